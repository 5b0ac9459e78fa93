"""``gustguard serve``: the dashboard (API + page on --port, 3D view on --viser-port)."""
from __future__ import annotations

import argparse
import sys


def add_serve_command(sub) -> None:
    from app.cli import _add_wind_options  # app.cli is loaded by now (it calls us)

    p = sub.add_parser("serve", help="operator dashboard: HTTP API and page, live 3D view (viser)",
                       description="Run the flight source, the HTTP API + operator page and the viser 3D view "
                                   "in one process. Ctrl-C / SIGTERM stop everything cleanly.")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 for other machines)")
    p.add_argument("--port", type=int, default=8000, help="HTTP port of the API and the page (default 8000)")
    p.add_argument("--viser-port", type=int, default=8080, help="port of the 3D view (default 8080)")
    p.add_argument("--source", choices=("sim", "mavlink"), default="sim",
                   help="built-in simulator (default) or a MAVLink vehicle")
    p.add_argument("--mavlink", metavar="CONN", help="MAVLink connection for --source mavlink, e.g. udpin:0.0.0.0:14550")
    _add_wind_options(p)
    p.add_argument("--seed", type=int, default=0, help="simulator seed (wind, sensor noise)")
    p.set_defaults(func=run_serve)


def build_source(args: argparse.Namespace):
    if args.source == "mavlink":
        if not args.mavlink:
            raise ValueError("--source mavlink needs --mavlink CONN (e.g. udpin:0.0.0.0:14550)")
        try:
            from app.vehicles.mavlink_link import MavlinkSource
        except ModuleNotFoundError as exc:
            if exc.name in ("app.vehicles.mavlink_link", "pymavlink"):
                raise SystemExit(f"gustguard serve: --source mavlink is not available here ({exc.name} is missing)")
            raise
        return MavlinkSource(args.mavlink)
    from sim.wind import WindConfig

    from app.flight import LoopConfig, SimFlightLoop

    wind = WindConfig(model=args.turbulence, speed_m_s=args.wind_speed, gust_m_s=args.gust, from_deg=args.wind_from,
                      seed=args.seed)  # ValueError on bad options → exit 2 in app.cli.main
    return SimFlightLoop(LoopConfig(wind=wind, seed=args.seed))


def run_serve(args: argparse.Namespace) -> int:
    for name in ("port", "viser_port"):
        value = getattr(args, name)
        if not 0 <= value <= 65535:
            raise ValueError(f"--{name.replace('_', '-')} must be a port number 0..65535, got {value}")
    if args.port == args.viser_port and args.port != 0:
        raise ValueError("--port and --viser-port must differ")
    source = build_source(args)

    import uvicorn

    from app.server import create_app

    app = create_app(source, viser_port=args.viser_port, viser_host=args.host)
    print(f"gustguard: dashboard on http://{args.host}:{args.port}/  3D view on http://{args.host}:{args.viser_port}/  "
          f"API docs on http://{args.host}:{args.port}/docs", file=sys.stderr, flush=True)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="info", timeout_graceful_shutdown=5)
    server = uvicorn.Server(config)
    server.run()
    return 0 if server.started else 1
