"""Pick MuJoCo's offscreen OpenGL backend before anything imports mujoco.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported. Unset, it falls back
to GLFW, which needs a display and fails on a headless machine; EGL works with the base
image's Mesa (facts.md), so it is the default. ``osmesa`` (software, needs libosmesa6) is
the fallback a user can choose by setting the variable themselves.
"""

from __future__ import annotations

import os
import sys

DEFAULT_BACKEND = "egl"
CONTEXT_HINT = (
    "install the OpenGL libraries with `apt-get install libegl1 libgl1-mesa-dri`, "
    "or use software rendering: `apt-get install libosmesa6` and set MUJOCO_GL=osmesa"
)


def context_hint() -> str:
    """What to do when no context could be made, given the backend mujoco picked."""
    if active_backend() in ("", "glfw", "enable", "enabled", "on", "true", "1"):
        return ("mujoco was imported with MUJOCO_GL unset or 'glfw', which needs a display: set MUJOCO_GL=egl "
                "in the environment, or import ovgrasp_studio.perception before anything imports mujoco; "
                "if EGL itself fails, " + CONTEXT_HINT)
    return CONTEXT_HINT


def ensure_backend() -> str:
    """Default ``MUJOCO_GL`` to egl when unset; return the backend mujoco will use."""
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", DEFAULT_BACKEND)
        return os.environ["MUJOCO_GL"]
    return active_backend()


def active_backend() -> str:
    """The backend the already-imported mujoco chose ('' means GLFW's default)."""
    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # older layouts keep the module at the top level
        from mujoco import gl_context  # type: ignore[no-redef]
    return getattr(gl_context, "_MUJOCO_GL", os.environ.get("MUJOCO_GL", ""))


ensure_backend()


def preload_llvm_users() -> None:
    """Import triton before the first EGL context exists.

    Mesa's EGL driver loads its own LLVM; importing triton (which torchvision, hence
    segment_anything and open_clip, pull in) after that segfaults the process. Loaded
    first, both coexist. Call this right before creating a MuJoCo renderer.
    """
    if "triton" in sys.modules:
        return
    try:
        import triton  # noqa: F401
    except ImportError:   # no triton: nothing to clash with
        pass
