"""Numeric input limits, declared once, and the two front ends built from them.

A ``Limit`` is one number an operator may give — its name, unit, range, and optionally a
second unit to quote it in (wind in km/h, for the page's km/h form). The same object makes

* the **API** field: ``Limit.field()`` is a pydantic type that refuses bools, strings,
  NaN/±Infinity and out-of-range values with a message that starts with the field's name and
  gives the figure in the caller's unit, e.g. ``speed_m_s: 30 m/s is above the limit 25 m/s
  (90 km/h)``; the OpenAPI document carries the range (``ge``/``le``/``gt``/``lt``);
* the **CLI** option: ``Limit.arg_type()`` (argparse ``type=``) refuses the same values with the
  same reason, which argparse prints as one line (``argument --wind-speed: 500 m/s is above the
  limit 25 m/s (90 km/h)``) with exit status 2;
* the plain check: ``Limit.check(value)`` → float or ValueError (dataclass ``__post_init__``).

``param_arg_type(spec)`` does the CLI side for a gain of the parameter spec
(``app/control/params.py``), whose ``ParamSpec.check`` is that spec's one check.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Annotated, Any, Callable, Optional

from pydantic import BeforeValidator, Field
from pydantic_core import PydanticCustomError


def _g(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True)
class Limit:
    """One numeric input: ``name`` (the API field / the reason's prefix), ``unit`` (as the
    caller gives it), range ``min``..``max`` (None: unbounded on that side; exclusive with
    ``min_exclusive``/``max_exclusive``), whole numbers only with ``integer``, and ``also``
    = (unit, factor) to quote a figure in a second unit too (``("km/h", 3.6)``)."""

    name: str
    unit: str
    min: Optional[float] = None
    max: Optional[float] = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    integer: bool = False
    also: Optional[tuple[str, float]] = None
    description: str = ""

    def show(self, value: float) -> str:
        """``30 m/s``, or with ``also`` ``25 m/s (90 km/h)``."""
        text = f"{_g(value)} {self.unit}".rstrip()
        if self.also is not None and value != 0:
            unit, factor = self.also
            text += f" ({_g(round(value * factor, 6))} {unit})"
        return text

    def problem(self, value: Any) -> Optional[str]:
        """Why ``value`` is refused, without the name (None: it is fine)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"expected a number, got {type(value).__name__} {value!r}"
        v = float(value)
        if not math.isfinite(v):
            return f"must be a finite number, got {value!r}"
        if self.integer and v != round(v):
            return f"must be a whole number, got {_g(v)}"
        num = f"{_g(v)} {self.unit}".rstrip()
        if self.min is not None and (v <= self.min if self.min_exclusive else v < self.min):
            return f"{num} is {'at or ' if self.min_exclusive and v == self.min else ''}below the " \
                   f"{'exclusive ' if self.min_exclusive else ''}limit {self.show(self.min)}"
        if self.max is not None and (v >= self.max if self.max_exclusive else v > self.max):
            return f"{num} is {'at or ' if self.max_exclusive and v == self.max else ''}above the " \
                   f"{'exclusive ' if self.max_exclusive else ''}limit {self.show(self.max)}"
        return None

    def check(self, value: Any) -> float:
        """``value`` as a float, or ValueError ``"<name>: <why>"``."""
        why = self.problem(value)
        if why is not None:
            raise ValueError(f"{self.name}: {why}")
        return float(value)

    # -- the API side ---------------------------------------------------------------------
    def _validate(self, value: Any) -> float:
        why = self.problem(value)
        if why is not None:
            raise PydanticCustomError("value_error", "{field}: {why}", {"field": self.name, "why": why})
        return float(value)

    def field(self) -> Any:
        """A pydantic field type: ``speed_m_s: WIND_SPEED.field() = Field(description=…)``."""
        bounds: dict[str, float] = {}
        if self.min is not None:
            bounds["gt" if self.min_exclusive else "ge"] = self.min
        if self.max is not None:
            bounds["lt" if self.max_exclusive else "le"] = self.max
        kind = int if self.integer else float
        return Annotated[kind, Field(allow_inf_nan=False, **bounds), BeforeValidator(self._validate)]

    # -- the CLI side ---------------------------------------------------------------------
    def arg_type(self) -> Callable[[str], float]:
        """An argparse ``type=``: the option's text → a checked number (int with ``integer``)."""
        def parse(text: str) -> float:
            value = _parse_number(text)
            why = self.problem(value)
            if why is not None:
                raise argparse.ArgumentTypeError(why)
            return int(value) if self.integer else value
        parse.__name__ = self.name  # argparse names the type in some messages
        return parse


def _parse_number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def param_arg_type(spec) -> Callable[[str], float]:
    """An argparse ``type=`` for a gain of the parameter spec (its ``check`` decides)."""
    def parse(text: str) -> float:
        try:
            return spec.check(_parse_number(text))
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = spec.name
    return parse


def checked_arg_type(check: Callable[[str], Any], name: str) -> Callable[[str], Any]:
    """An argparse ``type=`` from any check that takes the option's text and raises ValueError
    (e.g. a MAVLink connection string)."""
    def parse(text: str) -> Any:
        try:
            return check(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = name
    return parse


# -- limits shared by several inputs -------------------------------------------------------------
PORT = Limit("port", "", 1, 65535, integer=True, description="TCP/UDP port")
SEED = Limit("seed", "", 0, 2**32 - 1, integer=True, description="seed of everything random")
# fly/survey --seeds N (seeds S..S+N-1 from --seed S) and their --workers
PAIRED_SEEDS = Limit("seeds", "", 1, 1000, integer=True, description="seeds S..S+N-1 from --seed S")
