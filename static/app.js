// gustguard operator page: live state over WS /api/stream, commands over the HTTP API.
// Plain JS, no build step. Units at the display edge: degrees, metres, km/h, "from" bearings.
"use strict";

const KMH_PER_M_S = 3.6;
const RENDER_INTERVAL_MS = 100; // the DOM is redrawn at most 10 times a second
const $ = (id) => document.getElementById(id);

const page = {
  state: null,        // latest /api/state object
  dirty: false,       // a new state arrived since the last render
  params: [],         // /api/params
  editedGains: new Set(),
  stream: null,
  streamFrames: 0,
  onState: [],        // called with every state the stream brings (static/plots.js keeps its samples)
};
window.__gustguard = page; // for tests and for curious operators

// ---------- access control: anyone may watch, the operator token acts ----------
// The token arrives once in the login URL (?token=…, printed by `gustguard serve`); it is kept
// in sessionStorage (this tab, this browser session) and removed from the address bar at once.
const TOKEN_KEY = "gustguard.operatorToken";
function takeTokenFromUrl() {
  const url = new URL(location.href);
  const t = url.searchParams.get("token");
  if (t === null) return;
  if (t) sessionStorage.setItem(TOKEN_KEY, t);
  url.searchParams.delete("token");
  history.replaceState(history.state, "", url.pathname + url.search + url.hash);
}
takeTokenFromUrl();
function operatorToken() { return sessionStorage.getItem(TOKEN_KEY) || ""; }
function askForToken(why) {
  const t = window.prompt(`${why}\nOperator token (printed by "gustguard serve" in the login URL, ?token=…):`);
  if (t === null || !t.trim()) return false;
  sessionStorage.setItem(TOKEN_KEY, t.trim());
  return true;
}
async function refreshRole() {
  try {
    const a = await api("GET", "/api/auth");
    const was = page.operator;
    page.operator = !!a.operator;
    if (page.viewReady && was !== undefined && was !== page.operator) showView(); // the 3D panel follows the login
    setText("st-role", !a.auth ? "operator (no auth)" : a.operator ? "operator" : "viewer",
      a.operator ? "operator" : "");
    $("btn-login").textContent = a.operator && a.auth ? "log out" : "operator login";
    $("btn-login").hidden = !a.auth;
  } catch (_) { /* the status bar shows the stream state */ }
}

// ---------- formatting ----------
function fmt(v, digits = 1, signed = true) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  const s = v.toFixed(digits);
  return signed && v >= 0 ? "+" + s : s;
}
function bearing(north, east) { // compass bearing of a direction, 0..360
  return ((Math.atan2(east, north) * 180 / Math.PI) + 360) % 360;
}
function fmtBearing(deg) {
  if (deg === null || deg === undefined || !Number.isFinite(deg)) return "—";
  return String(Math.round(deg) % 360).padStart(3, "0") + "°";
}
function fmtTime(t) {
  if (!Number.isFinite(t)) return "—";
  const m = Math.floor(t / 60), s = t - 60 * m;
  return `${String(m).padStart(2, "0")}:${s.toFixed(1).padStart(4, "0")}`;
}
function wrapDeg(d) { return ((d + 180) % 360 + 360) % 360 - 180; }
function setText(id, text, cls) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
  if (cls !== undefined) el.className = cls;
}

// ---------- HTTP ----------
async function api(method, path, body, retried = false) {
  const headers = body === undefined ? {} : { "Content-Type": "application/json" };
  const token = operatorToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  const res = await fetch(path, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (res.status === 401 && !retried) { // ask once, then try again with the token
    if (token) sessionStorage.removeItem(TOKEN_KEY);
    if (askForToken(token ? "That operator token was refused." : "This action needs the operator.")) {
      const again = await api(method, path, body, true);
      refreshRole();
      return again;
    }
    refreshRole();
    throw new Error("401: operator token required — nothing changed");
  }
  if (res.status === 401) { sessionStorage.removeItem(TOKEN_KEY); refreshRole(); }
  const text = await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch (_) { data = text; }
  if (!res.ok) {
    const detail = data && data.detail;
    const reason = Array.isArray(detail) ? detail.map((d) => d.msg).join("; ") : (detail || res.statusText);
    const err = new Error(`${res.status}: ${reason}`);
    err.status = res.status;
    err.detail = Array.isArray(detail) ? detail : []; // FastAPI's [{loc: [..., field], msg}]: showFieldErrors
    throw err;
  }
  return data;
}
function say(id, text, ok) {
  const el = $(id);
  el.textContent = text;
  el.className = "msg " + (ok ? "good" : "bad");
}

// ---------- live stream ----------
function connectStream() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${proto}//${location.host}/api/stream`);
  page.stream = ws;
  ws.onopen = () => setText("st-stream", "live", "good");
  ws.onmessage = (ev) => {
    page.state = JSON.parse(ev.data);
    page.streamFrames += 1;
    page.dirty = true;
    for (const fn of page.onState) {
      try { fn(page.state); } catch (err) { console.error(err); }
    }
  };
  ws.onclose = () => {
    setText("st-stream", "LOST — retrying", "bad");
    setTimeout(connectStream, 1000);
  };
  ws.onerror = () => ws.close();
}

// ---------- rendering ----------
function render() {
  const s = page.state;
  if (!s || !page.dirty) return;
  page.dirty = false;

  setText("st-source", s.source === "sim" ? "SIMULATOR" : String(s.source).toUpperCase());
  setText("st-link", linkText(s.link), linkClass(s.link));
  setText("st-time", fmtTime(s.t));
  // a replay's frames carry the loop rate recorded in that flight, not this server's
  setText("st-loop-label", s.source === "replay" ? "recorded loop" : "loop");
  setText("st-loop", Number.isFinite(s.loop_hz) ? `${Math.round(s.loop_hz)} Hz` : "—",
    s.source === "sim" && s.loop_hz < 900 ? "bad" : "");
  $("st-paused").hidden = !s.paused;
  const alarms = (s.alerts || []).filter((a) => alertLevel(a) === "alarm"); // INFO / NOTICE are no alarm
  const alert = alarms.length ? alarms[alarms.length - 1] : "";
  $("st-alert").hidden = !alert;
  setText("st-alert", alert ? `⚠ ${alert}` : "");
  renderAlerts(s.alerts || []);
  const replaying = s.source === "replay";
  document.body.classList.toggle("replaying", replaying);
  $("st-replay").hidden = !replaying;
  $("card-replay").hidden = !replaying;
  if (replaying && page.replay && page.replay.active) {
    setText("st-replay", `REPLAY ${page.replay.speed}×`);
    setText("replay-name", page.replay.name);
    // where in the recording (session time, which goes on across a reset) against its end; the
    // flight time (the status bar's) too when a reset made them differ
    const pos = Number.isFinite(s.session_t) ? s.session_t : s.t;
    setText("replay-pos", `${fmtTime(pos)} of ${fmtTime(page.replay.end_s)}`
      + (Math.abs(pos - s.t) > 0.05 ? ` · flight time ${fmtTime(s.t)}` : "") + (s.paused ? " · paused" : ""));
    setText("btn-replay-pause", s.paused ? "Resume" : "Pause");
    const note = page.replay.record_note || "";
    $("replay-note").hidden = !note;
    setText("replay-note", note ? `not in this record: ${note}` : "");
  }

  const sw = $("comp-switch");
  const on = !!s.compensation;
  if (sw.getAttribute("aria-checked") !== String(on)) sw.setAttribute("aria-checked", String(on));
  setText("comp-switch", on ? "ON — compensating" : `OFF — ${page.baselineLabel || "PID baseline"}`,
          "switch " + (on ? "on" : "off"));
  const settling = $("comp-settling");  // compensation fading in after an observer-gain change
  if (settling) settling.hidden = !s.compensation_settling;
  setText("btn-pause", s.paused ? "Resume" : "Pause");
  renderPositionSwitch(s);

  for (const axis of ["roll", "pitch", "yaw"]) {
    const a = s.attitude_deg ? s.attitude_deg[axis] : null;
    const r = s.attitude_ref_deg ? s.attitude_ref_deg[axis] : null;
    setText(`att-${axis}`, fmt(a));
    setText(`ref-${axis}`, fmt(r));
    const err = Number.isFinite(a) && Number.isFinite(r) ? wrapDeg(a - r) : null;
    setText(`err-${axis}`, fmt(err), err !== null && Math.abs(err) > 5 ? "bad" : "");
    setText(`dist-${axis}`, fmt(s.disturbance ? s.disturbance[axis] : null, 2));
    setText(`est-${axis}`, fmt(s.estimate ? s.estimate[axis] : null, 2));
  }

  const pe = s.position_error_m || {};
  setText("pos-h", fmt(pe.horizontal, 2, false), pe.horizontal > 2 ? "bad" : "");
  setText("pos-n", fmt(pe.n, 2));
  setText("pos-e", fmt(pe.e, 2));
  setText("pos-alt", s.position_m ? fmt(-s.position_m.d, 1, false) + " m" : "—");
  setText("pos-alt-sp", s.setpoint_m ? fmt(-s.setpoint_m.d, 1, false) + " m" : "—");

  const w = s.wind || {};
  setText("wind-now", Number.isFinite(w.current_speed_m_s) ? (w.current_speed_m_s * KMH_PER_M_S).toFixed(0) : "—");
  setText("wind-now-from", fmtBearing(w.current_from_deg));
  setText("wind-set", Number.isFinite(w.speed_m_s) ? `${(w.speed_m_s * KMH_PER_M_S).toFixed(0)} km/h` : "—");
  setText("wind-set-from", fmtBearing(w.from_deg));
  setText("wind-gust", Number.isFinite(w.gust_m_s) ? `${(w.gust_m_s * KMH_PER_M_S).toFixed(0)} km/h` : "—");
  setText("wind-model", w.model || "—");
  setText("wind-est", observerText(s));
  renderWindEstimate(s);

  for (const p of page.params) {
    const input = $(`gain-${p.name}`);
    if (!input || page.editedGains.has(p.name) || document.activeElement === input) continue;
    const v = s.gains ? s.gains[p.name] : undefined;
    const known = v !== undefined && v !== null;
    // a replay shows the recorded gains; one the record does not hold is blank, not the live value
    const placeholder = replaying && !known ? "not recorded" : "";
    if (input.placeholder !== placeholder) input.placeholder = placeholder;
    if (known && input.value !== String(v)) input.value = String(v);
    else if (!known && replaying && input.value !== "") input.value = "";
  }
  syncWindForm(s);
}

// An alert's level: "vehicle SEVERITY: text" is the vehicle's STATUSTEXT (MAVLink severity: EMERGENCY..
// WARNING are alarms, NOTICE a notice, INFO/DEBUG information); the dashboard's own link news is
// information when it is good news, an alarm otherwise.
function alertLevel(text) {
  const m = /^vehicle (EMERGENCY|ALERT|CRITICAL|ERROR|WARNING|NOTICE|INFO|DEBUG|\d+):/.exec(text);
  if (m) return m[1] === "NOTICE" ? "notice" : (m[1] === "INFO" || m[1] === "DEBUG") ? "info" : "alarm";
  return /^(connected to vehicle|link reconnected)/.test(text) ? "info" : "alarm";
}

function renderAlerts(alerts) {
  const key = alerts.join("\n");
  if (key === page.alertsKey) return;
  page.alertsKey = key;
  $("card-alerts").hidden = !alerts.length;
  $("card-alerts").classList.toggle("calm", !alerts.some((a) => alertLevel(a) === "alarm"));
  const list = $("alert-list");
  list.replaceChildren();
  for (const a of alerts.slice(-6).reverse()) { // newest first
    const li = document.createElement("li");
    li.textContent = a;
    li.className = "sev-" + alertLevel(a);
    list.append(li);
  }
}

// ---------- flight recorder and replay ----------
async function refreshLogs() {
  let logs, replay;
  try {
    [logs, replay] = await Promise.all([api("GET", "/api/logs"), api("GET", "/api/replay")]);
  } catch (_) { return; }
  page.replay = replay;
  const rec = logs.recording;
  setText("rec-state", rec.recording ? `recording ${rec.session}` : "not recording", rec.recording ? "good" : "bad");
  $("btn-rec").textContent = rec.recording ? "stop recording" : "start recording";
  page.recording = rec.recording;
  const key = JSON.stringify(logs.sessions);
  if (key === page.logsKey) return;
  page.logsKey = key;
  const body = $("log-list");
  body.replaceChildren();
  for (const sess of logs.sessions.slice(-8).reverse()) { // newest first
    const tr = document.createElement("tr");
    const name = document.createElement("td");
    name.textContent = sess.name.replace("gustguard-", "");
    name.title = `${sess.name}: ${(sess.telemetry_bytes / 1e6).toFixed(1)} MB telemetry`;
    const links = document.createElement("td");
    for (const file of ["telemetry.csv", "events.jsonl"]) {
      const a = document.createElement("a");
      a.href = `/api/logs/${encodeURIComponent(sess.name)}/${file}`;
      a.textContent = file.split(".")[1];
      a.setAttribute("download", "");
      a.setAttribute("aria-label", `download ${file} of ${sess.name}`);
      links.append(a, " ");
    }
    const act = document.createElement("td");
    const b = document.createElement("button");
    b.type = "button"; b.className = "small replay-btn"; b.textContent = "replay"; b.dataset.name = sess.name;
    b.setAttribute("aria-label", `replay ${sess.name}`);
    b.addEventListener("click", () => startReplay(sess.name));
    act.append(b);
    tr.append(name, links, act);
    body.append(tr);
  }
}
async function startReplay(name) {
  try {
    page.replay = await api("POST", "/api/replay", { name, speed: Number($("replay-speed").value) });
    say("logs-msg", `replaying ${name}`, true);
  } catch (err) { say("logs-msg", `refused — ${err.message}`, false); }
}
async function replayCommand(method, path, body, okText) {
  try {
    const r = await api(method, path, body);
    if (r && "active" in r) page.replay = r;
    say("replay-msg", okText, true);
  } catch (err) { say("replay-msg", `refused — ${err.message}`, false); }
}

function observerText(s) {
  // A roll/pitch disturbance (δφ, δθ) pushes the quad toward body (−δθ, δφ): see app/view/scene.py.
  const e = s.estimate, yaw = s.attitude_deg ? s.attitude_deg.yaw : null;
  if (!e || !Number.isFinite(e.roll) || !Number.isFinite(e.pitch) || !Number.isFinite(yaw)) return "—";
  const fx = -e.pitch, fy = e.roll, y = yaw * Math.PI / 180;
  const n = fx * Math.cos(y) - fy * Math.sin(y), east = fx * Math.sin(y) + fy * Math.cos(y);
  const mag = Math.hypot(n, east);
  if (mag < 0.05) return "≈ 0";
  return `${mag.toFixed(1)} rad/s², as if from ${fmtBearing((bearing(n, east) + 180) % 360)}`;
}

function linkText(link) {
  if (!link) return "in-process";
  const state = link.state || link.status || ("connected" in link ? (link.connected ? "connected" : "lost") : "unknown");
  const parts = [String(state).toUpperCase()];
  if (Number.isFinite(link.heartbeat_age_s)) parts.push(`HB ${link.heartbeat_age_s.toFixed(1)} s`);
  if (Number.isFinite(link.packet_loss_pct)) parts.push(`loss ${link.packet_loss_pct.toFixed(0)}%`);
  return parts.join(" · ");
}
function linkClass(link) {
  if (!link) return "good";
  const t = linkText(link).toLowerCase();
  return /lost|down|disconnected|unknown|stale/.test(t) ? "bad" : "good";
}

// ---------- gain fields from /api/params ----------
// Readable names for the gains (the parameter name stays beside it, as the API and the logs spell it);
// a gain not listed here is named by its description.
const GAIN_LABELS = {
  obs_h: "Observer gain h", obs_c: "Observer switching gain c", obs_eps: "Observer boundary layer ε",
  att_kp: "Roll/pitch angle Kp", rate_kd: "Roll/pitch rate Kd", rate_ki: "Roll/pitch rate Ki",
  yaw_kp: "Yaw angle Kp", yaw_kd: "Yaw rate Kd", yaw_ki: "Yaw rate Ki",
  pos_kp: "Position Kp", pos_kd: "Velocity Kd", pos_ki: "Position Ki", tilt_max: "Max tilt",
};
function gainLabel(p) {
  return GAIN_LABELS[p.name] || String(p.description || p.name).split(/[(:—]/)[0].trim() || p.name;
}
function buildGainFields(params) {
  page.params = params.filter((p) => p.name !== "comp_en" && p.name !== "comp_pos"); // the switches above
  const box = $("gain-fields");
  box.replaceChildren();
  for (const p of page.params) {
    const row = document.createElement("div");
    row.className = "gain-row";
    row.title = `${p.description} — range ${p.min}…${p.max} ${p.unit}, default ${p.default}`;
    const label = document.createElement("label");
    label.htmlFor = `gain-${p.name}`;
    const text = document.createElement("span");
    text.className = "gtext";
    text.textContent = gainLabel(p) + (p.unit ? ` (${p.unit})` : "");
    const name = document.createElement("code");
    name.className = "gname";
    name.textContent = p.name;
    label.append(text, " ", name);
    const input = document.createElement("input");
    input.type = "number";
    input.id = `gain-${p.name}`;
    input.name = p.name;
    input.min = String(p.min);
    input.max = String(p.max);
    input.step = p.integer ? "1" : "any";
    input.required = true;
    input.addEventListener("input", () => { page.editedGains.add(p.name); input.classList.add("edited"); });
    const range = document.createElement("span");
    range.className = "range";
    range.id = `gain-${p.name}-range`;
    range.textContent = `${p.min}–${p.max}${p.unit ? " " + p.unit : ""}`;
    const err = document.createElement("span");
    err.className = "field-msg";
    err.id = `gain-${p.name}-err`;
    err.setAttribute("aria-live", "polite");
    input.setAttribute("aria-describedby", `${range.id} ${err.id}`);
    row.append(label, input, range, err);
    box.append(row);
  }
}

async function applyGains(ev) {
  ev.preventDefault();
  const changes = {};
  let bad = 0;
  clearFieldErrors($("gain-fields"));
  for (const name of page.editedGains) {
    const v = readNumber($(`gain-${name}`));
    if (v === null) bad += 1; else changes[name] = v;
  }
  if (bad) { say("gains-msg", "not sent: fix the field marked beside it", false); return; }
  if (!Object.keys(changes).length) { say("gains-msg", "no gain was edited", false); return; }
  try {
    await api("PUT", "/api/gains", changes);
    clearGainEdits();
    say("gains-msg", `applied: ${Object.entries(changes).map(([k, v]) => `${k} = ${v}`).join(", ")}`, true);
  } catch (err) {
    showFieldErrors(err, (field) => $(`gain-${field}`));
    say("gains-msg", `refused, nothing changed — ${err.message}`, false);
  }
}
function clearGainEdits() {
  clearFieldErrors($("gain-fields"));
  for (const name of page.editedGains) $(`gain-${name}`).classList.remove("edited");
  page.editedGains.clear();
  page.dirty = true;
}

// ---------- wind form (simulator only) ----------
let windFormEdited = false;
function syncWindForm(s) {
  const form = $("wind-form");
  form.hidden = s.source !== "sim";
  if (form.hidden || windFormEdited || form.contains(document.activeElement)) return;
  const w = s.wind || {};
  form.speed_kmh.value = Number.isFinite(w.speed_m_s) ? (w.speed_m_s * KMH_PER_M_S).toFixed(0) : "";
  form.gust_kmh.value = Number.isFinite(w.gust_m_s) ? (w.gust_m_s * KMH_PER_M_S).toFixed(0) : "";
  form.from_deg.value = Number.isFinite(w.from_deg) ? String(Math.round(w.from_deg) % 360) : "";
  if (w.model) form.model.value = w.model;
}
async function applyWind(ev) {
  ev.preventDefault();
  const f = $("wind-form");
  clearFieldErrors(f);
  const speed = readNumber(f.speed_kmh), gust = readNumber(f.gust_kmh), from = readNumber(f.from_deg);
  if (speed === null || gust === null || from === null) { say("wind-msg", "not sent: fix the field marked beside it", false); return; }
  const body = {
    speed_m_s: Math.round(speed / KMH_PER_M_S * 1000) / 1000,
    gust_m_s: Math.round(gust / KMH_PER_M_S * 1000) / 1000,
    from_deg: from,
    model: f.model.value,
  };
  try {
    await api("PUT", "/api/wind", body);
    windFormEdited = false;
    say("wind-msg", "wind set", true);
  } catch (err) {
    const byField = { speed_m_s: f.speed_kmh, gust_m_s: f.gust_kmh, from_deg: f.from_deg, model: f.model };
    showFieldErrors(err, (field) => byField[field] || null);
    say("wind-msg", `refused, nothing changed — ${err.message}`, false);
  }
}

// ---------- the translational axes: position switch, wind estimate ----------
function renderPositionSwitch(s) {
  const sw = $("comp-pos-switch");
  const known = s.gains && s.gains.comp_pos !== undefined && s.gains.comp_pos !== null;
  const on = !!s.position_compensation;
  sw.hidden = !known && s.source !== "sim"; // a stock vehicle has no GG_COMP_POS
  if (sw.getAttribute("aria-checked") !== String(on)) sw.setAttribute("aria-checked", String(on));
  setText("comp-pos-switch", on ? "Position ON — compensating" : "Position OFF — PID", "switch " + (on ? "on" : "off"));
}
function windText(w) {
  return Number.isFinite(w.speed_m_s) ? (w.speed_m_s * KMH_PER_M_S).toFixed(0) : "—";
}
function renderWindEstimate(s) {
  const w = s.wind_estimate;
  const live = w && w.valid;
  const uncalibrated = w && w.calibrated === false; // ground-side: the bearing holds, the speed not yet
  setText("wind-est-now", w && !uncalibrated ? windText(w) : "—", live ? "" : "stale");
  setText("wind-est-from", w ? fmtBearing(w.from_deg) : "—", w && (w.bearing_valid ?? w.valid) ? "" : "stale");
  const whose = !w ? "no estimate" : w.origin === "ground" ? "estimated ground-side from telemetry" : "estimated on board";
  const how = w && w.origin === "ground" ? `tilt and velocity; ${w.calibration || "nominal drag model"}` : "translational observer, nominal drag model";
  setText("wind-est-hint", `${whose} (${how})${w && !w.valid && !uncalibrated ? " — not valid now" : ""}`);
  $("wind-now").parentElement.hidden = s.source !== "sim"; // a vehicle: ours alone
  const v = s.vehicle_wind;
  $("wind-vehicle").hidden = !v;
  if (v) setText("wind-vehicle", `the autopilot's own: ${windText(v)} km/h from ${fmtBearing(v.from_deg)}`);
}
async function togglePositionCompensation() {
  const sw = $("comp-pos-switch");
  const want = sw.getAttribute("aria-checked") !== "true";
  sw.disabled = true;
  try {
    const gains = await api("PUT", "/api/gains", { comp_pos: want ? 1 : 0 });
    sw.setAttribute("aria-checked", String(!!gains.comp_pos));
    say("comp-msg", `position compensation ${gains.comp_pos ? "ON" : "OFF"}`, true);
  } catch (err) {
    say("comp-msg", `refused — ${err.message}`, false);
  } finally {
    sw.disabled = false;
  }
}

// ---------- commands ----------
async function toggleCompensation() {
  const sw = $("comp-switch");
  const want = sw.getAttribute("aria-checked") !== "true";
  sw.disabled = true;
  try {
    const res = await api("PUT", "/api/compensation", { enabled: want });
    sw.setAttribute("aria-checked", String(res.enabled));
    say("comp-msg", `compensation ${res.enabled ? "ON" : "OFF"}`, true);
  } catch (err) {
    say("comp-msg", `refused — ${err.message}`, false);
  } finally {
    sw.disabled = false;
  }
}


// ---------- survey ----------
const SURVEY_FIELDS = { // API field → [input id, factor from the field's unit to the API's]
  altitude_m: ["sv-alt", 1], area_north_m: ["sv-n", 1], area_east_m: ["sv-e", 1], speed_m_s: ["sv-speed", 1],
  front_overlap: ["sv-front", 0.01], side_overlap: ["sv-side", 0.01],
};
function surveyBody() { // null (and the reason beside each field) when a field is blank or not a number
  clearFieldErrors($("survey-form"));
  const body = {};
  let bad = 0;
  for (const [field, [id, factor]] of Object.entries(SURVEY_FIELDS)) {
    const v = readNumber($(id));
    if (v === null) bad += 1; else body[field] = v * factor;
  }
  if (bad) { say("survey-msg", "not sent: fix the field marked beside it", false); return null; }
  return body;
}
function surveyInput(field, prefix) {
  if (SURVEY_FIELDS[field]) return $(SURVEY_FIELDS[field][0]);
  if (!prefix) return null; // a message's first word ("altitude must be …") names altitude_m
  const hit = Object.keys(SURVEY_FIELDS).find((k) => k === field || k.split("_")[0] === field);
  return hit ? $(SURVEY_FIELDS[hit][0]) : null;
}
function surveyRefused(err) {
  showFieldErrors(err, surveyInput);
  say("survey-msg", `refused — ${err.message}`, false);
}
function showPlan(plan) {
  $("survey-plan").textContent = `GSD ${plan.gsd_cm.toFixed(2)} cm · ${plan.photos} photos on ${plan.lines} lines · ` +
    `trigger every ${plan.trigger_distance_m.toFixed(1)} m · lines ${plan.line_spacing_m.toFixed(1)} m apart · ` +
    `${(plan.flight_time_s / 60).toFixed(1)} min` + (plan.flight_time_includes ? ` (${plan.flight_time_includes})` : "");
}
// Which DEM processing the measured evidence (bench/evidence.json) supports for this GNSS and mount, and why.
function showSurveyAdvice(advice) {
  let el = $("survey-advice");
  if (!el) {
    el = document.createElement("p");
    el.id = "survey-advice";
    $("survey-plan").after(el);
  }
  el.hidden = !advice;
  if (!advice) return;
  const head = advice.supported ? `Processing the evidence supports (${advice.gnss} GNSS, ${advice.mount} camera): ` +
    `${advice.camera} camera parameters.` : `No measured evidence for ${advice.gnss} GNSS with a ${advice.mount} camera.`;
  el.textContent = [head, ...(advice.why || [])].join(" · ");
}
async function planSurvey() {
  const body = surveyBody();
  if (!body) return;
  try {
    const p = await api("POST", "/api/survey/plan", body);
    showPlan(p.plan || p);
    showSurveyAdvice(p.advice);
    say("survey-msg", "planned (nothing flown)", true);
  } catch (err) { surveyRefused(err); }
}
async function flySurvey(ev) {
  ev.preventDefault();
  const body = surveyBody();
  if (!body) return;
  try {
    await api("POST", "/api/survey", { ...body, compensation: "both" });
    say("survey-msg", "flying both runs in the background…", true);
  } catch (err) { surveyRefused(err); }
}
const SURVEY_ROWS = [
  ["DEM RMSE", "dem_rmse_m", 3, "m"], ["DEM vertical RMSE", "dem_vertical_rmse_m", 3, "m"],
  ["photo tilt RMS", "photo_tilt_rms_deg", 1, "°"], ["footprint shift RMS", "footprint_shift_rms_m", 2, "m"],
  ["blur p95", "blur_px_p95", 2, "px"], ["coverage gaps", "gaps", 0, ""],
];
async function refreshSurvey() {
  let st;
  try { st = await api("GET", "/api/survey"); } catch (_) { return; }
  // The poll shows a job's state once, when it changes: a plan or an error the operator got
  // since then is newer than the job's old result and must stay (the 2 s poll overwrote it).
  const key = JSON.stringify([st.state, st.state === "running" ? null : st.elapsed_s, st.error, st.config]);
  const changed = key !== page.surveyKey;
  page.surveyKey = key;
  if (st.state === "running") {
    setText("survey-progress", `flying both runs… ${Number(st.elapsed_s || 0).toFixed(0)} s`);
    return;
  }
  setText("survey-progress", "");
  if (!changed) return;
  if (st.state === "failed") { say("survey-msg", `survey failed — ${st.error}`, false); return; }
  if (st.state !== "done" || !st.result) return;
  const res = st.result;
  showPlan(res.plan);
  showSurveyAdvice(res.advice);
  const by = {};
  for (const r of res.runs) by[r.compensation ? "on" : "off"] = r;
  const body = $("survey-rows");
  body.replaceChildren();
  for (const [label, key, digits, unit] of SURVEY_ROWS) {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    th.textContent = label;
    tr.append(th);
    for (const mode of ["off", "on"]) {
      const td = document.createElement("td");
      const v = by[mode] ? by[mode][key] : null;
      td.textContent = v === null || v === undefined ? "—" : `${Number(v).toFixed(digits)} ${unit}`;
      tr.append(td);
    }
    body.append(tr);
  }
  $("survey-result").hidden = false;
  showSurveyPipelines(res, st.elapsed_s);
  const imp = res.improvement_pct;
  say("survey-msg", imp === null || imp === undefined ? "done" :
    `DEM ${imp >= 0 ? "improved" : "worse"} by ${Math.abs(imp).toFixed(1)} % with compensation`, imp >= 0);
}

// Both pipelines' DEM numbers side by side (result.pipelines) and the check-point error picture.
const PIPELINE_LABELS = { sfm: "SfM (ODM-like)", direct: "direct georef." };
const PIPELINE_ROWS = [
  ["vertical RMSE", "dem_vertical_rmse_m", "improvement_pct"],
  ["horizontal RMSE", "dem_horizontal_rmse_m", null],
  ["relative vertical", "dem_relative_vertical_rmse_m", "improvement_relative_pct"],
];
function showSurveyPipelines(res, jobKey) {
  const pl = res.pipelines;
  const box = $("survey-pipelines");
  if (!pl) { box.hidden = true; return; }
  const body = $("survey-pipeline-rows");
  body.replaceChildren();
  const cell = (tag, text) => { const c = document.createElement(tag); c.textContent = text; return c; };
  const m = (x) => (x === null || x === undefined ? "—" : `${Number(x).toFixed(3)} m`);
  for (const name of ["sfm", "direct"]) {
    const p = pl[name];
    if (!p || (!p.off && !p.on)) continue;
    for (const [label, key, impKey] of PIPELINE_ROWS) {
      const tr = document.createElement("tr");
      tr.dataset.pipeline = name;
      tr.append(cell("th", `${PIPELINE_LABELS[name] || name} · ${label}`));
      tr.append(cell("td", m(p.off && p.off[key])), cell("td", m(p.on && p.on[key])));
      const imp = impKey ? p[impKey] : null;
      tr.append(cell("td", imp === null || imp === undefined ? "—" : `${imp >= 0 ? "+" : ""}${imp.toFixed(1)} %`));
      body.append(tr);
    }
  }
  page.surveyPictureKey = String(jobKey);
  const runs = (res.runs || []).map((r) => (r.compensation ? "on" : "off"));
  for (const mode of ["off", "on"]) $(`btn-survey-cp-${mode}`).disabled = !runs.includes(mode);
  showSurveyPicture(runs.includes(page.surveyPicture || "on") ? (page.surveyPicture || "on") : runs[0]);
  box.hidden = false;
}
function showSurveyPicture(mode) {
  if (!mode) return;
  page.surveyPicture = mode;
  for (const m of ["off", "on"]) $(`btn-survey-cp-${m}`).setAttribute("aria-pressed", String(m === mode));
  $("survey-checkpoints").src = `/api/survey/checkpoints.png?run=${mode}&job=${encodeURIComponent(page.surveyPictureKey || "")}`;
}

async function init() {
  $("btn-login").addEventListener("click", () => {
    if (page.operator) { endViewSession().finally(() => { sessionStorage.removeItem(TOKEN_KEY); refreshRole(); }); return; }
    if (askForToken("Log in as the operator.")) refreshRole();
  });
  $("btn-rec").addEventListener("click", () =>
    api("PUT", "/api/recording", { enabled: !page.recording })
      .then(() => { say("logs-msg", page.recording ? "recording stopped" : "recording started", true); refreshLogs(); })
      .catch((err) => say("logs-msg", `refused — ${err.message}`, false)));
  $("replay-speed").addEventListener("change", () => {
    if (page.replay && page.replay.active) {
      replayCommand("PUT", "/api/replay", { speed: Number($("replay-speed").value) }, "speed changed");
    }
  });
  $("btn-replay-pause").addEventListener("click", () =>
    replayCommand("POST", "/api/pause", { paused: !(page.state && page.state.paused) }, "ok"));
  $("btn-replay-restart").addEventListener("click", () => replayCommand("POST", "/api/reset", undefined, "restarted"));
  $("btn-replay-stop").addEventListener("click", () =>
    replayCommand("POST", "/api/replay/stop", undefined, "back to live").then(refreshLogs));
  refreshRole();
  refreshLogs();
  setInterval(refreshLogs, 2000);
  $("btn-survey-plan").addEventListener("click", planSurvey);
  $("survey-form").addEventListener("submit", flySurvey);
  for (const m of ["off", "on"]) $(`btn-survey-cp-${m}`).addEventListener("click", () => showSurveyPicture(m));
  refreshSurvey();
  setInterval(refreshSurvey, 2000);
  $("comp-switch").addEventListener("click", toggleCompensation);
  $("comp-pos-switch").addEventListener("click", togglePositionCompensation);
  $("btn-pause").addEventListener("click", () =>
    api("POST", "/api/pause", { paused: !(page.state && page.state.paused) })
      .catch((err) => say("comp-msg", err.message, false)));
  $("btn-reset").addEventListener("click", () => {
    if (!confirm("Reset the flight? The vehicle goes back to the hold point.")) return;
    api("POST", "/api/reset").then(() => say("comp-msg", "flight reset", true))
      .catch((err) => say("comp-msg", err.message, false));
  });
  $("gains-form").addEventListener("submit", applyGains);
  $("gains-revert").addEventListener("click", () => { clearGainEdits(); say("gains-msg", "edits discarded", true); });
  const wf = $("wind-form");
  wf.addEventListener("input", () => { windFormEdited = true; });
  wf.addEventListener("submit", applyWind);

  const params = await api("GET", "/api/params");
  buildGainFields(params);
  const health = await api("GET", "/api/health");
  showBaseline(health.baseline);
  const wantView = new URLSearchParams(location.search).get("view") !== "0";
  if (wantView && health.viser_port) {
    page.viewReady = true;
    await showView();
  } else {
    $("viser").hidden = true;
    $("view-off").hidden = false;
  }
  connectStream();
  setInterval(render, RENDER_INTERVAL_MS);
}

// What the compensation switch flies when off: the PID at default gains or a gains file's (serve --gains FILE).
function showBaseline(baseline) {
  page.baselineLabel = baseline ? baseline.label : "";
  const floor = baseline && baseline.margin_floor_ms != null ? ` at ≥ ${baseline.margin_floor_ms} ms delay margin` : "";
  const file = baseline && baseline.file ? ` (${baseline.file}${floor})` : "";
  setText("comp-baseline", baseline ? `off = ${baseline.label}${file}` : "off = the vehicle's own PID");
}

// ---------- the embedded 3D view: behind this page's own port (/viser/…, app/view/proxy.py) ----------
// Each tab has a random id; its iframe loads /viser/t/<id>/. Logged in, the tab first asks the
// server for a view session (POST /api/view/session, with the token): an HttpOnly cookie scoped
// to that path, which the iframe's WebSocket then carries, so its panel opens unlocked — no
// second login. Logged out (or a viewer), the same path without the cookie: a read-only panel.
const TAB_KEY = "gustguard.tabId";
function tabId() {
  let id = sessionStorage.getItem(TAB_KEY);
  if (!id) {
    const bytes = crypto.getRandomValues(new Uint8Array(12));
    id = Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
    sessionStorage.setItem(TAB_KEY, id);
  }
  return id;
}
async function showView() {
  const tab = tabId();
  page.viewOperator = false;
  if (page.operator !== false && operatorToken()) {
    try {
      await api("POST", "/api/view/session", { tab }, true); // no token prompt from here
      page.viewOperator = true;
    } catch (_) { /* a viewer's panel */ }
  }
  const src = `/viser/t/${tab}/?hideViserLogo`;
  const frame = $("viser");
  frame.src = "about:blank"; // a fresh WebSocket (and so a fresh panel) for the new login state
  frame.src = src;
}
async function endViewSession() {
  if (!page.viewReady) return;
  try { await api("DELETE", "/api/view/session", { tab: tabId() }, true); } catch (_) { /* it ends with the tab */ }
}

// ---------- form fields: refuse a blank or non-number here, show the server's reason beside its field ----------
// A blank <input type=number> reads as "" and Number("") is 0: it must never be sent as 0. Text
// the browser cannot parse (e.g. "1e") also reads as ""; validity.badInput tells the two apart.
function fieldError(input, text) {
  const box = $(`${input.id}-err`);
  input.setAttribute("aria-invalid", text ? "true" : "false");
  if (box) box.textContent = text || "";
}
function clearFieldErrors(root) {
  for (const input of root.querySelectorAll("input, select")) if (input.id) fieldError(input, "");
}
function readNumber(input) { // a finite number, or null with the reason beside the field
  if (input.validity && input.validity.badInput) { fieldError(input, "not a number"); return null; }
  const text = input.value.trim();
  if (text === "") { fieldError(input, "required: enter a number (blank is not 0)"); return null; }
  const v = Number(text);
  if (!Number.isFinite(v)) { fieldError(input, "not a number"); return null; }
  fieldError(input, "");
  return v;
}
function showFieldErrors(err, inputFor, fallbackId) {
  // FastAPI-shaped 422s name the field as the last element of detail[].loc; the reason goes beside it.
  // A detail without a known field (loc ["body"]) is matched by a field name its message starts with.
  let placed = 0;
  for (const d of err.detail || []) {
    const loc = Array.isArray(d.loc) ? d.loc : [];
    let input = inputFor(String(loc[loc.length - 1]));
    if (!input && typeof d.msg === "string") {
      const m = /^[A-Za-z_]+/.exec(d.msg);
      input = m ? inputFor(m[0], true) : null;
    }
    if (input) { fieldError(input, d.msg); placed += 1; }
  }
  if (!placed && fallbackId) say(fallbackId, `refused — ${err.message}`, false);
  return placed;
}

function fillWindModels() {
  // The models and limits the API accepts (GET /api/wind), so the page holds no copy of them.
  return api("GET", "/api/wind").then((w) => {
    const f = $("wind-form");
    for (const m of w.models) {
      const o = document.createElement("option");
      o.value = m; o.textContent = m; f.model.append(o);
    }
    f.speed_kmh.max = String(Math.floor(w.speed_max_m_s * KMH_PER_M_S));
    f.gust_kmh.max = String(Math.floor(w.gust_max_m_s * KMH_PER_M_S));
  }).catch(() => {});
}

document.addEventListener("DOMContentLoaded", () => {
  init().catch((err) => { setText("st-stream", `error: ${err.message}`, "bad"); });
  fillWindModels();
});

// ---------- margins of the gain card (POST /api/margins) ----------
// The card always shows the margins of the gains in use (on load, after Apply, every 20 s while
// nothing is edited) and, as the operator edits a gain, those of the candidate set; a change
// that leaves less than the stated delay margin (or an unstable loop) is warned about, and Apply
// must be pressed a second time to go ahead with it. Self-contained: it only listens.
const marginsUi = { timer: null, seq: 0, warning: null, acknowledged: false, shownFor: "" };
function marginsCandidate() {
  const changes = {};
  for (const name of page.editedGains) changes[name] = Number($(`gain-${name}`).value);
  return changes;
}
async function refreshMargins() {
  const changes = marginsCandidate();
  const key = JSON.stringify(changes);
  const seq = ++marginsUi.seq;
  const headers = { "Content-Type": "application/json" };
  const token = operatorToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  let res, data;
  try {
    res = await fetch("/api/margins", { method: "POST", headers, body: JSON.stringify({ gains: changes }) });
    data = await res.json();
  } catch (err) { return; }
  if (seq !== marginsUi.seq) return; // a newer edit is on its way
  const el = $("gains-margins");
  if (res.status === 401) { el.textContent = "margins: operator only"; el.className = "msg"; return; }
  if (!res.ok) {
    const d = data && data.detail;
    el.textContent = `margins: ${Array.isArray(d) ? d.map((x) => x.msg).join("; ") : d}`;
    el.className = "msg bad";
    marginsUi.warning = null;
    return;
  }
  const w = data.margins.worst_roll_pitch, roll = data.margins.roll;
  const lag = roll.motor_lag_limit_s == null ? "> 300" : (1e3 * roll.motor_lag_limit_s).toFixed(0);
  const pos = data.margins.position;
  const posText = pos && pos.stable
    ? ` · position loop: phase ${pos.phase_margin_deg.toFixed(0)}°, nav delay ` +
      `${pos.delay_margin_s == null ? "> 2000" : (1e3 * pos.delay_margin_s).toFixed(0)} ms`
    : (pos ? " · position loop UNSTABLE" : "");
  el.textContent = (w.stable
    ? `margins ${key === "{}" ? "now" : "if applied"} (roll/pitch, ${data.plant}, ` +
      `${data.compensation ? data.observer : "PID"}): delay ` +
      `${(1e3 * w.delay_margin_s).toFixed(1)} ms · phase ${w.phase_margin_deg.toFixed(0)}° · disk α ` +
      `${w.disk_alpha.toFixed(2)} · stable with motors up to ${lag} ms` + posText
    : "margins: UNSTABLE") + (data.warning ? ` — WARNING: ${data.warning}` : "");
  el.className = "msg " + (data.warning ? "bad" : "good");
  el.dataset.delayMarginMs = String(1e3 * w.delay_margin_s);
  if (marginsUi.shownFor !== key) marginsUi.acknowledged = false;
  marginsUi.shownFor = key;
  marginsUi.warning = data.warning;
}
document.addEventListener("input", (ev) => {
  if (!ev.target.closest || !ev.target.closest("#gain-fields")) return;
  clearTimeout(marginsUi.timer);
  marginsUi.timer = setTimeout(refreshMargins, 250);
}, true);
document.addEventListener("submit", (ev) => { // before the card's own handler (capture phase)
  if (ev.target.id !== "gains-form") return;
  const current = JSON.stringify(marginsCandidate()) === marginsUi.shownFor;
  if (marginsUi.warning && current && !marginsUi.acknowledged) {
    ev.preventDefault();
    ev.stopImmediatePropagation();
    marginsUi.acknowledged = true;
    say("gains-msg", `not applied yet: ${marginsUi.warning} — press Apply again to apply anyway`, false);
    return;
  }
  marginsUi.acknowledged = false;
  setTimeout(() => { if (!page.editedGains.size) refreshMargins(); }, 500); // the margins of the gains now in use
}, true);
document.addEventListener("DOMContentLoaded", () => { setTimeout(refreshMargins, 1000); });
setInterval(() => { if (!page.editedGains.size && !document.hidden) refreshMargins(); }, 20000);
