// gustguard operator page — the plots under the 3D view: attitude error, position error (navigation,
// and true in the simulator), the wind's push against its estimate per axis, and the wind speed, over
// a window the operator picks (10 s / 60 s / 5 min) of simulated flight time. The periods with
// compensation on and off are shaded; each plot has its unit on the y axis, flight time on the x axis,
// and a legend with the current values. Drawn as SVG by this file; the samples come from the live
// stream (app.js's page.onState) into a ring buffer of fixed size, so a long flight uses no more memory.
"use strict";

(() => {
  const CAPACITY = 12000;      // samples kept: 5 min of the 30 Hz stream, with room to spare
  const DRAW_MS = 250;         // the plots are redrawn at most 4 times a second
  const WINDOWS_S = [10, 60, 300];
  const HEIGHT_PX = 120;
  const M = { left: 46, right: 8, top: 6, bottom: 28 };  // plot margins, px (axis labels inside)
  const SVG_NS = "http://www.w3.org/2000/svg";
  const $ = (id) => document.getElementById(id);
  const KMH = 3.6;
  const wrap = (d) => ((d + 180) % 360 + 360) % 360 - 180;
  const num = (v) => (v === null || v === undefined || !Number.isFinite(v) ? NaN : v);

  const axisOf = (obj, axis) => (obj ? num(obj[axis]) : NaN);
  const attErr = (s, axis) => wrap(axisOf(s.attitude_deg, axis) - axisOf(s.attitude_ref_deg, axis));
  function truePosErr(s) {
    const p = s.true_position_m, sp = s.setpoint_m;
    return p && sp ? Math.hypot(num(p.n) - num(sp.n), num(p.e) - num(sp.e)) : NaN;
  }
  function windEst(s) {
    const w = s.wind_estimate;
    return w && w.valid ? num(w.speed_m_s) * KMH : NaN;
  }
  // Each plot: its title, the unit of its y axis, and its lines (label, the symbol in the tooltip, value).
  const PLOTS = [
    { id: "att", title: "Attitude error", unit: "deg", digits: 2, lines: [
      { key: "att_roll", label: "roll", tip: "roll angle minus its reference (Δφ), degrees", get: (s) => attErr(s, "roll") },
      { key: "att_pitch", label: "pitch", tip: "pitch angle minus its reference (Δθ), degrees", get: (s) => attErr(s, "pitch") }] },
    { id: "pos", title: "Position error, horizontal", unit: "m", digits: 2, unsigned: true, lines: [
      { key: "pos_nav", label: "navigation", tip: "distance from the setpoint by the navigation solution (what the controller sees)",
        get: (s) => num(s.position_error_m && s.position_error_m.horizontal) },
      { key: "pos_true", truth: true, label: "true (simulator)", tip: "distance from the setpoint of the simulator's true position", get: truePosErr }] },
    ...["roll", "pitch", "yaw"].map((axis) => ({
      id: `dist-${axis}`, title: `Wind push, ${axis}`, unit: "rad/s²", digits: 2, lines: [
        { key: `dist_${axis}`, truth: true, label: "true", tip: `the wind's true push on ${axis} (δ, simulator)`,
          get: (s) => axisOf(s.disturbance, axis) },
        { key: `est_${axis}`, label: "estimated", tip: `the observer's estimate of the push on ${axis} (δ̂), what compensation cancels`,
          get: (s) => axisOf(s.estimate, axis), dashed: true }] })),
    { id: "wind", title: "Wind speed", unit: "km/h", digits: 0, unsigned: true, lines: [
      { key: "wind_true", truth: true, label: "at the vehicle (true)", tip: "the simulator's wind at the vehicle, horizontal speed",
        get: (s) => num(s.wind && s.wind.current_speed_m_s) * KMH },
      { key: "wind_est", label: "estimated", tip: "the wind estimated from the translational observer (nominal drag model)",
        get: windEst, dashed: true }] },
  ];
  const LINES = PLOTS.flatMap((p) => p.lines);
  const COLORS = ["#4da3ff", "#ffa000"];

  // ---- the ring buffer: time, compensation, one Float32Array per line ----
  const ring = { t: new Float64Array(CAPACITY), comp: new Uint8Array(CAPACITY), head: 0, size: 0,
    v: Object.fromEntries(LINES.map((l) => [l.key, new Float32Array(CAPACITY)])), source: null, lastT: NaN };
  const ui = { window_s: 60, shown: true, dirty: false, built: false };
  window.__gustguard_plots = { ring, ui, capacity: CAPACITY, PLOTS };

  function clear() { ring.head = 0; ring.size = 0; ring.lastT = NaN; }
  function push(s) {
    const t = num(s.t);
    if (!Number.isFinite(t)) return;
    if (s.source !== ring.source || t < ring.lastT - 1e-6) { clear(); ring.source = s.source; } // a new flight
    if (t === ring.lastT) return;  // paused, or the same frame again
    const i = ring.head;
    ring.t[i] = t;
    ring.comp[i] = s.compensation ? 1 : 0;
    for (const l of LINES) ring.v[l.key][i] = l.get(s);
    ring.head = (i + 1) % CAPACITY;
    ring.size = Math.min(ring.size + 1, CAPACITY);
    ring.lastT = t;
    ui.dirty = true;
  }
  const at = (k) => (ring.head - ring.size + k + CAPACITY) % CAPACITY; // k-th oldest sample's slot

  // ---- axes ----
  function niceStep(span, count) {
    const raw = span / Math.max(1, count), p = 10 ** Math.floor(Math.log10(raw)), f = raw / p;
    return p * (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10);
  }
  function ticks(lo, hi, count) {
    const step = niceStep(hi - lo, count), out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return { step, values: out };
  }
  const tickText = (v, step) => (step >= 1 ? v.toFixed(0) : v.toFixed(Math.min(3, Math.ceil(-Math.log10(step)))));
  function el(tag, attrs, text) {
    const e = document.createElementNS(SVG_NS, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
    if (text !== undefined) e.textContent = text;
    return e;
  }

  // ---- building the panel once ----
  function build() {
    const grid = $("plots-grid");
    for (const p of PLOTS) {
      const fig = document.createElement("figure");
      fig.className = "plot";
      fig.id = `plot-${p.id}`;
      const cap = document.createElement("figcaption");
      const h = document.createElement("span");
      h.className = "plot-title";
      h.textContent = `${p.title} (${p.unit})`;
      const legend = document.createElement("span");
      legend.className = "legend";
      p.lines.forEach((l, n) => {
        const item = document.createElement("span");
        item.className = "legend-item" + (l.truth ? " truth" : "");
        item.title = l.tip;
        const sw = document.createElement("i");
        sw.className = "swatch" + (l.dashed ? " dashed" : "");
        sw.style.borderColor = COLORS[n];
        const value = document.createElement("b");
        value.id = `plot-val-${l.key}`;
        value.textContent = "—";
        item.append(sw, `${l.label} `, value);
        legend.append(item);
      });
      cap.append(h, legend);
      const svg = el("svg", { class: "plot-svg", role: "img", "aria-label": `${p.title}, ${p.unit}, against flight time` });
      fig.append(cap, svg);
      grid.append(fig);
    }
    for (const w of WINDOWS_S) {
      const b = $(`plots-win-${w}`);
      b.addEventListener("click", () => { ui.window_s = w; ui.dirty = true; pressWindow(); draw(); });
    }
    $("plots-toggle").addEventListener("click", () => {
      ui.shown = !ui.shown;
      $("plots").classList.toggle("collapsed", !ui.shown);
      $("plots-toggle").setAttribute("aria-expanded", String(ui.shown));
      $("plots-toggle").textContent = ui.shown ? "Hide plots" : "Show plots";
      ui.dirty = true;
    });
    pressWindow();
    ui.built = true;
  }
  function pressWindow() {
    for (const w of WINDOWS_S) $(`plots-win-${w}`).setAttribute("aria-pressed", String(w === ui.window_s));
  }

  // ---- drawing ----
  function visibleRange() { // [first k, count] of the samples inside the window
    if (!ring.size) return [0, 0];
    const tEnd = ring.t[at(ring.size - 1)], tStart = tEnd - ui.window_s;
    let lo = 0, hi = ring.size - 1;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (ring.t[at(mid)] < tStart) lo = mid + 1; else hi = mid; }
    return [lo, ring.size - lo];
  }
  function drawPlot(p, first, count, tEnd) {
    const fig = $(`plot-${p.id}`), svg = fig.querySelector("svg");
    const width = Math.max(160, Math.floor(svg.clientWidth || fig.clientWidth || 300));
    svg.setAttribute("viewBox", `0 0 ${width} ${HEIGHT_PX}`);
    svg.setAttribute("height", String(HEIGHT_PX));
    const x0 = M.left, x1 = width - M.right, y0 = M.top, y1 = HEIGHT_PX - M.bottom;
    const tStart = tEnd - ui.window_s;
    const X = (t) => x0 + (x1 - x0) * (t - tStart) / ui.window_s;
    let lo = Infinity, hi = -Infinity;
    for (const l of p.lines) {
      const a = ring.v[l.key];
      for (let k = first; k < first + count; k++) { const v = a[at(k)]; if (v < lo) lo = v; if (v > hi) hi = v; }
    }
    if (!Number.isFinite(lo)) { lo = -1; hi = 1; }
    lo = Math.min(lo, 0); hi = Math.max(hi, 0);
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const Y = (v) => y1 - (y1 - y0) * (v - lo) / (hi - lo);
    const parts = [];
    // compensation periods: one band per run of equal state
    let runStart = first;
    for (let k = first; count && k <= first + count; k++) {
      if (k < first + count && ring.comp[at(k)] === ring.comp[at(runStart)]) continue;
      const on = ring.comp[at(runStart)] === 1;
      const tA = ring.t[at(runStart)], tB = k < first + count ? ring.t[at(k)] : tEnd;
      const xa = Math.max(x0, X(tA)), xb = Math.min(x1, X(tB));
      if (xb > xa) parts.push(el("rect", { class: on ? "shade-on" : "shade-off", x: xa.toFixed(1), y: y0,
        width: (xb - xa).toFixed(1), height: y1 - y0, "data-from-t": tA.toFixed(2), "data-to-t": tB.toFixed(2) }));
      runStart = k;
    }
    // axes, grid and tick labels
    const yt = ticks(lo, hi, 4);
    for (const v of yt.values) {
      parts.push(el("line", { class: "grid", x1: x0, x2: x1, y1: Y(v).toFixed(1), y2: Y(v).toFixed(1) }));
      parts.push(el("text", { class: "tick y", x: x0 - 4, y: (Y(v) + 4).toFixed(1), "text-anchor": "end" }, tickText(v, yt.step)));
    }
    const xt = ticks(tStart, tEnd, Math.max(2, Math.floor((x1 - x0) / 70)));
    for (const v of xt.values) {
      parts.push(el("line", { class: "tickmark", x1: X(v).toFixed(1), x2: X(v).toFixed(1), y1: y1, y2: y1 + 4 }));
      parts.push(el("text", { class: "tick x", x: X(v).toFixed(1), y: y1 + 15, "text-anchor": "middle" }, tickText(v, xt.step)));
    }
    parts.push(el("line", { class: "axis", x1: x0, x2: x0, y1: y0, y2: y1 }));
    parts.push(el("line", { class: "axis", x1: x0, x2: x1, y1: y1, y2: y1 }));
    parts.push(el("text", { class: "axis-label y", x: 11, y: (y0 + y1) / 2, "text-anchor": "middle",
      transform: `rotate(-90 11 ${(y0 + y1) / 2})` }, p.unit));
    parts.push(el("text", { class: "axis-label x", x: x1, y: HEIGHT_PX - 2, "text-anchor": "end" }, "flight time, s (simulated)"));
    // the lines: per pixel column the first, lowest, highest and last sample (keeps the peaks)
    const cols = Math.max(1, Math.round(x1 - x0));
    p.lines.forEach((l, n) => {
      const a = ring.v[l.key], pts = [];
      let col = -1, mn = 0, mx = 0, last = 0, tCol = 0;
      const flush = () => { if (col >= 0) pts.push([tCol, mn], [tCol, mx], [tCol, last]); };
      for (let k = first; k < first + count; k++) {
        const v = a[at(k)];
        if (!Number.isFinite(v)) { flush(); col = -1; pts.push(null); continue; }
        const t = ring.t[at(k)], c = Math.floor(cols * (t - tStart) / ui.window_s);
        if (c !== col) { flush(); col = c; mn = mx = v; tCol = t; pts.push([t, v]); } else { mn = Math.min(mn, v); mx = Math.max(mx, v); }
        last = v;
      }
      flush();
      let d = "", pen = false;
      for (const pt of pts) {
        if (!pt) { pen = false; continue; }
        d += `${pen ? "L" : "M"}${X(pt[0]).toFixed(1)} ${Y(pt[1]).toFixed(1)}`;
        pen = true;
      }
      if (d) parts.push(el("path", { class: "trace" + (l.dashed ? " dashed" : ""), d, stroke: COLORS[n], "data-line": l.key }));
    });
    svg.replaceChildren(...parts);
    for (const l of p.lines) {
      const v = count ? ring.v[l.key][at(first + count - 1)] : NaN;
      const text = Number.isFinite(v) ? `${v >= 0 && !p.unsigned ? "+" : ""}${v.toFixed(p.digits)} ${p.unit}` : "—";
      const b = $(`plot-val-${l.key}`);
      if (b.textContent !== text) b.textContent = text;
    }
  }
  function draw() {
    if (!ui.built || !ui.shown) return;
    ui.dirty = false;
    const [first, count] = visibleRange();
    const tEnd = ring.size ? ring.t[at(ring.size - 1)] : ui.window_s;
    const sim = window.__gustguard && window.__gustguard.state && window.__gustguard.state.source === "sim";
    for (const p of PLOTS) {
      // a vehicle has no true wind push, true position or true wind: those plots and lines say so
      const fig = $(`plot-${p.id}`);
      fig.classList.toggle("no-truth", !sim);
      drawPlot(p, first, count, tEnd);
    }
  }

  document.addEventListener("DOMContentLoaded", () => {
    build();
    const g = window.__gustguard;
    if (g && g.onState) g.onState.push(push);
    setInterval(() => { if (ui.dirty) draw(); }, DRAW_MS);
    window.addEventListener("resize", () => { ui.dirty = true; });
  });
})();
