"""ovgrasp-studio: open-vocabulary 6-DoF grasping you can see into.

Layers (arrows point down; nothing low imports anything high):
lie ← objects/gripper ← perception/simulation ← generation/grounding ← ranking ← pipeline
← session ← recording/notebook/report/bench ← cli
"""

import os

# MuJoCo picks its GL backend when first imported, from whichever module imports it first;
# headless machines have no display, so default to EGL (facts: works with Debian's Mesa).
os.environ.setdefault("MUJOCO_GL", "egl")

# Before anything can import torch: OpenMP workers that sleep instead of spinning (threads.py).
from ovgrasp_studio import threads as _threads  # noqa: E402

_threads.apply()

__version__ = "0.1.0"
