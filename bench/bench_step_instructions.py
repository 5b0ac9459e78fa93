"""Benchmark: machine instructions per vehicle-step of the compiled hover flight, by where they run
(the compiled loop, libm's functions, numpy's random generator, the rest), counted by valgrind's
callgrind. Instruction counts do not depend on what else the box is doing, so this figure can be
compared across sessions on a noisy machine where µs per step (bench_step_cost.py) wander by 2×.

Two flights of the sweep's lean record are counted in separate processes, --short and --long
seconds at 1 kHz; their difference divided by the extra steps is the per-step cost, with the
imports, the compile-cache load and each flight's set-up differenced out. The inputs drawn before
the flight (noise rows, the wind's series) grow with its length, so they are in the figure too.

    python bench/bench_step_instructions.py [--turbulence sines|dryden] [--short 6] [--long 26]

valgrind emulates a CPU without AVX-512, so numba compiles the kernels again for it the first time
(~15 min under valgrind; cached after, ~1 min a flight); a first flight, not counted, does that and numpy's vectorised sin/exp run as
scalar libm calls: the libm figure is an upper bound for a machine with AVX-512.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

BUDGET_NS = 2 / 5.0e6 * 1e9  # ns per step per core at the target of 5 M vehicle-steps/s on 2 cores
_LIBM = re.compile(r"_*(?:ieee754_)?(sincos|sin|cos|tan|atan2|asin|acos|exp|log|hypot|pow)(?:_fma|_avx2|_sse2)?"
                   r"(?:@.*)?")
_LINE = re.compile(r"\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(\S.*)$")


def _fly(duration_s: float, turbulence: str) -> None:
    from app.headless.fly import FlyConfig, _compiled_job, _start

    config = FlyConfig(duration_s=duration_s, turbulence=turbulence)
    _compiled_job(config, _start(config, True, False, lean=True))()


def _where(entry: str) -> str:
    """The part of the program a callgrind ``file:function [object]`` entry belongs to."""
    function, _, obj = entry.partition(" [")
    obj = obj.rstrip("]").rsplit("/", 1)[-1]
    if function.startswith("???:0x") and obj in ("", "???"):
        return "compiled loop (numba, no symbol)"
    name = function.rsplit(":", 1)[-1]
    libm = _LIBM.fullmatch(name)
    if libm and (obj.startswith("libm") or obj in ("", "???")):  # "" : code of libm's inlined headers
        return "libm: " + libm.group(1)
    if "_helperlib" in obj:
        return "numba's math wrappers (numba_sin, ...)"
    if "_generator" in obj or "_pcg64" in obj:
        return "numpy random (noise rows drawn before)"
    if "openblas" in obj:
        return "OpenBLAS thread (idle spin, valgrind's scheduling)"
    return "the rest (Python, numpy, libc)"


def _counts(out_file: Path) -> dict[str, int]:
    text = subprocess.run(["callgrind_annotate", "--threshold=100", str(out_file)], capture_output=True,
                          text=True, check=True).stdout
    parts: dict[str, int] = {}
    for line in text.splitlines():
        m = _LINE.match(line)
        if not m or m.group(2).startswith("PROGRAM TOTALS"):
            continue
        key = _where(m.group(2))
        parts[key] = parts.get(key, 0) + int(m.group(1).replace(",", ""))
    return parts


def _counted_flight(duration_s: float, turbulence: str, folder: Path) -> dict[str, int]:
    out = folder / f"callgrind.{duration_s:g}"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, __file__,
                    "--child", str(duration_s), "--turbulence", turbulence],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return _counts(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--turbulence", default="sines", choices=("sines", "dryden"))
    ap.add_argument("--short", type=float, default=6.0, help="seconds of the short flight (> 5 s of settling)")
    ap.add_argument("--long", type=float, default=26.0, help="seconds of the long flight")
    ap.add_argument("--child", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        _fly(args.child, args.turbulence)
        return
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        raise SystemExit("bench_step_instructions: needs valgrind (Debian package valgrind)")
    if not 5.0 < args.short < args.long:
        raise SystemExit("bench_step_instructions: needs 5 < --short < --long")
    steps = int(round((args.long - args.short) * 1000))
    with tempfile.TemporaryDirectory() as tmp:
        _counted_flight(args.short, args.turbulence, Path(tmp))  # not counted: fills numba's cache for valgrind's CPU
        short = _counted_flight(args.short, args.turbulence, Path(tmp))
        long = _counted_flight(args.long, args.turbulence, Path(tmp))
    per_step = {k: (long.get(k, 0) - short.get(k, 0)) / steps for k in set(short) | set(long)}
    spin = per_step.pop("OpenBLAS thread (idle spin, valgrind's scheduling)", 0.0)
    total = sum(per_step.values())
    print(f"{args.turbulence} hover, sweep record, {steps:,} extra steps at 1 kHz: instructions per vehicle-step")
    for key, n in sorted(per_step.items(), key=lambda kv: -kv[1]):
        if abs(n) >= 5:
            print(f"  {key:<44} {n:8.0f}")
    print(f"  {'total':<44} {total:8.0f}")
    if abs(spin) >= 5:
        print(f"  (left out: {spin:.0f} of an idle OpenBLAS thread's spinning, which valgrind's one-thread-at-a-time"
              " scheduling stretches over the flight; on the machine it spins once at start)")
    print(f"  goal budget (5 M/s on 2 cores): {BUDGET_NS:.0f} ns a step, ~{BUDGET_NS * 3:.0f} instructions at"
          " 3 GHz and 3 instructions a cycle")


if __name__ == "__main__":
    main()
