"""The thread policy: how the compute libraries' thread pools behave on a shared CPU.

On a machine where another process keeps a core busy, OpenMP's default workers spin while
they wait for work and fight that process for its core: the generator's 25-step sampling
took 10.1 s instead of 0.2 s on two cores with one busy (../shared/facts.md, and
benchmarks/results/threads.json, which measures every stage idle and busy, old policy vs
this one, side by side). Workers that sleep while they wait do not fall off that cliff.

The policy, applied once by ``ovgrasp_studio/__init__.py`` (so before any entry point of the
package can import torch: the CLI, the notebook package, bench workers, benchmarks):

- ``OMP_WAIT_POLICY=PASSIVE`` (libgomp reads it once, when torch loads it), unless the user
  set ``OMP_WAIT_POLICY`` themselves: a user's own variable always wins;
- the thread count is left to the libraries (all cores this process may run on), or to
  ``OMP_NUM_THREADS`` where the user set it: with sleeping workers, two threads beside one
  busy core beat one thread (the benchmark's ``threads=1`` column);
- onnxruntime sessions never spin (``grounding/sam/onnx_backend.session_options``).

``OVGRASP_THREAD_POLICY=off`` keeps the libraries' own defaults (for measuring the old
behaviour; nothing else should need it). This module imports nothing heavy on purpose.
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

OFF_SWITCH = "OVGRASP_THREAD_POLICY"
WAIT_POLICY = "OMP_WAIT_POLICY"
PASSIVE = "PASSIVE"

# What apply() did in this process, for machine_info() and --json timings.
state: dict[str, object] = {}


def apply(environ: MutableMapping[str, str] | None = None) -> dict[str, object]:
    """Apply the policy to ``environ`` (default: this process's environment) and say what it did.

    Returns ``{"policy", "omp_wait_policy", "set_by", "torch_already_loaded"}``; a policy applied
    after torch was imported cannot reach libgomp any more, which the result says rather than hides.
    """
    env = os.environ if environ is None else environ
    late = "torch" in sys.modules
    if env.get(OFF_SWITCH, "").strip().lower() in ("off", "0", "false", "no"):
        result = {"policy": "off", "omp_wait_policy": env.get(WAIT_POLICY), "set_by": "library default"}
    elif WAIT_POLICY in env:
        result = {"policy": "on", "omp_wait_policy": env[WAIT_POLICY], "set_by": "user"}
    else:
        env[WAIT_POLICY] = PASSIVE
        result = {"policy": "on", "omp_wait_policy": PASSIVE, "set_by": "ovgrasp_studio"}
    result["torch_already_loaded"] = late
    if environ is None:
        state.clear()
        state.update(result)
    return result
