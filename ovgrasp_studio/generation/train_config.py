"""The training loop's knobs (TrainConfig), torch-free so the command line can make its flags
without importing torch (a device is checked, with torch, when a config is made)."""

from __future__ import annotations

from dataclasses import dataclass

from ovgrasp_studio.configs import knob
from ovgrasp_studio.errors import InvalidInputError


def check_device(device: str) -> None:
    """A clear error for a device torch cannot name or this machine does not have."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise InvalidInputError(f"unknown torch device {device!r} ({exc})", "e.g. cpu, cuda or cuda:1") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise InvalidInputError(f"device {device!r} asked for, but this torch has no usable CUDA GPU",
                                "train with --device cpu here, or on a machine with a GPU")


@dataclass(frozen=True)
class TrainConfig:
    lr: float = knob(1e-4, "peak AdamW learning rate (the paper's)")
    weight_decay: float = knob(1e-4, "AdamW weight decay")
    batch_size: int = knob(16, "clouds per step")
    grasps_per_cloud: int = knob(8, "grasps drawn per cloud and step (repeated when a sample has fewer); they "
                                    "share one encoding, each gets its own noise")
    min_lr_ratio: float = knob(0.0, "the cosine decays lr to lr * this")
    warmup_steps: int = knob(0, "linear warm-up steps before the cosine (useful above the paper's lr)",
                             flag="warmup")
    grad_clip: float = knob(1.0, "gradient-norm clip (0: none)")
    augment_yaw: bool = knob(True, "generator: rotate cloud and grasps about the vertical through the centroid")
    rotation_weighting: str = knob("eps", "generator: eps = Eq. (1); output = EDM weight 1/c_out^2 (diffusion.py)",
                                   choices=("eps", "output"))
    seed: int = knob(0, "seed of the draws and the initial weights")
    device: str = knob("cpu", "torch device, e.g. cuda")
    checkpoint_every: int = knob(250, "write the weights so far every this many steps (0: only at the end)")

    def __post_init__(self):
        check_device(self.device)   # before any data is loaded
