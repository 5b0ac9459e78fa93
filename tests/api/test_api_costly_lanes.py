"""The costly-work workers (app/api/costly.py), real spawned processes: an operator's job is
answered while the viewers' worker is busy (it never queues behind a viewer's job), at a higher
CPU priority than the viewers' worker, and never behind a long one in the bulk lane (a replay's
parse; that worker ends once idle), the viewers' lane refuses what is over its limit with WorkBusy, and a worker over its memory limit is replaced
by a fresh one once idle, the next job answered by the new worker."""
from __future__ import annotations

import asyncio
import os
import time

import pytest

from app.api.costly import CostlyWork, WorkBusy


def _wait(pred, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def _gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


@pytest.mark.slow  # 10 s jobs in spawned workers, a worker replaced and one left to end idle: ~20-35 s
def test_operator_jobs_never_wait_behind_a_viewers_and_a_big_worker_is_replaced():
    work = CostlyWork(max_pending=2, timeout_s=300.0, preload=())  # workers without the product's imports
    work.warm()

    async def scenario():
        await asyncio.gather(work.run(os.getpid, operator=False), work.run(os.getpid, operator=True))  # both warm
        nice = {lane: os.getpriority(os.PRIO_PROCESS, work.worker_pids()[lane][0]) for lane in ("viewer", "operator")}
        own = os.getpriority(os.PRIO_PROCESS, 0)
        assert nice["viewer"] == min(19, own + 20) and nice["operator"] == min(19, own + 3), (own, nice)
        viewer = asyncio.ensure_future(work.run(time.sleep, 10.0, operator=False))
        bulk = asyncio.ensure_future(work.run(time.sleep, 10.0, operator=True, bulk=True))  # a replay's parse
        await asyncio.sleep(0.5)  # the viewer's job is running
        with pytest.raises(WorkBusy):  # the viewers' lane holds max_pending // 2 = 1
            await work.run(os.getpid, operator=False)
        pid = await work.run(os.getpid, operator=True)
        assert not viewer.done(), "the operator's answer came after the viewer's 10 s job: it queued behind it"
        assert not bulk.done(), "the operator's answer came after the 10 s bulk job: it queued behind it"
        assert pid != os.getpid() and pid in work.worker_pids()["operator"], (pid, work.worker_pids())
        viewer.cancel()
        bulk.cancel()
        return pid

    try:
        first = asyncio.run(scenario())
        assert work.refused == 1
        lane = work.lanes["operator"]
        lane.rss_limit_mb = 1.0  # any worker is over 1 MB: replaced after its next job
        assert asyncio.run(work.run(os.getpid, operator=True)) == first
        assert _wait(lambda: lane.recycled >= 1, 180.0), "the worker over its limit was not replaced"
        lane.rss_limit_mb = 1e6
        second = asyncio.run(work.run(os.getpid, operator=True))
        assert second != first and second in work.worker_pids()["operator"]
        assert _wait(lambda: _gone(first), 30.0), "the replaced worker lives on"
        bulk_lane = work.lanes["bulk"]
        bulk_lane.idle_exit_s = 0.5
        bulk_pid = asyncio.run(work.run(os.getpid, operator=True, bulk=True))
        assert bulk_pid not in work.worker_pids()["operator"] + work.worker_pids()["viewer"]
        assert _wait(lambda: bulk_lane.exited >= 1 and _gone(bulk_pid), 60.0), "the idle bulk worker lives on"
    finally:
        work.close()
