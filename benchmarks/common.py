"""What every benchmark records beside its numbers: the machine and the command.

The implementation lives in the package (ovgrasp_studio/bench/machine.py) so that
`ovgrasp-studio bench` records the same fields; the scripts here import it from there.
"""

from __future__ import annotations

import json
from pathlib import Path

from ovgrasp_studio.atomic import write_json
from ovgrasp_studio.bench.machine import command_line, machine_info

RESULTS = Path(__file__).resolve().parent / "results"

__all__ = ["RESULTS", "command_line", "machine_info", "merge_json"]


def merge_json(path: Path, updates: dict) -> dict:
    """Write ``updates`` into the JSON object at ``path``, keeping the keys other scripts own
    (latency.json is written by bench_latency and bench_threads)."""
    current = json.loads(path.read_text()) if path.exists() else {}
    merged = current | updates
    write_json(path, merged)
    return merged
