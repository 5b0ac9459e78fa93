"""The sweep's pictures (matplotlib, Agg backend, PNG):

* ``envelope.png``: attitude and position RMS vs wind speed, PID baseline against the DHGO
  compensation, one column per turbulence model: the median over the seeds as a line, the band
  up to the 90th percentile shaded. PID: the default gains (or the first swept set); DHGO: the
  default h = 30, c = 1 when swept (else the first pair); the first gust value.
* ``stability_map.png``: over (h, c), the fraction of compensated runs that diverged (all winds,
  gusts, turbulences and gains pooled), the 50 % boundary as a contour, and the (h, c) where the
  linearised compensated roll loop (app/control/margins.py) is unstable marked ×.
* ``pid_robustness.png`` (only when the baseline gains were swept): each PID gain set's median
  attitude RMS at the highest wind against its airframe delay margin, with the compensated cases
  that did not diverge beside them — read "the best PID at equal robustness" as the lowest PID
  point at or right of a given margin, and compare it with the lowest DHGO point there.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from app.control.params import default_gains, study_gains  # noqa: E402
from app.control.margins_report import margins_report, sim_plant_view  # noqa: E402
from app.sweep.names import PICTURES  # noqa: E402



def _pick(values: Sequence, preferred):
    return preferred if preferred in values else values[0]


def envelope(cases: list[dict], path: Path) -> None:
    d = default_gains()
    gusts = sorted({c["gust_m_s"] for c in cases})
    gust = gusts[0]
    turbs = sorted({c["turbulence"] for c in cases})
    pid_sets = [c["gains"] for c in cases if c["compensation"] == "off"]
    default_set = {"att_kp": d["att_kp"], "rate_kd": d["rate_kd"], "rate_ki": d["rate_ki"]}
    pid_gains = _pick(pid_sets, default_set) if pid_sets else None
    hc = sorted({(c["h"], c["c"]) for c in cases if c["compensation"] == "on"})
    dhgo_hc = _pick(hc, (d["obs_h"], d["obs_c"])) if hc else None
    comp_sets = [c["gains"] for c in cases if c["compensation"] == "on"]
    comp_gains = _pick(comp_sets, default_set) if comp_sets else None
    fig, axes = plt.subplots(2, len(turbs), figsize=(5.2 * len(turbs), 6.4), squeeze=False, sharex=True)
    series = []
    if pid_gains is not None:
        series.append(("PID baseline", "tab:red", lambda c: c["compensation"] == "off" and c["gains"] == pid_gains))
    if dhgo_hc is not None:
        series.append((f"DHGO h={dhgo_hc[0]:g} c={dhgo_hc[1]:g}", "tab:blue",
                       lambda c: c["compensation"] == "on" and (c["h"], c["c"]) == dhgo_hc and c["gains"] == comp_gains))
    for col, turb in enumerate(turbs):
        for row, (metric, label) in enumerate((("attitude_rms_deg", "attitude RMS, °"),
                                               ("position_rms_m", "position RMS, m"))):
            ax = axes[row][col]
            for name, colour, select in series:
                pts = sorted((c["wind_speed_m_s"], c[metric]["median"], c[metric]["p90"]) for c in cases
                             if c["turbulence"] == turb and c["gust_m_s"] == gust and select(c)
                             and c[metric]["median"] is not None)
                if not pts:
                    continue
                w, med, p90 = (np.array(x, dtype=float) for x in zip(*pts))
                ax.plot(w, med, "-o", color=colour, label=f"{name}, median", ms=4)
                ax.fill_between(w, med, p90, color=colour, alpha=0.2, label=f"{name}, median…p90")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"{turb} turbulence, gust {gust:g} m/s")
            else:
                ax.set_xlabel("mean wind speed, m/s")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Hover envelope: PID baseline vs DHGO compensation")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _loop_unstable(h: float, c: float, plant, rate_hz: float, observer: str) -> bool:
    g = study_gains(default_gains(), {"obs_h": h, "obs_c": c})
    obs = observer if observer in ("dhgo", "dhgo-sat", "eso", "dhgo-lag") else "dhgo"
    return not margins_report(g, obs, True, sim_plant_view(plant, rate_hz=rate_hz))["worst_roll_pitch"]["stable"]


def stability_map(cases: list[dict], path: Path, plant, rate_hz: float, observer: str) -> None:
    comp = [c for c in cases if c["compensation"] == "on"]
    hs = sorted({c["h"] for c in comp})
    cs = sorted({c["c"] for c in comp})
    frac = np.zeros((len(cs), len(hs)))
    for j, h in enumerate(hs):
        for i, cc in enumerate(cs):
            sel = [c for c in comp if c["h"] == h and c["c"] == cc]
            frac[i, j] = sum(c["diverged"] for c in sel) / max(1, sum(c["seeds"] for c in sel))
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    x, y = np.arange(len(hs)), np.arange(len(cs))
    im = ax.imshow(frac, origin="lower", cmap="RdYlGn_r", vmin=0.0, vmax=1.0, aspect="auto")
    for i in y:
        for j in x:
            ax.text(j, i, f"{frac[i, j]:.0%}", ha="center", va="center", fontsize=8)
            if _loop_unstable(hs[j], cs[i], plant, rate_hz, observer):
                ax.plot(j, i, "kx", ms=14, mew=1.5, alpha=0.6)
    if len(hs) > 1 and len(cs) > 1 and frac.min() < 0.5 < frac.max():
        ax.contour(x, y, frac, levels=[0.5], colors="k", linewidths=2)
    ax.set_xticks(x, [f"{h:g}" for h in hs])
    ax.set_yticks(y, [f"{c:g}" for c in cs])
    ax.set_xlabel("observer gain h, 1/s")
    ax.set_ylabel("DHGO gain c  (f(h) = c·h²)")
    ax.set_title("Stability map: fraction of runs diverged\n(line: 50 % boundary; ×: linearised loop unstable)",
                 fontsize=10)
    fig.colorbar(im, ax=ax, label="diverged fraction")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pid_robustness(cases: list[dict], path: Path) -> bool:
    pid = [c for c in cases if c["compensation"] == "off" and c.get("robustness")]
    if len({tuple(sorted(c["gains"].items())) for c in pid}) < 2:
        return False
    wind = max(c["wind_speed_m_s"] for c in pid)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for turb, marker in zip(sorted({c["turbulence"] for c in pid}), "os^vD"):
        sel = [c for c in pid if c["wind_speed_m_s"] == wind and c["turbulence"] == turb
               and c["attitude_rms_deg"]["median"] is not None]
        ax.scatter([c["robustness"]["delay_margin_ms"] for c in sel], [c["attitude_rms_deg"]["median"] for c in sel],
                   marker=marker, label=f"PID, {turb}")
        for c in sel:
            g = c["gains"]
            ax.annotate(f"kp{g['att_kp']:g} kd{g['rate_kd']:g} ki{g['rate_ki']:g}",
                        (c["robustness"]["delay_margin_ms"], c["attitude_rms_deg"]["median"]), fontsize=6)
    dhgo = [c for c in cases if c["compensation"] == "on" and c["wind_speed_m_s"] == wind and c.get("robustness")
            and c["diverged"] == 0 and c["attitude_rms_deg"]["median"] is not None]
    if dhgo:
        ax.scatter([c["robustness"]["delay_margin_ms"] for c in dhgo], [c["attitude_rms_deg"]["median"] for c in dhgo],
                   marker="x", color="tab:blue", label="DHGO (no seed diverged)")
        for c in dhgo:
            ax.annotate(f"h{c['h']:g} c{c['c']:g}", (c["robustness"]["delay_margin_ms"],
                                                      c["attitude_rms_deg"]["median"]), fontsize=6, color="tab:blue")
    ax.set_xlabel("airframe delay margin, ms (more = more robust)")
    ax.set_ylabel(f"median attitude RMS at {wind:g} m/s, °")
    ax.set_title("PID gains: performance against robustness")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def write_pictures(cases: list[dict], out_dir: Path, plant, rate_hz: float, observer: str) -> list[str]:
    """Draw what the cases allow into ``out_dir``; the file names written."""
    os.makedirs(out_dir, exist_ok=True)
    written = []
    if any(c["compensation"] == "off" for c in cases) or any(c["compensation"] == "on" for c in cases):
        envelope(cases, out_dir / "envelope.png")
        written.append("envelope.png")
    if any(c["compensation"] == "on" for c in cases):
        stability_map(cases, out_dir / "stability_map.png", plant, rate_hz, observer)
        written.append("stability_map.png")
    if pid_robustness(cases, out_dir / "pid_robustness.png"):
        written.append("pid_robustness.png")
    for name in PICTURES:  # a picture this sweep cannot draw must not survive from an earlier one
        if name not in written and (out_dir / name).exists():
            (out_dir / name).unlink()
    return written
