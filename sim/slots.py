"""Named slots of a flat float64 array, declared once as an ordered table of (name, size).

A kernel array (a state vector, a parameter vector, a record row) is described by a ``Layout``:
each ``slot`` call appends a field of ``size`` slots after the last one and returns its offset,
which the module binds to a constant of the same name::

    BODY = Layout("rigid-body state")
    B_POS = BODY.slot("B_POS", 3)   # 0
    B_QUAT = BODY.slot("B_QUAT", 4)  # 3
    N_STATE = BODY.size              # 7

The offsets are derived (nobody writes a number), the fields never overlap and leave no slot
unnamed, and the constants stay ordinary module-level ints, which numba folds into the compiled
code. ``parts`` names a field's components (``B_PN, B_PE, B_PD = BODY.parts("B_POS")``);
``record`` says that a field holds one row of another layout (its slots are named by that
layout's names: ``x[X_GOOD + M_VN]``); ``span`` names a run of fields as one (a bank of records).
Two layouts may describe the same slots (a union: INDI reads an observer's slots its own way).
``tests/control/test_kernel_layout.py`` checks every module constant against its table.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Field:
    """One named run of slots: ``offset`` .. ``offset + size - 1``."""

    name: str
    offset: int
    size: int
    parts: tuple[str, ...] = ()
    record: Layout | None = None

    @property
    def end(self) -> int:
        return self.offset + self.size


class Layout:
    """An ordered table of fields over one flat array; see the module docstring."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._fields: list[Field] = []
        self._size = 0
        self._spans: dict[str, tuple[int, int]] = {}

    def slot(self, name: str, size: int | None = None, parts: tuple[str, ...] = (),
             record: Layout | None = None) -> int:
        """Append a field of ``size`` slots (default: ``record.size``, ``len(parts)`` or 1); its offset."""
        implied = record.size if record is not None else (len(parts) if parts else None)
        if size is None:
            size = 1 if implied is None else implied
        if not isinstance(size, int) or size < 1:
            raise ValueError(f"{self.name}: field {name} needs a whole number of slots >= 1, got {size!r}")
        if implied is not None and implied != size:
            raise ValueError(f"{self.name}: field {name} has {size} slots but its record or part names {implied}")
        taken = {f.name for f in self._fields} | {p for f in self._fields for p in f.parts} | set(self._spans)
        for n in (name, *parts):
            if n in taken:
                raise ValueError(f"{self.name}: {n} is named twice")
        offset = self._size
        self._fields.append(Field(name, offset, size, tuple(parts), record))
        self._size += size
        return offset

    def slots(self, *names: str) -> tuple[int, ...]:
        """Append one-slot fields ``names``, in order; their offsets."""
        return tuple(self.slot(n) for n in names)

    def span(self, name: str, first: str, last: str) -> int:
        """Name the run of fields ``first`` .. ``last`` (already declared, in order) as one: a bank of
        records (three axis observers) addressed from its start; its offset."""
        names = [f.name for f in self._fields]
        i, j = names.index(first), names.index(last)
        if j < i or name in self._spans or name in names:
            raise ValueError(f"{self.name}: span {name} from {first} to {last} is not a new run of fields")
        self._spans[name] = (self._fields[i].offset, self._fields[j].end - self._fields[i].offset)
        return self._fields[i].offset

    def parts(self, name: str) -> tuple[int, ...]:
        """The offsets of a field's named components, in order."""
        f = self.field(name)
        if not f.parts:
            raise KeyError(f"{self.name}: field {name} has no named parts")
        return tuple(range(f.offset, f.end))

    def field(self, name: str) -> Field:
        for f in self._fields:
            if f.name == name:
                return f
        raise KeyError(f"{self.name} has no field {name}")

    @property
    def fields(self) -> tuple[Field, ...]:
        return tuple(self._fields)

    @property
    def size(self) -> int:
        return self._size

    def constants(self) -> dict[str, int]:
        """Every name this layout defines (fields and their parts) -> its offset."""
        out: dict[str, int] = {}
        for f in self._fields:
            out[f.name] = f.offset
            for i, p in enumerate(f.parts):
                out[p] = f.offset + i
        out.update((name, offset) for name, (offset, _) in self._spans.items())
        return out

    def sizes(self) -> dict[str, int]:
        """Every name -> how many slots from it belong to it (a part: 1)."""
        out: dict[str, int] = {}
        for f in self._fields:
            out[f.name] = f.size
            out.update((p, 1) for p in f.parts)
        out.update((name, size) for name, (_, size) in self._spans.items())
        return out

    def covered(self) -> list[int]:
        """How many fields hold each slot 0 .. size − 1 (1 everywhere in a sound layout)."""
        count = [0] * self._size
        for f in self._fields:
            for i in range(f.offset, f.end):
                count[i] += 1
        return count

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {len(self._fields)} fields, {self._size} slots)"
