"""Perturbed copies of successful grasps: the candidates for Q_geo's negatives.

Each perturbation moves the TCP by 1-3 cm in a uniformly random direction and turns the hand
by 10-30 deg about a uniformly random axis through the TCP (so the rotation re-aims the grasp
at the same spot instead of swinging the fingers through the hand's origin). A perturbed pose
whose open hand would dip below the table is redrawn: the dataset only holds poses a robot
could execute over the table. Whether a perturbed pose fails is decided by the MuJoCo trial,
not assumed; the ones that still hold are kept as positives of kind "perturbed".
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ovgrasp_studio import gripper
from ovgrasp_studio.datagen import feasibility
from ovgrasp_studio.errors import InvalidInputError


@dataclass(frozen=True)
class PerturbConfig:
    translation: tuple[float, float] = (0.01, 0.03)                        # m
    rotation: tuple[float, float] = (math.radians(10), math.radians(30))   # rad
    per_positive: int = 2                    # perturbations tried per verified positive
    table_clearance: float = 0.001           # m, as the antipodal sampler's
    draws: int = 32                          # redraws per perturbation to clear the table

    def __post_init__(self):
        (t0, t1), (r0, r1) = self.translation, self.rotation
        if not (0 <= t0 <= t1 and 0 <= r0 <= r1 <= math.pi):
            raise InvalidInputError(f"perturbation ranges must be ordered and non-negative, got {self.translation}, {self.rotation}")
        if self.per_positive < 0 or self.draws < 1:
            raise InvalidInputError("per_positive must be >= 0 and draws >= 1")

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def random_unit(n: int, rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def axis_angle_matrices(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by Rodrigues' formula."""
    k = np.zeros((len(axes), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = axes[:, 2], -axes[:, 1], axes[:, 0]
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def perturb_poses(poses: np.ndarray, rng: np.random.Generator, config: PerturbConfig = PerturbConfig()) -> np.ndarray:
    """One random perturbation of each pose (K, 4, 4) about its TCP, float64."""
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    k = len(poses)
    shift = random_unit(k, rng) * rng.uniform(*config.translation, k)[:, None]
    turn = axis_angle_matrices(random_unit(k, rng), rng.uniform(*config.rotation, k))
    out = poses.copy()
    tcp = poses[:, :3, 3] + gripper.TCP_Z * poses[:, :3, 2] + shift
    out[:, :3, :3] = turn @ poses[:, :3, :3]
    out[:, :3, 3] = tcp - gripper.TCP_Z * out[:, :3, 2]
    return out


def perturbed_candidates(positives: np.ndarray, rng: np.random.Generator,
                         config: PerturbConfig = PerturbConfig()) -> tuple[np.ndarray, np.ndarray]:
    """``per_positive`` table-clearing perturbations of each positive: (poses (M, 4, 4) float32,
    source index (M,) into ``positives``). A perturbation that finds no table-clearing draw in
    ``config.draws`` tries is left out (flat objects on the table lose some)."""
    positives = np.asarray(positives, np.float64).reshape(-1, 4, 4)
    source = np.repeat(np.arange(len(positives)), config.per_positive)
    if len(source) == 0:
        return np.zeros((0, 4, 4), np.float32), np.zeros(0, np.int32)
    draws = perturb_poses(np.repeat(positives[source], config.draws, axis=0), rng, config)
    ok = feasibility.clears_table(draws, config.table_clearance).reshape(len(source), config.draws)
    has = ok.any(axis=1)
    first = np.argmax(ok, axis=1)
    chosen = draws.reshape(len(source), config.draws, 4, 4)[np.arange(len(source)), first][has]
    return chosen.astype(np.float32), source[has].astype(np.int32)
