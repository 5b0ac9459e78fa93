"""The flight loop's CPU priority (app/server.py raise_loop_priority): with scope "loop" the loop's
thread gets the nice value asked for and the other threads keep theirs; a bad setting is a log
line and the default. Raising a nice value needs no privilege, so the test asks for +5 (the
product asks for -10)."""
from __future__ import annotations

import subprocess
import sys
import threading

from app.server import raise_loop_priority


def _nice(tid: int) -> int:
    with open(f"/proc/self/task/{tid}/stat") as f:
        return int(f.read().rsplit(")", 1)[1].split()[16])


def test_the_loop_thread_alone_gets_the_priority_asked_for():
    stop = threading.Event()
    loop = threading.Thread(target=stop.wait, name="gustguard-loop", daemon=True)
    other = threading.Thread(target=stop.wait, name="someone-else", daemon=True)
    loop.start()
    other.start()
    try:
        before = _nice(other.native_id)
        done = raise_loop_priority(nice=before + 5, scope="loop")
        assert done == [f"gustguard-loop: nice {before + 5}"], done
        assert _nice(loop.native_id) == before + 5
        assert _nice(other.native_id) == before and _nice(threading.get_native_id()) == before
    finally:
        stop.set()


def test_bad_settings_are_a_log_line_not_a_crash():
    code = ("import os; os.environ['GUSTGUARD_LOOP_NICE'] = 'high'; from app.server import raise_loop_priority; "
            "import threading; e = threading.Event(); "
            "t = threading.Thread(target=e.wait, name='gustguard-loop'); t.start(); "
            "print(raise_loop_priority(scope='loop')); e.set()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "gustguard-loop" in r.stdout, r.stdout  # the default value used, or why it could not be
