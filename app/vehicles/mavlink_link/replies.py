"""Callers waiting for the vehicle's replies (PARAM_VALUE by parameter id, COMMAND_ACK by
command): a caller ``expect``s a reply, sends its request and ``wait``s; the I/O thread
``resolve``s what arrives. One condition variable (the source's) guards them all."""
from __future__ import annotations

import collections
import threading
from typing import Hashable, Iterable


class Waiter:
    def __init__(self) -> None:
        self.value = None
        self.done = False


class Replies:
    """The waiters for one kind of reply, by key."""

    def __init__(self, cond: threading.Condition) -> None:
        self._cond = cond
        self._waiting: dict[Hashable, list[Waiter]] = collections.defaultdict(list)

    def expect(self, key: Hashable) -> Waiter:
        w = Waiter()
        with self._cond:
            self._waiting[key].append(w)
        return w

    def forget(self, key: Hashable, w: Waiter) -> None:
        with self._cond:
            if w in self._waiting[key]:
                self._waiting[key].remove(w)

    def wait(self, waiters: Iterable[Waiter], timeout_s: float) -> bool:
        """True once every one of ``waiters`` has its reply; False after ``timeout_s``."""
        with self._cond:
            self._cond.wait_for(lambda: all(w.done for w in waiters), timeout=timeout_s)
            return all(w.done for w in waiters)

    def resolve(self, key: Hashable, value) -> None:
        """(I/O thread) A reply arrived: every waiter for ``key`` has it."""
        with self._cond:
            for w in self._waiting.get(key, ()):
                w.value, w.done = value, True
            self._cond.notify_all()
