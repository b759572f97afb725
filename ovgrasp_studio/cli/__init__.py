"""The `ovgrasp-studio` command: a thin layer over the Python API, one module per verb.

Every verb module has ``register(subparsers)``; its flags for config fields are made from the
dataclasses (cli/flags.py), so a field, its default and its help are written once. Every
command that prints results takes --json (one JSON document on stdout). Errors caused by
input or setup print `error:` and `hint:` lines on stderr and exit with status 2. Messages quote
inputs (paths, ids, names), so every line printed is escaped for the terminal (escape.py).
"""

from __future__ import annotations

import argparse
import sys

from ovgrasp_studio.cli import fast_exit  # first: its atexit handler must precede every one the verbs' imports register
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


def program() -> None:
    """The console command: main(), then exit without the interpreter's teardown (cli/fast_exit.py).
    Only the entry points call this; main() in-process (tests, notebooks) is unchanged."""
    status = main()                    # an exception (argparse's SystemExit too) exits as Python always does
    fast_exit.arm(status)
    sys.exit(status)
