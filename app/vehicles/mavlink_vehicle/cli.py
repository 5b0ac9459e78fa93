"""``gustguard vehicle``: the command line of the simulated MAVLink vehicle (also
``python -m app.vehicles.mavlink_vehicle``)."""
from __future__ import annotations

import math
import sys
import time

from sim.wind import WindConfig

from app.control.params import DEFAULT_OBSERVER
from app.flight_options import RATE_HZ, add_seed_argument, add_wind_arguments
from app.limits import Limit, checked_arg_type
from app.cli.plant_options import add_plant_arguments, plant_from_args
from app.vehicles.mavlink_address import check_cli_connection
from app.vehicles.mavlink_signing import load_signing_key
from app.vehicles.mavlink_vehicle.config import ALTITUDE_LIMIT_M, AUTOPILOTS, FRAMES, VehicleConfig

DURATION_MAX_S = 30 * 86400.0  # 30 days: longer is a typo (0 runs until killed)
DURATION = Limit("duration_s", "s", 0.0, DURATION_MAX_S, description="stop after this long; 0 = run until killed")
TAKEOFF_ALT = Limit("takeoff_alt_m", "m", 1.0, ALTITUDE_LIMIT_M, description="default takeoff altitude")
GCS_TIMEOUT = Limit("gcs_timeout_s", "s", 1.0, 300.0, description="hold position after this long without a GCS")
PREARM_DELAY = Limit("prearm_delay_s", "s", 0.0, 600.0, description="arming refused this long after boot")
ACK_DELAY = Limit("ack_delay_s", "s", 0.0, 60.0, description="COMMAND_ACK sent this late")
SYSTEM_ID = Limit("sysid", "", 1, 254, integer=True, description="MAVLink system id")
OPEN_WAIT_S = 5.0  # how long the connection may take to open before the vehicle gives up


def add_vehicle_command(subparsers) -> None:
    from app.control.observer_registry import OBSERVERS

    p = subparsers.add_parser(
        "vehicle", help="a simulated Pixhawk: sim plant + on-board DHGO firmware speaking MAVLink 2",
        description="Run the simulator as a MAVLink flight controller (system 1, component 1, PX4 or ArduPilot flavour) in real "
                    "time. Starts disarmed on the ground at home unless --start hover.")
    p.add_argument("--mavlink", default="udpout:127.0.0.1:14550", metavar="CONNECTION",
                   type=checked_arg_type(check_cli_connection, "connection"),
                   help="pymavlink connection string (default udpout:127.0.0.1:14550, where ground stations listen)")
    p.add_argument("--rate", type=RATE_HZ.arg_type(), default=1000.0, metavar="HZ",
                   help=f"physics/control rate, {RATE_HZ.min:g}..{RATE_HZ.max:g} (default 1000)")
    add_wind_arguments(p)
    p.add_argument("--observer", default=DEFAULT_OBSERVER, choices=tuple(OBSERVERS),
                   help=f"on-board disturbance observer (default {DEFAULT_OBSERVER})")
    add_seed_argument(p)
    p.add_argument("--start", default="ground", choices=("ground", "hover"),
                   help="ground: disarmed at home (default); hover: armed, holding at the takeoff altitude")
    p.add_argument("--takeoff-alt", type=TAKEOFF_ALT.arg_type(), default=10.0, metavar="M",
                   help=f"default takeoff altitude, m, 1..{ALTITUDE_LIMIT_M:g} (default 10)")
    p.add_argument("--gcs-timeout", type=GCS_TIMEOUT.arg_type(), default=5.0, metavar="S",
                   help="hold position after this long without a GCS heartbeat, 1..300 s (default 5 s)")
    p.add_argument("--sysid", type=SYSTEM_ID.arg_type(), default=1, help="MAVLink system id, 1..254 (default 1)")
    p.add_argument("--duration", type=DURATION.arg_type(), default=0.0, metavar="S",
                   help=f"stop after S seconds, at most {DURATION_MAX_S:g} (0 = run until killed)")
    p.add_argument("--no-missions", action="store_true",
                   help="refuse mission uploads (MISSION_ACK UNSUPPORTED), as an autopilot without mission support")
    p.add_argument("--stock", action="store_true",
                   help="behave like a stock autopilot: no GG_ parameters, no GG_DHAT/GG_DTRUE, PID baseline "
                        "(the dashboard then runs its ground-side estimate)")
    p.add_argument("--autopilot", default="px4", choices=AUTOPILOTS,
                   help="the autopilot it speaks as: px4 (default) or ardupilot (ArduCopter mode numbers, GUIDED "
                        "takeoff, streams only on request, a pre-arm delay)")
    p.add_argument("--frame", default="x", choices=FRAMES,
                   help="motor layout it reports and mixes for: x (default), plus, h, y4 "
                        "(FRAME_CLASS/FRAME_TYPE or CA_ROTOR* parameters)")
    p.add_argument("--prearm-delay", type=PREARM_DELAY.arg_type(), default=None, metavar="S",
                   help="arming refused and no local position for S s after boot (default 0 for px4, "
                        "20 for ardupilot)")
    p.add_argument("--no-camera", action="store_true",
                   help="no camera configured (CAM1_TYPE 0 / TRIG_MODE 0, a stock autopilot's default): the "
                        "mission's distance trigger takes no photos")
    p.add_argument("--mission-ready-delay", type=PREARM_DELAY.arg_type(), default=None, metavar="S",
                   help="answer mission uploads NO_SPACE for S s after boot (default 2 for ardupilot, as a real "
                        "ArduCopter in its first seconds; 0 for px4)")
    p.add_argument("--ack-delay", type=ACK_DELAY.arg_type(), default=0.0, metavar="S",
                   help="send every COMMAND_ACK S s late, the command carried out at once (a loaded machine or "
                        "link; default 0)")
    p.add_argument("--mavlink-signing-key", metavar="FILE", default=None,
                   help="MAVLink 2 signing: sign every message with the key in FILE (32 bytes, 64 hex digits or a "
                        "passphrase) and refuse unsigned ones (RADIO_STATUS excepted)")
    p.add_argument("--quiet", action="store_true", help="do not print vehicle events on stderr")
    add_plant_arguments(p)
    p.set_defaults(func=run_vehicle_command)


def run_vehicle_command(args) -> int:
    from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle

    wind = WindConfig(model=args.turbulence, speed_m_s=args.wind_speed, gust_m_s=args.gust, from_deg=args.wind_from,
                      seed=args.seed)
    config = VehicleConfig(connection=args.mavlink, rate_hz=args.rate, wind=wind, seed=args.seed,
                           observer=args.observer, start=args.start, takeoff_altitude_m=args.takeoff_alt,
                           gcs_timeout_s=args.gcs_timeout, system_id=args.sysid, stock=args.stock, missions=not args.no_missions,
                           autopilot=args.autopilot, frame=args.frame, prearm_delay_s=args.prearm_delay,
                           plant=plant_from_args(args), camera=not args.no_camera,
                           mission_ready_delay_s=args.mission_ready_delay, ack_delay_s=args.ack_delay,
                           signing_key=None if args.mavlink_signing_key is None
                           else load_signing_key(args.mavlink_signing_key))
    held: list[str] = []  # the vehicle's events until its connection opened (else the error is the one line)
    opened = False

    def log(text: str) -> None:
        if args.quiet:
            return
        if opened:
            print(text, file=sys.stderr, flush=True)
        else:
            held.append(text)
    sys.setswitchinterval(0.0005)  # the flight thread must get the GIL back quickly from the I/O thread
    vehicle = MavlinkVehicle(config, log=log)
    vehicle.start()
    if not _opened(vehicle):
        error = vehicle.io.open_error or f"MAVLink connection {config.connection} did not open"
        vehicle.stop()
        raise ConnectionError(error)
    print(f"gustguard vehicle: {config.connection}, system {config.system_id}:{config.component_id}, "
          f"{config.rate_hz:g} Hz, wind {wind.model} {wind.speed_m_s:g} m/s from {wind.from_deg:g} deg, "
          f"start {config.start}, {config.autopilot}, frame {config.frame}", file=sys.stderr, flush=True)
    opened = True
    for text in held:
        log(text)
    try:
        t_end = time.monotonic() + args.duration if args.duration > 0 else math.inf
        while time.monotonic() < t_end:
            time.sleep(min(0.2, max(0.0, t_end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.stop()
    return 0


def _opened(vehicle, timeout_s: float = OPEN_WAIT_S) -> bool:
    """Did the connection open (a wrong device, a busy or unassignable address: it never does)?"""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if vehicle.io.opened.wait(0.05):
            return True
        if vehicle.io.open_error is not None:
            return False
    return vehicle.io.opened.is_set()

