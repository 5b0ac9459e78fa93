"""Spawned worker processes for survey runs (``pool_map``), and the signal handling that lets a
Ctrl-C end them cleanly: the workers leave Ctrl-C to the parent, which terminates them."""
from __future__ import annotations

from contextlib import contextmanager

__all__ = ["pool_map"]


def _init_worker(sfm: bool) -> None:
    """Pool workers leave Ctrl-C to the parent, which terminates them (SIGTERM) without a word from them.

    A worker is born with SIGINT and SIGTERM blocked (``_sigint_held``), and so is every thread its
    imports start (numpy's OpenBLAS threads keep both blocked for good). A Ctrl-C during its start-up
    stays pending instead of raising KeyboardInterrupt; SIG_IGN discards it (POSIX: setting a pending
    signal to SIG_IGN drops it), and only then is SIGINT unblocked. pycolmap's import installs glog's
    failure-signal handler, SIGTERM among its signals, which prints a native stack trace to the
    survey's stderr when the pool is terminated during the SfM: for an SfM run it is imported here,
    SIGTERM gets its default action back (a crash still gets glog's report), and only then does this
    thread take SIGTERM. A SIGTERM sent meanwhile waits; it could not land in an OpenBLAS thread and
    meet glog's handler there (CI saw that once with SIGTERM blocked in this thread alone)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if sfm:
        try:
            import pycolmap  # noqa: F401  (installs glog's handlers)
        except ImportError:
            pass
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})


@contextmanager
def _sigint_held():
    """While the pool's workers are spawned: they are born with SIGINT and SIGTERM blocked (until
    ``_init_worker``), and a Ctrl-C to this process is noted and raised on leaving, once the pool exists
    and the caller can terminate it. A SIGTERM to this process meanwhile waits the few milliseconds.

    Blocked, not ignored: the block is per thread and the kernel may hand a Ctrl-C to any thread of
    this process that does not block it (OpenBLAS's, the pool's own); were SIGINT ignored meanwhile,
    that Ctrl-C would be gone. The spawned workers inherit the calling thread's mask across fork and
    exec and keep it until ``_init_worker``. The handler that notes it is a Python one, as is the
    default, so the C-level handler stays in place throughout. The resource tracker is started first:
    on CPython 3.11, as here, its start unblocks SIGINT in the calling thread (cpython gh-110844, fixed by
    gh-127586), which would let the workers be born open to a Ctrl-C."""
    import signal
    import threading
    from multiprocessing import resource_tracker
    try:
        resource_tracker.ensure_running()
    except (OSError, RuntimeError, ImportError):
        pass                                # then the pool cannot start either (_start_pool)
    noted: list[int] = []
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        handler = None
        if threading.current_thread() is threading.main_thread() and callable(signal.getsignal(signal.SIGINT)):
            handler = signal.signal(signal.SIGINT, lambda signum, _frame: noted.append(signum))
        try:
            yield
        finally:
            if handler is not None:
                signal.signal(signal.SIGINT, handler)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    if noted:
        signal.raise_signal(signal.SIGINT)  # to the handler back in place (KeyboardInterrupt)


def _start_pool(processes: int, sfm: bool):
    """A pool of spawned worker processes, or None where this machine cannot start subprocesses."""
    import multiprocessing as mp
    try:
        return mp.get_context("spawn").Pool(processes, initializer=_init_worker, initargs=(sfm,))
    except (OSError, RuntimeError, ImportError):
        return None


def pool_map(processes: int, sfm: bool, fn, items: list, on_each=None) -> list | None:
    """``[fn(x) for x in items]`` on ``processes`` spawned workers (``_start_pool``), or None where no pool
    can start. ``on_each(i, result)``: called in this process as each item finishes (any order; the list
    returned is in order). A Ctrl-C (the workers ignore it) or a worker's error terminates the workers."""
    pool = None
    try:
        with _sigint_held():        # a Ctrl-C while the workers start is raised here, on leaving
            pool = _start_pool(processes, sfm=sfm)
        if pool is None:
            return None
        if on_each is None:
            out = pool.map(fn, items)
        else:
            out = [None] * len(items)
            for i, result in pool.imap_unordered(_indexed, [(fn, i, x) for i, x in enumerate(items)], chunksize=1):
                out[i] = result
                on_each(i, result)
        pool.close()
        return out
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    finally:
        if pool is not None:
            pool.join()


def _indexed(item):
    fn, i, x = item
    return i, fn(x)
