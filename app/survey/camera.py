"""Survey camera geometry: the camera model, poses, projection and pixel rays.

Conventions (project-wide, see DESIGN.md):

* World NED (n, e, d) in metres; a terrain height h (up positive) is d = -h.
* Body FRD; Euler ZYX (roll phi, pitch theta, yaw psi) in radians;
  body->world rotation ``R_wb = Rz(psi) @ Ry(theta) @ Rx(phi)``.
* Camera frame of a hard-mounted nadir camera: optical axis ``z_cam = body +z``
  (down), ``x_cam`` (image u, to the right) ``= body +y``, ``y_cam`` (image v,
  downward) ``= body -x``.  So the top of the image looks forward.
  ``R_BODY_CAM`` has the columns (0,1,0), (-1,0,0), (0,0,1).
* A ``"gimbal"`` camera keeps the optical axis at nadir and follows yaw only:
  ``R_wc = Rz(psi) @ R_BODY_CAM``.
* Pinhole with continuous pixel coordinates: the image covers
  ``u in [0, image_width_px]``, ``v in [0, image_height_px]``, the principal
  point is the image centre ``(W/2, H/2)``, and
  ``u = c_x + f_x * x_c / z_c``, ``v = c_y + f_y * y_c / z_c`` with
  ``f_x = focal_mm / sensor_width_mm * image_width_px`` (``f_px``) and
  ``f_y = focal_mm / sensor_height_mm * image_height_px`` (equal for square
  pixels, as for the default camera).  No lens distortion.
* The image width (sensor width, u) is across track, the height (v) along track.

Everything here is pure numpy, no I/O.  The terrain is passed in duck-typed: any
object with ``ray_intersect_many(origins (N,3), directions (N,3)) -> (points
(N,3), hit (N,))`` (``sim.terrain.Terrain`` provides it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "R_BODY_CAM",
    "MOUNTS",
    "Camera",
    "Pose",
    "Photo",
    "euler_to_matrix",
    "camera_rotation",
    "optical_axis",
    "project",
    "pixel_ray",
    "footprint_corners",
    "footprint_centre",
    "footprint_centres",
    "camera_angular_rate",
    "rotational_blur_px",
    "translational_blur_px",
]

#: Columns are the camera axes expressed in the body frame: x_cam = body +y,
#: y_cam = body -x, z_cam = body +z.
R_BODY_CAM = np.array([[0.0, -1.0, 0.0],
                       [1.0, 0.0, 0.0],
                       [0.0, 0.0, 1.0]])
R_BODY_CAM.setflags(write=False)

MOUNTS = ("fixed", "gimbal")


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class Camera:
    """A frame camera.  Defaults: a Phantom-4-Pro-class 1" camera.

    ``mount`` is ``"fixed"`` (hard-mounted, looks along body +z) or
    ``"gimbal"`` (nadir-stabilised, follows yaw only).
    """

    sensor_width_mm: float = 13.2
    sensor_height_mm: float = 8.8
    focal_mm: float = 8.8
    image_width_px: int = 5472
    image_height_px: int = 3648
    exposure_s: float = 1.0 / 1000.0
    mount: str = "fixed"
    #: rolling-shutter readout (first row to last row), s; 0 = global shutter.  Only the
    #: rolling-shutter projection (``app.survey.rolling_shutter``) uses it.
    readout_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("sensor_width_mm", "sensor_height_mm", "focal_mm", "exposure_s"):
            _positive(name, getattr(self, name))
        r = float(self.readout_s)
        if not math.isfinite(r) or r < 0.0 or r > 0.5:
            raise ValueError(f"readout must be within 0..500 ms, got {self.readout_s!r} s")
        for name in ("image_width_px", "image_height_px"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v <= 0:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.mount not in MOUNTS:
            raise ValueError(f"mount must be one of {MOUNTS}, got {self.mount!r}")

    # --- intrinsics -------------------------------------------------------
    @property
    def f_px(self) -> float:
        """Focal length in pixels across the image width (the project's f_px)."""
        return self.focal_mm / self.sensor_width_mm * self.image_width_px

    @property
    def fx_px(self) -> float:
        return self.f_px

    @property
    def fy_px(self) -> float:
        return self.focal_mm / self.sensor_height_mm * self.image_height_px

    @property
    def cx_px(self) -> float:
        return self.image_width_px / 2.0

    @property
    def cy_px(self) -> float:
        return self.image_height_px / 2.0

    # --- ground sampling at a given range --------------------------------
    def gsd_m(self, range_m: float) -> float:
        """Ground sample distance (m/px) at ``range_m`` along a nadir axis."""
        return self.sensor_width_mm * _positive("range_m", range_m) / (
            self.focal_mm * self.image_width_px)

    def footprint_m(self, range_m: float) -> tuple[float, float]:
        """(across, along) flat-ground footprint of a level nadir image, m."""
        r = _positive("range_m", range_m)
        return (self.sensor_width_mm * r / self.focal_mm,
                self.sensor_height_mm * r / self.focal_mm)

    def with_mount(self, mount: str) -> "Camera":
        from dataclasses import replace
        return replace(self, mount=mount)


def _vec3(name: str, value: Any) -> tuple[float, float, float]:
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {np.shape(value)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class Pose:
    """Camera-carrier pose: NED position (m) and ZYX Euler (roll, pitch, yaw) in rad."""

    position_ned: tuple[float, float, float]
    euler_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_ned", _vec3("position_ned", self.position_ned))
        object.__setattr__(self, "euler_rad", _vec3("euler_rad", self.euler_rad))

    @property
    def position(self) -> np.ndarray:
        return np.array(self.position_ned)

    def level(self) -> "Pose":
        """Same position and yaw, zero roll and pitch."""
        return Pose(self.position_ned, (0.0, 0.0, self.euler_rad[2]))


@dataclass(frozen=True)
class Photo:
    """One exposure, as the flight code records it.

    * ``true_position_ned`` / ``true_euler_rad``: the vehicle's TRUE pose at the
      exposure (from the simulator state) - where the camera really was.
    * ``logged_position_ned`` / ``logged_euler_rad``: the pose the vehicle
      LOGGED for the photo (navigation solution / attitude estimate), used for
      direct georeferencing.  Default: equal to the true pose.
    * ``body_rate_rad_s``: TRUE body rates (p, q, r) in FRD during the exposure
      (for motion blur).
    * ``time_s``: exposure time.
    * ``velocity_ned_m_s``: optional TRUE NED velocity (translational blur);
      ``None`` means "not recorded" (translational blur reported as 0).
    * ``line_index`` / ``index``: optional bookkeeping (-1 = unknown).

    Euler angles are ZYX (roll, pitch, yaw) of the BODY; the camera rotation
    follows from the camera's mount (see ``camera_rotation``).
    """

    true_position_ned: tuple[float, float, float]
    true_euler_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    logged_position_ned: tuple[float, float, float] | None = None
    logged_euler_rad: tuple[float, float, float] | None = None
    body_rate_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_s: float = 0.0
    velocity_ned_m_s: tuple[float, float, float] | None = None
    line_index: int = -1
    index: int = -1
    #: optional TRUE motion samples from the exposure on, one row per physics tick, columns
    #: ``rolling_shutter.MOTION_COLUMNS`` (for the rolling shutter); None = not recorded
    motion: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "true_position_ned", _vec3("true_position_ned", self.true_position_ned))
        s(self, "true_euler_rad", _vec3("true_euler_rad", self.true_euler_rad))
        s(self, "logged_position_ned", self.true_position_ned if self.logged_position_ned is None
          else _vec3("logged_position_ned", self.logged_position_ned))
        s(self, "logged_euler_rad", self.true_euler_rad if self.logged_euler_rad is None
          else _vec3("logged_euler_rad", self.logged_euler_rad))
        s(self, "body_rate_rad_s", _vec3("body_rate_rad_s", self.body_rate_rad_s))
        if self.velocity_ned_m_s is not None:
            s(self, "velocity_ned_m_s", _vec3("velocity_ned_m_s", self.velocity_ned_m_s))
        t = float(self.time_s)
        if not math.isfinite(t):
            raise ValueError(f"time_s must be finite, got {self.time_s!r}")
        s(self, "time_s", t)

    @property
    def true_pose(self) -> Pose:
        return Pose(self.true_position_ned, self.true_euler_rad)

    @property
    def logged_pose(self) -> Pose:
        return Pose(self.logged_position_ned, self.logged_euler_rad)


# --- rotations ------------------------------------------------------------

def euler_to_matrix(euler_rad: Any) -> np.ndarray:
    """Body->world rotation ``Rz(psi) @ Ry(theta) @ Rx(phi)`` for ZYX Euler."""
    phi, theta, psi = (float(x) for x in np.asarray(euler_rad, dtype=float).reshape(3))
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ])


def _as_pose(pose: Any) -> Pose:
    if isinstance(pose, Pose):
        return pose
    if isinstance(pose, (tuple, list)) and len(pose) == 2:
        return Pose(pose[0], pose[1])
    raise ValueError("pose must be a Pose or a (position_ned, euler_rad) pair")


def camera_rotation(pose: Any, camera: Camera) -> np.ndarray:
    """Camera->world rotation ``R_wc`` (columns: x_cam, y_cam, z_cam in NED)."""
    p = _as_pose(pose)
    if camera.mount == "gimbal":
        return euler_to_matrix((0.0, 0.0, p.euler_rad[2])) @ R_BODY_CAM
    return euler_to_matrix(p.euler_rad) @ R_BODY_CAM


def optical_axis(pose: Any, camera: Camera) -> np.ndarray:
    """Unit optical axis (camera +z) in NED."""
    return camera_rotation(pose, camera)[:, 2].copy()


# --- projection -----------------------------------------------------------

def project(points_ned: Any, pose: Any, camera: Camera,
            min_depth_m: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Project NED points into the image.

    Returns ``(uv, visible)``: ``uv`` (N, 2) pixel coordinates (NaN for points
    not in front of the camera), ``visible`` (N,) bool: in front of the camera
    (depth > ``min_depth_m``) and inside the image ``[0, W] x [0, H]``.
    A single point (3,) gives uv (2,) and a 0-d bool.  No occlusion test.
    """
    pts = np.asarray(points_ned, dtype=float)
    single = pts.ndim == 1
    pts = np.atleast_2d(pts)
    if pts.shape[-1] != 3:
        raise ValueError(f"points_ned must have shape (N, 3), got {np.shape(points_ned)}")
    p = _as_pose(pose)
    R = camera_rotation(p, camera)
    pc = (pts - np.asarray(p.position_ned)) @ R  # rows: R^T (X - C)
    z = pc[:, 2]
    front = z > min_depth_m
    with np.errstate(divide="ignore", invalid="ignore"):
        u = camera.cx_px + camera.fx_px * pc[:, 0] / z
        v = camera.cy_px + camera.fy_px * pc[:, 1] / z
    u = np.where(front, u, np.nan)
    v = np.where(front, v, np.nan)
    inside = front & (u >= 0.0) & (u <= camera.image_width_px) & (v >= 0.0) & (
        v <= camera.image_height_px)
    uv = np.stack([u, v], axis=-1)
    if single:
        return uv[0], inside[0]
    return uv, inside


def pixel_ray(u: Any, v: Any, pose: Any, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """World ray through pixel(s) ``(u, v)``.

    Returns ``(origin (3,), directions (..., 3))`` with unit directions in NED;
    ``u``, ``v`` may be scalars or broadcastable arrays.
    """
    p = _as_pose(pose)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    u, v = np.broadcast_arrays(u, v)
    xc = (u - camera.cx_px) / camera.fx_px
    yc = (v - camera.cy_px) / camera.fy_px
    dc = np.stack([xc, yc, np.ones_like(xc)], axis=-1)
    d = dc @ camera_rotation(p, camera).T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return np.asarray(p.position_ned, dtype=float), d


# --- footprints on the terrain ------------------------------------------

def _corner_pixels(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    W, H = camera.image_width_px, camera.image_height_px
    return np.array([0.0, W, W, 0.0]), np.array([0.0, 0.0, H, H])


def footprint_corners(pose: Any, camera: Camera, terrain: Any) -> np.ndarray:
    """Image corners on the terrain, (4, 3) NED.

    Order: top-left, top-right, bottom-right, bottom-left pixel corners (for a
    fixed camera the top edge is the forward edge).  Rows are NaN where the
    corner ray misses the terrain.
    """
    u, v = _corner_pixels(camera)
    origin, d = pixel_ray(u, v, pose, camera)
    pts, _hit = terrain.ray_intersect_many(np.broadcast_to(origin, d.shape), d)
    return pts


def footprint_centres(poses: Any, camera: Camera, terrain: Any) -> np.ndarray:
    """Where the image centre of each pose hits the terrain: (N, 3), NaN on a miss."""
    poses = [_as_pose(p) for p in poses]
    if not poses:
        return np.zeros((0, 3))
    origins = np.array([p.position_ned for p in poses])
    dirs = np.array([optical_axis(p, camera) for p in poses])
    pts, _hit = terrain.ray_intersect_many(origins, dirs)
    return pts


def footprint_centre(pose: Any, camera: Camera, terrain: Any) -> np.ndarray | None:
    """Where the ray through the image centre hits the terrain (3,), or None."""
    pt = footprint_centres([pose], camera, terrain)[0]
    return None if not np.all(np.isfinite(pt)) else pt


# --- motion blur ----------------------------------------------------------

def camera_angular_rate(body_rate_rad_s: Any, pose: Any, camera: Camera) -> np.ndarray:
    """Angular velocity of the CAMERA in the camera frame (rad/s).

    Fixed mount: the body rates, rotated into the camera frame.  Gimbal: the
    gimbal cancels roll/pitch motion and follows yaw, so the camera turns at
    the yaw rate psi_dot = (q sin(phi) + r cos(phi)) / cos(theta) about the
    vertical, which is its optical axis."""
    w = np.asarray(body_rate_rad_s, dtype=float).reshape(3)
    if camera.mount == "gimbal":
        phi, theta, _ = _as_pose(pose).euler_rad
        psi_dot = (w[1] * math.sin(phi) + w[2] * math.cos(phi)) / max(math.cos(theta), 1e-9)
        return np.array([0.0, 0.0, psi_dot])
    return R_BODY_CAM.T @ w


def rotational_blur_px(body_rate_rad_s: Any, pose: Any, camera: Camera) -> float:
    """Motion blur at the image centre from rotation, in pixels:
    |camera angular rate perpendicular to the optical axis| * exposure_s * f_px.
    (Rotation about the optical axis does not move the image centre.)"""
    wc = camera_angular_rate(body_rate_rad_s, pose, camera)
    return float(math.hypot(wc[0], wc[1]) * camera.exposure_s * camera.f_px)


def translational_blur_px(velocity_ned_m_s: Any, pose: Any, camera: Camera, range_m: float) -> float:
    """Motion blur at the image centre from translation, in pixels:
    |velocity perpendicular to the optical axis| * exposure_s * f_px / range_m,
    i.e. speed * exposure / GSD for a nadir view at range ``range_m``."""
    r = float(range_m)
    if not math.isfinite(r) or r <= 0.0:
        raise ValueError(f"range_m must be positive, got {range_m!r}")
    vc = camera_rotation(pose, camera).T @ np.asarray(velocity_ned_m_s, dtype=float).reshape(3)
    return float(math.hypot(vc[0], vc[1]) * camera.exposure_s * camera.f_px / r)
