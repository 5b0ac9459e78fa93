"""``gustguard serve``: the dashboard (API + page on --port, 3D view on --viser-port)."""
from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

LOG_DIR_ENV = "GUSTGUARD_LOG_DIR"
DEFAULT_LOG_DIR = "gustguard-logs"
WS_PING_S = 5.0
SWITCH_INTERVAL_ENV = "GUSTGUARD_SWITCH_INTERVAL_S"
DEFAULT_SWITCH_INTERVAL_S: float | None = None  # None: Python's own (5 ms)


def add_serve_command(sub) -> None:
    from app.flight_options import add_wind_arguments

    p = sub.add_parser("serve", help="operator dashboard: HTTP API and page, live 3D view (viser)",
                       description="Run the flight source, the HTTP API + operator page and the viser 3D view "
                                   "in one process. Ctrl-C / SIGTERM stop everything cleanly.")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 for other machines)")
    p.add_argument("--port", type=int, default=8000, help="HTTP port of the API and the page (default 8000)")
    p.add_argument("--viser-port", type=int, default=8080, help="port of the 3D view (default 8080)")
    p.add_argument("--source", choices=("sim", "mavlink"), default="sim",
                   help="built-in simulator (default) or a MAVLink vehicle")
    p.add_argument("--mavlink", metavar="CONN", help="MAVLink connection for --source mavlink, e.g. udpin:0.0.0.0:14550")
    add_wind_arguments(p)
    p.add_argument("--seed", type=int, default=0, help="simulator seed (wind, sensor noise)")
    a = p.add_argument_group("access control (anyone may watch; only an operator may act)")
    a.add_argument("--token", metavar="TOKEN",
                   help="operator token (≥ 16 characters) for Authorization: Bearer …; default: $GUSTGUARD_TOKEN, "
                        "else a random one, printed at start in the login URL (?token=…)")
    a.add_argument("--no-auth", action="store_true",
                   help="let anyone act, without a token; refused unless --host is a loopback address")
    r = p.add_argument_group("flight recorder")
    r.add_argument("--log-dir", metavar="DIR", default=None,
                   help=f"where sessions are written (default: ${LOG_DIR_ENV}, else ./{DEFAULT_LOG_DIR})")
    r.add_argument("--no-record", action="store_true", help="do not start recording at start-up "
                   "(logs stay listable; PUT /api/recording starts one)")
    p.add_argument("--fault-injection", action="store_true",
                   help="enable POST /api/debug/inject (operator only) to break a simulated sensor: drills and tests")
    p.set_defaults(func=run_serve)


def build_source(args: argparse.Namespace):
    if args.source == "mavlink":
        if not args.mavlink:
            raise ValueError("--source mavlink needs --mavlink CONN (e.g. udpin:0.0.0.0:14550)")
        try:
            from app.vehicles.mavlink_link.source import MavlinkSource
        except ModuleNotFoundError as exc:
            if exc.name == "pymavlink" or (exc.name or "").startswith("app.vehicles.mavlink_link"):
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
    from app.auth import AccessPolicy, RedactTokenFilter

    policy = AccessPolicy.from_options(args.host, args.token, args.no_auth)  # AuthConfigError → one line, exit 2
    log_dir = Path(args.log_dir or os.environ.get(LOG_DIR_ENV) or DEFAULT_LOG_DIR)
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
        probe = log_dir / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"--log-dir {log_dir}: cannot write there ({exc.strerror or exc})")
    interval = os.environ.get(SWITCH_INTERVAL_ENV) or DEFAULT_SWITCH_INTERVAL_S
    if interval is not None:
        try:  # how long a thread may hold the GIL while another waits (the loop thread, mostly)
            sys.setswitchinterval(float(interval))
        except ValueError as exc:
            raise ValueError(f"${SWITCH_INTERVAL_ENV}={interval!r}: {exc}")
    source = build_source(args)

    import uvicorn

    from app.server import create_app

    app = create_app(source, viser_port=args.viser_port, viser_host=args.host, policy=policy, log_dir=log_dir,
                     record=not args.no_record, fault_injection=args.fault_injection)
    shown = policy.login_url(args.host, args.port).split("?")[0]  # 0.0.0.0 is no address to open
    print(f"gustguard: dashboard on {shown}  3D view on {shown}viser/ (also port {args.viser_port})  "
          f"API docs on {shown}docs" + (f"  (listening on all interfaces, {args.host})"
                                        if args.host in ("0.0.0.0", "::") else ""), file=sys.stderr, flush=True)
    if not policy.enabled:
        print("gustguard: --no-auth: anyone who can reach this loopback address may act", file=sys.stderr, flush=True)
    elif policy.generated:
        print(f"gustguard: operator login (token generated for this run; set --token or $GUSTGUARD_TOKEN to fix it):\n"
              f"    {policy.login_url(args.host, args.port)}", file=sys.stderr, flush=True)
    else:
        print("gustguard: operator actions need the token given with --token / $GUSTGUARD_TOKEN "
              f"(open {policy.login_url(args.host, args.port).split('?')[0]}?token=…)", file=sys.stderr, flush=True)
    print(f"gustguard: flight recorder {'off (PUT /api/recording to start)' if args.no_record else 'on'}, "
          f"logs in {log_dir.resolve()}", file=sys.stderr, flush=True)
    if args.fault_injection:
        print("gustguard: FAULT INJECTION ENABLED (POST /api/debug/inject)", file=sys.stderr, flush=True)
    # ws ping every 5 s, 5 s to answer: a stream client that stopped reading (its kernel buffers
    # absorb megabytes before a send would block) is disconnected within ~10 s (app/api/stream.py)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="info", timeout_graceful_shutdown=5,
                            ws_ping_interval=WS_PING_S, ws_ping_timeout=WS_PING_S)
    logging.getLogger("uvicorn.access").addFilter(RedactTokenFilter())  # after Config set logging up
    server = uvicorn.Server(config)
    server.run()
    return 0 if server.started else 1
