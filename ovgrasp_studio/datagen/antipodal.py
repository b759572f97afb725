"""Antipodal grasp candidates from a mesh: contact pairs inside a friction cone, hand poses around them.

Recipe (all vectorised):
  1. area-uniform surface points p1 with outward normals n1;
  2. a grasp axis drawn uniformly inside the friction cone about the inward normal -n1
     (half-angle atan(mu)), a ray cast along it through the mesh: its first hit is the
     opposite surface point p2 (the mesh is watertight, so the ray exits there);
  3. keep the pair if the exit normal n2 also lies inside the cone about the axis and the
     width |p2 - p1| leaves room in the open hand;
  4. per pair, approach directions z uniform on the circle perpendicular to the finger axis
     y = (p2 - p1)/|p2 - p1|, and a depth offset d: the TCP sits at the contact midpoint
     moved d along z (d > 0 reaches in, d < 0 pulls back; |d| stays within the pad);
  5. if the open hand dips below the table plane, retract it along z just far enough to
     clear it when the contact stays on the pad, else drop the pose; drop poses whose hand
     overlaps the mesh.

mu defaults to 0.5 (cone half-angle 26.6 deg), more conservative than the simulated
friction of the objects (0.8-0.9): pairs near the edge of the real cone slip under the shake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.datagen import feasibility
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation import antipodal_geometry
# the mesh-free half of the recipe, shared with the cloud sampler (generation/antipodal_cloud.py)
from ovgrasp_studio.generation.antipodal_geometry import (PAD_HALF_LENGTH, hand_poses_on_pairs,  # noqa: F401
                                                          perpendicular_basis, sample_in_cone)
from ovgrasp_studio.objects.model import ObjectModel
RAY_START_OFFSET = 1e-4   # start rays just inside the surface so they do not hit their own face


@dataclass(frozen=True)
class AntipodalConfig(antipodal_geometry.ContactSettings):
    mu: float = 0.5                          # friction coefficient of the cone test
    width_margin: float = 0.008              # contact widths up to MAX_WIDTH - margin (7.2 cm)
    min_width: float = 0.001                 # m: shorter rays are numerical noise
    approaches_per_pair: int = 4             # hand orientations drawn around each finger axis
    depth_range: tuple[float, float] = (-0.006, 0.008)   # m, TCP offset along the approach
    max_retract: float = 0.008               # m: deepest pull-back allowed to clear the table (< pad half-length)
    table_clearance: float = 0.001           # m above z = 0 for the lowest point of the open hand
    collision_samples: int = 8192            # dense surface samples for the hand/mesh overlap test
    collision_margin: float = 0.0            # m added to the hand boxes in that test

    def __post_init__(self):
        self.check_contact_settings()
        if self.approaches_per_pair < 1 or self.collision_samples < 100:
            raise InvalidInputError("approaches_per_pair must be >= 1 and collision_samples >= 100")


@dataclass(frozen=True, eq=False)
class AntipodalCandidates:
    """Feasible candidates in the object frame, plus how many survived each stage."""

    poses: np.ndarray      # (K, 4, 4) float32 hand poses
    contacts: np.ndarray   # (K, 2, 3) float32 p1, p2 (p2 - p1 along the hand's +y)
    stats: dict            # counts: contacts, pairs, poses, below_table, collisions, feasible

    def __len__(self) -> int:
        return len(self.poses)


def contact_pairs(obj: ObjectModel, n: int, rng: np.random.Generator, config: AntipodalConfig) -> tuple[np.ndarray, np.ndarray]:
    """Antipodal pairs from ``n`` sampled contacts: (p1 (P, 3), p2 (P, 3)) in the object frame."""
    points, normals, _ = obj.sample_surface(int(n), seed=int(rng.integers(2**31)))
    points, normals = points.astype(np.float64), normals.astype(np.float64)
    axis = sample_in_cone(-normals, config.cone_half_angle, rng)
    locations, ray_idx, tri_idx = obj.mesh.ray.intersects_location(
        points + RAY_START_OFFSET * axis, axis, multiple_hits=False)
    if len(ray_idx) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    p1, p2, axis = points[ray_idx], np.asarray(locations, np.float64), axis[ray_idx]
    n2 = obj.mesh.face_normals[tri_idx]
    width = np.linalg.norm(p2 - p1, axis=1)
    ok = ((n2 * axis).sum(1) >= math.cos(config.cone_half_angle)) \
        & (width > config.min_width) & (width < config.max_contact_width)
    return p1[ok], p2[ok]


def poses_around_pairs(p1: np.ndarray, p2: np.ndarray, rng: np.random.Generator, config: AntipodalConfig):
    """Hand poses (P*A, 4, 4) float64 for each pair and A approaches; contacts repeated alongside."""
    a = config.approaches_per_pair
    p1, p2 = np.repeat(p1, a, axis=0), np.repeat(p2, a, axis=0)
    theta = rng.uniform(0.0, 2 * math.pi, len(p1))
    depth = rng.uniform(*config.depth_range, len(p1))
    return hand_poses_on_pairs(p1, p2, theta, depth), np.stack([p1, p2], axis=1), depth


def retract_to_clear_table(poses: np.ndarray, depth: np.ndarray, config: AntipodalConfig) -> tuple[np.ndarray, np.ndarray]:
    """Pull each hand back along its approach until it clears the table (z = 0), if that keeps the contact on
    the pad; returns the moved poses and a (K,) bool of the poses that now clear the table."""
    return antipodal_geometry.retract_to_clear_table(poses, depth, clearance=config.table_clearance,
                                                     max_retract=config.max_retract)


def sample_antipodal(obj: ObjectModel, n_contacts: int, rng: np.random.Generator,
                     config: AntipodalConfig = AntipodalConfig(), surface_points: np.ndarray | None = None) -> AntipodalCandidates:
    """Feasible antipodal candidates (object frame) from ``n_contacts`` sampled surface points."""
    if not isinstance(obj, ObjectModel):
        raise InvalidInputError(f"expected an ObjectModel, got {type(obj).__name__}", hint="load one with objects.library.load_object")
    if int(n_contacts) < 1:
        raise InvalidInputError(f"n_contacts must be positive, got {n_contacts}")
    if surface_points is None:
        surface_points, _, _ = obj.sample_surface(config.collision_samples, seed=int(rng.integers(2**31)))
    p1, p2 = contact_pairs(obj, n_contacts, rng, config)
    poses, contacts, depth = poses_around_pairs(p1, p2, rng, config)
    poses, above = retract_to_clear_table(poses, depth, config)
    free = np.zeros(len(poses), bool)
    free[above] = feasibility.collision_free(poses[above], surface_points, config.collision_margin)
    stats = {"contacts": int(n_contacts), "pairs": int(len(p1)), "poses": int(len(poses)),
             "below_table": int((~above).sum()), "collisions": int((above & ~free).sum()), "feasible": int(free.sum())}
    return AntipodalCandidates(poses=poses[free].astype(np.float32), contacts=contacts[free].astype(np.float32), stats=stats)
