"""Flying the sweep: every (case, seed) run, in chunks, on a local process pool or on Ray.

A run is a ``(StudyFlyConfig, compensation, position_compensation)`` triple; ``_fly_chunk`` flies a
list of them and is the ONE place that calls the flight code (a batched flight can replace its body
without touching anything else). Each run is deterministic for its seed, so the order and the
place a chunk runs (this process, a worker process, a Ray node) do not change the numbers: the
results are put back in the grid's order.
"""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Callable, Sequence

from app.headless import FlyConfig, fly_hover_batch
from app.sweep.grid import Case, SweepOptions, case_grid

Run = tuple[FlyConfig, bool, bool]
Progress = Callable[[int, int], None]  # (runs done, runs in all)
CHUNKS_PER_WORKER = 8  # more chunks than workers: an even finish and a smoother progress bar


def run_summary(metrics: dict) -> dict:
    """What the sweep keeps of one flight's ``fly --json`` run."""
    return {"attitude_rms_deg": metrics["attitude_rms_deg"], "position_rms_m": metrics["position_rms_m"],
            "alerts": list(metrics["alerts"]), "wall_seconds": metrics["wall_seconds"]}


def _fly_chunk(runs: Sequence[Run]) -> list[dict]:
    """Fly ``runs`` in order; one summary each. The margins are computed once per case elsewhere
    (app/sweep/robustness.py), not once per seed."""
    # one thread: the chunks are already spread over the worker processes (or Ray tasks)
    return [run_summary(m) for m in fly_hover_batch(runs, workers=1, with_margins=False, summary_only=True)]


@dataclass(frozen=True)
class SweepRuns:
    cases: tuple[Case, ...]
    runs: tuple[Run, ...]  # case-major: case i's seeds are runs[i*seeds:(i+1)*seeds]
    seeds: int

    @property
    def vehicle_steps(self) -> int:
        return sum(int(round(c.duration_s * c.rate_hz)) for c, _, _ in self.runs)


def sweep_runs(options: SweepOptions) -> SweepRuns:
    cases = case_grid(options)
    runs = tuple((case.fly_config(options, seed), case.compensation == "on", False)
                 for case in cases for seed in range(options.seeds))
    return SweepRuns(cases, runs, options.seeds)


def chunks(runs: Sequence[Run], workers: int) -> list[tuple[int, list[Run]]]:
    """(first index, runs) chunks, about CHUNKS_PER_WORKER per worker."""
    size = max(1, math.ceil(len(runs) / (workers * CHUNKS_PER_WORKER)))
    return [(i, list(runs[i:i + size])) for i in range(0, len(runs), size)]


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def fly_local(runs: Sequence[Run], workers: int, progress: Progress | None = None) -> list[dict]:
    """All runs on ``workers`` processes (1: in this process)."""
    out: list[dict | None] = [None] * len(runs)
    done = 0
    if progress:
        progress(0, len(runs))
    if workers <= 1:
        for i, chunk in chunks(runs, 1):
            out[i:i + len(chunk)] = _fly_chunk(chunk)
            done += len(chunk)
            if progress:
                progress(done, len(runs))
        return out  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(_fly_chunk, chunk): (i, len(chunk)) for i, chunk in chunks(runs, workers)}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                i, n = pending.pop(f)
                out[i:i + n] = f.result()
                done += n
                if progress:
                    progress(done, len(runs))
    return out  # type: ignore[return-value]


def fly_ray(runs: Sequence[Run], address: str, progress: Progress | None = None) -> list[dict]:
    """All runs as Ray tasks (one per chunk) on the cluster at ``address`` ("auto": the running
    one; "local": a Ray started here for this sweep). ValueError if Ray is not installed."""
    try:
        import ray
    except ImportError:
        raise ValueError("--ray needs Ray: pip install 'gustguard[ray]'") from None
    started = False
    if not ray.is_initialized():
        try:
            ray.init(address=None if address == "local" else address, include_dashboard=False,
                     log_to_driver=False, configure_logging=False,
                     runtime_env={"env_vars": {"PYTHONPATH": os.environ.get("PYTHONPATH", "")}})
        except ConnectionError as exc:
            raise ConnectionError(f"cannot reach Ray at {address!r}: {exc}") from None
        started = True
    try:
        task = ray.remote(_fly_chunk)
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        refs = {task.remote(chunk): (i, len(chunk)) for i, chunk in chunks(runs, cpus)}
        out: list[dict | None] = [None] * len(runs)
        done = 0
        if progress:
            progress(0, len(runs))
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                i, n = refs[ref]
                out[i:i + n] = ray.get(ref)
                done += n
                if progress:
                    progress(done, len(runs))
        return out  # type: ignore[return-value]
    finally:
        if started:
            ray.shutdown()


def run_sweep(options: SweepOptions, workers: int | None = None, ray_address: str | None = None,
              progress: Progress | None = None) -> tuple[SweepRuns, list[dict], float]:
    """(the runs, their summaries in grid order, wall seconds)."""
    plan = sweep_runs(options)
    t0 = time.perf_counter()
    if ray_address:
        results = fly_ray(plan.runs, ray_address, progress)
    else:
        results = fly_local(plan.runs, workers or default_workers(), progress)
    return plan, results, time.perf_counter() - t0
