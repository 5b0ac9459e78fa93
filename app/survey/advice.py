"""Which DEM processing the measured evidence supports for an operator's GNSS and camera mount.

The evidence is the ``dem`` section of the committed evidence file (``bench/evidence.json``, written by
``python -m bench.evidence`` from ``survey --seeds`` runs): per case (GNSS standard or RTK, camera mount,
camera model self-calibrated or fixed) the paired comparison of compensation off and on over the seeds,
for the absolute and the relative vertical RMSE (``app.survey.seeds``). ``processing_advice`` picks, among
the cases of the operator's GNSS class and mount, the camera model whose compensated absolute vertical
RMSE has the lowest median, and says what compensation did to the absolute and the relative error there,
from the intervals (``seeds.verdict``). Nothing here is a typed number: every figure comes from the file,
and with no matching case the advice says that there is no evidence and how to measure it.
"""
from __future__ import annotations

import json
from pathlib import Path

from .seeds import gnss_label, verdict

EVIDENCE_PATH = Path(__file__).resolve().parents[2] / "bench" / "evidence.json"


def load_dem_evidence(path: Path | None = None) -> dict | None:
    """The evidence file's ``dem`` section, or None when the file is missing or unreadable."""
    try:
        return json.loads((path or EVIDENCE_PATH).read_text(encoding="utf-8")).get("dem")
    except (OSError, ValueError, AttributeError):
        return None


def _pct(stats: dict) -> str:
    med, ci = stats.get("median_improvement_pct"), stats.get("ci95_pct")
    if med is None:
        return "no defined improvement"
    c = f" [{ci[0]:+.0f}, {ci[1]:+.0f}]" if ci and ci[0] is not None else ""
    return f"median {med:+.0f} %{c}, better on {stats['wins']} of {stats['n']} seeds"


def processing_advice(nav_sigma_m: float, mount: str, evidence: dict | None = None) -> dict:
    """{"gnss", "mount", "supported": bool, "camera": "fixed" | "self-calibrated" | None, "why": [lines]}."""
    gnss = gnss_label(nav_sigma_m)
    out = {"gnss": gnss, "mount": mount, "supported": False, "camera": None, "why": []}
    cases = [c for c in (evidence or {}).get("cases", [])
             if c.get("gnss") == gnss and c.get("mount") == mount and c.get("comparison")]
    if not cases:
        out["why"].append(f"no measured evidence for {gnss} GNSS with a {mount} camera in the evidence file; "
                          f"measure it: gustguard survey --mount {mount} --nav-sigma {nav_sigma_m:g} --seeds 12 "
                          f"--compare-camera-models")
        return out

    def on_median(c: dict) -> float:
        m = c["comparison"]["dem_vertical_rmse_m"]["treatment"]["median"]
        return float("inf") if m is None else m

    best = min(cases, key=on_median)
    n = best["comparison"]["dem_vertical_rmse_m"]["n"]
    out.update(supported=True, camera=best["camera"])
    a, r = best["comparison"]["dem_vertical_rmse_m"], best["comparison"]["dem_vertical_plane_removed_rmse_m"]
    out["why"].append(f"{gnss} GNSS, {mount} camera: {best['camera']} camera parameters gave the lowest absolute "
                      f"vertical RMSE with compensation (median {a['treatment']['median']:.3f} m, "
                      f"{a['baseline']['median']:.3f} m without, {n} paired seeds)")
    for other in cases:
        if other is not best:
            o = other["comparison"]["dem_vertical_rmse_m"]
            out["why"].append(f"{other['camera']} camera parameters: median {o['treatment']['median']:.3f} m with "
                              f"compensation, {o['baseline']['median']:.3f} m without")
    words = {"better": "improves it", "worse": "makes it worse", "not shown": "shows no clear effect",
             "too few seeds": "is not measured on enough seeds to say"}
    out["why"].append(f"compensation {words[verdict(a)]} on the absolute error ({_pct(a)}) and "
                      f"{words[verdict(r)]} on the relative error, offset and tilt removed ({_pct(r)})")
    return out
