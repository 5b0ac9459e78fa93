"""The ``gustguard`` console script: ``app.cli.main.main`` behind a guard that answers a Ctrl-C at any
moment with one line and exit status 130, as every command does. The CLI's modules (numpy, numba,
FastAPI, ...) take about a second to import, and a Ctrl-C then, or while the options are parsed, used
to end in a traceback and a process killed by SIGINT. So this module imports nothing of the app at
its top."""
from __future__ import annotations

import sys

INTERRUPTED = 130  # 128 + SIGINT, the shell's code for a command ended by Ctrl-C


def main(argv: list[str] | None = None) -> int:
    try:
        from app.cli.main import main as run

        return run(argv)
    except KeyboardInterrupt:  # before the command's own handling (app.cli.main.main) began
        print("gustguard: interrupted", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
