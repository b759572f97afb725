"""What the training loops consume: (cloud, grasps, labels) samples, independent of storage.

Any object with ``__len__`` and ``__getitem__(i) -> GraspSample`` is a ``GraspDataset``; the
data-generation stage provides one over its files, tests use ``InMemoryGraspDataset``.
A sample may carry one grasp or G grasps of the same cloud: encoding a 4096-point cloud is
the expensive part of a training step, so several grasps per cloud share one encoding.
The generator trains on positives only (label 1); Q_geo on both. A dataset may expose
``labels`` (one value per sample, 1 if it has any positive) so positives can be found
without loading clouds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


@dataclass(frozen=True)
class GraspSample:
    cloud: np.ndarray          # (N, 3) float32, world frame, metres: the partial observed cloud
    grasp: np.ndarray          # (4, 4) or (G, 4, 4) float32 world-frame hand poses (gripper.py)
    label: float | np.ndarray = 1.0   # 1 = held in the MuJoCo trial, 0 = failed; scalar or (G,)
    weight: np.ndarray | None = None  # (G,) relative draw weights of the grasps; None = uniform

    def grasps_and_labels(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, 4, 4) float32 grasps and (G,) float32 labels."""
        grasps = np.asarray(self.grasp, np.float32).reshape(-1, 4, 4)
        labels = np.asarray(self.label, np.float32)
        if labels.ndim > 1 or labels.size not in (1, len(grasps)):
            raise InvalidInputError(f"label shape {labels.shape} does not match {len(grasps)} grasps",
                                    "give one label for all grasps or one per grasp")
        return grasps, np.array(np.broadcast_to(labels.reshape(-1), (len(grasps),)))

    def draw_weights(self) -> np.ndarray | None:
        """(G,) float64 relative draw weights, or None when grasps are drawn uniformly."""
        if self.weight is None:
            return None
        weights = np.asarray(self.weight, np.float64).reshape(-1)
        if len(weights) != len(np.asarray(self.grasp).reshape(-1, 4, 4)) or not (weights > 0).all():
            raise InvalidInputError(f"draw weights of shape {weights.shape} do not give every grasp a positive weight",
                                    "give one positive weight per grasp, or none")
        return weights


@runtime_checkable
class GraspDataset(Protocol):
    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> GraspSample: ...


class InMemoryGraspDataset:
    """A list of samples as a GraspDataset."""

    def __init__(self, samples: Sequence[GraspSample]):
        self.samples = list(samples)
        for i, sample in enumerate(self.samples):
            check_sample(sample, i)
        self.labels = np.array([float((s.grasps_and_labels()[1] == 1).any()) for s in self.samples])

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
    if grasp.shape[-2:] != (4, 4) or grasp.ndim not in (2, 3) or grasp.size == 0 or not np.isfinite(grasp).all():
        raise InvalidInputError(f"dataset sample {index}: grasp has shape {grasp.shape} or non-finite values",
                                "each sample needs a finite (4, 4) or (G, 4, 4) world-frame grasp pose array")
    label = np.asarray(sample.label)
    if label.ndim > 1 or (label.ndim == 1 and (grasp.ndim != 3 or len(label) != len(grasp))):
        raise InvalidInputError(f"dataset sample {index}: label shape {label.shape} does not match grasps {grasp.shape}",
                                "give one label for all grasps or one per grasp")
    if not np.isin(label, (0, 1)).all():
        raise InvalidInputError(f"dataset sample {index}: labels {np.unique(label)} are not 0 or 1",
                                "label 1 means the grasp held in simulation, 0 that it failed")
