"""FastAPI dependencies for what a route needs of the flight source.

``needs(cap, action)`` is a dependency that hands the route the live source typed as the
capability's Protocol (resolved once, when the source was installed in the SourceHolder:
app/live/capabilities.py), or answers 409 before the request body is looked at, with one line
saying why: ``this source cannot arm, change mode, take off or land: it is the built-in simulator;
only a MAVLink vehicle can (serve --source mavlink)``. ``live_only`` actions are refused too while a
replay is shown (it is read-only).
"""
from __future__ import annotations

from typing import Callable

from fastapi import Request

from app.live.capabilities import Capability, T
from app.live.holder import SourceHolder


def holder(request: Request) -> SourceHolder:
    """The app's SourceHolder (set once in app/server.py)."""
    return request.app.state.source


def needs(cap: Capability[T], action: str, live_only: bool = True) -> Callable[[Request], T]:
    """A dependency giving the live source as ``cap``'s Protocol; 409 (NotSupported) when it cannot ``action``."""
    def dependency(request: Request) -> T:
        return holder(request).need(cap, action, live_only)
    dependency.__name__ = f"needs_{cap.name}"
    return dependency
