"""Leave the console command without the interpreter's teardown, once its work is done.

Tearing down torch, open3d, onnxruntime and the rest (their finalisers and C++ static
destructors) took ~0.8 s of a cold `run` on two cores. ``arm(status)`` makes the handler below
exit the process with ``status`` instead. It is an atexit handler registered when this module is
imported, first thing in cli/__init__.py, before the verbs import anything: atexit runs handlers
last-registered first, so by the time it runs, non-daemon threads are joined (threading's own
shutdown comes before atexit) and every handler the run's modules registered (logging, rerun,
multiprocessing, tempfile's finalisers) has run; it flushes stdout and stderr and leaves. Unarmed
(main() in a test or a notebook, or a command that raised) it does nothing and Python exits as
always.
"""

from __future__ import annotations

import atexit
import os
import sys

_status: int | None = None


def arm(status: int) -> None:
    global _status
    _status = int(status)


def _leave_now() -> None:
    if _status is None:
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`| head`): nothing more can reach it
            pass
    os._exit(_status)


atexit.register(_leave_now)
