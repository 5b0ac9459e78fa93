// gustguard operator page — the "Is it helping?" card: this flight's errors with compensation on
// against off, in words and numbers (GET /api/helping, tallied by the server over the whole flight),
// and during a live survey the lines flown with compensation on against off (tilt, camera rate,
// photos: GET /api/mission's per-line summary, which static/mission.js fetches).
"use strict";

(() => {
  const POLL_MS = 1000;
  const MIN_S = 5;  // seconds of each state before the two are compared
  const $ = (id) => document.getElementById(id);
  const ui = { data: null, key: "" };
  window.__gustguard_helping = ui; // for tests

  const n = (v, d) => (v === null || v === undefined || !Number.isFinite(v) ? "—" : Number(v).toFixed(d));
  function dur(s) {
    if (!Number.isFinite(s)) return "—";
    return s >= 60 ? `${Math.floor(s / 60)} min ${Math.round(s % 60)} s` : `${s.toFixed(0)} s`;
  }
  function cell(tag, text, title) {
    const c = document.createElement(tag);
    c.textContent = text;
    if (title) c.title = title;
    return c;
  }
  // "lower by 62 %" / "higher by 10 %" of on against off, or null when either is missing
  function change(on, off) {
    if (!Number.isFinite(on) || !Number.isFinite(off) || off <= 0) return null;
    return 100 * (on - off) / off;
  }

  function verdict(h) {
    const on = h.on, off = h.off;
    if (on.seconds < MIN_S || off.seconds < MIN_S) {
      const need = on.seconds < MIN_S ? "on" : "off";
      return { cls: "", text: `Not known yet: this flight has ${dur(on.seconds)} with compensation on and ` +
        `${dur(off.seconds)} off. Fly at least ${MIN_S} s with it ${need} (the switch above) to compare.` };
    }
    const att = change(on.tilt_error_rms_deg, off.tilt_error_rms_deg);
    const posOn = Number.isFinite(on.true_position_error_rms_m) ? on.true_position_error_rms_m : on.position_error_rms_m;
    const posOff = Number.isFinite(off.true_position_error_rms_m) ? off.true_position_error_rms_m : off.position_error_rms_m;
    const pos = change(posOn, posOff);
    const says = (c) => (c === null ? "no figure" : `${Math.abs(c).toFixed(0)} % ${c <= 0 ? "lower" : "higher"}`);
    const helping = att !== null && att < -5;
    const hurting = att !== null && att > 5;
    const head = helping ? "Yes" : hurting ? "No — it is worse" : "About the same";
    let text = `${head}: with compensation on the attitude error is ${says(att)} ` +
      `(${n(on.tilt_error_rms_deg, 2)}° against ${n(off.tilt_error_rms_deg, 2)}° RMS) and the position error ` +
      `${says(pos)} (${n(posOn, 2)} m against ${n(posOff, 2)} m), over ${dur(on.seconds)} on and ${dur(off.seconds)} off.`;
    const wOn = on.wind_mean_m_s, wOff = off.wind_mean_m_s;
    if (Number.isFinite(wOn) && Number.isFinite(wOff)) {
      text += ` Mean wind ${n(wOn * 3.6, 0)} km/h while on, ${n(wOff * 3.6, 0)} km/h while off`;
      text += Math.abs(wOn - wOff) > 0.2 * Math.max(wOn, wOff, 1) ? " — not the same wind, so compare with care." : ".";
    }
    return { cls: helping ? "good" : hurting ? "bad" : "", text };
  }

  const unit = (v, d, u) => (Number.isFinite(v) ? `${n(v, d)} ${u}` : "—");
  const ROWS = [
    ["time flown", (p) => dur(p.seconds), "simulated flight time with compensation in this state"],
    ["attitude error RMS", (p) => unit(p.tilt_error_rms_deg, 2, "°"), "roll and pitch against their reference, √(Δφ² + Δθ²)"],
    ["position error RMS", (p) => unit(p.position_error_rms_m, 2, "m"), "horizontal, navigation solution against the setpoint"],
    ["true position error RMS", (p) => unit(p.true_position_error_rms_m, 2, "m"), "horizontal, the simulator's true position against the setpoint"],
    ["mean wind", (p) => unit(Number.isFinite(p.wind_mean_m_s) ? p.wind_mean_m_s * 3.6 : NaN, 0, "km/h"), "true in the simulator, else the estimate"],
  ];
  function renderFlight(h) {
    const v = verdict(h);
    const el = $("help-verdict");
    el.textContent = v.text;
    el.className = "verdict " + v.cls;
    const body = $("help-rows");
    body.replaceChildren();
    for (const [label, f, tip] of ROWS) {
      if (label.startsWith("true") && h.source !== "sim") continue;
      const tr = document.createElement("tr");
      tr.append(cell("th", label, tip), cell("td", f(h.on)), cell("td", f(h.off)));
      body.append(tr);
    }
    $("help-since").textContent = `since flight time ${n(h.since_t, 0)} s` +
      (h.switches ? ` · ${h.switches} switch${h.switches > 1 ? "es" : ""}` : " · no switch yet");
  }

  // ---- the live survey, line by line ----
  function lineState(ln) {
    if (!ln.photos) return "—";
    return ln.photos_compensated === ln.photos ? "on" : ln.photos_compensated === 0 ? "off" : "mixed";
  }
  function renderSurvey(detail) {
    const lines = ((detail && detail.lines_summary) || []).filter((ln) => ln.state !== "planned");
    $("help-survey").hidden = !lines.length;
    if (!lines.length) return;
    const body = $("help-line-rows");
    body.replaceChildren();
    const groups = { on: [], off: [] };
    for (const ln of lines) {
      const st = lineState(ln);
      if (groups[st]) groups[st].push(ln);
      const tr = document.createElement("tr");
      tr.dataset.comp = st;
      tr.append(cell("td", `${ln.line}${ln.state === "flying" ? " ▸" : ""}`), cell("td", st),
        cell("td", n(ln.tilt_rms_deg, 2)), cell("td", n(ln.body_rate_rms_deg_s, 1)),
        cell("td", `${ln.photos} (${ln.photos_compensated})`));
      body.append(tr);
    }
    const mean = (xs, k) => { const v = xs.map((x) => x[k]).filter(Number.isFinite); return v.length ? v.reduce((a, b) => a + b, 0) / v.length : NaN; };
    const say = (g, name) => (g.length ? `${g.length} line${g.length > 1 ? "s" : ""} ${name}: tilt ${n(mean(g, "tilt_rms_deg"), 2)}°, ` +
      `camera rate ${n(mean(g, "body_rate_rms_deg_s"), 1)} °/s, ${g.reduce((a, x) => a + x.photos, 0)} photos` : `no line ${name}`);
    $("help-survey-summary").textContent = `${say(groups.on, "with compensation on")}; ${say(groups.off, "with it off")}.`;
  }

  async function poll() {
    try {
      const res = await fetch("/api/helping");
      if (!res.ok) return;
      ui.data = await res.json();
      renderFlight(ui.data);
    } catch (_) { /* the status bar shows the stream state */ }
    const ms = window.__gustguard_mission;
    renderSurvey(ms && ms.detail);
  }

  document.addEventListener("DOMContentLoaded", () => {
    poll();
    setInterval(poll, POLL_MS);
  });
})();
