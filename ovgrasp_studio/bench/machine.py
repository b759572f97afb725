"""What every benchmark records beside its numbers: the machine and the command that made them."""

from __future__ import annotations

import datetime as dt
import os
import platform
import sys
from pathlib import Path


def machine_info() -> dict:
    info = {
        "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "cpu": _cpu_model(),
        "load_average_1m": round(os.getloadavg()[0], 2),
    }
    try:
        import torch

        info["torch"] = torch.__version__
        info["torch_threads"] = torch.get_num_threads()
    except ImportError:
        pass
    return info


def command_line(argv: list[str] | None = None, prog: str | None = None) -> str:
    """The command as typed: ``prog`` replaces argv[0] (the CLI passes "ovgrasp-studio")."""
    argv = list(sys.argv if argv is None else argv)
    head = [prog] if prog else [".venv/bin/python", *argv[:1]]
    return " ".join([*head, *[a if " " not in a else repr(a) for a in argv[1:]]])


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"
