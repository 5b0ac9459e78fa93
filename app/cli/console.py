"""The ``gustguard`` console script: ``app.cli.main.main`` behind a guard that answers a Ctrl-C at any
moment with one line and exit status 130, as every command does. The CLI's modules (numpy, numba,
FastAPI, ...) take about a second to import, and a command imports more as it goes; so this module
imports nothing of the app at its top.

Why the guard's SIGINT handler does not simply raise KeyboardInterrupt: a signal handler runs
wherever the main thread happens to be, and inside an import that is not a safe place. A
KeyboardInterrupt raised in importlib's module-lock callback is swallowed ("Exception ignored in:
<function _get_module_lock.<locals>.cb>") and the command runs on to exit 0; one raised inside an
extension module's own start-up comes out as another error (numpy's C import of ``datetime``:
``ImportError: PyCapsule_Import could not import module "datetime"``); one raised in a ctypes callback
(llvmlite's, while numba compiles or loads its cache) is printed and dropped. So the handler only records
the signal when it lands inside such a frame and asks for it again a moment later
(``RETRY_S``), until it lands where raising is safe; there it raises KeyboardInterrupt, which the
command (or this guard) turns into one line and exit 130. An error that follows a recorded SIGINT
is reported as the interruption it is."""
from __future__ import annotations

import os
import signal
import sys
import threading

INTERRUPTED = 130  # 128 + SIGINT, the shell's code for a command ended by Ctrl-C
RETRY_S = 0.02  # a SIGINT deferred out of an import is delivered again this much later
_LLVMLITE_BINDING = os.path.join("llvmlite", "binding", "")  # its ctypes callbacks swallow exceptions


def _unsafe(frame) -> bool:
    """Whether an exception raised in the interrupted code could be lost: the import machinery
    (or code it runs), a finaliser (``__del__``; its exceptions are only printed), or llvmlite's
    binding layer, whose ctypes callbacks (numba's object cache notified while it compiles or loads)
    print and drop an exception ("Exception ignored on calling ctypes callback function")."""
    while frame is not None:
        code = frame.f_code
        if (code.co_filename.startswith("<frozen importlib") or code.co_name == "__del__"
                or _LLVMLITE_BINDING in code.co_filename):
            return True
        frame = frame.f_back
    return False


class InterruptGuard:
    """The SIGINT handler of the guard: records every SIGINT; raises KeyboardInterrupt only where
    it cannot be lost (``_unsafe``), re-delivering a deferred one every RETRY_S until then."""

    def __init__(self) -> None:
        self.received = 0
        self.deferred = 0
        self.active = True
        self._timer: threading.Timer | None = None

    def __call__(self, signum, frame) -> None:
        self.received += 1
        if _unsafe(frame):
            self.deferred += 1
            self._redeliver_later()
            return
        raise KeyboardInterrupt

    def _redeliver_later(self) -> None:
        if self._timer is not None and self._timer.is_alive():
            return  # one already on its way
        self._timer = threading.Timer(RETRY_S, self._redeliver)
        self._timer.daemon = True
        self._timer.start()

    def _redeliver(self) -> None:
        if self.active:
            os.kill(os.getpid(), signal.SIGINT)

    def close(self) -> None:
        self.active = False
        if self._timer is not None:
            self._timer.cancel()


def main(argv: list[str] | None = None) -> int:
    guard = InterruptGuard()
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.default_int_handler:  # an ignored SIGINT stays ignored
        signal.signal(signal.SIGINT, guard)
    try:
        from app.cli.early_health import answer_before_import  # the standard library only

        answer_before_import(sys.argv[1:] if argv is None else argv)  # `serve`: its port says "starting" now
        from app.cli.main import main as run

        return run(argv)
    except KeyboardInterrupt:  # before the command's own handling (app.cli.main.main) began
        print("gustguard: interrupted", file=sys.stderr)
        return INTERRUPTED
    except Exception:
        if not guard.received:
            raise
        print("gustguard: interrupted", file=sys.stderr)  # what a Ctrl-C became inside an import
        return INTERRUPTED
    finally:
        guard.close()
        if previous is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":
    sys.exit(main())
