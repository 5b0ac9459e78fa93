"""The observers an operator can choose by name (``--observer``, the gains' ``observer``): the
paper's DHGO, its boundary-layer variant and the ESO peer (``app.control.observers``), and, beyond
the paper, the DHGO that learns the actuator lag (``app.control.lag_observer``, which subclasses the
DHGO: so the registry lives here, above both, and neither imports the other back) and incremental
nonlinear dynamic inversion (``app.control.indi``: the field's INDI, δ̂ from synchronised filters)."""
from __future__ import annotations

from app.control.indi import Indi
from app.control.lag_observer import LagDhgo
from app.control.observers import AxisObserver, Dhgo, DhgoSat, Eso

OBSERVERS = {"dhgo": Dhgo, "dhgo-sat": DhgoSat, "eso": Eso, "dhgo-lag": LagDhgo, "indi": Indi}
# what an operator reads for each (the dashboard's compensation switch)
OBSERVER_LABELS = {"dhgo": "DHGO", "dhgo-sat": "DHGO, boundary layer", "eso": "ESO", "dhgo-lag": "DHGO, learnt lag",
                   "indi": "INDI"}


def make_observer(kind: str, h: float, c: float, eps: float, wrap: bool = False) -> AxisObserver:
    """A one-axis observer of ``kind`` (one of OBSERVERS) with gains h, c and sign width eps;
    ``wrap``: the angle is wrapped to ±π (yaw). ValueError for an unknown kind."""
    try:
        cls = OBSERVERS[kind]
    except KeyError:
        raise ValueError(f"unknown observer {kind!r} (choose from {', '.join(OBSERVERS)})") from None
    return cls(h, c, eps, wrap)
