"""The flight loop's CPU priority (app/live/realtime.py raise_loop_priority, raise_loop_policy): with scope "loop" the loop's
thread gets the nice value asked for and the other threads keep theirs; a bad setting is a log
line and the default. Raising a nice value needs no privilege, so the test asks for +5 (the
product asks for -10)."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
import threading

from app.live.realtime import raise_loop_priority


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
    code = ("import os; os.environ['GUSTGUARD_LOOP_NICE'] = 'high'; from app.live.realtime import raise_loop_priority; "
            "import threading; e = threading.Event(); "
            "t = threading.Thread(target=e.wait, name='gustguard-loop'); t.start(); "
            "print(raise_loop_priority(scope='loop')); e.set()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "gustguard-loop" in r.stdout, r.stdout  # the default value used, or why it could not be


_POLICY_CODE = """
import os, sys, threading
from app.live.realtime import raise_loop_policy
policy_set, born = threading.Event(), {}
def child():
    born["policy"] = os.sched_getscheduler(threading.get_native_id())
def loop_body():  # once its policy is set, the loop starts a thread (as a survey starts its report)
    policy_set.wait()
    t = threading.Thread(target=child); t.start(); t.join()
loop = threading.Thread(target=loop_body, name="gustguard-loop"); loop.start()
other = threading.Thread(target=policy_set.wait, name="someone-else"); other.start()
done = raise_loop_policy(sys.argv[1])
print(done)
policies = [os.sched_getscheduler(t) & ~os.SCHED_RESET_ON_FORK
            for t in (loop.native_id, other.native_id, threading.get_native_id())]
policy_set.set(); loop.join()
print(*policies, born["policy"])
"""


def _policy_run(policy: str, **env) -> tuple[list[str], list[int]]:
    r = subprocess.run([sys.executable, "-c", _POLICY_CODE, policy], capture_output=True, text=True, timeout=120,
                       env={**os.environ, **env})
    assert r.returncode == 0, r.stderr[-2000:]
    done_line, policies_line = r.stdout.strip().splitlines()[-2:]
    return ast.literal_eval(done_line), [int(x) for x in policies_line.split()]


def test_the_loop_thread_alone_runs_under_the_real_time_policy_where_allowed():
    done, (loop, other, main, started_by_loop) = _policy_run("fifo")
    assert len(done) == 1 and done[0].startswith("gustguard-loop: "), done
    if done == ["gustguard-loop: SCHED_FIFO 1"]:
        assert loop == os.SCHED_FIFO
    else:  # no CAP_SYS_NICE here: the reason is said and the thread keeps the normal policy
        assert "normal policy" in done[0] and "CAP_SYS_NICE" in done[0] and loop == os.SCHED_OTHER
    assert other == os.SCHED_OTHER and main == os.SCHED_OTHER
    assert started_by_loop == os.SCHED_OTHER  # what the loop starts does not compete with it


def test_the_normal_policy_or_a_bad_setting_leaves_the_loop_alone_or_uses_the_default():
    assert _policy_run("normal") == ([], [os.SCHED_OTHER] * 4)
    done, _ = _policy_run("", GUSTGUARD_LOOP_POLICY="realtime-please")  # a typo: the default, not a crash
    assert len(done) == 1 and done[0].startswith("gustguard-loop: "), done
