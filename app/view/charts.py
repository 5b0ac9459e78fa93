"""Live uPlot charts with a 10 s window: roll and pitch disturbance vs estimate, attitude vs
reference, horizontal position error.

The recipe that stays correct in the browser (notes/viser.md §5): x = t − t_now ("seconds ago")
on a fixed x scale (−10, 0), fixed-length ring buffers pre-filled with NaN (drawn as gaps), and a
fixed y range that only changes in coarse steps when the data outgrows it.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot

from app.live.snapshot import Snapshot

WINDOW_S = 10.0
SAMPLE_HZ = 20.0
N_SAMPLES = int(WINDOW_S * SAMPLE_HZ)
NAN = float("nan")


@dataclass(frozen=True)
class SeriesSpec:
    label: str
    stroke: str
    dash: tuple[float, ...] = ()


@dataclass(frozen=True)
class ChartSpec:
    title: str
    unit: str
    series: tuple[SeriesSpec, ...]
    ranges: tuple[float, ...]  # candidate symmetric y half-ranges, smallest first


TRUE_C, EST_C = "#e8e8e8", "#ff8c00"
CHARTS = (
    ChartSpec("Roll disturbance δ vs estimate δ̂ [rad/s²]", "rad/s²",
              (SeriesSpec("δ true", TRUE_C), SeriesSpec("δ̂ observer", EST_C)), (10, 20, 50, 100, 200, 500)),
    ChartSpec("Pitch disturbance δ vs estimate δ̂ [rad/s²]", "rad/s²",
              (SeriesSpec("δ true", TRUE_C), SeriesSpec("δ̂ observer", EST_C)), (10, 20, 50, 100, 200, 500)),
    ChartSpec("Attitude vs reference [deg]", "deg",
              (SeriesSpec("roll", "#00c8ff"), SeriesSpec("roll ref", "#00c8ff", (6, 4)),
               SeriesSpec("pitch", "#ff5ad2"), SeriesSpec("pitch ref", "#ff5ad2", (6, 4))), (2, 5, 10, 20, 45, 90)),
    ChartSpec("Horizontal position error [m]", "m",
              (SeriesSpec("north", "#00c8ff"), SeriesSpec("east", "#ff5ad2"), SeriesSpec("|horizontal|", "#ffe63c")),
              (0.5, 1, 2, 5, 10, 20, 50)),
)


def chart_values(snap: Snapshot) -> tuple[tuple[float, ...], ...]:
    """One sample per chart, in the order of CHARTS (display units)."""
    d = snap.disturbance or (NAN, NAN, NAN)
    e = snap.estimate or (NAN, NAN, NAN)
    deg = 180.0 / math.pi
    a, ar = snap.attitude_rad, snap.attitude_ref_rad
    en = snap.position_ned_m[0] - snap.setpoint_ned_m[0]
    ee = snap.position_ned_m[1] - snap.setpoint_ned_m[1]
    return ((d[0], e[0]), (d[1], e[1]), (a[0] * deg, ar[0] * deg, a[1] * deg, ar[1] * deg),
            (en, ee, math.hypot(en, ee)))


def pick_range(values: np.ndarray, ranges: tuple[float, ...]) -> float:
    finite = np.abs(values[np.isfinite(values)])
    peak = float(finite.max()) if finite.size else 0.0
    for r in ranges:
        if peak <= 0.95 * r:
            return float(r)
    return float(ranges[-1])


class LiveCharts:
    def __init__(self, gui) -> None:
        self._t = collections.deque([NAN] * N_SAMPLES, maxlen=N_SAMPLES)
        self._y = [[collections.deque([NAN] * N_SAMPLES, maxlen=N_SAMPLES) for _ in c.series] for c in CHARTS]
        self._range = [c.ranges[1] for c in CHARTS]
        self._last_t: float | None = None
        self.handles = []
        for c, r in zip(CHARTS, self._range):
            self.handles.append(gui.add_uplot(
                data=self._data(len(self.handles), 0.0),
                series=(viser.uplot.Series(label="s ago"),
                        *(viser.uplot.Series(label=s.label, stroke=s.stroke, width=2,
                                             **({"dash": s.dash} if s.dash else {})) for s in c.series)),
                scales=self._scales(r), title=c.title, aspect=2.0))

    @staticmethod
    def _scales(half_range: float) -> dict:
        return {"x": viser.uplot.Scale(time=False, range=(-WINDOW_S, 0.0)),
                "y": viser.uplot.Scale(range=(-half_range, half_range))}

    def sample(self, snap: Snapshot) -> None:
        t = snap.t_s
        if self._last_t is not None and t < self._last_t - 1e-6:  # the flight was reset
            self.clear()
        if self._last_t is not None and t == self._last_t:  # paused: nothing new
            return
        self._last_t = t
        self._t.append(t)
        for ys, values in zip(self._y, chart_values(snap)):
            for y, v in zip(ys, values):
                y.append(float(v) if v is not None else NAN)

    def clear(self) -> None:
        self._t.extend([NAN] * N_SAMPLES)
        for ys in self._y:
            for y in ys:
                y.extend([NAN] * N_SAMPLES)
        self._last_t = None

    def push(self, t_now: float) -> None:
        """Send the buffers to the browsers (x = t − t_now)."""
        for i, (c, h) in enumerate(zip(CHARTS, self.handles)):
            data = self._data(i, t_now)
            r = pick_range(np.concatenate(data[1:]), c.ranges)
            if r != self._range[i]:
                self._range[i] = r
                h.scales = self._scales(r)
            h.data = data

    def _data(self, i: int, t_now: float) -> tuple[np.ndarray, ...]:
        x = np.fromiter(self._t, float, N_SAMPLES) - t_now
        gap = np.isnan(x)  # no sample yet (always the oldest end): park x off-scale, still increasing
        if gap.any():
            x[gap] = np.linspace(-3.0 * WINDOW_S, -2.0 * WINDOW_S, int(gap.sum()))
        return (x, *(np.fromiter(y, float, N_SAMPLES) for y in self._y[i]))
