"""The `ovgrasp-studio` command: a thin layer over the Python API, one module per verb.

Every verb module has ``register(subparsers)``; its flags for config fields are made from the
dataclasses (cli/flags.py), so a field, its default and its help are written once. Every
command that prints results takes --json (one JSON document on stdout). Errors caused by
input or setup print `error:` and `hint:` lines on stderr and exit with status 2. Messages quote
inputs (paths, ids, names), so every line printed is escaped for the terminal (escape.py).
"""

from __future__ import annotations

import argparse
import atexit
import os
import sys

from ovgrasp_studio.cli import (bench, datagen, demo, objects, observe, parse, record, report, rerank, run,
                                sessions, train, view)
from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.escape import for_terminal

VERBS = (objects, observe, sessions, demo, parse, run, rerank, datagen, train, report, bench, record, view)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ovgrasp-studio", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for verb in VERBS:
        verb.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except OvgraspError as exc:
        print(f"error: {for_terminal(exc.message)}", file=sys.stderr)
        if exc.hint:
            print(f"hint: {for_terminal(exc.hint)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; finished stages are kept (`run --resume` continues)", file=sys.stderr)
        return 130
    return 0


_exit_status = 1                       # until main() returns: an uncaught exception exits with 1


def program() -> None:
    """The console command: main(), then exit without the interpreter's teardown.

    Tearing down torch, open3d, onnxruntime and the rest takes ~0.6 s of a cold `run` on two
    cores (the modules' finalisers and C++ static destructors), while the work is done. The
    exit below is the last atexit handler (registered first, so it runs last): non-daemon
    threads are joined and every other atexit handler (rerun, logging, multiprocessing,
    tempfile's finalisers) has run when it flushes stdout and stderr and leaves with main's
    status. Only the entry points call this; main() in-process (tests, notebooks) is unchanged.
    """
    global _exit_status
    atexit.register(_leave_now)
    try:
        _exit_status = main()
    except SystemExit as stop:         # argparse: --help (0), a bad flag (2)
        _exit_status = stop.code if isinstance(stop.code, int) else int(stop.code is not None)
        raise
    sys.exit(_exit_status)


def _leave_now() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`| head`): nothing more can reach it
            pass
    os._exit(_exit_status)
