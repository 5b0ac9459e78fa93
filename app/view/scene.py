"""The 3D scene: a quadrotor posed live, body axes, trail, ground grid, true-wind,
observer-disturbance and wind-estimate arrows, labels with units. Reads snapshots only.

Made to be read at any distance: a sky background and a coloured ground plane (a screenshot
is never an empty dark grid); the aircraft carries a tag of constant screen size (a viser label,
drawn over everything) with its height and attitude above it and the wind below it, so the two
never overlap; the arrows are sized to the view (``view_m``: how far the nearest tab's camera is
from the aircraft) and clamped, so they neither vanish zoomed out nor run off the screen up close.
"""
from __future__ import annotations

import math

import numpy as np
import viser

from app.live.snapshot import Snapshot
from app.view.frames import attitude_to_viser, body_to_ned, ned_to_viser
from app.view.units import from_bearing_deg, kmh

ARM_M = 0.225  # default airframe's arm (display only)
ROTOR_RADIUS_M = 0.11
TRAIL_SEGMENTS = 300  # 60 s at TRAIL_HZ (each update resends the whole trail: ~7 KB)
TRAIL_HZ = 5.0
# arrows: a fraction of the view distance at full scale, clamped there
ARROW_MAX_OF_VIEW = 0.18
WIND_FULL_M_S = 15.0  # true wind and wind estimate: this speed (and above) draws the longest arrow
PUSH_FULL_RAD_S2 = 70.0  # observer: ≈ 15 m/s steady wind on the default airframe
ARROW_SHAFT_OF_VIEW = 0.0025
VIEW_DEFAULT_M = 9.0
VIEW_MIN_M, VIEW_MAX_M = 1.5, 400.0
SKY_TOP_RGB, SKY_HORIZON_RGB = (120, 165, 210), (222, 232, 240)
GROUND_RGB = (150, 165, 140)
TRUE_WIND_RGB = (0, 190, 255)  # cyan
ESTIMATE_RGB = (255, 140, 0)  # orange
TRAIL_RGB = (200, 40, 160)  # magenta: reads on the sky, the ground and the terrain
SETPOINT_RGB = (60, 220, 90)
WIND_ESTIMATE_RGB = (200, 80, 255)  # violet: the translational observer's wind estimate


def disturbance_push_frd(delta_roll: float, delta_pitch: float) -> tuple[float, float, float]:
    """The horizontal body direction a disturbance "pushes" toward.

    A force F acting above the centre of mass (r = (0, 0, −l) in FRD) gives τ = r × F =
    (l·F_y, −l·F_x, 0), so a roll/pitch disturbance (δφ, δθ) corresponds to F ∝ (−δθ, δφ).
    Checked on the simulator: in a steady wind the arrow points where the wind blows.
    """
    return (-delta_pitch, delta_roll, 0.0)


def arrow_length_m(magnitude: float, full: float, view_m: float) -> float:
    """An arrow's length: proportional up to ``full``, clamped at ARROW_MAX_OF_VIEW of the view."""
    if not math.isfinite(magnitude) or magnitude <= 0.0:
        return 0.0
    return ARROW_MAX_OF_VIEW * view_m * min(magnitude / full, 1.0)


def scaled_arrow(tail_ned, direction_ned, magnitude: float, full: float, view_m: float) -> np.ndarray:
    """(tail, head) in NED: from ``tail`` along ``direction`` for arrow_length_m."""
    d = np.asarray(direction_ned, dtype=float)
    n = float(np.linalg.norm(d))
    tail = np.asarray(tail_ned, dtype=float)
    if not math.isfinite(n) or n < 1e-9:
        return np.array([tail, tail + (0.0, 0.0, -1e-3)])
    return np.array([tail, tail + d / n * arrow_length_m(magnitude, full, view_m)])


def wind_estimate_arrow_ned(pos_ned, speed_m_s: float, from_deg: float, view_m: float = VIEW_DEFAULT_M):
    """(tail, head) in NED of the wind-estimate arrow: where the wind blows, at the true wind's scale,
    above the true-wind arrow."""
    toward = math.radians(from_deg + 180.0)
    tail = np.asarray(pos_ned, dtype=float) + (0.0, 0.0, -0.09 * view_m)
    tail, head = scaled_arrow(tail, (math.cos(toward), math.sin(toward), 0.0), speed_m_s, WIND_FULL_M_S, view_m)
    return tail, head


def sky_gradient(height_px: int = 64) -> np.ndarray:
    """A (height, 2, 3) uint8 background: the sky from the top to a pale horizon."""
    f = np.linspace(0.0, 1.0, height_px)[:, None]
    rows = (1.0 - f) * np.array(SKY_TOP_RGB) + f * np.array(SKY_HORIZON_RGB)
    return np.repeat(rows[:, None, :], 2, axis=1).astype(np.uint8)


class QuadScene:
    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        scene = server.scene
        scene.set_up_direction("+z")
        scene.set_background_image(sky_gradient(), format="png")
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_hemisphere("/light_sky", sky_color=(235, 242, 255), ground_color=(120, 110, 90),
                                   intensity=0.8)
        self.ground = scene.add_grid("/ground", width=200.0, height=200.0, plane="xy", cell_size=5.0, section_size=25.0,
                       cell_color=(120, 132, 112), section_color=(90, 100, 84), plane_color=GROUND_RGB,
                       plane_opacity=1.0, position=(0.0, 0.0, -0.05))
        scene.add_label("/ground/north", "N", position=tuple(ned_to_viser((25.0, 0.0, 0.0))), anchor="center-center")
        scene.add_label("/ground/east", "E", position=tuple(ned_to_viser((0.0, 25.0, 0.0))), anchor="center-center")
        self.view_m = VIEW_DEFAULT_M

        # The quad, drawn in its body frame FRD (x front, y right, z down).
        self.quad = scene.add_frame("/quad", show_axes=False)
        scene.add_frame("/quad/axes", show_axes=True, axes_length=0.35, axes_radius=0.008)
        scene.add_box("/quad/body", color=(70, 70, 80), dimensions=(0.16, 0.12, 0.05))
        half = math.radians(45.0) / 2.0
        for i, sign in enumerate((1.0, -1.0)):
            scene.add_box(f"/quad/arm{i}", color=(40, 40, 45), dimensions=(2 * ARM_M, 0.018, 0.015),
                          wxyz=(math.cos(half), 0.0, 0.0, sign * math.sin(half)))
        d = ARM_M * math.sqrt(0.5)
        for i, (x, y) in enumerate(((d, d), (-d, -d), (d, -d), (-d, d))):  # X layout
            front = x > 0
            scene.add_cylinder(f"/quad/rotor{i}", radius=ROTOR_RADIUS_M, height=0.01,
                               color=(255, 90, 60) if front else (200, 200, 210), opacity=0.75,
                               position=(x, y, -0.035))
        scene.add_icosphere("/quad/nose", radius=0.025, color=(255, 40, 40), position=(0.1, 0.0, 0.0))
        # the tag: constant screen size, over everything; not a child of the quad (it does not tilt)
        self.tag = scene.add_frame("/aircraft", show_axes=False)
        self.quad_label = scene.add_label("/aircraft/label", "▼ aircraft", position=(0.0, 0.0, 0.25),
                                          anchor="bottom-left", font_screen_scale=1.1)
        self.wind_label = scene.add_label("/aircraft/wind", "wind", position=(0.0, 0.0, -0.25), anchor="top-left",
                                          font_screen_scale=0.9)

        self.setpoint = scene.add_icosphere("/setpoint", radius=0.06, color=SETPOINT_RGB, opacity=0.6)
        self.setpoint_label = scene.add_label("/setpoint/label", "hold point", position=(0.0, 0.0, -0.12),
                                              anchor="top-center", visible=False)
        zero = np.zeros((TRAIL_SEGMENTS, 2, 3))
        self._trail = zero.copy()
        self._trail_primed = False
        self.trail = scene.add_line_segments("/trail", points=zero, colors=TRAIL_RGB, thickness=2.0,
                                             thickness_units="screen")
        stub = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 0.01]]])
        self.wind_arrow = scene.add_arrows("/wind_true", points=stub, colors=TRUE_WIND_RGB, **_arrow_sizes(self.view_m))
        self.push_arrow = scene.add_arrows("/disturbance_estimate", points=stub, colors=ESTIMATE_RGB,
                                           **_arrow_sizes(self.view_m))
        self.wind_est_arrow = scene.add_arrows("/wind_estimate", points=stub, colors=WIND_ESTIMATE_RGB,
                                               **_arrow_sizes(self.view_m))
        self._sized_for_m = self.view_m

    # -- fast: pose ---------------------------------------------------------
    def update_pose(self, snap: Snapshot) -> None:
        p = tuple(ned_to_viser(_vehicle_position(snap)))
        with self.server.atomic():
            self.quad.position = p
            self.quad.wxyz = attitude_to_viser(snap.q_wxyz)
            self.tag.position = p

    def set_view_distance(self, view_m: float) -> None:
        """How far the nearest tab's camera is from the aircraft: the arrows' scale."""
        if math.isfinite(view_m):
            self.view_m = min(max(view_m, VIEW_MIN_M), VIEW_MAX_M)

    # -- slower: arrows, trail, labels ---------------------------------------
    def update_arrows(self, snap: Snapshot) -> None:
        pos_ned = np.asarray(_vehicle_position(snap), dtype=float)
        view = self.view_m
        with self.server.atomic():
            if abs(view / self._sized_for_m - 1.0) > 0.2:  # zoomed: thicker or thinner arrows
                self._sized_for_m = view
                for arrow in (self.wind_arrow, self.push_arrow, self.wind_est_arrow):
                    for name, value in _arrow_sizes(view).items():
                        setattr(arrow, name, value)
            sp = np.asarray(snap.setpoint_ned_m, dtype=float)
            self.setpoint.position = tuple(ned_to_viser(sp))
            far = bool(np.all(np.isfinite(sp))) and float(np.linalg.norm(sp - pos_ned)) > 0.15 * view
            flying = snap.mission is not None and snap.mission.state == "flying"  # then it is the path's reference
            self.setpoint_label.visible = far and not flying  # beside the aircraft it would cover its tag
            w = snap.wind.true_ned_m_s
            if w is not None:
                wv = np.asarray(w, dtype=float)
                tail = pos_ned + (0.0, 0.0, -0.03 * view)  # a little above the quad
                self.wind_arrow.points = ned_to_viser(scaled_arrow(tail, wv, float(np.linalg.norm(wv)),
                                                                   WIND_FULL_M_S, view)[None])
            self.wind_arrow.visible = w is not None
            e = snap.estimate
            if e is not None:
                push = body_to_ned(snap.q_wxyz, disturbance_push_frd(e[0], e[1]))
                push[2] = 0.0
                tail = pos_ned + (0.0, 0.0, -0.06 * view)
                self.push_arrow.points = ned_to_viser(scaled_arrow(tail, push, float(np.hypot(push[0], push[1])),
                                                                   PUSH_FULL_RAD_S2, view)[None])
            self.push_arrow.visible = e is not None
            self._update_wind_estimate_arrow(snap, pos_ned)

    def _update_wind_estimate_arrow(self, snap: Snapshot, pos_ned: np.ndarray) -> None:
        """The estimated wind, drawn like the true wind (where it blows, same scale), a little higher."""
        we = snap.wind_estimate
        if we is not None:
            tail, head = wind_estimate_arrow_ned(pos_ned, we.speed_m_s, we.from_deg, self.view_m)
            self.wind_est_arrow.points = ned_to_viser(np.array([[tail, head]]))
        self.wind_est_arrow.visible = we is not None

    def update_trail(self, snap: Snapshot) -> None:
        self._append_trail(np.asarray(_vehicle_position(snap), dtype=float))

    def update_labels(self, snap: Snapshot) -> None:
        self.quad_label.text = aircraft_text(snap)
        self.wind_label.text = wind_text(snap)

    def clear_trail(self) -> None:
        self._trail_primed = False

    def _append_trail(self, pos_ned: np.ndarray) -> None:
        p = ned_to_viser(pos_ned)
        if not self._trail_primed:
            self._trail[:] = p
            self._trail_primed = True
        else:
            self._trail[:-1] = self._trail[1:]
            self._trail[-1, 0] = self._trail[-2, 1]
            self._trail[-1, 1] = p
        self.trail.points = self._trail.copy()


def aircraft_text(snap: Snapshot) -> str:
    """The aircraft's tag: what it is, its height above the start and its tilt."""
    r, p, _y = (math.degrees(a) for a in snap.attitude_rad)
    height = -_vehicle_position(snap)[2]
    text = f"▼ aircraft  {height:.0f} m up  roll {r:+.0f}°  pitch {p:+.0f}°" if math.isfinite(height) \
        else "▼ aircraft"
    if snap.status == "starting":
        text += "  (starting)"
    return text


def wind_text(snap: Snapshot) -> str:
    """Below the tag: the wind now (blue arrow) and the onboard estimate of it (violet)."""
    parts = []
    w = snap.wind.true_ned_m_s
    if w is not None:
        speed = math.hypot(w[0], w[1])
        parts.append(f"wind {kmh(speed):.0f} km/h from {from_bearing_deg(w[0], w[1]):03.0f}°" if speed > 0.05
                     else "wind calm")
    we = snap.wind_estimate
    if we is not None:
        parts.append(f"estimated {kmh(we.speed_m_s):.0f} km/h from {we.from_deg:03.0f}°"
                     + ("" if we.valid else " (not valid yet)"))
    return "  ·  ".join(parts) or "wind: not known"


def _arrow_sizes(view_m: float) -> dict:
    r = ARROW_SHAFT_OF_VIEW * view_m
    return {"shaft_radius": r, "head_radius": 2.4 * r, "head_length": 6.0 * r}


def _vehicle_position(snap: Snapshot):
    return snap.true_position_ned_m if snap.true_position_ned_m is not None else snap.position_ned_m
