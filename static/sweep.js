// gustguard operator page — the Sweep card: the pictures of the latest `gustguard sweep --out DIR`
// (serve --sweep-dir DIR) from GET /api/sweep, re-read every POLL_MS so a sweep that finishes while
// the page is open shows up. Read-only: anyone watching sees it. Each picture opens full size.
"use strict";

(() => {
  const POLL_MS = 10000;
  const $ = (id) => document.getElementById(id);
  let shown = "";

  function describe(s) {
    const when = new Date(s.written_unix_s * 1000).toISOString().replace("T", " ").slice(0, 16) + " UTC";
    const rate = s.wall_seconds > 0 ? ` (${Math.round(s.vehicle_steps / s.wall_seconds).toLocaleString("en")} steps/s)` : "";
    return `${s.cases} cases × ${s.seeds} seeds of ${s.duration_s} s, ${s.diverged_runs} of ${s.runs} runs diverged; ` +
      `${s.vehicle_steps.toLocaleString("en")} vehicle-steps in ${s.wall_seconds.toFixed(0)} s${rate}; written ${when}`;
  }

  function render(data) {
    const key = JSON.stringify(data);
    if (key === shown) return;  // unchanged: keep the images (no reload flicker)
    shown = key;
    const box = $("sweep-pictures");
    box.replaceChildren();
    if (!data.available) {
      $("sweep-summary").textContent = `No sweep yet${data.directory ? ` in ${data.directory}` : ""}: ` +
        "run gustguard sweep --out DIR, serve with --sweep-dir DIR.";
      return;
    }
    $("sweep-summary").textContent = describe(data.summary);
    for (const pic of data.pictures) {
      const a = document.createElement("a");
      a.href = pic.url;
      a.target = "_blank";
      a.rel = "noopener";
      const img = document.createElement("img");
      img.src = pic.url;
      img.alt = pic.name.replace(".png", "").replace("_", " ");
      img.dataset.name = pic.name;
      a.append(img);
      box.append(a);
    }
  }

  async function refresh() {
    try {
      const res = await fetch("/api/sweep");
      if (res.ok) render(await res.json());
    } catch (_) { /* the server is away: keep what is shown */ }
  }

  function start() {
    if (!$("card-sweep")) return;
    refresh();
    setInterval(refresh, POLL_MS);
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
