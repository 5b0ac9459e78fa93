// gustguard operator page — the Vehicle card (a MAVLink vehicle: PX4 or ArduPilot) and what changes
// on the page when the source is a vehicle rather than the simulator. Self-contained: reads the live
// state app.js keeps (window.__gustguard), acts through the same HTTP API (/api/vehicle/*).
//
// Arm/disarm needs a press-and-hold (HOLD_MS) as QGroundControl's slide-to-confirm does; every
// control is enabled only when it can work, and the reason is shown when it cannot.
"use strict";

(() => {
  const HOLD_MS = 1200;
  const REFRESH_MS = 200;
  const $ = (id) => document.getElementById(id);
  const g = () => window.__gustguard || {};
  const veh = { modesFor: null, busy: false, holdTimer: null, holdStart: 0, holdAnim: null };

  async function call(method, path, body) {
    const headers = body === undefined ? {} : { "Content-Type": "application/json" };
    const token = sessionStorage.getItem("gustguard.operatorToken") || "";
    if (token) headers.Authorization = `Bearer ${token}`;
    const res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
    const text = await res.text();
    let data = null;
    try { data = text ? JSON.parse(text) : null; } catch (_) { data = text; }
    if (!res.ok) {
      const d = data && data.detail;
      throw new Error(`${res.status}: ${Array.isArray(d) ? d.map((x) => x.msg).join("; ") : (d || res.statusText)}`);
    }
    return data;
  }

  function say(text, ok) {
    const el = $("veh-msg");
    el.textContent = text;
    el.className = "msg " + (ok ? "good" : "bad");
  }

  async function act(label, method, path, body) {
    if (veh.busy) return;
    veh.busy = true;
    say(`${label}…`, true);
    try {
      const r = await call(method, path, body);
      const state = `${r.armed ? "armed" : "disarmed"}, ${r.mode}`;
      say(`${label}: ${r.confirmed ? "done" : "accepted, not confirmed yet"} — ${state}${r.note ? ` (${r.note})` : ""}`,
        true);
    } catch (err) {
      say(`${label} refused — ${err.message}`, false);
    } finally {
      veh.busy = false;
    }
  }

  // ---- what can work now, and why not ----
  function blockers(s) {
    const link = s.link || {};
    const why = {};
    const all = why.all = !g().operator ? "viewer: log in as operator to command the vehicle"
      : link.state !== "connected" ? `link ${link.state || "down"}`
        : !link.autopilot_kind ? "autopilot not PX4 or ArduPilot: its commands are unknown"
          : veh.busy ? "waiting for the vehicle's answer" : "";
    const flying = ["in_air", "takeoff", "landing"].includes(link.landed_state);
    why.arm = all || (!s.armed && !link.position_estimate ? "no position estimate yet (the vehicle's EKF)"
      : s.armed && flying ? "in the air: land first" : "");
    why.mode = all || (!veh.modesFor ? "mode list not loaded" : "");
    why.takeoff = all || (!s.armed ? "not armed: hold the arm button first"
      : flying ? "already in the air" : !link.position_estimate ? "no position estimate" : "");
    why.land = all || (!s.armed ? "not armed" : "");
    why.rtl = all || (!s.armed ? "not armed" : !link.home_known ? "home position not known yet" : "");
    return why;
  }

  function enable(id, reason) {
    const el = $(id);
    el.disabled = !!reason;
    el.title = reason || "";
  }

  async function loadModes(kind) {
    veh.modesFor = null;
    try {
      const m = await call("GET", "/api/vehicle/modes");
      const sel = $("veh-mode-select");
      sel.replaceChildren();
      for (const name of m.modes) {
        const o = document.createElement("option");
        o.value = name; o.textContent = name;
        sel.append(o);
      }
      if (m.current && m.modes.includes(m.current)) sel.value = m.current;
      veh.takeoffMode = m.takeoff_mode;
      veh.modesFor = kind;
    } catch (_) { /* retried on the next refresh */ }
  }

  // ---- simulator-only controls, the wind card's source ----
  function pageForSource(s) {
    const onVehicle = s.source === "mavlink";
    for (const id of ["btn-pause", "btn-reset"]) { if ($(id)) $(id).hidden = onVehicle; }
    const ws = $("wind-source");
    if (ws) {
      const w = s.wind || {};
      const text = s.source === "sim" ? "now, at the vehicle (true wind, simulator)"
        : onVehicle ? (Number.isFinite(w.current_speed_m_s) ? "the vehicle's own wind estimate (its telemetry)"
          : "no wind numbers: the vehicle sends no wind estimate")
          : `recorded (${s.source})`;
      if (ws.textContent !== text) ws.textContent = text;
    }
  }

  // The link's quality (loss from sequence numbers, message rate, the radio's own RADIO_STATUS where one
  // reports) and whether it is signed (MAVLink 2 signing: no stranger on the channel can command it).
  function renderLinkQuality(link) {
    let el = $("veh-link");
    if (!el) {
      el = document.createElement("p");
      el.id = "veh-link";
      el.className = "hint";
      document.querySelector("#card-vehicle .veh-state").after(el);
    }
    const parts = [];
    if (Number.isFinite(link.packet_loss_pct)) parts.push(`loss ${link.packet_loss_pct.toFixed(1)} %`);
    if (Number.isFinite(link.telemetry_msgs_per_s)) parts.push(`${Math.round(link.telemetry_msgs_per_s)} msg/s`);
    const radio = link.radio;
    if (radio) parts.push(`radio RSSI ${radio.rssi} / remote ${radio.remrssi}, ${radio.rxerrors} rx errors`);
    if (link.budget) parts.push(`telemetry ${link.budget}`);
    const sig = link.signing || {};
    parts.push(sig.enabled ? (sig.signed_in > 0 ? "signed both ways" : "signing ours (the vehicle's not signed yet)")
      : "not signed: anyone on the channel can command it");
    const t = `link: ${parts.join(" · ")}`;
    if (el.textContent !== t) el.textContent = t;
    el.dataset.signed = sig.enabled && sig.signed_in > 0 ? "yes" : "no";
  }

  function render() {
    const s = g().state;
    if (!s) return;
    pageForSource(s);
    const card = $("card-vehicle");
    card.hidden = s.source !== "mavlink";
    if (card.hidden) return;
    const link = s.link || {};
    const kind = link.autopilot_kind || null;
    if (kind && veh.modesFor !== kind && !veh.loading) {
      veh.loading = true;
      loadModes(kind).finally(() => { veh.loading = false; });
    }
    $("veh-autopilot").textContent = kind ? `${link.autopilot}${link.gustguard_onboard ? " + gustguard" : ""}` : "—";
    const armed = $("veh-armed");
    armed.textContent = s.armed ? "ARMED" : "disarmed";
    armed.className = s.armed ? "bad" : "";
    $("veh-mode").textContent = s.mode || "—";
    $("veh-landed").textContent = (link.landed_state || "—").replace("_", " ");
    $("veh-frame").textContent = link.frame ? link.frame + (link.frame_known ? "" : " (no ground estimate)") : "reading…";
    renderLinkQuality(link);
    const btn = $("veh-arm");
    if (!veh.holdTimer) btn.textContent = s.armed ? "Hold to disarm" : "Hold to arm";
    btn.classList.toggle("armed", !!s.armed);
    const why = blockers(s);
    enable("veh-arm", why.arm);
    enable("veh-mode-select", why.mode);
    enable("veh-mode-set", why.mode);
    enable("veh-alt", why.takeoff);
    enable("veh-takeoff", why.takeoff);
    enable("veh-land", why.land);
    enable("veh-rtl", why.rtl);
    const sel = $("veh-mode-select");
    if (document.activeElement !== sel && !veh.modeEdited && [...sel.options].some((o) => o.value === s.mode)) {
      sel.value = s.mode;
    }
    const reasons = [["arm", why.arm], ["take off", why.takeoff], ["land / RTL", why.land || why.rtl]]
      .filter(([, r]) => r).map(([what, r]) => `${what}: ${r}`);
    const first = why.all || reasons.join(" · ");
    const hint = veh.takeoffMode && !why.takeoff && s.mode !== veh.takeoffMode
      ? `take off switches to ${veh.takeoffMode} first (${link.autopilot} takes off only in ${veh.takeoffMode})` : "";
    const text = [first, hint].filter(Boolean).join(" · ");
    if ($("veh-why").textContent !== text) $("veh-why").textContent = text;
  }

  // ---- hold-to-arm ----
  function holdStart(ev) {
    const btn = $("veh-arm");
    if (btn.disabled || veh.holdTimer) return;
    if (ev) ev.preventDefault();
    const arming = !(g().state && g().state.armed);
    veh.holdStart = performance.now();
    btn.textContent = arming ? "keep holding to arm…" : "keep holding to disarm…";
    veh.holdAnim = setInterval(() => {
      const pct = Math.min(100, (performance.now() - veh.holdStart) / HOLD_MS * 100);
      btn.style.setProperty("--hold", `${pct.toFixed(0)}%`);
    }, 30);
    veh.holdTimer = setTimeout(() => {
      holdEnd();
      act(arming ? "arm" : "disarm", "POST", "/api/vehicle/arm", { armed: arming });
    }, HOLD_MS);
  }
  function holdEnd() {
    clearTimeout(veh.holdTimer);
    clearInterval(veh.holdAnim);
    veh.holdTimer = null;
    $("veh-arm").style.setProperty("--hold", "0%");
  }
  function holdCancel() {
    if (!veh.holdTimer) return;
    holdEnd();
    say("released too early: nothing sent (hold the button to confirm)", false);
  }

  document.addEventListener("DOMContentLoaded", () => {
    const btn = $("veh-arm");
    btn.addEventListener("pointerdown", holdStart);
    btn.addEventListener("pointerup", holdCancel);
    btn.addEventListener("pointerleave", holdCancel);
    btn.addEventListener("pointercancel", holdCancel);
    btn.addEventListener("keydown", (ev) => { if ((ev.key === " " || ev.key === "Enter") && !ev.repeat) holdStart(ev); });
    btn.addEventListener("keyup", (ev) => { if (ev.key === " " || ev.key === "Enter") holdCancel(); });
    $("veh-mode-select").addEventListener("change", () => { veh.modeEdited = true; });
    $("veh-mode-set").addEventListener("click", () => {
      const mode = $("veh-mode-select").value;
      veh.modeEdited = false;
      act(`mode ${mode}`, "PUT", "/api/vehicle/mode", { mode });
    });
    $("veh-takeoff").addEventListener("click", () => {
      const alt = Number($("veh-alt").value);
      if (!Number.isFinite(alt) || alt < 1 || alt > 500) { say("takeoff altitude must be 1..500 m above home", false); return; }
      act(`take off to ${alt} m`, "POST", "/api/vehicle/takeoff", { altitude_m: alt });
    });
    $("veh-land").addEventListener("click", () => act("land", "POST", "/api/vehicle/land"));
    $("veh-rtl").addEventListener("click", () => act("return to launch", "POST", "/api/vehicle/rtl"));
    setInterval(render, REFRESH_MS);
  });
})();
