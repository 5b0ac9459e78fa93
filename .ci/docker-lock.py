"""Write .ci/docker-constraints.txt: the exact versions of gustguard's runtime dependencies (and of
everything they pull in), taken from an environment where the tests pass, for the image's pip
install (`pip install -c .ci/docker-constraints.txt ...`). Re-run it after changing a dependency:

    /path/to/venv/bin/python .ci/docker-lock.py

It walks the installed distributions' metadata from pyproject.toml's [project] dependencies
(extras included, markers evaluated for Linux / this Python), so test-only packages stay out.
"""
from __future__ import annotations

import sys
import tomllib
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / ".ci" / "docker-constraints.txt"
BUILD_TOOLS = {"setuptools": "80.9.0"}  # builds gustguard itself (--no-build-isolation); pyproject needs >= 68


def closure(roots: list[str]) -> dict[str, str]:
    pinned: dict[str, str] = {}
    todo = [(Requirement(r), "") for r in roots]
    seen: set[tuple[str, frozenset]] = set()
    while todo:
        req, extra = todo.pop()
        if req.marker is not None and not req.marker.evaluate({"extra": extra}):
            continue
        name = canonicalize_name(req.name)
        key = (name, frozenset(req.extras))
        if key in seen:
            continue
        seen.add(key)
        dist = metadata.distribution(req.name)
        pinned[name] = dist.version
        for sub in dist.requires or []:
            sub_req = Requirement(sub)
            for e in req.extras or {""}:
                todo.append((sub_req, e))
    return pinned


def main() -> int:
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    pinned = closure(deps)
    pinned.update(BUILD_TOOLS)
    lines = [f"{name}=={version}\n" for name, version in sorted(pinned.items())]
    OUT.write_text("# gustguard image: pinned runtime dependencies (written by .ci/docker-lock.py; do not edit by hand)\n"
                   f"# from Python {sys.version.split()[0]}\n" + "".join(lines))
    print(f"{OUT.relative_to(REPO)}: {len(lines)} packages")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
