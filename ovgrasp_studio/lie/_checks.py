"""Shape and dtype checks shared by the numpy and torch Lie-group functions.

They raise InvalidInputError so that a wrong array reaching the math says
which argument was wrong and what shape it should have had.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


def as_float_array(x, name: str) -> np.ndarray:
    """``x`` as a numpy float array; float32 stays float32, everything else becomes float64."""
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise InvalidInputError(
            f"{name} is not an array: {exc}", "pass a numpy array or nested list of numbers"
        ) from exc
    if arr.dtype.kind not in "fiub":
        raise InvalidInputError(
            f"{name} has dtype {arr.dtype}, expected real numbers", "convert it with np.asarray(x, dtype=float)"
        )
    if arr.dtype not in (np.float32, np.float64):
        arr = arr.astype(np.float64)
    return arr


def check_trailing(shape: tuple, trailing: tuple[int, ...], name: str) -> None:
    """Fail unless ``shape`` ends in ``trailing`` (batch dimensions before it are free)."""
    k = len(trailing)
    if len(shape) < k or tuple(shape[-k:]) != trailing:
        want = "[..., " + ", ".join(str(t) for t in trailing) + "]"
        raise InvalidInputError(
            f"{name} has shape {tuple(shape)}, expected {want}",
            f"give {name} trailing dimensions {trailing}; leading batch dimensions are allowed",
        )


def check_torch_float(x, name: str) -> None:
    """Torch functions need a floating tensor (float32 or float64) to differentiate through."""
    import torch

    if not isinstance(x, torch.Tensor):
        raise InvalidInputError(
            f"{name} is a {type(x).__name__}, expected a torch.Tensor", "wrap it with torch.as_tensor(x, dtype=torch.float32)"
        )
    if not x.is_floating_point():
        raise InvalidInputError(
            f"{name} has dtype {x.dtype}, expected a floating dtype", "convert it with x.float() or x.double()"
        )
