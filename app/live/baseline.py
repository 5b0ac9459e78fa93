"""The dashboard's PID baseline — what the compensation switch flies when it is off — and where its
gains come from: the defaults, or a gains file (``gustguard serve --gains FILE``, the format of
``app.tune.gains_file`` that ``gustguard tune`` writes).

The firmware holds one set of gains for both sides of the switch. Of the file's ``pid.gains``,
rate_ki and yaw_ki act only with compensation off; att_kp, rate_kd, the yaw and position gains and
tilt_max act on both sides. So the built-in simulator keeps the two sides' values of every gain the
file's pid section names and swaps them when compensation is switched (``SimFlightLoop``): off flies
the file's PID values, on flies the compensated side's own (the defaults, the file's ``gains`` for
every run and its ``compensated`` section, with the file's compensated observer). A gain the operator
changes on the page is kept for the side in force. A fault that turns compensation off hands over to
the baseline's gains as a switch does.

The label says which baseline flies: "PID (tuned at equal margin)" when the file's pid section was
written by ``tune`` (it carries ``tuned_for.margin_floor_ms``), "PID (default gains)" when nothing
changes the PID's own gains, and "PID (gains from FILE)" for a hand-written pid section.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from app.control.params import SPEC_BY_NAME, Gains, updated_gains

DEFAULT_LABEL = "PID (default gains)"
TUNED_LABEL = "PID (tuned at equal margin)"


@dataclass(frozen=True)
class Baseline:
    """The PID side's gains that differ from what the compensated side flies (name, value), the file
    they come from and the minimum airframe delay margin (ms) ``tune`` found them at."""

    label: str = DEFAULT_LABEL
    file: str | None = None
    margin_floor_ms: float | None = None
    gains: tuple[tuple[str, float], ...] = field(default=())

    def as_dict(self) -> dict:
        return {"label": self.label, "file": self.file, "margin_floor_ms": self.margin_floor_ms,
                "gains": dict(self.gains)}

    def switched(self, before: Gains, after: Gains, sides: dict[bool, dict[str, float]]) -> Gains:
        """``after`` with the entering side's values of the baseline's gains when ``after`` switches
        compensation relative to ``before``; ``sides`` (compensation on → values) is updated with the
        leaving side's values as they were flown. ``after`` unchanged otherwise."""
        if not self.gains or bool(before["comp_en"]) == bool(after["comp_en"]):
            return after
        leaving, entering = bool(before["comp_en"]), bool(after["comp_en"])
        sides[leaving] = {name: float(before[name]) for name, _ in self.gains}
        return updated_gains(after, sides[entering])


@dataclass(frozen=True)
class ServeGains:
    """What ``serve --gains FILE`` flies: the loop's starting gain changes (every run's and the
    compensated side's), the compensated observer (None: the command's) and the baseline."""

    changes: tuple[tuple[str, float], ...] = ()
    observer: str | None = None
    baseline: Baseline = Baseline()


def serve_gains(path: str | Path | None, observer: str | None = None) -> ServeGains:
    """The ``ServeGains`` of ``--gains FILE`` (and ``--observer``); ValueError of one line for an
    unreadable, malformed or unknown file, or an observer that contradicts the file's."""
    if path is None:
        return ServeGains()
    from app.tune.gains_file import read_gains_file

    gains, meta = read_gains_file(path)
    if observer and gains.observer and observer != gains.observer:
        raise ValueError(f"--gains {path}: compensated.observer {gains.observer!r} contradicts --observer {observer!r}")
    compensated = {**dict(gains.compensated), **dict(gains.every_run)}
    # a gain only the compensated section sets flies its default on the PID side
    pid = {**{n: float(SPEC_BY_NAME[n].default) for n in compensated}, **dict(gains.pid), **dict(gains.every_run)}
    tuned_for = meta.get("tuned_for") if isinstance(meta.get("tuned_for"), dict) else {}
    floor = tuned_for.get("margin_floor_ms")
    floor = float(floor) if isinstance(floor, (int, float)) and not isinstance(floor, bool) else None
    name = Path(path).name
    if not (gains.pid or gains.every_run):
        label = DEFAULT_LABEL
    elif floor is not None:
        label = TUNED_LABEL
    else:
        label = f"PID (gains from {name})"
    baseline = Baseline(label=label, file=name, margin_floor_ms=floor, gains=tuple(sorted(pid.items())))
    return ServeGains(tuple(sorted(compensated.items())), gains.observer, baseline)
