"""The 3D scene: a quadrotor posed live, body axes, trail, ground grid, true-wind,
observer-disturbance and wind-estimate arrows, labels with units. Reads snapshots only."""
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
WIND_ARROW_M_PER_M_S = 0.2  # true wind: 6 m/s → 1.2 m
PUSH_ARROW_M_PER_RAD_S2 = 0.04  # observer: 28 rad/s² (≈ 6 m/s steady wind) → 1.1 m
TRUE_WIND_RGB = (0, 190, 255)  # cyan
ESTIMATE_RGB = (255, 140, 0)  # orange
TRAIL_RGB = (255, 230, 60)
SETPOINT_RGB = (60, 220, 90)
WIND_ESTIMATE_RGB = (200, 80, 255)  # violet: the translational observer's wind estimate


def disturbance_push_frd(delta_roll: float, delta_pitch: float) -> tuple[float, float, float]:
    """The horizontal body direction a disturbance "pushes" toward.

    A force F acting above the centre of mass (r = (0, 0, −l) in FRD) gives τ = r × F =
    (l·F_y, −l·F_x, 0), so a roll/pitch disturbance (δφ, δθ) corresponds to F ∝ (−δθ, δφ).
    Checked on the simulator: in a steady wind the arrow points where the wind blows.
    """
    return (-delta_pitch, delta_roll, 0.0)


def wind_estimate_arrow_ned(pos_ned, speed_m_s: float, from_deg: float):
    """(tail, head) in NED of the wind-estimate arrow: where the wind blows, at the true wind's scale."""
    toward = math.radians(from_deg + 180.0)
    tail = np.asarray(pos_ned, dtype=float) + (0.0, 0.0, -0.85)  # above the true-wind arrow
    head = tail + WIND_ARROW_M_PER_M_S * speed_m_s * np.array([math.cos(toward), math.sin(toward), 0.0])
    return tail, head


class QuadScene:
    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        scene = server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/ground", width=60.0, height=60.0, plane="xy", cell_size=1.0, section_size=5.0)
        scene.add_label("/ground/north", "N (+north)", position=tuple(ned_to_viser((6.0, 0.0, 0.0))),
                        anchor="center-center")
        scene.add_label("/ground/east", "E (+east)", position=tuple(ned_to_viser((0.0, 6.0, 0.0))),
                        anchor="center-center")
        scene.add_label("/ground/scale", "grid 1 m, sections 5 m", position=tuple(ned_to_viser((-6.0, -6.0, 0.0))),
                        anchor="center-center")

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
        self.quad_label = scene.add_label("/quad/label", "quad (axes: red front, green right, blue down)",
                                          position=(0.0, 0.0, -0.3), anchor="bottom-center")

        self.setpoint = scene.add_icosphere("/setpoint", radius=0.06, color=SETPOINT_RGB, opacity=0.6)
        scene.add_label("/setpoint/label", "hold point", position=(0.0, 0.0, -0.12), anchor="top-center")
        zero = np.zeros((TRAIL_SEGMENTS, 2, 3))
        self._trail = zero.copy()
        self._trail_primed = False
        self.trail = scene.add_line_segments("/trail", points=zero, colors=TRAIL_RGB, thickness=2.0,
                                             thickness_units="screen")
        stub = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 0.01]]])
        self.wind_arrow = scene.add_arrows("/wind_true", points=stub, colors=TRUE_WIND_RGB,
                                           shaft_radius=0.025, head_radius=0.07, head_length=0.15)
        self.wind_label = scene.add_label("/wind_true_label", "true wind", anchor="bottom-left")
        self.push_arrow = scene.add_arrows("/disturbance_estimate", points=stub, colors=ESTIMATE_RGB,
                                           shaft_radius=0.025, head_radius=0.07, head_length=0.15)
        self.push_label = scene.add_label("/disturbance_estimate_label", "observer", anchor="top-left")
        self.wind_est_arrow = scene.add_arrows("/wind_estimate", points=stub, colors=WIND_ESTIMATE_RGB,
                                               shaft_radius=0.025, head_radius=0.07, head_length=0.15)
        self.wind_est_label = scene.add_label("/wind_estimate_label", "wind estimate", anchor="bottom-right")

    # -- fast: pose ---------------------------------------------------------
    def update_pose(self, snap: Snapshot) -> None:
        p = ned_to_viser(_vehicle_position(snap))
        with self.server.atomic():
            self.quad.position = tuple(p)
            self.quad.wxyz = attitude_to_viser(snap.q_wxyz)

    # -- slower: arrows, trail, labels ---------------------------------------
    def update_arrows(self, snap: Snapshot) -> None:
        pos_ned = np.asarray(_vehicle_position(snap), dtype=float)
        with self.server.atomic():
            self.setpoint.position = tuple(ned_to_viser(snap.setpoint_ned_m))
            w = snap.wind.true_ned_m_s
            if w is not None:
                tail = pos_ned + (0.0, 0.0, -0.35)  # a little above the quad
                head = tail + WIND_ARROW_M_PER_M_S * np.asarray(w, dtype=float)
                self.wind_arrow.points = ned_to_viser(np.array([[tail, head]]))
                self.wind_label.position = tuple(ned_to_viser(head))
            self.wind_arrow.visible = w is not None
            self.wind_label.visible = w is not None
            e = snap.estimate
            if e is not None:
                push = body_to_ned(snap.q_wxyz, disturbance_push_frd(e[0], e[1]))
                push[2] = 0.0
                tail = pos_ned + (0.0, 0.0, -0.6)
                head = tail + PUSH_ARROW_M_PER_RAD_S2 * push
                self.push_arrow.points = ned_to_viser(np.array([[tail, head]]))
                self.push_label.position = tuple(ned_to_viser(head))
            self.push_arrow.visible = e is not None
            self.push_label.visible = e is not None
            self._update_wind_estimate_arrow(snap, pos_ned)

    def _update_wind_estimate_arrow(self, snap: Snapshot, pos_ned: np.ndarray) -> None:
        """The estimated wind, drawn like the true wind (where it blows, same scale), a little higher."""
        we = snap.wind_estimate
        if we is not None:
            tail, head = wind_estimate_arrow_ned(pos_ned, we.speed_m_s, we.from_deg)
            self.wind_est_arrow.points = ned_to_viser(np.array([[tail, head]]))
            self.wind_est_label.position = tuple(ned_to_viser(head))
        self.wind_est_arrow.visible = we is not None
        self.wind_est_label.visible = we is not None

    def update_trail(self, snap: Snapshot) -> None:
        self._append_trail(np.asarray(_vehicle_position(snap), dtype=float))

    def update_labels(self, snap: Snapshot) -> None:
        w = snap.wind.true_ned_m_s
        if w is not None:
            speed = math.hypot(w[0], w[1])
            self.wind_label.text = (f"true wind {kmh(speed):.0f} km/h from {from_bearing_deg(w[0], w[1]):03.0f}°"
                                    if speed > 0.05 else "true wind calm")
        e = snap.estimate
        if e is not None:
            push = body_to_ned(snap.q_wxyz, disturbance_push_frd(e[0], e[1]))
            mag = math.hypot(push[0], push[1])
            self.push_label.text = (f"observer δ̂ {mag:.1f} rad/s², as if from {from_bearing_deg(push[0], push[1]):03.0f}°"
                                    if mag > 0.05 else "observer δ̂ ≈ 0")
        we = snap.wind_estimate
        if we is not None:
            self.wind_est_label.text = (f"wind estimate {kmh(we.speed_m_s):.0f} km/h from {we.from_deg:03.0f}°"
                                        + ("" if we.valid else " (not valid now)"))
        r, p, y = (math.degrees(a) for a in snap.attitude_rad)
        self.quad_label.text = f"roll {r:+.1f}°  pitch {p:+.1f}°  yaw {y:+.0f}°"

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


def _vehicle_position(snap: Snapshot):
    return snap.true_position_ned_m if snap.true_position_ned_m is not None else snap.position_ned_m
