"""Loss-curve figure of a training run (for the docs and the dataset/model cards)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ovgrasp_studio.atomic import write_bytes
from ovgrasp_studio.errors import InvalidInputError


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first points average what exists so far)."""
    values = np.asarray(values, np.float64)
    csum = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (csum[idx] - csum[lo]) / (idx - lo)


def save_loss_curve(history: dict[str, np.ndarray], path, title: str = "training loss",
                    keys: tuple[str, ...] | None = None, window: int = 50) -> Path:
    """PNG of the per-step losses in ``history`` (raw, faint; smoothed, solid) on a log axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = keys or tuple(k for k in history if k.startswith("loss"))
    if not keys or any(k not in history or len(history[k]) == 0 for k in keys):
        raise InvalidInputError(f"history has no usable series among {keys}", "pass TrainResult.history")
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for key in keys:
        y = np.asarray(history[key], np.float64)
        steps = np.arange(1, len(y) + 1)
        (line,) = ax.plot(steps, smooth(y, window), label=key)
        ax.plot(steps, y, color=line.get_color(), alpha=0.2, linewidth=0.6)
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_yscale("log")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    path = Path(path)
    write_bytes(path, buf.getvalue())
    return path
