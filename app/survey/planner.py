"""Lawnmower survey planning with the textbook photogrammetry formulas.

For a camera at height H above flat ground (here: ``altitude_m`` above home,
i.e. the NED origin's ground level):

* GSD = sensor_width * H / (focal * image_width)            (m/px; reported in cm/px)
* footprint across = GSD * image_width  = sensor_width * H / focal
* footprint along  = GSD_along * image_height = sensor_height * H / focal
* trigger distance = footprint_along * (1 - front_overlap)
* line spacing     = footprint_across * (1 - side_overlap)

The image width is across track (fixed camera: image u = body +y).

Layout rules (documented so counts can be computed by hand):

* Lines run along the area's longer axis (north on a tie); consecutive lines
  alternate direction, the first flies towards +north (or +east).
* ``n_lines = ceil(width / spacing) + 1`` lines, spaced exactly ``spacing``,
  centred on the area: the outermost lines lie on or just beyond the area
  edges, so every point of the area is covered by at least two strips when the
  side overlap is >= 50 %.
* On each line, ``n = ceil(length / trigger) + 1`` triggers, spaced exactly
  ``trigger``, centred on the line's extent inside the area; the line's start
  and end points are its first and last trigger.  For a polygon area the extent
  of each line is the span of its intersection with the polygon (for a
  non-convex polygon, the span from the first to the last crossing).
* Waypoints: start and end of every line, in flight order, at ``d = -altitude_m``.
* Flight time = (sum of line lengths + straight transits between consecutive
  line ends) / speed.  Take-off, the transit from/to home and turns are not included.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .camera import Camera, Photo

__all__ = ["Camera", "SurveyArea", "TriggerPoint", "SurveyPlan", "plan_survey", "planned_photo_count", "ideal_photos"]


def _finite(name: str, v: Any) -> float:
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


@dataclass(frozen=True)
class SurveyArea:
    """Survey area in NED metres: a north/east rectangle, optionally a polygon.

    ``polygon_ne`` is a sequence of (north, east) vertices (>= 3, not closed);
    when given it must lie inside the rectangle, which then only bounds it.
    ``SurveyArea.from_polygon(vertices)`` sets the rectangle to the bounding box.
    Default: 400 m (north) x 300 m (east), centred on home.
    """

    north_min_m: float = -200.0
    north_max_m: float = 200.0
    east_min_m: float = -150.0
    east_max_m: float = 150.0
    polygon_ne: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        for name in ("north_min_m", "north_max_m", "east_min_m", "east_max_m"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if not self.north_max_m > self.north_min_m:
            raise ValueError("survey area: north_max_m must be greater than north_min_m")
        if not self.east_max_m > self.east_min_m:
            raise ValueError("survey area: east_max_m must be greater than east_min_m")
        if self.polygon_ne is not None:
            poly = np.asarray(self.polygon_ne, dtype=float)
            if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
                raise ValueError("polygon_ne must be >= 3 (north, east) vertices")
            if not np.all(np.isfinite(poly)):
                raise ValueError("polygon_ne must be finite")
            area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
            if abs(area2) < 1e-9:
                raise ValueError("polygon_ne has zero area")
            tol = 1e-9
            if (poly[:, 0].min() < self.north_min_m - tol or poly[:, 0].max() > self.north_max_m + tol
                    or poly[:, 1].min() < self.east_min_m - tol or poly[:, 1].max() > self.east_max_m + tol):
                raise ValueError("polygon_ne must lie inside the area rectangle")
            object.__setattr__(self, "polygon_ne", tuple((float(a), float(b)) for a, b in poly))

    @classmethod
    def from_polygon(cls, vertices_ne: Any) -> "SurveyArea":
        poly = np.asarray(vertices_ne, dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
            raise ValueError("polygon must be >= 3 (north, east) vertices")
        return cls(float(poly[:, 0].min()), float(poly[:, 0].max()),
                   float(poly[:, 1].min()), float(poly[:, 1].max()),
                   tuple(map(tuple, poly)))

    @property
    def size_north_m(self) -> float:
        return self.north_max_m - self.north_min_m

    @property
    def size_east_m(self) -> float:
        return self.east_max_m - self.east_min_m

    @property
    def centre_ne(self) -> tuple[float, float]:
        return (0.5 * (self.north_min_m + self.north_max_m), 0.5 * (self.east_min_m + self.east_max_m))

    def contains(self, n: Any, e: Any) -> np.ndarray:
        """Point-in-area test (rectangle, and polygon if given; boundary counts)."""
        n = np.asarray(n, dtype=float)
        e = np.asarray(e, dtype=float)
        inside = (n >= self.north_min_m) & (n <= self.north_max_m) & (e >= self.east_min_m) & (
            e <= self.east_max_m)
        if self.polygon_ne is None:
            return inside
        poly = np.asarray(self.polygon_ne)
        pn, pe = poly[:, 0], poly[:, 1]
        qn, qe = np.roll(pn, -1), np.roll(pe, -1)
        nn = n[..., None]
        ee = e[..., None]
        crosses = ((pe > ee) != (qe > ee))
        with np.errstate(divide="ignore", invalid="ignore"):
            n_at = pn + (ee - pe) * (qn - pn) / (qe - pe)
        odd = np.sum(crosses & (nn < n_at), axis=-1) % 2 == 1
        return inside & odd

    def _line_extent(self, axis: int, across: float) -> tuple[float, float] | None:
        """Extent along ``axis`` (0 = north, 1 = east) of the line at the given
        across-axis coordinate.  None when the line does not meet the area."""
        if self.polygon_ne is None:
            return ((self.north_min_m, self.north_max_m) if axis == 0
                    else (self.east_min_m, self.east_max_m))
        poly = np.asarray(self.polygon_ne)
        a = poly[:, axis]          # along-axis coordinate
        c = poly[:, 1 - axis]      # across-axis coordinate
        a2, c2 = np.roll(a, -1), np.roll(c, -1)
        lo, hi = np.minimum(c, c2), np.maximum(c, c2)
        sel = (lo <= across) & (across <= hi) & (hi > lo)
        if not np.any(sel):
            return None
        s = (across - c[sel]) / (c2[sel] - c[sel])
        xs = a[sel] + s * (a2[sel] - a[sel])
        return (float(xs.min()), float(xs.max()))


@dataclass(frozen=True)
class TriggerPoint:
    """A planned exposure: NED position, index of its line, planned yaw (rad),
    and the planned time since the start of the first line (s)."""

    index: int
    line_index: int
    position_ned: tuple[float, float, float]
    yaw_rad: float
    time_s: float


@dataclass(frozen=True)
class SurveyPlan:
    """Result of ``plan_survey``.  Lengths in metres, times in seconds."""

    area: SurveyArea
    camera: Camera
    altitude_m: float
    front_overlap: float
    side_overlap: float
    speed_m_s: float
    gsd_cm_per_px: float
    footprint_across_m: float
    footprint_along_m: float
    trigger_distance_m: float
    line_spacing_m: float
    line_axis: str                      # "north" or "east"
    lines: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]
    line_yaws_rad: tuple[float, ...]
    triggers: tuple[TriggerPoint, ...]
    waypoints: tuple[tuple[float, float, float], ...]
    flight_length_m: float
    flight_time_s: float

    @property
    def gsd_m(self) -> float:
        return self.gsd_cm_per_px / 100.0

    @property
    def photo_count(self) -> int:
        return len(self.triggers)

    @property
    def line_count(self) -> int:
        return len(self.lines)

    def trigger_positions_ned(self) -> np.ndarray:
        """(N, 3) NED positions of all triggers in flight order."""
        return np.array([t.position_ned for t in self.triggers]).reshape(-1, 3)

    def line_indices(self) -> np.ndarray:
        return np.array([t.line_index for t in self.triggers], dtype=int)

    def waypoints_ned(self) -> np.ndarray:
        return np.array(self.waypoints).reshape(-1, 3)


def _overlap(name: str, v: Any) -> float:
    v = _finite(name, v)
    if not 0.0 <= v <= 0.95:
        raise ValueError(f"{name} must be within [0, 0.95], got {v!r}")
    return v


def _ceil_div(x: float, d: float) -> int:
    """ceil(x / d) robust to rounding (400/20 -> 20, not 21)."""
    q = x / d
    r = round(q)
    return int(r) if abs(q - r) < 1e-9 * max(1.0, abs(q)) else int(math.ceil(q))


def plan_survey(area: SurveyArea | None = None, camera: Camera | None = None,
                altitude_m: float = 80.0, front_overlap: float = 0.75,
                side_overlap: float = 0.65, speed_m_s: float = 5.0) -> SurveyPlan:
    """Plan a lawnmower survey over ``area`` (see the module docstring)."""
    area = SurveyArea() if area is None else area
    camera = Camera() if camera is None else camera
    if not isinstance(area, SurveyArea):
        raise ValueError("area must be a SurveyArea")
    if not isinstance(camera, Camera):
        raise ValueError("camera must be a Camera")
    altitude_m = _finite("altitude_m", altitude_m)
    if altitude_m <= 0.0:
        raise ValueError(f"altitude_m must be positive, got {altitude_m!r}")
    front_overlap = _overlap("front_overlap", front_overlap)
    side_overlap = _overlap("side_overlap", side_overlap)
    speed_m_s = _finite("speed_m_s", speed_m_s)
    if speed_m_s <= 0.0:
        raise ValueError(f"speed_m_s must be positive, got {speed_m_s!r}")

    gsd_m = camera.gsd_m(altitude_m)
    across_m, along_m = camera.footprint_m(altitude_m)
    trigger = along_m * (1.0 - front_overlap)
    spacing = across_m * (1.0 - side_overlap)

    axis = 0 if area.size_north_m >= area.size_east_m else 1   # along-line axis
    if axis == 0:
        width = area.size_east_m
        across_min = area.east_min_m
    else:
        width = area.size_north_m
        across_min = area.north_min_m
    n_lines = _ceil_div(width, spacing) + 1
    span = (n_lines - 1) * spacing
    first = across_min + 0.5 * (width - span)
    d = -altitude_m

    lines = []
    yaws = []
    triggers: list[TriggerPoint] = []
    flight_len = 0.0
    prev_end = None
    forward = True
    for _k in range(n_lines):
        c = first + _k * spacing
        # outer lines may lie beyond the area: use the extent at the nearest edge
        ext = area._line_extent(axis, min(max(c, across_min), across_min + width))
        if ext is None:
            continue
        a0, a1 = ext
        length_in = a1 - a0
        n_trig = _ceil_div(length_in, trigger) + 1 if length_in > 0 else 1
        tl = (n_trig - 1) * trigger
        s0 = a0 + 0.5 * (length_in - tl)
        along = [s0 + i * trigger for i in range(n_trig)]
        if not forward:
            along = along[::-1]
        li = len(lines)
        if axis == 0:
            pts = [(a, c, d) for a in along]
            yaw = 0.0 if forward else math.pi
        else:
            pts = [(c, a, d) for a in along]
            yaw = 0.5 * math.pi if forward else -0.5 * math.pi
        start, end = pts[0], pts[-1]
        if prev_end is not None:
            flight_len += math.dist(prev_end, start)
        t_start = flight_len / speed_m_s
        for i, p in enumerate(pts):
            triggers.append(TriggerPoint(len(triggers), li, p, yaw, t_start + i * trigger / speed_m_s))
        flight_len += math.dist(start, end)
        lines.append((start, end))
        yaws.append(yaw)
        prev_end = end
        forward = not forward

    waypoints = tuple(p for ln in lines for p in ln)
    return SurveyPlan(
        area=area, camera=camera, altitude_m=altitude_m, front_overlap=front_overlap,
        side_overlap=side_overlap, speed_m_s=speed_m_s, gsd_cm_per_px=100.0 * gsd_m,
        footprint_across_m=across_m, footprint_along_m=along_m, trigger_distance_m=trigger,
        line_spacing_m=spacing, line_axis="north" if axis == 0 else "east",
        lines=tuple(lines), line_yaws_rad=tuple(yaws), triggers=tuple(triggers),
        waypoints=waypoints, flight_length_m=flight_len, flight_time_s=flight_len / speed_m_s)


def planned_photo_count(area: SurveyArea | None = None, camera: Camera | None = None, altitude_m: float = 80.0,
                        front_overlap: float = 0.75, side_overlap: float = 0.65) -> int:
    """The photo count ``plan_survey`` gives for these settings, by the layout rules of the module
    docstring and without building the plan (constant time, so a request for a huge plan is
    refused before any work): exact for a rectangle, an upper bound for a polygon (each line's
    extent is at most the rectangle's). The same inputs are refused with the same errors."""
    area = SurveyArea() if area is None else area
    camera = Camera() if camera is None else camera
    altitude_m = _finite("altitude_m", altitude_m)
    if altitude_m <= 0.0:
        raise ValueError(f"altitude_m must be positive, got {altitude_m!r}")
    front_overlap = _overlap("front_overlap", front_overlap)
    side_overlap = _overlap("side_overlap", side_overlap)
    across_m, along_m = camera.footprint_m(altitude_m)
    trigger = along_m * (1.0 - front_overlap)
    spacing = across_m * (1.0 - side_overlap)
    if area.size_north_m >= area.size_east_m:
        width, length = area.size_east_m, area.size_north_m
    else:
        width, length = area.size_north_m, area.size_east_m
    return (_ceil_div(width, spacing) + 1) * (_ceil_div(length, trigger) + 1)


def ideal_photos(plan: SurveyPlan) -> list[Photo]:
    """Perfect photos at every trigger: level, yaw along the line, logged pose =
    true pose, no body rate, velocity = planned speed along the line.
    A baseline, and a template for the flight code."""
    photos = []
    for t in plan.triggers:
        v = (plan.speed_m_s * math.cos(t.yaw_rad), plan.speed_m_s * math.sin(t.yaw_rad), 0.0)
        photos.append(Photo(true_position_ned=t.position_ned, true_euler_rad=(0.0, 0.0, t.yaw_rad),
                            time_s=t.time_s, velocity_ned_m_s=v, line_index=t.line_index,
                            index=t.index))
    return photos
