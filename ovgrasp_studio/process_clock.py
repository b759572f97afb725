"""How long this process has existed: the clock a user's stopwatch starts with the command.

A cold ``run`` spends seconds before the package's first line executes (the interpreter, its
site packages); ``time.perf_counter`` at import time misses that, the kernel's record does not.
"""

from __future__ import annotations

import os


def age_ms() -> float | None:
    """Milliseconds since this process started (Linux /proc; None where it cannot be read)."""
    try:
        with open("/proc/self/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()     # the name in (...) may hold spaces
        with open("/proc/uptime", "rb") as f:
            uptime_s = float(f.read().split()[0])
        started_s = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22 of stat(5), after pid and name
    except (OSError, ValueError, IndexError):
        return None
    return round(max(0.0, uptime_s - started_s) * 1e3, 1)

