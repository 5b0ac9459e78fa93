"""The command lines refuse bad input the way the API does (the same limits, from app/limits.py,
app/wind_spec.py and the parameter spec): one line on stderr, a non-zero exit, no traceback;
``serve`` finds a busy port before it prints the login URL (and leaves no session folder), stops
on Ctrl-C without a traceback (exit 0), and logs no HTTP requests unless ``--access-log``;
closing the page's survey worker pool frees its semaphores."""
from __future__ import annotations

import signal
import socket
import subprocess
import sys
import textwrap
import time

import httpx
import pytest

from app.cli.main import main
from tests.support.dashboard_proc import REPO, ServerProcess, free_ports, gustguard_command, wait_for

pytestmark = [pytest.mark.slow]

# the cases of issue 9, each run as a user would (a subprocess of the real entry point)
ISSUE_CASES = [
    (["fly", "--duration", "1e9"], "--duration: 1e+09 s is above the limit 3600 s"),
    (["vehicle", "--mavlink", "bogus"], "no serial device bogus"),
    (["vehicle", "--mavlink", "udpout:999.1.1.1:14550"], "999.1.1.1 is not an IPv4 address"),
    (["vehicle", "--duration", "-1"], "--duration: -1 s is below the limit 0 s"),
    (["serve", "--source", "mavlink", "--mavlink", "bogus"], "no serial device bogus"),
    (["serve", "--port", "0"], "--port: 0 is below the limit 1"),
    (["serve", "--wind-speed", "500"], "--wind-speed: 500 m/s is above the limit 25 m/s (90 km/h)"),
    (["fly", "--wind-from", "720"], "--wind-from: 720 deg is above the limit 360 deg"),
]
# more of the same, through app.cli.main.main in this process (the same parser and checks, faster)
BAD = [
    (["fly", "--duration", "3000", "--rate", "5000"], "ticks, more than the"),
    (["fly", "--duration", "nan"], "--duration: must be a finite number"),
    (["fly", "--rate", "20000"], "--rate: 20000 Hz is above the limit 10000 Hz"),
    (["fly", "--wind-speed", "500"], "--wind-speed: 500 m/s is above the limit 25 m/s (90 km/h)"),
    (["fly", "--wind-from", "720"], "--wind-from: 720 deg is above the limit 360 deg"),
    (["fly", "--gust", "-1"], "--gust: -1 m/s is below the limit 0 m/s"),
    (["fly", "--h", "inf"], "--h: obs_h: must be finite"),
    (["fly", "--c", "2"], "--c: obs_c: 2 outside"),
    (["fly", "--seed", "-1"], "--seed: -1 is below the limit 0"),
    (["fly", "--seed", "1.5"], "--seed: must be a whole number"),
    (["survey", "--wind-speed", "500"], "--wind-speed: 500 m/s is above the limit 25 m/s"),
    (["vehicle", "--mavlink", "udpout:127.0.0.1:0"], "port 1-65535"),
    (["vehicle", "--mavlink", "udpin::14550"], "no host"),
    (["vehicle", "--duration", "1e12"], "--duration: 1e+12 s is above the limit"),
    (["vehicle", "--wind-speed", "500"], "--wind-speed: 500 m/s is above the limit 25 m/s"),
    (["vehicle", "--wind-from", "720"], "--wind-from: 720 deg is above"),
    (["vehicle", "--sysid", "255"], "--sysid: 255 is above the limit 254"),
    (["vehicle", "--takeoff-alt", "0"], "--takeoff-alt: 0 m is below the limit 1 m"),
    (["serve", "--viser-port", "70000"], "--viser-port: 70000 is above the limit 65535"),
    (["serve", "--source", "mavlink", "--mavlink", "udpin:999.0.0.1:14550"], "not an IPv4 address"),
    (["serve", "--wind-speed", "500"], "--wind-speed: 500 m/s is above the limit 25 m/s (90 km/h)"),
    (["serve", "--wind-from", "720"], "--wind-from: 720 deg is above the limit 360 deg"),
    (["serve", "--port", "8123", "--viser-port", "8123"], "must differ"),
]


def gustguard(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli.main", *args], capture_output=True, text=True, timeout=timeout,
                          cwd=REPO, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize(("args", "reason"), ISSUE_CASES, ids=[" ".join(a) for a, _ in ISSUE_CASES])
def test_a_bad_option_is_one_line_and_a_non_zero_exit(args, reason):
    r = gustguard(*args)
    assert r.returncode != 0, r
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert reason in lines[0], lines[0]
    assert lines[0].startswith(f"gustguard {args[0]}")


@pytest.mark.parametrize(("args", "reason"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_more_bad_options_are_one_line_and_a_non_zero_exit(args, reason, capsys):
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's refusal
        code = exc.code
    out, err = capsys.readouterr()
    assert code not in (0, None)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert reason in lines[0] and lines[0].startswith(f"gustguard {args[0]}"), lines[0]


def test_the_vehicle_module_entry_point_refuses_the_same_way():
    r = subprocess.run([sys.executable, "-m", "app.vehicles.mavlink_vehicle", "--mavlink", "bogus"],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "bogus" in r.stderr, r.stderr


def test_a_connection_that_cannot_open_is_an_error_exit():
    with socket.socket() as s:  # a TCP port nothing listens on: connection refused
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = gustguard("vehicle", "--mavlink", f"tcp:127.0.0.1:{port}", "--duration", "1", timeout=120)
    assert r.returncode == 1, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot open MAVLink connection" in lines[0], r.stderr


def _serve(tmp_path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*gustguard_command(), "serve", "--log-dir", str(tmp_path), *args], capture_output=True,
                          text=True, timeout=120, cwd=REPO)


@pytest.mark.parametrize("which", ["--port", "--viser-port"])
def test_a_busy_port_is_found_before_the_login_url_and_leaves_no_session(tmp_path, which):
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen()
        busy = blocker.getsockname()[1]
        port, viser_port = free_ports(2)
        ports = {"--port": str(port), "--viser-port": str(viser_port), which: str(busy)}
        r = _serve(tmp_path, *[x for kv in ports.items() for x in kv])
    assert r.returncode == 1, r
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"gustguard serve: {which} {busy}: ") and "busy" in lines[0], lines[0]
    assert "token=" not in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.glob("gustguard-*")) == []  # no (empty) session folder


def test_ctrl_c_on_serve_is_a_clean_exit_without_a_traceback_and_no_request_was_logged():
    srv = ServerProcess().start()
    for _ in range(3):
        assert httpx.get(srv.base + "/api/state", timeout=10).status_code == 200
    srv.proc.send_signal(signal.SIGINT)
    code = srv.proc.wait(30)
    srv.stop()
    log = srv.log()
    assert code == 0, log
    assert "Traceback" not in log and "KeyboardInterrupt" not in log, log
    assert "Application shutdown complete" in log and "gustguard: stopped (SIGINT)" in log, log
    assert "GET /api/" not in log  # the access log is off by default


def test_access_log_logs_every_request():
    srv = ServerProcess("--access-log").start()
    try:
        assert httpx.get(srv.base + "/api/state", timeout=10).status_code == 200
        wait_for(lambda: '"GET /api/state HTTP/1.1" 200' in srv.log(), timeout_s=10)
    finally:
        srv.stop()


def test_closing_the_survey_pool_frees_its_semaphores(tmp_path):
    """A server that closed its survey worker and then died by a signal (no exit handlers)
    left "leaked semaphore objects" for the resource tracker to complain about."""
    script = tmp_path / "survey_close.py"
    script.write_text(textwrap.dedent("""
        import os, signal, time
        from app.survey.dashboard import SurveyService
        from app.survey.config import SurveyConfig
        if __name__ == "__main__":
            service = SurveyService()
            service.start(SurveyConfig(area_north_m=120.0, area_east_m=80.0, altitude_m=60.0, check_points=40,
                                       compensation="on"))
            deadline = time.monotonic() + 60
            while service.status()["state"] != "running" and time.monotonic() < deadline:
                time.sleep(0.1)
            time.sleep(1.0)  # the worker is up and flying
            service.close()
            print("closed", service.status()["state"], flush=True)
            os.kill(os.getpid(), signal.SIGKILL)
    """))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=REPO)
    time.sleep(1.0)  # the resource tracker notices the parent's death and reports what is left
    assert r.stdout.strip() == "closed running", r
    assert "leaked semaphore" not in r.stderr, r.stderr


@pytest.mark.parametrize("good", ["udpin:0.0.0.0:14550", "udpout:127.0.0.1:14550", "tcp:localhost:5760",
                                  "udpout:gcs.example.org:14550", "tcpin:0.0.0.0:5760", "/dev/null", "/dev/null,57600"])
def test_valid_mavlink_addresses_pass(good):
    from app.vehicles.mavlink_address import check_cli_connection
    assert check_cli_connection(good) == good


@pytest.mark.parametrize(("bad", "reason"), [
    ("udpout:999.1.1.1:14550", "not an IPv4 address"), ("udpout:1.2.3:14550", "not an IPv4 address"),
    ("udpin:0.0.0.0:65536", "port 1-65535"), ("udpin:0.0.0.0", "HOST:PORT"), ("tcp:-bad-:5760", "not a host name"),
    ("bogus", "no serial device"), ("/dev/null,fast", "baud rate"), ("", "non-empty"),
])
def test_bad_mavlink_addresses_are_refused_with_the_reason(bad, reason):
    from app.vehicles.mavlink_address import check_cli_connection
    with pytest.raises(ValueError, match=reason):
        check_cli_connection(bad)


def _importing_numpy(pid: int) -> bool:
    """Whether the process has loaded numpy's core: the CLI's own imports are under way (Python's
    start-up before them, the site module, takes a Ctrl-C as a fatal error no program can catch)."""
    try:
        with open(f"/proc/{pid}/maps") as maps:
            return "_multiarray_umath" in maps.read()
    except FileNotFoundError:
        return False


# the longest flight `fly` accepts: ~15 s of wall time here (a 600 s flight takes ~1 s, so a SIGINT 3 s in
# landed in the interpreter's shutdown, where Python has put SIGINT back to its default: death by signal, -2)
LONGEST_FLIGHT_S = 3600


def _ctrl_c_at(after_s: float) -> tuple[int | None, str, bool]:
    """``gustguard fly`` (a long flight) given SIGINT ``after_s`` after its imports began:
    (exit status, stderr, whether it was still running when the signal was sent). SIGINT gets its
    default action as from a terminal: where this test runs in a background job, SIGINT is
    ignored, an ignored signal stays ignored across exec, and Python then never raises it."""
    proc = subprocess.Popen([*gustguard_command(), "fly", "--duration", str(LONGEST_FLIGHT_S)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        wait_for(lambda: _importing_numpy(proc.pid) or proc.poll() is not None, timeout_s=60, interval_s=0.002)
        time.sleep(after_s)
        running = proc.poll() is None
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        running = running and "att RMS" not in out  # the flight's table printed: it had ended, it was exiting
    finally:
        proc.kill()
    return proc.returncode, err, running


# start-up (imports: numpy, numba, the command's own lazy imports), option parsing, the flight
CTRL_C_DELAYS_S = [0.0, 0.01, 0.03, 0.06, 0.1, 0.15, 0.25, 0.4, 0.6, 0.9, 1.3, 2.0, 3.0]


@pytest.mark.slow
@pytest.mark.parametrize("repeat", [0, 1])
@pytest.mark.parametrize("after_s", CTRL_C_DELAYS_S)
def test_ctrl_c_at_any_moment_of_start_up_or_work_is_one_line_and_exit_130(after_s, repeat):
    """A Ctrl-C at any moment, from the first imports on, ends like one in a command: exit 130, one
    line, no traceback. (A KeyboardInterrupt raised inside importlib's module-lock callback was
    swallowed and the command ran to exit 0: the console's handler now defers a SIGINT out of the
    import machinery, app/cli/console.py.) The flight is long, so every moment is inside the run."""
    code, err, running = _ctrl_c_at(after_s)
    assert running, f"the flight ended within {after_s} s of its start: {err}"
    assert code == 130, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert err.strip() in ("gustguard: interrupted", "gustguard fly: interrupted"), err


@pytest.mark.parametrize("after_s", [0.0, 0.1, 0.4])
def test_ctrl_c_while_the_cli_is_still_importing_is_one_line_and_exit_130(after_s):
    """``gustguard`` takes about a second to import its modules (numpy, numba, FastAPI, ...) before a
    command starts; a Ctrl-C then ends like one in a command: exit 130, one line, no traceback."""
    code, err, _ = _ctrl_c_at(after_s)
    assert code == 130, err
    assert "Traceback" not in err and err.strip() in ("gustguard: interrupted", "gustguard fly: interrupted"), err


def test_a_sigint_inside_an_import_is_deferred_until_the_import_is_done(tmp_path):
    """The guard's handler, given a SIGINT in the middle of an import, raises nothing there (where
    the exception would be lost) and delivers it right after: the importing code sees a
    KeyboardInterrupt once the module is imported, and the module's own code ran to its end."""
    (tmp_path / "slow_module.py").write_text(textwrap.dedent("""
        import os, signal, time
        os.kill(os.getpid(), signal.SIGINT)  # lands in this module's import
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            pass
        FINISHED = True
    """))
    script = textwrap.dedent(f"""
        import signal, sys, time
        sys.path.insert(0, {str(tmp_path)!r})
        from app.cli.console import InterruptGuard
        guard = InterruptGuard()
        signal.signal(signal.SIGINT, guard)
        try:
            import slow_module
            t_end = time.monotonic() + 5.0
            while time.monotonic() < t_end:
                pass
            print("no interrupt")
        except KeyboardInterrupt:
            print("interrupted after the import", slow_module.FINISHED, guard.received >= 1, guard.deferred >= 1)
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.stdout.strip() == "interrupted after the import True True True", r


def test_an_error_a_ctrl_c_became_inside_an_import_is_reported_as_the_interruption(monkeypatch, capsys):
    """A SIGINT inside numpy's C start-up comes out as ``ImportError: PyCapsule_Import could not import
    module "datetime"`` (seen on a loaded CI box): still one line and exit 130. The same error without
    a SIGINT is a real failure and propagates."""
    import app.cli.main as cli_main
    from app.cli import console

    def interrupted_import(argv):
        try:
            signal.raise_signal(signal.SIGINT)  # the console's handler notes it, then raises
        except KeyboardInterrupt:
            raise ImportError('PyCapsule_Import could not import module "datetime"') from None

    def broken_import(argv):
        raise ImportError('PyCapsule_Import could not import module "datetime"')

    # SIGINT as a terminal gives it (Python's own handler): pytest may run where SIGINT is ignored (a
    # background job, CI), and then the console leaves it ignored and a Ctrl-C never arrives
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        monkeypatch.setattr(cli_main, "main", interrupted_import)
        assert console.main([]) == 130
        assert capsys.readouterr().err.strip() == "gustguard: interrupted"
        monkeypatch.setattr(cli_main, "main", broken_import)
        with pytest.raises(ImportError):
            console.main([])
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the guard leaves Python's own
    finally:
        signal.signal(signal.SIGINT, before)
