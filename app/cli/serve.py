"""``gustguard serve``: the dashboard (API + page on --port, 3D view on --viser-port)."""
from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path

from app.cli.early_health import bind_http_socket
from app.limits import PORT, Limit, checked_arg_type

LOG_SEGMENT_MB = Limit("log_segment_mb", "MB", 0.01, 4096.0, description="telemetry segment size")
from app.vehicles.mavlink_address import check_cli_connection

LOG_DIR_ENV = "GUSTGUARD_LOG_DIR"
DEFAULT_LOG_DIR = "gustguard-logs"
SWEEP_DIR_ENV = "GUSTGUARD_SWEEP_DIR"
DEFAULT_SWEEP_DIR = "gustguard-sweep"  # where `gustguard sweep --out gustguard-sweep` writes
WS_PING_S = 5.0
SWITCH_INTERVAL_ENV = "GUSTGUARD_SWITCH_INTERVAL_S"
LOOP_PROCESS_ENV = "GUSTGUARD_LOOP_PROCESS"  # 0: the simulator's loop in the server's own process
# how long another thread may hold the GIL while the flight loop waits for it (Python's own: 5 ms);
# bench/bench_load.py --switch-interval compares values
DEFAULT_SWITCH_INTERVAL_S: float | None = 0.0005


def add_serve_command(sub) -> None:
    from app.flight_options import add_wind_arguments

    p = sub.add_parser("serve", help="operator dashboard: HTTP API and page, live 3D view (viser)",
                       description="Run the flight source, the HTTP API + operator page and the viser 3D view "
                                   "in one process. Ctrl-C / SIGTERM stop everything cleanly.")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 for other machines)")
    p.add_argument("--port", type=PORT.arg_type(), default=8000, help="HTTP port of the API and the page, 1..65535 (default 8000)")
    p.add_argument("--viser-port", type=PORT.arg_type(), default=8080, help="port of the 3D view, 1..65535 (default 8080)")
    p.add_argument("--source", choices=("sim", "mavlink"), default="sim",
                   help="built-in simulator (default) or a MAVLink vehicle")
    p.add_argument("--mavlink", metavar="CONN", type=checked_arg_type(check_cli_connection, "connection"), help="MAVLink connection for --source mavlink, e.g. udpin:0.0.0.0:14550")
    p.add_argument("--mavlink-signing-key", metavar="FILE", default=None,
                   help="--source mavlink: sign every MAVLink message with the key in FILE (32 bytes, 64 hex digits "
                        "or a passphrase); the vehicle's unsigned messages are refused once it signs")
    p.add_argument("--mavlink-signing-setup", action="store_true",
                   help="give the vehicle the signing key on connect (SETUP_SIGNING, sent in the clear: only over "
                        "a trusted link such as USB)")
    p.add_argument("--airframe", metavar="FILE", default=None,
                   help="--source mavlink: the flown airframe's profile (JSON: mass_kg, drag_* coefficients or "
                        "drag_scale) for the ground-side wind estimate; without it the drag is identified in flight")
    add_wind_arguments(p)
    p.add_argument("--seed", type=int, default=0, help="simulator seed (wind, sensor noise)")
    from app.control.observer_registry import OBSERVERS

    p.add_argument("--observer", choices=tuple(OBSERVERS), default=None,
                   help="what the compensation switch flies on the built-in simulator: a disturbance observer or "
                        "INDI (default: the default compensated configuration)")
    p.add_argument("--gains", type=Path, default=None, metavar="FILE",
                   help="a gains file (the JSON gustguard tune writes): with compensation off the built-in "
                        "simulator flies its pid gains (the baseline, labelled on the page), with it on its "
                        "compensated gains and observer")
    from app.live.speedup import SPEEDUP

    p.add_argument("--speedup", type=SPEEDUP.arg_type(), default=1.0, metavar="N",
                   help="fly the built-in simulator N times faster than real time, 1..10 (default 1; the page "
                        "and PUT /api/sim/speedup change it live), e.g. 5 to watch a survey in a fifth of its time")
    from app.cli.plant_options import add_plant_arguments

    add_plant_arguments(p)
    a = p.add_argument_group("access control (anyone may watch; only an operator may act)")
    a.add_argument("--token", metavar="TOKEN",
                   help="operator token (≥ 16 characters) for Authorization: Bearer …; default: $GUSTGUARD_TOKEN, "
                        "else a random one, printed at start in the login URL (?token=…)")
    a.add_argument("--no-auth", action="store_true",
                   help="let anyone act, without a token; refused unless --host is a loopback address")
    r = p.add_argument_group("flight recorder")
    r.add_argument("--log-dir", metavar="DIR", default=None,
                   help=f"where sessions are written (default: ${LOG_DIR_ENV}, else ./{DEFAULT_LOG_DIR})")
    r.add_argument("--log-segment-mb", type=LOG_SEGMENT_MB.arg_type(), default=32.0, metavar="MB",
                   help="close telemetry.csv, gzip it and start a new one every MB megabytes (default 32, ~7 min)")
    r.add_argument("--no-record", action="store_true", help="do not start recording at start-up "
                   "(logs stay listable; PUT /api/recording starts one)")
    p.add_argument("--sweep-dir", metavar="DIR", default=None,
                   help=f"the folder of a `gustguard sweep --out DIR` whose pictures the page's sweep card shows "
                        f"(default: ${SWEEP_DIR_ENV}, else ./{DEFAULT_SWEEP_DIR}; it need not exist yet)")
    p.add_argument("--access-log", action="store_true",
                   help="log every HTTP request (off by default: the page polls several routes every 2 s)")
    p.add_argument("--demo-survey", action="store_true",
                   help="fly a small survey on the simulator, over and over (the Docker demo); an abort ends it")
    p.add_argument("--fault-injection", action="store_true",
                   help="enable POST /api/debug/inject (operator only) to break a simulated sensor: drills and tests")
    p.set_defaults(func=run_serve)


def sim_loop_config(args: argparse.Namespace):
    """The built-in simulator's LoopConfig from the wind and plant options; ValueError (one line,
    exit 2 in app.cli.main.main) on a bad one. Checked before any port is touched, so a bad option is
    reported as such even when the default ports are busy."""
    from sim.wind import WindConfig

    from app.live.flight import LoopConfig
    from app.cli.plant_options import plant_from_args

    wind = WindConfig(model=args.turbulence, speed_m_s=args.wind_speed, gust_m_s=args.gust, from_deg=args.wind_from,
                      seed=args.seed)
    from app.live.baseline import serve_gains

    chosen = serve_gains(getattr(args, "gains", None), getattr(args, "observer", None))  # ValueError: one line
    observer = getattr(args, "observer", None) or chosen.observer
    return LoopConfig(wind=wind, seed=args.seed, plant=plant_from_args(args), speedup=getattr(args, "speedup", 1.0),
                      gain_changes=chosen.changes, baseline=chosen.baseline,
                      **({"observer": observer} if observer else {}))


def build_source(args: argparse.Namespace, sim_config=None):
    if args.source == "mavlink":
        if not args.mavlink:
            raise ValueError("--source mavlink needs --mavlink CONN (e.g. udpin:0.0.0.0:14550)")
        try:
            from app.vehicles.mavlink_link.source import MavlinkSource
        except ModuleNotFoundError as exc:
            if exc.name == "pymavlink" or (exc.name or "").startswith("app.vehicles.mavlink_link"):
                raise SystemExit(f"gustguard serve: --source mavlink is not available here ({exc.name} is missing)")
            raise
        airframe = None
        if getattr(args, "airframe", None):
            from app.vehicles.mavlink_link.airframe_profile import load_profile

            airframe = load_profile(args.airframe)  # ValueError naming the file and the field
        key = None
        if getattr(args, "mavlink_signing_key", None):
            from app.vehicles.mavlink_signing import load_signing_key

            key = load_signing_key(args.mavlink_signing_key)  # ValueError naming the file
        elif getattr(args, "mavlink_signing_setup", False):
            raise ValueError("--mavlink-signing-setup needs --mavlink-signing-key FILE")
        return MavlinkSource(args.mavlink, airframe=airframe, signing_key=key,
                             signing_setup=bool(getattr(args, "mavlink_signing_setup", False)))
    config = sim_config or sim_loop_config(args)
    if os.environ.get(LOOP_PROCESS_ENV, "1") != "0":  # its own process, its own GIL (app/live/loop_process.py)
        from app.live.loop_process import ProcessFlightLoop

        return ProcessFlightLoop(config)
    from app.live.flight import SimFlightLoop

    # the vehicle is built in the loop thread: on a first start that compiles the flight code for
    # tens of seconds, while the server already answers ("starting", GET /api/health)
    return SimFlightLoop(config, build_now=False)


def _hand_over(server, early, poll_s: float = 0.05) -> None:
    """Stop the early answers once uvicorn serves (or has given up starting)."""
    while not server.started and not server.should_exit:
        time.sleep(poll_s)
    early.stop()


class _Stopped(Exception):
    """SIGINT/SIGTERM after uvicorn's graceful shutdown (it re-raises the signal it caught)."""


def _raise_stopped(signum, frame) -> None:
    raise _Stopped(signal.Signals(signum).name)


def check_port_free(host: str, port: int, option: str) -> None:
    """ConnectionError when nothing could listen on host:port now (the 3D view binds it later)."""
    try:
        bind_http_socket(host, port).close()
    except ConnectionError as exc:
        raise ConnectionError(str(exc).replace("--port", option, 1)) from None


def run_serve(args: argparse.Namespace) -> int:
    if args.port == args.viser_port:
        raise ValueError("--port and --viser-port must differ")
    if getattr(args, "demo_survey", False) and args.source != "sim":
        raise ValueError("--demo-survey flies the built-in simulator (--source sim)")
    if getattr(args, "speedup", 1.0) != 1.0 and args.source != "sim":
        raise ValueError("--speedup is for the built-in simulator (--source sim): a vehicle flies in real time")
    if getattr(args, "gains", None) is not None and args.source != "sim":
        raise ValueError("--gains is for the built-in simulator (--source sim): a vehicle flies its own gains")
    early = _answer_early(args)  # the HTTP port says "starting" while the rest loads (None: not bound now)
    try:
        http_socket, policy, sim_config, log_dir = _checked_setup(args, early)
    except BaseException:
        if early is not None:
            early.stop()
            early.sock.close()
        raise
    return _serve(args, http_socket, policy, sim_config, log_dir, early)


def _answer_early(args: argparse.Namespace):
    """Bind the HTTP port now and answer "starting" on it (app/cli/early_health.py), unless the
    console script already does; None when it cannot be bound now: then binding it again after
    the options are checked reports why."""
    from app.cli.early_health import EarlyAnswers, take_early

    early = take_early(args.host, args.port)
    if early is not None:
        return early
    try:
        sock = bind_http_socket(args.host, args.port)
    except (ConnectionError, ValueError):
        return None
    return EarlyAnswers(sock, source=args.source, speedup=getattr(args, "speedup", 1.0)).start()


def _checked_setup(args: argparse.Namespace, early):
    """The options checked (a bad one reported as such, whatever the ports), then the ports:
    (HTTP socket, access policy, simulator LoopConfig or None, log folder)."""
    from app.auth import AccessPolicy

    policy = AccessPolicy.from_options(args.host, args.token, args.no_auth)  # AuthConfigError → one line, exit 2
    sim_config = sim_loop_config(args) if args.source == "sim" else None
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
    check_port_free(args.host, args.viser_port, "--viser-port")  # both ports before the login URL is printed
    http_socket = early.sock if early is not None else bind_http_socket(args.host, args.port)
    return http_socket, policy, sim_config, log_dir


def _serve(args: argparse.Namespace, http_socket, policy, sim_config, log_dir, early) -> int:
    from app.auth import RedactTokenFilter

    try:
        source = build_source(args, sim_config)
    except BaseException:
        if early is not None:
            early.stop()
        http_socket.close()
        raise

    import uvicorn

    from app.server import create_app

    app = create_app(source, viser_port=args.viser_port, viser_host=args.host, policy=policy, log_dir=log_dir,
                     record=not args.no_record, fault_injection=args.fault_injection,
                     log_segment_bytes=int(args.log_segment_mb * 2**20),
                     sweep_dir=Path(args.sweep_dir or os.environ.get(SWEEP_DIR_ENV) or DEFAULT_SWEEP_DIR))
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
    if getattr(args, "demo_survey", False):
        from app.live.demo_survey import DemoSurvey
        app.state.background.append(DemoSurvey(app.state.source).start())
        print("gustguard: demo survey: a small survey is flown over and over (an abort ends it)",
              file=sys.stderr, flush=True)
    # ws ping every 5 s, 5 s to answer: a stream client that stopped reading (its kernel buffers
    # absorb megabytes before a send would block) is disconnected within ~10 s (app/api/stream.py)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="info", timeout_graceful_shutdown=5,
                            ws_ping_interval=WS_PING_S, ws_ping_timeout=WS_PING_S, access_log=args.access_log)
    logging.getLogger("uvicorn.access").addFilter(RedactTokenFilter())  # after Config set logging up
    server = uvicorn.Server(config)
    # uvicorn turns SIGINT/SIGTERM into a graceful shutdown and then raises the signal again for
    # the handler that was there before it: ours, which ends the run here — exit 0, no traceback
    previous = {sig: signal.signal(sig, _raise_stopped) for sig in (signal.SIGINT, signal.SIGTERM)}
    if early is not None:  # both accept on the socket until uvicorn serves, then only uvicorn
        threading.Thread(target=_hand_over, args=(server, early), name="gustguard-early-handover",
                         daemon=True).start()
    try:
        server.run(sockets=[http_socket])
    except _Stopped as stop:
        print(f"gustguard: stopped ({stop})", file=sys.stderr, flush=True)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        http_socket.close()
    return 0 if server.started else 1
