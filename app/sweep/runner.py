"""Flying the sweep: every (case, seed) run, in chunks, on a local process pool or on Ray.

A run is a ``(StudyFlyConfig, compensation, position_compensation)`` triple; ``_fly_chunk`` flies a
list of them and is the ONE place that calls the flight code (a batched flight can replace its body
without touching anything else). Each run is deterministic for its seed, so the order and the
place a chunk runs (this process, a worker process, a Ray node) do not change the numbers: the
results are put back in the grid's order.

The runs are flown seed by seed, those with the same wind next to each other (``share_order``), and
chunks are cut between such groups where they can be (``chunks``): the runs of one chunk that share
a seed or a wind share the noise or the wind series drawn for the first of them
(``fly_hover_batch``), where the grid's order (case-major) would draw them again for every case. A
process (a thread of it) keeps what it drew for its last chunks (``_drawn_here``): a worker's next chunk
is most often of the same seed, and reads that seed's noise rows without drawing them again.
"""
from __future__ import annotations

import math
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Callable, Sequence

from sim.lanes import LANES

from app.headless.fly import FlyConfig, fly_hover_batch, input_keys
from app.headless.hover_loop import InputCache
from app.sweep.grid import Case, SweepOptions, case_grid

Run = tuple[FlyConfig, bool, bool]
Progress = Callable[[int, int], None]  # (runs done, runs in all)
CHUNKS_PER_WORKER = 8  # more chunks than workers: an even finish and a smoother progress bar
# but no chunk below this many runs where the runs allow it: the flights of a chunk fly four at a time in lanes
# (app/headless/lanes_loop.py) and share their draws, which smaller chunks would split
MIN_CHUNK_RUNS = 4 * LANES
_DRAWN = threading.local()


def _drawn_here() -> InputCache:
    """The inputs this thread drew for its last chunks (read-only arrays; a seed's noise rows are 2.9 MB
    for a 30 s flight at 1 kHz): two of each kind, enough for chunks of one seed, wind after wind."""
    if not hasattr(_DRAWN, "cache"):
        _DRAWN.cache = InputCache(max_entries=2)
    return _DRAWN.cache


def run_summary(metrics: dict) -> dict:
    """What the sweep keeps of one flight's ``fly --json`` run."""
    return {"attitude_rms_deg": metrics["attitude_rms_deg"], "position_rms_m": metrics["position_rms_m"],
            "alerts": list(metrics["alerts"]), "wall_seconds": metrics["wall_seconds"]}


def _fly_chunk(runs: Sequence[Run]) -> list[dict]:
    """Fly ``runs`` in order; one summary each. The margins are computed once per case elsewhere
    (app/sweep/robustness.py), not once per seed."""
    # one thread: the chunks are already spread over the worker processes (or Ray tasks)
    return [run_summary(m) for m in fly_hover_batch(runs, workers=1, with_margins=False, summary_only=True,
                                                    cache=_drawn_here())]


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


def share_order(runs: Sequence[Run]) -> tuple[list[int], list[tuple]]:
    """(the runs' indices in flying order, each one's group key there): seed by seed in the order the
    seeds first come, and within a seed wind by wind, so the runs that share drawn inputs
    (``app.headless.fly.input_keys``) are next to each other; the grid's order otherwise."""
    by_noise: dict[tuple, dict[tuple, list[int]]] = {}
    for i, (config, _, _) in enumerate(runs):
        noise, wind = input_keys(config)
        by_noise.setdefault(noise, {}).setdefault(wind, []).append(i)
    order, keys = [], []
    for noise, winds in by_noise.items():
        for wind, members in winds.items():
            order += members
            keys += [(noise, wind)] * len(members)
    return order, keys


def chunks(runs: Sequence[Run], workers: int, keys: Sequence | None = None,
           min_runs: int = 1) -> list[tuple[int, list[Run]]]:
    """(first index, runs) chunks, about CHUNKS_PER_WORKER per worker but at least ``min_runs`` runs (or
    an even share of the workers, if that is fewer). With ``keys`` (each run's group, equal keys next to
    each other) a chunk that would cut a group ends before it if the group starts in the chunk, or else
    runs on to the group's end if that is within twice the size and a worker's even share; only a group
    longer than that is cut (in pieces of the size)."""
    n = len(runs)
    share = math.ceil(n / workers)
    size = max(1, math.ceil(n / (workers * CHUNKS_PER_WORKER)), min(min_runs, share))
    run_on = min(2 * size, max(size, share))  # a chunk never outgrows a worker's share to keep a group whole
    out, start = [], 0
    while start < n:
        end = min(start + size, n)
        if keys is not None and end < n and keys[end] == keys[end - 1]:
            back = end - 1
            while back > start and keys[back] == keys[back - 1]:
                back -= 1
            ahead = end
            while ahead < min(start + run_on, n) and keys[ahead] == keys[ahead - 1]:
                ahead += 1
            if back > start:
                end = back  # the chunk ends where the cut group starts
            elif ahead == n or keys[ahead] != keys[ahead - 1]:
                end = ahead  # the cut group's end is within twice the size: take it whole
        out.append((start, list(runs[start:end])))
        start = end
    return out


def _planned(runs: Sequence[Run], workers: int) -> list[tuple[list[int], list[Run]]]:
    """(the runs' grid indices, the runs) of each chunk, in share_order."""
    order, keys = share_order(runs)
    return [(order[i:i + len(chunk)], chunk)
            for i, chunk in chunks([runs[j] for j in order], workers, keys, MIN_CHUNK_RUNS)]


def _place(out: list, where: Sequence[int], results: Sequence[dict]) -> int:
    """Put a chunk's results back at their grid indices; how many that was."""
    for i, r in zip(where, results):
        out[i] = r
    return len(where)


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def fly_local(runs: Sequence[Run], workers: int, progress: Progress | None = None) -> list[dict]:
    """All runs on ``workers`` processes (1: in this process)."""
    out: list[dict | None] = [None] * len(runs)
    done = 0
    if progress:
        progress(0, len(runs))
    if workers <= 1:
        for where, chunk in _planned(runs, 1):
            done += _place(out, where, _fly_chunk(chunk))
            if progress:
                progress(done, len(runs))
        return out  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending = {pool.submit(_fly_chunk, chunk): where for where, chunk in _planned(runs, workers)}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                done += _place(out, pending.pop(f), f.result())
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
        refs = {task.remote(chunk): where for where, chunk in _planned(runs, cpus)}
        out: list[dict | None] = [None] * len(runs)
        done = 0
        if progress:
            progress(0, len(runs))
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                done += _place(out, refs[ref], ray.get(ref))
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
