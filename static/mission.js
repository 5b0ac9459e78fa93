// gustguard operator page — the live survey (issue 12): "Fly it live" / "Abort" in the survey card
// and the Live survey card (progress, per-line summary, the quality report at the end).
// Uses app.js's api(), say(), surveyBody(), surveyRefused() and its live state (window.__gustguard);
// the progress comes with the stream (state.mission), the summary from GET /api/mission.
"use strict";

(() => {
  const POLL_MS = 1000;
  const RENDER_MS = 200;
  const FLYING_NOTE = "flying it live (Live survey card)";
  const $ = (id) => document.getElementById(id);
  const g = () => window.__gustguard || {};
  const ms = { detail: null, lastKey: null };
  window.__gustguard_mission = ms; // for tests

  function fmtS(s) {
    if (s === null || s === undefined || !Number.isFinite(s)) return "—";
    const m = Math.floor(s / 60);
    return m ? `${m} min ${Math.round(s - 60 * m)} s` : `${Math.round(s)} s`;
  }
  function num(v, d) { return v === null || v === undefined || !Number.isFinite(v) ? "—" : Number(v).toFixed(d); }
  function text(id, t) { const el = $(id); if (el.textContent !== t) el.textContent = t; }

  // 409 "confirmation_required": the vehicle has no camera configured (or did not say) — the operator
  // is warned and asked whether to fly the survey without photos (sent again with without_photos).
  function cameraConfirmation(err) {
    const d = err.status === 409 && Array.isArray(err.detail) ? err.detail[0] : null;
    return d && d.type === "confirmation_required" ? d : null;
  }
  async function flyLive() {
    const body = surveyBody();
    if (!body) return;
    let without = false;
    for (;;) {
      try {
        const st = await api("POST", "/api/mission", { ...body, end_action: $("ms-end").value, without_photos: without });
        say("ms-msg", without ? `flying ${st.lines} lines live WITHOUT photos (no camera configured)`
          : `flying ${st.lines} lines live, ${st.photos_planned} photos planned`, !without);
        say("survey-msg", FLYING_NOTE, true);
        ms.flyingNoteAt = Date.now();
        ms.withoutPhotos = without;
        poll();
        return;
      } catch (err) {
        const ask = cameraConfirmation(err);
        if (ask && !without) {
          const cam = ask.camera || {};
          say("ms-msg", `warning: ${cam.text || ask.msg}`, false);
          ms.cameraWarning = cam.text || ask.msg;
          if (window.confirm(`${cam.text || ask.msg}.\n\nFly the survey without photos?`)) { without = true; continue; }
          say("survey-msg", "not started — no camera: survey without photos not confirmed", false);
          return;
        }
        if (err.status === 409) say("survey-msg", `not started — ${err.message}`, false);
        else surveyRefused(err);
        return;
      }
    }
  }
  async function abort() {
    try {
      const st = await api("POST", "/api/mission/abort");
      say("ms-msg", st.state === "aborted" ? "aborted: holding where it is" : `nothing to abort (${st.state})`,
        st.state === "aborted");
      poll();
    } catch (err) { say("ms-msg", `refused — ${err.message}`, false); }
  }

  function render() {
    const s = g().state;
    const m = s && s.mission;
    if (!m) return;
    const flying = m.state === "flying";
    text("ms-state", m.state === "idle" ? "no live survey yet" :
      `${m.state}${m.state === "done" ? ` (${m.end_action === "return" ? "returning to the start" : "holding at the end"})` : ""}`);
    const pct = Math.round(100 * (m.progress || 0));
    const bar = $("ms-bar");
    if (bar.getAttribute("aria-valuenow") !== String(pct)) {
      bar.setAttribute("aria-valuenow", String(pct));
      bar.setAttribute("aria-valuetext", `${pct} % of the planned path`);
      $("ms-fill").style.width = `${pct}%`;
    }
    text("ms-line", m.lines ? `${m.line} of ${m.lines}` : "—");
    text("ms-photos", m.photos_planned ? `${m.photos_taken} of ${m.photos_planned}` : "—");
    text("ms-eta", flying ? fmtS(m.eta_s) : "—");
    text("ms-dist", m.state === "idle" ? "—" : `${num(m.distance_flown_m, 0)} m`);
    $("btn-mission-abort").disabled = !flying;
    const note = $("survey-msg");  // "flying it live" is news only while it flies
    if ((m.state === "done" || m.state === "aborted") && note.textContent === FLYING_NOTE &&
        Date.now() - (ms.flyingNoteAt || 0) > 3000) note.textContent = "";  // (not the previous mission's end)
  }

  function renderDetail(d) {
    const rows = $("ms-line-rows");
    const lines = d.lines_summary || [];
    const key = JSON.stringify([lines, d.report]);
    if (key === ms.lastKey) return;
    ms.lastKey = key;
    rows.replaceChildren();
    for (const ln of lines) {
      if (ln.state === "planned") continue;
      const tr = document.createElement("tr");
      for (const v of [`${ln.line}${ln.state === "flying" ? " ▸" : ""}`, `${ln.photos} (${ln.photos_compensated})`,
        num(ln.tilt_rms_deg, 2), num(ln.body_rate_rms_deg_s, 1),
        `${num(ln.cross_track_rms_m, 2)} / ${num(ln.cross_track_max_m, 2)}`]) {
        const td = document.createElement("td");
        td.textContent = v;
        tr.append(td);
      }
      rows.append(tr);
    }
    $("ms-lines").hidden = rows.children.length === 0;
    const rep = d.report;
    const rr = $("ms-report-rows");
    rr.replaceChildren();
    if (rep && !rep.error) {
      for (const [label, v] of [
        ["photos (with compensation)", `${rep.photos} of ${rep.photos_planned} (${rep.photos_compensated})`],
        ["DEM RMSE", `${num(rep.dem_rmse_m, 3)} m`], ["DEM vertical RMSE", `${num(rep.dem_vertical_rmse_m, 3)} m`],
        ["photo tilt RMS", `${num(rep.photo_tilt_rms_deg, 2)} °`], ["footprint shift RMS", `${num(rep.footprint_shift_rms_m, 2)} m`],
        ["blur p95", `${num(rep.blur_px_p95, 2)} px`], ["coverage gaps", String(rep.gaps ?? "—")],
        ["cross-track RMS / max", `${num(rep.cross_track_rms_m, 2)} / ${num(rep.cross_track_max_m, 2)} m`],
        ["pipeline", rep.pipeline]]) {
        const tr = document.createElement("tr");
        const th = document.createElement("th");
        th.textContent = label;
        const td = document.createElement("td");
        td.textContent = v;
        tr.append(th, td);
        rr.append(tr);
      }
    } else if (rep && rep.error) say("ms-msg", rep.error, false);
    $("ms-report").hidden = rr.children.length === 0;
  }

  async function poll() {
    try {
      const d = await api("GET", "/api/mission");
      ms.detail = d;
      renderDetail(d);
    } catch (_) { /* the status bar shows the link state */ }
  }

  document.addEventListener("DOMContentLoaded", () => {
    $("btn-mission-fly").addEventListener("click", flyLive);
    $("btn-mission-abort").addEventListener("click", abort);
    setInterval(render, RENDER_MS);
    setInterval(poll, POLL_MS);
    poll();
  });
})();
