"""The ``gustguard`` console script: ``app.cli.main.main`` behind a guard that answers a Ctrl-C at any
moment with one line and exit status 130, as every command does. The CLI's modules (numpy, numba,
FastAPI, ...) take about a second to import, and a Ctrl-C then, or while the options are parsed, used
to end in a traceback and a process killed by SIGINT. So this module imports nothing of the app at
its top.

A Ctrl-C that lands inside an extension module's own start-up need not come out as a
KeyboardInterrupt: numpy's C import of ``datetime`` turns it into ``ImportError: PyCapsule_Import could
not import module "datetime"``. The guard therefore notes every SIGINT itself (then raises
KeyboardInterrupt as Python's own handler does) and reports any error that follows one as the
interruption it is."""
from __future__ import annotations

import signal
import sys

INTERRUPTED = 130  # 128 + SIGINT, the shell's code for a command ended by Ctrl-C


def main(argv: list[str] | None = None) -> int:
    interrupts: list[int] = []

    def note_and_interrupt(signum, frame):
        interrupts.append(signum)
        raise KeyboardInterrupt

    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.default_int_handler:  # an ignored SIGINT stays ignored
        signal.signal(signal.SIGINT, note_and_interrupt)
    try:
        from app.cli.early_health import answer_before_import  # the standard library only

        answer_before_import(sys.argv[1:] if argv is None else argv)  # `serve`: its port says "starting" now
        from app.cli.main import main as run

        return run(argv)
    except KeyboardInterrupt:  # before the command's own handling (app.cli.main.main) began
        print("gustguard: interrupted", file=sys.stderr)
        return INTERRUPTED
    except Exception:
        if not interrupts:
            raise
        print("gustguard: interrupted", file=sys.stderr)  # what a Ctrl-C became inside an import
        return INTERRUPTED
    finally:
        if previous is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":
    sys.exit(main())
