"""Where a point of viser's world lands in a browser's 3D view, from the camera the browser renders with.

``read_camera(frame)`` reads the three.js camera of a viser page (``window.__viserMutable.camera``)
composed with viser's root node (its Z-up world turned into three.js's Y-up), plus the field of
view, aspect, the browser's clock and, in the same instant, where the page draws the aircraft
(``quad_enu``: the ``/quad`` node, a child of the root, so in viser's ENU). ``ndc(camera, p_enu)`` projects a point given in viser's
ENU world (x east, y north, z up) with that pose: normalised device coordinates (x right, y up,
both in [-1, 1] inside the view) and the depth in front of the camera (> 0: in front).
Written from the pinhole model, independently of the app's own camera code (app/view/camera.py).
"""
from __future__ import annotations

import math

import numpy as np

CAMERA_JS = """() => {
  const m = window.__viserMutable, cam = m.camera, root = m.nodeRefFromName[''], quad = m.nodeRefFromName['/quad'];
  cam.updateMatrixWorld(); root.updateMatrixWorld();
  const view = cam.matrixWorldInverse.clone().multiply(root.matrixWorld);
  return {view: Array.from(view.elements), fov_deg: cam.fov, aspect: cam.aspect, t_ms: Date.now(),
          quad_enu: quad ? [quad.position.x, quad.position.y, quad.position.z] : null};
}"""


def read_camera(frame) -> dict:
    """The camera a viser page (a playwright Page or Frame) renders with now."""
    return frame.evaluate(CAMERA_JS)


def ndc(camera: dict, p_enu) -> tuple[float, float, float]:
    """(x, y, depth) of ``p_enu`` in ``camera``'s view (module docstring)."""
    view = np.array(camera["view"], dtype=float).reshape(4, 4).T  # three.js stores column-major
    q = view @ np.array([*map(float, p_enu), 1.0])
    depth = -q[2]  # three.js cameras look along their −z
    t = math.tan(math.radians(camera["fov_deg"]) / 2.0)
    if depth <= 1e-9:
        return (math.inf, math.inf, depth)
    return (q[0] / depth / (t * camera["aspect"]), q[1] / depth / t, depth)


def inside(camera: dict, p_enu, margin: float = 0.0) -> bool:
    """``p_enu`` is in front of the camera and inside the view, ``margin`` (NDC units) from its edges."""
    x, y, depth = ndc(camera, p_enu)
    return depth > 0 and abs(x) <= 1.0 - margin and abs(y) <= 1.0 - margin


def ned_to_enu(p_ned) -> tuple[float, float, float]:
    n, e, d = (float(v) for v in p_ned)
    return (e, n, -d)
