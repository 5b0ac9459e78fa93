"""Run a function in many threads at once (the clients of a concurrency test)."""
from __future__ import annotations

import threading
import time
from typing import Callable


def run_in_threads(target: Callable[[int], None], n: int, timeout_s: float = 120.0) -> float:
    """``target(k)`` for k in 0..n-1, each in its own thread, all started together; the wall time (s)
    until the last has ended."""
    threads = [threading.Thread(target=target, args=(k,)) for k in range(n)]
    t0 = time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout_s)
    return time.monotonic() - t0
