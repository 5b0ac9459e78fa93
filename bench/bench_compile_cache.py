"""Benchmark: what choosing numba's cache folder (sim/compile_cache.py) adds to a process start —
scanning sim/ and app/ for compiled code, hashing those files and checking the folder — against
``import numba`` in the same fresh processes (the cost every command already pays).

    python bench/bench_compile_cache.py [--starts 7] [--repeats 50]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sim import compile_cache

START = """
import json, time
t0 = time.perf_counter(); import numba; t1 = time.perf_counter()
import sim.kernel; t2 = time.perf_counter()
print(json.dumps({"numba_ms": (t1 - t0) * 1e3, "cache_dir_ms": (t2 - t1) * 1e3}))
"""


def _fresh_starts(n: int) -> list[dict]:
    repo = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as base:
        env = dict(os.environ, NUMBA_CACHE_DIR=base)
        env.pop(compile_cache.BASE_ENV, None)
        return [json.loads(subprocess.run([sys.executable, "-c", START], cwd=repo, env=env, check=True,
                                          capture_output=True, text=True).stdout) for _ in range(n)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=7, help="fresh processes (import numba, then sim.kernel)")
    ap.add_argument("--repeats", type=int, default=50, help="in-process repeats of the scan and hash")
    args = ap.parse_args()

    digest_ms = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        compile_cache.sources_digest()
        digest_ms.append((time.perf_counter() - t) * 1e3)
    files = compile_cache.compiled_sources()
    starts = _fresh_starts(args.starts)
    numba_ms = statistics.median(s["numba_ms"] for s in starts)
    cache_ms = statistics.median(s["cache_dir_ms"] for s in starts)
    q = statistics.quantiles(digest_ms, n=10)
    print(f"load: {os.getloadavg()[0]:.1f} (1-min average, {os.cpu_count()} CPUs)")
    print(f"compiled sources hashed: {len(files)} files, {sum(f.stat().st_size for f in files) / 1e3:.0f} kB")
    print(f"scan + hash, in process: median {statistics.median(digest_ms):.1f} ms "
          f"(10-90 %: {q[0]:.1f}-{q[-1]:.1f} ms, {args.repeats} repeats)")
    print(f"fresh start, median of {args.starts}: import numba {numba_ms:.0f} ms; then import sim.kernel "
          f"(scan, hash, folder) {cache_ms:.1f} ms = {cache_ms / numba_ms:.1%} of import numba")


if __name__ == "__main__":
    main()
