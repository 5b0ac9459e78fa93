"""What ``gustguard vehicle`` is configured with, and the envelope it holds every request to."""
from __future__ import annotations

import dataclasses
import math
from typing import Optional

from sim.plant_mismatch import PlantMismatch
from sim.wind import WindConfig

from app.control.params import DEFAULT_OBSERVER
from app.vehicles.mavlink_common import check_connection_string

# the paper's fixed GNSS reference (LEICA GR10 on the Tamazula river basin, Sinaloa)
HOME_LAT_DEG = 24.0 + 47.0 / 60.0 + 42.30742 / 3600.0
HOME_LON_DEG = -(107.0 + 24.0 / 60.0 + 45.34764 / 3600.0)
HOME_ALT_AMSL_M = 55.0  # the paper gives no height; about the river plain near Culiacán

AUTOPILOTS = ("px4", "ardupilot")
FRAMES = ("x", "plus", "h", "y4")
ARDUPILOT_PREARM_DEFAULT_S = 20.0  # ArduCopter SITL refused arming ~25-45 s after boot (EKF settling)
# a real ArduCopter answered an upload NO_SPACE in its first seconds after boot; two later runs of the same
# firmware accepted the first upload at 2.5 s and 10.4 s after boot: NO_SPACE only in the first ~2 s
ARDUPILOT_MISSION_READY_S = 2.0

POSITION_SETPOINT_LIMIT_M = 5000.0  # north and east of home: reposition and position setpoints
ALTITUDE_LIMIT_M = 500.0  # above home: takeoff, reposition and position setpoints


@dataclasses.dataclass(frozen=True)
class VehicleConfig:
    connection: str = "udpout:127.0.0.1:14550"
    rate_hz: float = 1000.0
    wind: WindConfig = dataclasses.field(default_factory=WindConfig)
    seed: int = 0
    observer: str = DEFAULT_OBSERVER
    stock: bool = False  # behave like a stock autopilot: no GG_ parameters, no GG_DHAT/GG_DTRUE, PID baseline
    start: str = "ground"  # "ground" (disarmed at home) | "hover" (armed, holding at takeoff altitude)
    takeoff_altitude_m: float = 10.0
    gcs_timeout_s: float = 5.0
    system_id: int = 1
    component_id: int = 1
    home_lat_deg: float = HOME_LAT_DEG
    home_lon_deg: float = HOME_LON_DEG
    home_alt_amsl_m: float = HOME_ALT_AMSL_M
    autopilot: str = "px4"  # "px4" | "ardupilot": the flavour it speaks (flavour.py)
    frame: str = "x"  # "x" | "plus" | "h" | "y4" (frame.py)
    prearm_delay_s: Optional[float] = None  # arming refused this long after boot; None: 0 (PX4), 20 s (ArduPilot)
    plant: PlantMismatch = dataclasses.field(default_factory=PlantMismatch)  # the airframe as flown (--plant-*)
    missions: bool = True  # False (--no-missions): refuses mission uploads, as an autopilot without mission support
    camera: bool = True  # False (--no-camera): CAM1_TYPE / TRIG_MODE 0 and no photos, as a stock autopilot's default
    mission_ready_delay_s: Optional[float] = None  # uploads answered NO_SPACE this long after boot; None: flavour's
    ack_delay_s: float = 0.0  # every COMMAND_ACK sent this late (the command is carried out at once): a loaded link
    signing_key: Optional[bytes] = None  # MAVLink 2 signing: every message signed, unsigned ones refused

    def __post_init__(self) -> None:
        check_connection_string(self.connection)
        if not (math.isfinite(self.rate_hz) and 500 <= self.rate_hz <= 10000):
            raise ValueError(f"rate must be within 500..10000 Hz, got {self.rate_hz:g}")
        if self.start not in ("ground", "hover"):
            raise ValueError(f"start must be ground or hover, got {self.start!r}")
        if not (math.isfinite(self.takeoff_altitude_m) and 1.0 <= self.takeoff_altitude_m <= ALTITUDE_LIMIT_M):
            raise ValueError(f"takeoff altitude must be within 1..{ALTITUDE_LIMIT_M:g} m, got {self.takeoff_altitude_m:g}")
        if not (math.isfinite(self.gcs_timeout_s) and 1.0 <= self.gcs_timeout_s <= 300.0):
            raise ValueError(f"GCS timeout must be within 1..300 s, got {self.gcs_timeout_s:g}")
        if not (1 <= self.system_id <= 254 and 1 <= self.component_id <= 254):
            raise ValueError("system and component ids must be within 1..254")
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"autopilot must be one of {', '.join(AUTOPILOTS)}, got {self.autopilot!r}")
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {', '.join(FRAMES)}, got {self.frame!r}")
        for name in ("mission_ready_delay_s", "ack_delay_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and 0.0 <= value <= 600.0):
                raise ValueError(f"{name} must be within 0..600 s, got {value:g}")
        if self.prearm_delay_s is not None and not (math.isfinite(self.prearm_delay_s)
                                                    and 0.0 <= self.prearm_delay_s <= 600.0):
            raise ValueError(f"pre-arm delay must be within 0..600 s, got {self.prearm_delay_s:g}")

    @property
    def mission_ready_s(self) -> float:
        """Uploads are answered NO_SPACE this long after boot (a real ArduCopter's first seconds)."""
        if self.mission_ready_delay_s is not None:
            return self.mission_ready_delay_s
        return ARDUPILOT_MISSION_READY_S if self.autopilot == "ardupilot" else 0.0

    @property
    def prearm_s(self) -> float:
        if self.prearm_delay_s is not None:
            return self.prearm_delay_s
        return ARDUPILOT_PREARM_DEFAULT_S if self.autopilot == "ardupilot" else 0.0


def finite(*values) -> bool:
    """True when every value is a finite number (False for NaN, inf, None or a non-number):
    the first check of every number a ground station sends."""
    try:
        return all(math.isfinite(v) for v in values)
    except TypeError:
        return False
