"""``gustguard vehicle``: the command line of the simulated MAVLink vehicle (also
``python -m app.vehicles.mavlink_vehicle``)."""
from __future__ import annotations

import argparse
import math
import sys
import time

from sim.wind import WindConfig

from app.flight_options import add_wind_arguments
from app.plant_options import add_plant_arguments, plant_from_args
from app.vehicles.mavlink_vehicle.config import VehicleConfig
from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle


def add_vehicle_command(subparsers) -> None:
    from app.control.observers import OBSERVERS

    p = subparsers.add_parser(
        "vehicle", help="a simulated Pixhawk: sim plant + on-board DHGO firmware speaking MAVLink 2",
        description="Run the simulator as a MAVLink flight controller (system 1, component 1, PX4 flavour) in real "
                    "time. Starts disarmed on the ground at home unless --start hover.")
    p.add_argument("--mavlink", default="udpout:127.0.0.1:14550", metavar="CONNECTION",
                   help="pymavlink connection string (default udpout:127.0.0.1:14550, where ground stations listen)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="physics/control rate (default 1000)")
    add_wind_arguments(p)
    p.add_argument("--observer", default="dhgo", choices=tuple(OBSERVERS), help="on-board disturbance observer")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start", default="ground", choices=("ground", "hover"),
                   help="ground: disarmed at home (default); hover: armed, holding at the takeoff altitude")
    p.add_argument("--takeoff-alt", type=float, default=10.0, metavar="M", help="default takeoff altitude (m)")
    p.add_argument("--gcs-timeout", type=float, default=5.0, metavar="S",
                   help="hold position after this long without a GCS heartbeat (default 5 s)")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    p.add_argument("--duration", type=float, default=0.0, metavar="S", help="stop after S seconds (0 = run until killed)")
    p.add_argument("--stock", action="store_true",
                   help="behave like a stock autopilot: no GG_ parameters, no GG_DHAT/GG_DTRUE, PID baseline "
                        "(the dashboard then runs its ground-side estimate)")
    p.add_argument("--quiet", action="store_true", help="do not print vehicle events on stderr")
    add_plant_arguments(p)
    p.set_defaults(func=run_vehicle_command)


def run_vehicle_command(args) -> int:
    wind = WindConfig(model=args.turbulence, speed_m_s=args.wind_speed, gust_m_s=args.gust, from_deg=args.wind_from,
                      seed=args.seed)
    config = VehicleConfig(connection=args.mavlink, rate_hz=args.rate, wind=wind, seed=args.seed,
                           observer=args.observer, start=args.start, takeoff_altitude_m=args.takeoff_alt,
                           gcs_timeout_s=args.gcs_timeout, system_id=args.sysid, stock=args.stock,
                           plant=plant_from_args(args))
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    sys.setswitchinterval(0.0005)  # the flight thread must get the GIL back quickly from the I/O thread
    vehicle = MavlinkVehicle(config, log=log)
    print(f"gustguard vehicle: {config.connection}, system {config.system_id}:{config.component_id}, "
          f"{config.rate_hz:g} Hz, wind {wind.model} {wind.speed_m_s:g} m/s from {wind.from_deg:g} deg, "
          f"start {config.start}", file=sys.stderr, flush=True)
    vehicle.start()
    try:
        t_end = time.monotonic() + args.duration if args.duration > 0 else math.inf
        while time.monotonic() < t_end:
            time.sleep(min(0.2, max(0.0, t_end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.stop()
    return 0


def main(argv=None) -> int:  # `python -m app.vehicles.mavlink_vehicle` (see __main__.py)
    parser = argparse.ArgumentParser(prog="gustguard")
    sub = parser.add_subparsers(dest="command", required=True)
    add_vehicle_command(sub)
    args = parser.parse_args(["vehicle", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)

