"""What every benchmark records beside its numbers: the machine and the command.

The implementation lives in the package (ovgrasp_studio/bench/machine.py) so that
`ovgrasp-studio bench` records the same fields; the scripts here import it from there.
"""

from __future__ import annotations

from pathlib import Path

from ovgrasp_studio.bench.machine import command_line, machine_info

RESULTS = Path(__file__).resolve().parent / "results"

__all__ = ["RESULTS", "command_line", "machine_info"]
