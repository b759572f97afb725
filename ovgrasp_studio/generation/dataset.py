"""What the training loops consume: (cloud, grasp, label) samples, independent of storage.

Any object with ``__len__`` and ``__getitem__(i) -> GraspSample`` is a ``GraspDataset``; the
data-generation stage provides one over its files, tests use ``InMemoryGraspDataset``.
The generator trains on positives only (``label == 1``); Q_geo on both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


@dataclass(frozen=True)
class GraspSample:
    cloud: np.ndarray     # (N, 3) float32, world frame, metres: the partial observed cloud
    grasp: np.ndarray     # (4, 4) float32, world-frame hand pose (gripper.py convention)
    label: float = 1.0    # 1 = held in the MuJoCo trial, 0 = failed (Q_geo negatives)


@runtime_checkable
class GraspDataset(Protocol):
    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> GraspSample: ...


class InMemoryGraspDataset:
    """A list of samples as a GraspDataset."""

    def __init__(self, samples: Sequence[GraspSample]):
        self.samples = list(samples)

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, index: int) -> GraspSample:
        return self.samples[index]


def check_sample(sample: GraspSample, index: int) -> None:
    """Fail early with the sample's index when a dataset yields something malformed."""
    cloud, grasp = np.asarray(sample.cloud), np.asarray(sample.grasp)
    if cloud.ndim != 2 or cloud.shape[1] != 3 or len(cloud) == 0 or not np.isfinite(cloud).all():
        raise InvalidInputError(f"dataset sample {index}: cloud has shape {cloud.shape} or non-finite values",
                                "each sample needs a finite (N, 3) world-frame cloud")
    if grasp.shape != (4, 4) or not np.isfinite(grasp).all():
        raise InvalidInputError(f"dataset sample {index}: grasp has shape {grasp.shape} or non-finite values",
                                "each sample needs a finite 4x4 world-frame grasp pose")
    if sample.label not in (0, 1, 0.0, 1.0):
        raise InvalidInputError(f"dataset sample {index}: label {sample.label!r} is not 0 or 1",
                                "label 1 means the grasp held in simulation, 0 that it failed")
