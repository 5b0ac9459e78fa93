// gustguard operator page — getting ready, and the simulator's pace:
// * while the server says "starting" (GET /api/health and the stream's state.status, with
//   state.starting_reason: e.g. the flight code compiling on a first start) a banner says so and
//   every action on the page is disabled with that reason beside it and in its tooltip; a click that
//   still reaches one is stopped and the reason shown. Everything is enabled again once the loop runs.
// * the speed control (1×, 2×, 5×, 10×; PUT /api/sim/speedup) and the status bar's simulated and
//   real time of the flight (state.sim_time_s, state.real_time_s).
// Uses app.js's api() and fmtTime().
"use strict";

(() => {
  const ENFORCE_MS = 200;
  const HEALTH_MS = 1000;
  const $ = (id) => document.getElementById(id);
  const g = () => window.__gustguard || {};
  const st = { starting: false, reason: "", health: null, healthAt: 0 };
  window.__gustguard_status = st; // for tests
  // the controls that act; viewing controls (plot window, pictures, Help, login) carry data-view-only
  const ACTIONS = "main button, main input, main select, main textarea, #sim-speed";

  function reasonNow() {
    const s = g().state;
    if (s && s.status === "starting") return s.starting_reason || "the flight loop is getting ready";
    const h = st.health;
    if (h && h.status === "starting" && (!s || s.status === undefined)) return h.starting_reason || "the flight loop is getting ready";
    return "";
  }

  function hold(reason) {
    for (const c of document.querySelectorAll(ACTIONS)) {
      if (c.closest("[data-view-only]")) continue;
      if (!c.dataset.heldByStart) {
        if (c.disabled) continue;  // disabled for its own reason already
        c.dataset.heldByStart = "1";
        c.dataset.titleBefore = c.title || "";
      }
      c.disabled = true;
      c.title = `not yet — ${reason}`;
    }
  }
  function release() {
    for (const c of document.querySelectorAll("[data-held-by-start]")) {
      c.disabled = false;
      c.title = c.dataset.titleBefore || "";
      delete c.dataset.heldByStart;
      delete c.dataset.titleBefore;
    }
  }

  function enforce() {
    const reason = reasonNow();
    const starting = !!reason;
    if (starting) hold(reason);
    if (starting !== st.starting || reason !== st.reason) {
      st.starting = starting;
      st.reason = reason;
      $("starting-banner").hidden = !starting;
      $("starting-reason").textContent = reason;
      document.body.classList.toggle("starting", starting);
      if (!starting) release();
    }
    renderTimes();
  }

  // a click or submit that still reaches an action while starting is stopped, with the reason shown
  function block(ev) {
    if (!st.starting) return;
    const c = ev.target.closest && ev.target.closest("button, input, select, form");
    if (!c || c.closest("[data-view-only]") || !c.closest("main, #sim-speed")) return;
    ev.preventDefault();
    ev.stopImmediatePropagation();
    $("starting-refused").textContent = `Not done: ${st.reason}. It will work once the flight loop runs.`;
  }

  async function pollHealth() {
    try {
      const r = await fetch("/api/health");
      if (r.ok) st.health = await r.json();
    } catch (_) { /* the stream state says "LOST" */ }
  }

  // ---- the simulator's pace and the two clocks ----
  function renderTimes() {
    const s = g().state;
    if (!s) return;
    const sim = s.source === "sim";
    const sp = Number(s.speedup);
    $("st-speed-box").hidden = !sim || !Number.isFinite(sp);
    const real = $("st-real");
    const realS = Number(s.real_time_s);
    real.parentElement.hidden = !Number.isFinite(realS);
    const text = fmtTime(realS);
    if (real.textContent !== text) real.textContent = text;
    const sel = $("sim-speed");
    if (Number.isFinite(sp) && document.activeElement !== sel && !sel.dataset.busy) {
      const want = String(sp);
      if (![...sel.options].some((o) => o.value === want)) {
        const o = document.createElement("option");
        o.value = want; o.textContent = `${sp}×`;
        sel.append(o);
      }
      if (sel.value !== want) sel.value = want;
    }
    const ach = Number(s.achieved_speedup);
    const note = Number.isFinite(ach) && Number.isFinite(sp) && sp > 1 && ach < 0.9 * sp
      ? `flying at ${ach.toFixed(1)}× (this computer cannot keep ${sp}×)` : "";
    const el = $("st-speed-note");
    if (el.textContent !== note) el.textContent = note;
  }
  async function setSpeed() {
    const sel = $("sim-speed");
    sel.dataset.busy = "1";
    try {
      const r = await api("PUT", "/api/sim/speedup", { speedup: Number(sel.value) });
      $("st-speed-note").textContent = `${r.speedup}×`;
    } catch (err) {
      $("st-speed-note").textContent = `speed refused — ${err.message}`;
    } finally {
      delete sel.dataset.busy;
    }
  }

  document.addEventListener("click", block, true);
  document.addEventListener("submit", block, true);
  document.addEventListener("DOMContentLoaded", () => {
    $("sim-speed").addEventListener("change", setSpeed);
    pollHealth().then(enforce);
    setInterval(() => { if (st.starting || !g().state) pollHealth(); }, HEALTH_MS);
    setInterval(enforce, ENFORCE_MS);
  });
})();
