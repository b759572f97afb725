"""Where things live on disk. Environment variables override every default."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
ASSETS_DIR = PACKAGE_DIR / "assets"          # small committed files: trained weights, calibration


def cache_dir() -> Path:
    """Derived, rebuildable data (convex hulls, SAM weights): $OVGRASP_CACHE or ~/.cache/ovgrasp-studio."""
    path = Path(os.environ.get("OVGRASP_CACHE", Path.home() / ".cache" / "ovgrasp-studio"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def sessions_dir() -> Path:
    """The session store root: $OVGRASP_SESSIONS or ./sessions."""
    return Path(os.environ.get("OVGRASP_SESSIONS", "sessions")).resolve()
