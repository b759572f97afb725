"""Training-time augmentations of partial clouds (the paper's Sec. III-D), all seeded.

Every function takes a ``np.random.Generator`` and returns a new cloud. Those that move
points rigidly also return the 4x4 transform they applied, so grasp labels can be moved
with the cloud. Random camera views are chosen at render time (``AugmentConfig.random_view``,
used by observe.observe).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.camera import ViewRange
from ovgrasp_studio.perception.cloud import PointCloud


@dataclass(frozen=True)
class AugmentConfig:
    random_view: bool = True                  # render from a random camera on ViewRange's cap
    view_range: ViewRange = ViewRange()
    rotate_z: bool = True                     # uniform yaw about the vertical through the centroid
    max_tilt: float = math.radians(5)         # plus a small random tilt (rad)
    dropout: float = 0.1                      # at most this fraction of points dropped at random
    crop_probability: float = 0.3             # chance of one planar cut
    max_crop_fraction: float = 0.25           # a cut removes at most this fraction
    noise_std: float = 0.002                  # Gaussian jitter per coordinate (m)

    def __post_init__(self):
        for name in ("dropout", "max_crop_fraction"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise InvalidInputError(f"augment {name} must lie in [0, 1), got {getattr(self, name)}")
        if not 0.0 <= self.crop_probability <= 1.0:
            raise InvalidInputError(f"augment crop_probability must lie in [0, 1], got {self.crop_probability}")
        if self.noise_std < 0 or not 0 <= self.max_tilt <= math.pi / 2:
            raise InvalidInputError("augment noise_std must be >= 0 and max_tilt within [0, pi/2] rad")


NO_AUGMENT = AugmentConfig(random_view=False, rotate_z=False, max_tilt=0.0, dropout=0.0,
                           crop_probability=0.0, noise_std=0.0)


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def random_rotation(cloud: PointCloud, rng: np.random.Generator, *, rotate_z: bool = True,
                    max_tilt: float = math.radians(5)) -> tuple[PointCloud, np.ndarray]:
    """Rotate about the cloud's centroid: uniform yaw (if ``rotate_z``) then a tilt up to ``max_tilt``."""
    R = np.eye(3)
    if rotate_z:
        R = _axis_angle(np.array([0.0, 0.0, 1.0]), rng.uniform(0, 2 * math.pi))
    if max_tilt > 0:
        heading = rng.uniform(0, 2 * math.pi)  # tilt about a random horizontal axis
        R = _axis_angle(np.array([math.cos(heading), math.sin(heading), 0.0]), rng.uniform(0, max_tilt)) @ R
    c = cloud.points.mean(axis=0).astype(np.float64)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = c - R @ c
    return cloud.transform(T), T


def point_dropout(cloud: PointCloud, rng: np.random.Generator, max_fraction: float = 0.1) -> PointCloud:
    """Drop a random fraction in [0, max_fraction] of the points, each chosen uniformly."""
    if not 0 <= max_fraction < 1:
        raise InvalidInputError(f"dropout fraction must lie in [0, 1), got {max_fraction}")
    fraction = rng.uniform(0, max_fraction)
    keep = rng.random(len(cloud)) >= fraction
    return cloud.subset(keep)


def planar_crop(cloud: PointCloud, rng: np.random.Generator, max_fraction: float = 0.25) -> PointCloud:
    """Cut the cloud with a random plane, removing up to ``max_fraction`` of it (a simulated occlusion)."""
    if not 0 <= max_fraction < 1:
        raise InvalidInputError(f"crop fraction must lie in [0, 1), got {max_fraction}")
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    height = cloud.points @ direction.astype(np.float32)
    threshold = np.quantile(height, 1.0 - rng.uniform(0, max_fraction))
    return cloud.subset(height <= threshold)


def gaussian_noise(cloud: PointCloud, rng: np.random.Generator, std: float = 0.002) -> PointCloud:
    """Add N(0, std^2) jitter (metres) to every coordinate."""
    if not (np.isfinite(std) and std >= 0):
        raise InvalidInputError(f"noise std must be a non-negative length in metres, got {std}")
    noisy = cloud.points + rng.normal(0.0, std, cloud.points.shape).astype(np.float32)
    return replace(cloud, points=noisy)


def augment_cloud(cloud: PointCloud, config: AugmentConfig, rng: np.random.Generator) -> tuple[PointCloud, np.ndarray]:
    """Dropout, crop, noise, then rotation; returns the cloud and the rigid transform applied."""
    if config.dropout > 0:
        cloud = point_dropout(cloud, rng, config.dropout)
    if config.crop_probability > 0 and rng.random() < config.crop_probability:
        cloud = planar_crop(cloud, rng, config.max_crop_fraction)
    if config.noise_std > 0:
        cloud = gaussian_noise(cloud, rng, config.noise_std)
    T = np.eye(4)
    if config.rotate_z or config.max_tilt > 0:
        cloud, T = random_rotation(cloud, rng, rotate_z=config.rotate_z, max_tilt=config.max_tilt)
    return cloud, T
