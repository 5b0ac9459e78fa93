"""Shared by the lanes tests: a fixture counting each lanes group's ticks flown apart."""
from __future__ import annotations

import pytest

from app.headless import lanes_loop


@pytest.fixture
def ticks_apart(monkeypatch) -> list[int]:
    """Each lanes group's ticks that ran each flight's firmware on its own (fly_lanes' stats), in order."""
    apart: list[int] = []
    real = lanes_loop.fly_lanes

    def counted(*a):
        stats: dict = {}
        events = real(*a, stats=stats)
        apart.append(stats["ticks_apart"])
        return events

    monkeypatch.setattr(lanes_loop, "fly_lanes", counted)
    return apart
