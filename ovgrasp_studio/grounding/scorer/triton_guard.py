"""Keep triton from loading into a process that has already rendered with MuJoCo's EGL (Mesa).

Seen here: once Mesa's EGL driver (llvmpipe, with its own LLVM) is loaded by a MuJoCo render,
importing triton (its bundled LLVM) segfaults the process. torch imports triton lazily from
``torch._dynamo``, which ``torch.optim`` optimizers and open_clip pull in. Nothing here needs
triton (it only serves torch.compile on GPUs), so when mujoco is already imported and triton
is not, triton is marked unavailable: ``import triton`` then raises ImportError, which torch
handles as "no triton". Importing torch._dynamo *before* the first render also avoids it.
"""

from __future__ import annotations

import sys


def block_triton_after_mujoco() -> bool:
    """Mark triton unavailable if mujoco is loaded and triton is not; True when it did so."""
    if "mujoco" in sys.modules and "triton" not in sys.modules:
        sys.modules["triton"] = None          # import triton → ImportError (torch: has_triton_package() is False)
        return True
    return False
