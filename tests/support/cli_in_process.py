"""``gustguard ARGS`` run in the test's own process, for CLI tests that check a command's answer
and need no fresh interpreter: the session's compiled code is already loaded, so a command costs
its work and not an interpreter start plus the product's imports (~2-5 s on a busy machine). Tests
of what only a process shows (exit by signal, Ctrl-C, the entry point itself) keep a subprocess."""
from __future__ import annotations

import subprocess


def run_cli(capsys, *args: str) -> subprocess.CompletedProcess:
    """``app.cli.main.main(args)`` with stdout and stderr captured through pytest's ``capsys``;
    argparse's refusals (SystemExit) give their exit code like the process would."""
    from app.cli.main import main

    capsys.readouterr()
    try:
        rc = main(list(args))
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["gustguard", *args], rc, out, err)
