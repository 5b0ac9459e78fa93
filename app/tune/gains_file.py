"""Gains files: a set of gains (and the compensated runs' observer) that ``fly``, ``sweep`` and ``survey``
read with ``--gains FILE`` and ``gustguard tune`` writes.

The format (JSON, one object)::

    {"format": "gustguard-gains/1",
     "gains": {NAME: VALUE, ...},                          # every run (optional)
     "pid": {"gains": {NAME: VALUE, ...}},                 # the PID baseline runs only (optional)
     "compensated": {"observer": KIND, "gains": {...}},    # the compensated runs only (optional)
     "tuned_for": {...}, "achieved": {...}}                # what tune searched for and reached (optional)

NAME is a parameter of the spec (``app/control/params.py``) other than the two switches ``comp_en``
and ``comp_pos`` (the command's ``--compensation`` and ``--position-compensation`` set those per run);
a VALUE must lie in the operator's range, as the dashboard would accept it. KIND is a registered
observer (``app.control.observer_registry.OBSERVERS``). Any problem is a ValueError of one line that
names the file and what is wrong.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from app.control.params import SPEC_BY_NAME

FORMAT = "gustguard-gains/1"
PER_RUN_SWITCHES = ("comp_en", "comp_pos")
Changes = tuple[tuple[str, float], ...]


def check_changes(changes: Mapping[str, object], where: str) -> Changes:
    """``changes`` as a sorted tuple of (name, value), each checked against the operator's range;
    ValueError naming ``where`` and the first problem."""
    if not isinstance(changes, Mapping):
        raise ValueError(f"{where}: expected an object of NAME: VALUE, got {type(changes).__name__}")
    out = []
    for name, value in changes.items():
        spec = SPEC_BY_NAME.get(name)
        if spec is None:
            raise ValueError(f"{where}: unknown gain {name!r} (known: {', '.join(SPEC_BY_NAME)})")
        if name in PER_RUN_SWITCHES:
            raise ValueError(f"{where}: {name} is set per run by the command (--compensation, "
                             f"--position-compensation), not by a gains file")
        try:
            out.append((name, spec.check(value)))
        except ValueError as exc:  # "name: 99 outside [..] unit"
            raise ValueError(f"{where}: {exc}") from None
    return tuple(sorted(out))


@dataclass(frozen=True)
class GainSet:
    """Gain changes from a gains file and ``--gain`` options: for every run, for the PID baseline
    runs only, for the compensated runs only, and the compensated runs' observer (None: the
    command's ``--observer``)."""

    every_run: Changes = ()
    pid: Changes = ()
    compensated: Changes = ()
    observer: str | None = None

    def for_run(self, compensation: bool) -> dict[str, float]:
        """The changes one run applies (its section, then the every-run ones over it)."""
        return {**dict(self.compensated if compensation else self.pid), **dict(self.every_run)}

    def with_every_run(self, extra: Changes) -> "GainSet":
        return GainSet(tuple(sorted({**dict(self.every_run), **dict(extra)}.items())), self.pid, self.compensated,
                       self.observer)

    @property
    def empty(self) -> bool:
        return not (self.every_run or self.pid or self.compensated or self.observer)


def parse_gains_document(doc: object, where: str) -> tuple[GainSet, dict]:
    """(the GainSet, the document's ``tuned_for``/``achieved`` metadata) of a parsed gains file."""
    from app.control.observer_registry import OBSERVERS

    if not isinstance(doc, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(doc).__name__}")
    fmt = doc.get("format", FORMAT)
    if fmt != FORMAT:
        raise ValueError(f"{where}: format {fmt!r} is not {FORMAT!r}")
    known = {"format", "gains", "pid", "compensated", "tuned_for", "achieved", "note"}
    extra = sorted(set(doc) - known)
    if extra:
        raise ValueError(f"{where}: unknown key {extra[0]!r} (known: {', '.join(sorted(known))})")
    every = check_changes(doc.get("gains", {}), f"{where}: gains")
    sections = {}
    observer = None
    for key in ("pid", "compensated"):
        sec = doc.get(key, {})
        if not isinstance(sec, dict):
            raise ValueError(f"{where}: {key}: expected an object, got {type(sec).__name__}")
        allowed = {"gains", "observer"} if key == "compensated" else {"gains"}
        bad = sorted(set(sec) - allowed)
        if bad:
            raise ValueError(f"{where}: {key}: unknown key {bad[0]!r} (known: {', '.join(sorted(allowed))})")
        sections[key] = check_changes(sec.get("gains", {}), f"{where}: {key}.gains")
        if key == "compensated" and "observer" in sec:
            observer = sec["observer"]
            if observer not in OBSERVERS:
                raise ValueError(f"{where}: compensated.observer: unknown {observer!r} "
                                 f"(choose from {', '.join(OBSERVERS)})")
    meta = {k: doc[k] for k in ("tuned_for", "achieved", "note") if k in doc}
    return GainSet(every, sections["pid"], sections["compensated"], observer), meta


def read_gains_file(path: str | Path) -> tuple[GainSet, dict]:
    """Read and check a gains file; ValueError of one line when it cannot be read or is wrong."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"--gains {p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"--gains {p}: cannot be read ({exc.__class__.__name__}: {exc})") from None
    try:
        doc = json.loads(text, parse_constant=lambda c: math.nan)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--gains {p}: not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    return parse_gains_document(doc, f"--gains {p}")


def gains_document(pid: Mapping[str, float] | None = None, compensated: Mapping[str, float] | None = None,
                   observer: str | None = None, tuned_for: dict | None = None, achieved: dict | None = None,
                   note: str | None = None) -> dict:
    """The JSON object of a gains file (checked as ``read_gains_file`` would check it)."""
    doc: dict = {"format": FORMAT}
    if pid is not None:
        doc["pid"] = {"gains": dict(pid)}
    if compensated is not None or observer is not None:
        doc["compensated"] = {}
        if observer is not None:
            doc["compensated"]["observer"] = observer
        if compensated is not None:
            doc["compensated"]["gains"] = dict(compensated)
    for key, value in (("tuned_for", tuned_for), ("achieved", achieved), ("note", note)):
        if value is not None:
            doc[key] = value
    parse_gains_document(doc, "gains file")
    return doc


def write_gains_file(path: str | Path, doc: dict) -> None:
    """Write ``doc`` (``gains_document``) atomically: a reader never sees half a file."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    tmp.replace(p)
