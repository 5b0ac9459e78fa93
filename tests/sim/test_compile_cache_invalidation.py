"""The compiled-code cache follows the sources: a caller compiled in one file runs the kernel as it is
now in another file on the next process start, and unchanged sources load from the cache.

Each case builds a tiny project in a temporary folder (a kernel in ``app/callee.py``, a compiled caller
in ``app/caller.py``) and starts fresh Python processes on it, as a user's next command would.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim import compile_cache

REPO = Path(__file__).resolve().parents[2]

PROJECT_CALLEE = "from sim.kernel import kernel\n\n\n@kernel\ndef gain(x):\n    return x * {factor}\n"
PROJECT_CALLER = ("from sim.kernel import compiled\n\nfrom app.callee import gain\n\n\n"
                  "@compiled\ndef run(x):\n    return gain(x) + 1.0\n")
PLAIN_CALLEE = "from numba import njit\n\n\n@njit(cache=True)\ndef gain(x):\n    return x * {factor}\n"
PLAIN_CALLER = ("from numba import njit\n\nfrom app.callee import gain\n\n\n"
                "@njit(cache=True)\ndef run(x):\n    return gain(x) + 1.0\n")
DRIVER = """
import json, numba, sys
from app.caller import run
result = run(3.0)
import app.callee
print(json.dumps({"result": result, "hits": sum(run.stats.cache_hits.values()),
                  "misses": sum(run.stats.cache_misses.values()), "cache_dir": numba.config.CACHE_DIR,
                  "callee_file": app.callee.__file__, "sim_file": sys.modules.get("sim").__file__
                  if "sim" in sys.modules else None}))
"""


def _project(root: Path, callee: str, caller: str, with_sim: bool) -> Path:
    (root / "app").mkdir(parents=True)
    (root / "app" / "__init__.py").write_text("")
    (root / "app" / "callee.py").write_text(callee.format(factor=2.0))
    (root / "app" / "caller.py").write_text(caller)
    if with_sim:
        (root / "sim").mkdir()
        (root / "sim" / "__init__.py").write_text("")
        for name in ("kernel.py", "compile_cache.py"):
            shutil.copy(REPO / "sim" / name, root / "sim" / name)
    return root


def _edit_callee(root: Path, callee: str, factor: float) -> None:
    path = root / "app" / "callee.py"
    stat = path.stat()
    path.write_text(callee.format(factor=factor))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # a new mtime on any filesystem


def _start(root: Path, env_cache: dict[str, str]) -> dict:
    """One fresh process on ``root``: the caller's result and its cache statistics."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("NUMBA_") and k != compile_cache.BASE_ENV and k != "PYTHONPATH"}
    env.update(env_cache, PYTHONPATH=str(root), PYTHONDONTWRITEBYTECODE="1")
    out = subprocess.run([sys.executable, "-c", DRIVER], cwd=root, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert Path(report["callee_file"]).resolve().is_relative_to(root.resolve())  # the temp project, not ours
    return report


@pytest.mark.slow
def test_plain_numba_cache_keeps_the_old_callee(tmp_path):
    """The failure this module exists for: with numba's own cache, the caller's file is unchanged, so
    the next start loads the caller with the old callee compiled in."""
    root = _project(tmp_path / "plain", PLAIN_CALLEE, PLAIN_CALLER, with_sim=False)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "plain-cache")}
    assert _start(root, env)["result"] == 7.0
    _edit_callee(root, PLAIN_CALLEE, 3.0)
    stale = _start(root, env)
    assert stale["result"] == 7.0 and stale["hits"] == 1, (
        "numba now invalidates a caller when a callee in another file changes: sim.compile_cache "
        "may no longer be needed")


@pytest.mark.slow
def test_edited_callee_recompiles_the_caller_and_unchanged_sources_load(tmp_path):
    root = _project(tmp_path / "proj", PROJECT_CALLEE, PROJECT_CALLER, with_sim=True)
    base = tmp_path / "cache"
    first = _start(root, {"NUMBA_CACHE_DIR": str(base)})
    assert first["result"] == 7.0 and first["misses"] == 1 and first["hits"] == 0
    folder = Path(first["cache_dir"])
    assert folder.parent == base and re.fullmatch(r"gustguard-[0-9a-f]{16}", folder.name)
    assert list(folder.rglob("*.nbi")), "nothing cached in the user's NUMBA_CACHE_DIR"

    # unchanged sources, started the way a child of a configured process is (its NUMBA_CACHE_DIR is
    # the hash folder, with the base beside it): loaded from the cache, same folder
    again = _start(root, {"NUMBA_CACHE_DIR": str(folder), compile_cache.BASE_ENV: str(base)})
    assert again["result"] == 7.0 and again["hits"] == 1 and again["misses"] == 0
    assert Path(again["cache_dir"]) == folder

    _edit_callee(root, PROJECT_CALLEE, 3.0)
    edited = _start(root, {"NUMBA_CACHE_DIR": str(base)})
    assert edited["result"] == 10.0 and edited["misses"] == 1
    assert Path(edited["cache_dir"]) != folder and Path(edited["cache_dir"]).parent == base


def _hash_folder(base: Path, n: int, age_s: float) -> Path:
    p = base / f"gustguard-{n:016x}"
    (p / "sub").mkdir(parents=True)
    t = time.time() - age_s
    for q in (p / "sub", p):
        os.utime(q, (t, t))
    return p


def test_prune_keeps_the_newest_hash_folders_and_nothing_else_is_touched(tmp_path):
    olds = [_hash_folder(tmp_path, n, 86400.0 * (n + 1)) for n in range(5)]  # used 1..5 days ago
    foreign = tmp_path / "someone-else"
    foreign.mkdir()
    current = tmp_path / "gustguard-ffffffffffffffff"
    current.mkdir()
    removed = compile_cache.prune(tmp_path, current, keep_n=3)
    assert sorted(removed) == sorted(olds[2:])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([olds[0].name, olds[1].name, current.name,
                                                                 foreign.name])


def test_prune_spares_a_folder_used_in_the_last_hour(tmp_path):
    """A long run started from older sources may still be writing into its folder."""
    recent = _hash_folder(tmp_path, 1, 600.0)
    idle = _hash_folder(tmp_path, 2, 7200.0)
    written_now = _hash_folder(tmp_path, 3, 86400.0)
    os.utime(written_now / "sub")  # numba just saved a function there
    current = tmp_path / "gustguard-ffffffffffffffff"
    current.mkdir()
    assert compile_cache.prune(tmp_path, current, keep_n=1) == [idle]
    assert recent.is_dir() and written_now.is_dir()


def test_the_hash_covers_the_kernels_their_callers_and_the_constants_they_import():
    files = {p.relative_to(REPO).as_posix() for p in compile_cache.compiled_sources()}
    for path in ("app/control/kernels/tick.py", "app/control/kernels/tick_lanes.py", "app/headless/hover_loop.py",
                 "app/headless/lanes_loop.py", "app/survey/mission_loop.py", "sim/rigid_body.py", "sim/kernel.py",
                 "app/control/kernels/layout.py", "sim/airframe.py", "app/metrics.py", "sim/wind_series.py"):
        assert path in files
    assert "app/server.py" not in files  # plain Python: editing it keeps the cache


CACHED_MODULES = ("app.metrics", "app.headless.hover_loop", "app.headless.lanes_loop", "app.survey.mission_loop",
                  "app.survey.segment_profile", "app.control.kernels.tick", "app.control.kernels.tick_lanes",
                  "sim.wind_series", "sim.rigid_body", "sim.sensors", "sim.dryden", "sim.sines", "sim.lane_math")


def test_every_cached_function_of_the_packages_is_cached_in_the_hash_folder():
    """A module that decorated with ``cache=True`` before ``sim.kernel`` set the folder would cache
    beside its source, under numba's own per-file rule."""
    import importlib

    from numba.core.dispatcher import Dispatcher

    import sim.kernel

    assert sim.kernel.CACHE_DIR is not None
    checked = 0
    for name in CACHED_MODULES:
        for obj in vars(importlib.import_module(name)).values():
            if isinstance(obj, Dispatcher) and obj.__module__ == name and obj._cache.cache_path is not None:
                assert Path(obj._cache.cache_path).is_relative_to(sim.kernel.CACHE_DIR), (name, obj)
                checked += 1
    assert checked >= len(CACHED_MODULES)
