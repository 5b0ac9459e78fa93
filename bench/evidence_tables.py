"""The README's result tables, rendered from ``bench/evidence.json`` (``bench.evidence`` writes the file).

``render_all(evidence)`` gives {NAME: markdown} for every section the file holds; ``rewrite_readme``
puts each between the README's ``<!-- evidence:NAME -->`` and ``<!-- /evidence:NAME -->`` markers and
returns the names whose text changed. Nothing here flies or reads anything but the file: a test can
compare the README with the file in milliseconds.
"""
from __future__ import annotations

import re
from pathlib import Path
from statistics import median

ROOT = Path(__file__).resolve().parents[1]
EVIDENCE_PATH = ROOT / "bench" / "evidence.json"
README_PATH = ROOT / "README.md"
BLOCK = re.compile(r"(<!-- evidence:(?P<name>[a-z_-]+) -->\n)(?P<body>.*?)(\n<!-- /evidence:(?P=name) -->)", re.S)


def _n(v, f: str = ".2f") -> str:
    return "—" if v is None else format(v, f)


def _imp(stats: dict) -> str:
    med, ci = stats.get("median_improvement_pct"), stats.get("ci95_pct")
    if med is None:
        return "—"
    c = f" [{ci[0]:+.0f}, {ci[1]:+.0f}]" if ci and ci[0] is not None else ""
    return f"**{med:+.0f} %**{c}"


def _wins(stats: dict) -> str:
    return f"{stats['wins']}/{stats['n']}"


def _margin(m: dict | None) -> str:
    if not m or not m.get("stable"):
        return "unstable / not computed" if m and "error" not in m else "—"
    return f"{m['delay_margin_ms']:.1f} ms"


def _quick(section: dict) -> str:
    return " **(quick run: a smoke test, not evidence)**" if section.get("quick") else ""


def _gains(g: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in sorted(g.items())) or "defaults"


def render_control(s: dict) -> str:
    seeds = s["seeds"]
    labels = list(s["configs"])
    d = s["default"]
    lines = [f"*Attitude RMS, seed's wind (6.1 m/s, 5.6 m/s gusts), {s['duration_s']:g} s, held-out seeds "
             f"{seeds[0]}–{seeds[-1]} ({len(seeds)} paired per wind); compensated default = {d['observer']} "
             f"h {d['h']:g} c {d['c']:g}; PID and INDI tuned by `gustguard tune` at airframe delay margin ≥ "
             f"{s['tuned_for']['margin_floor_ms']:.1f} ms (the default's){_quick(s)}.*", "",
             "| | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels),
             "| airframe delay margin | " + " | ".join(_margin(s["configs"][k]["margins"]) for k in labels) + " |"]
    for wind, w in s["wind"].items():
        cells = []
        for k in labels:
            v = [x for x in w["per_seed"][k]["attitude_rms_deg"] if x is not None]
            cells.append(f"{median(v):.2f}°" if v else "—")
        lines.append(f"| {wind}: median attitude RMS | " + " | ".join(cells) + " |")
    lines += ["", "| paired comparison (attitude RMS, same seed) | wind | median improvement [95 % CI] | wins | "
                  "pooled RMS |", "|---|---|---|---|---|"]
    for wind, w in s["wind"].items():
        for c in w["comparisons"]:
            st = c["metrics"]["attitude_rms_deg"]
            lines.append(f"| {c['treatment']} vs {c['baseline']} | {wind} | {_imp(st)} | {_wins(st)} | "
                         f"{_n(st['baseline']['pooled_rms'])}° → {_n(st['treatment']['pooled_rms'])}° |")
    lines += ["", "Tuned gains: " + "; ".join(f"{k}: {_gains(s['configs'][k]['gains'])}" for k in labels
                                                if s["configs"][k]["gains"])]
    return "\n".join(lines)


def render_position(s: dict) -> str:
    seeds = s["seeds"]
    (base_label, base), (treat_label, treat) = [(k, v) for k, v in s["configs"].items()][:2]
    pm = lambda m: "—" if not m or m.get("position_margin_ms") is None else f"{m['position_margin_ms']:.0f} ms"
    lines = [f"*Hover position RMS, seed's wind, {s['duration_s']:g} s, held-out seeds {seeds[0]}–{seeds[-1]} "
             f"({len(seeds)} paired per wind); {base_label}: {_gains(base['gains'])} (position-loop margin "
             f"{pm(base['margins'])}, airframe delay margin {_margin(base['margins'])}); {treat_label}: position-loop "
             f"margin {pm(treat['margins'])}, airframe delay margin {_margin(treat['margins'])}{_quick(s)}.*", "",
             "| wind | nav position RMS, median | improvement [95 % CI] | wins | true position RMS, median | "
             "improvement [95 % CI] | wins |", "|---|---|---|---|---|---|---|"]
    for wind, w in s["wind"].items():
        c = w["comparisons"][0]["metrics"]
        nav, true = c["position_rms_m"], c["true_position_rms_m"]
        lines.append(f"| {wind} | {_n(nav['baseline']['median'], '.3f')} → {_n(nav['treatment']['median'], '.3f')} m"
                     f" | {_imp(nav)} | {_wins(nav)} | {_n(true['baseline']['median'], '.3f')} → "
                     f"{_n(true['treatment']['median'], '.3f')} m | {_imp(true)} | {_wins(true)} |")
    return "\n".join(lines)


def render_dem(s: dict) -> str:
    seeds = s["seeds"]
    comp = s.get("compensation") or {}
    by = s.get("seeds_by_nav_sigma_m") or {}
    counts = ", ".join(f"σ {float(k):g} m: {len(v)}" for k, v in by.items()) or str(len(seeds))
    lines = [f"*DEM at 224 check points, {s['config']}, seeds {seeds[0]}–{seeds[-1]} (paired seeds {counts}; "
             f"PID → compensation {comp.get('observer', '')} h {comp.get('h', 0):g}); absolute = against the true heights, relative = after the check-point "
             f"errors' least-squares plane (offset and tilt) is removed{_quick(s)}.*", "",
             "| GNSS | camera parameters | absolute vertical RMSE, median | improvement [95 % CI] | wins | "
             "relative vertical RMSE, median | improvement [95 % CI] | wins |", "|---|---|---|---|---|---|---|---|"]
    for c in s["cases"]:
        if "comparison" not in c:
            continue
        a, r = c["comparison"]["dem_vertical_rmse_m"], c["comparison"]["dem_vertical_plane_removed_rmse_m"]
        gnss = f"{c['gnss']} (σ {c['nav_sigma_m']:g} m)"
        lines.append(f"| {gnss} | {c['camera']} | {_n(a['baseline']['median'], '.3f')} → "
                     f"{_n(a['treatment']['median'], '.3f')} m | {_imp(a)} | {_wins(a)} | "
                     f"{_n(r['baseline']['median'], '.3f')} → {_n(r['treatment']['median'], '.3f')} m | {_imp(r)} | "
                     f"{_wins(r)} |")
    return "\n".join(lines)


def render_speed(s: dict, evidence: dict) -> str:
    lines = ["| what | figure |", "|---|---|",
             f"| `gustguard sweep`, {s['grid']} ({s['vehicle_steps'] / 1e6:.1f} M vehicle-steps), {s['workers']}-worker "
             f"pool | {s['vehicle_steps_per_s'] / 1e6:.2f} M vehicle-steps/s ({s['wall_seconds']:.1f} s; 1-min load "
             f"average {s['load_average_1min_before']:.1f} before) |"]
    for name in ("control", "position", "dem", "speed"):
        sec = evidence.get(name)
        if sec and sec.get("command"):
            work = (f"; its survey flights and bundle adjustments {sec['work_seconds'] / 60:.0f} min of one "
                    f"process, summed" if sec.get("work_seconds") else "")
            lines.append(f"| this file's {name} section: `{sec['command'].strip()}` | {sec['wall_seconds'] / 60:.1f} min "
                         f"of the run{work}, {sec.get('finished_utc', '')} |")
    return "\n".join(lines)


def render_all(evidence: dict) -> dict[str, str]:
    out = {}
    for name, fn in (("control", render_control), ("position", render_position), ("dem", render_dem)):
        if name in evidence:
            out[name] = fn(evidence[name])
    if "speed" in evidence:
        out["speed"] = render_speed(evidence["speed"], evidence)
    return out


def readme_blocks(text: str) -> dict[str, str]:
    return {m.group("name"): m.group("body") for m in BLOCK.finditer(text)}


def rewrite_readme(path: Path, blocks: dict[str, str], write: bool = True) -> list[str]:
    """Replace each block of ``blocks`` present in the README; the names that changed (written unless
    ``write`` is False)."""
    text = path.read_text(encoding="utf-8")
    changed = []

    def sub(m: re.Match) -> str:
        name = m.group("name")
        if name not in blocks or blocks[name] == m.group("body"):
            return m.group(0)
        changed.append(name)
        return m.group(1) + blocks[name] + m.group(4)

    new = BLOCK.sub(sub, text)
    if write and changed:
        path.write_text(new, encoding="utf-8")
    return changed
