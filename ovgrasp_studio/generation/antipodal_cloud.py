"""sample_antipodal: K grasp candidates from the observed cloud alone, by the classical recipe (nothing learned).

The baseline generator of benchmark v2 (issue 18 item 5): the diffusion model's contribution is
measured against it, ranked by the same Q_geo and Eq. 5-9. It sees what the method sees (the
instance's partial, noisy depth-sensor cloud and the fitted table height), never a mesh.

Recipe (vectorised numpy; the pose and table geometry are the mesh sampler's, antipodal_geometry.py):
  1. normals: open3d's PCA estimate over each point's k nearest neighbours, oriented towards the
     camera when its position is known, else away from the cloud's centroid. A depth sensor sees
     only surfaces that face it, so the camera gives the outward sign on every observed point, a
     mug's inner wall included; the centroid rule is right on convex parts only (sensor clouds);
  2. contacts p1 drawn from the cloud, each with a grasp axis inside the friction cone about its
     inward normal -n1 (half-angle atan(mu));
  3. the opposite contact p2: the ray from p1 along the axis is marched in steps of the ray radius
     from min_width to the widest opening; the first cloud point within the radius of a step and at
     least min_width along the ray is where the ray leaves the object. The pair is kept when both
     normals lie inside the cone about the closing axis p1 -> p2 (n1 against it, n2 along it) and
     the width fits the open hand less a margin. A first hit facing the wrong way (material in
     the way) or no hit at all (the far side was never seen: most of a single view) drops it;
  4. hand poses around each pair: approaches around the finger axis, from the camera's side of the
     pair when the camera is known (behind the observed surfaces the cloud holds no points, so a
     hand reaching from there would pass a collision check whatever lies there), TCP depth offsets
     within the pad; hands below the fitted table are pulled back along their approach where the
     contact stays on the pad;
  5. collision check of the open hand (palm and finger boxes, gripper.count_points_in_hand) against the
     observed points, and of its lowest point against the fitted table: ``kept``.
The K returned are collision-free ones first (a random subset when there are more), then the
rejected ones, so the pipeline sees K candidates with ``kept`` marking the feasible ones, as the
diffusion sampler's filter does. Fewer than K come back only when the cloud holds too few pairs.

Defaults (friction 0.5, width margin 8 mm, 4 approaches, depth -6..+8 mm, 8 mm retreat, 1 mm table
clearance) are the mesh sampler's that labelled the training data (datagen/antipodal.py), so the
two generators aim at the same grasps; min_width, the normal neighbourhood and the ray radius are
the cloud's own (docs/generation.md, "The antipodal baseline").
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.generation.antipodal_geometry import (ContactSettings, hand_poses_on_pairs,
                                                          perpendicular_basis, retract_to_clear_table, sample_in_cone)
from ovgrasp_studio.generation.clouds import validate_cloud

MAX_CANDIDATES = 10_000
MAX_APPROACHES = 32            # per pair when the cloud holds few pairs (more are near-duplicates)


class NoAntipodalPairError(OvgraspError):
    """The observed cloud holds no contact pair the hand could close on: the generator has no
    candidate to offer (the benchmark counts that trial as "no grasp" for the antipodal rows)."""


@dataclass(frozen=True)
class AntipodalCloudConfig(ContactSettings):
    mu: float = 0.5                          # friction coefficient of the cone test (datagen's)
    width_margin: float = 0.008              # contact widths up to MAX_WIDTH - margin (7.2 cm)
    min_width: float = 0.005                 # m: nearer hits are the same surface under ~1 mm sensor noise
    normal_neighbours: int = 24              # k of the normal estimate (~5 mm patches at 4096 points)
    ray_radius: float | None = None          # m a cloud point may lie off the ray; None: 1.5 point spacings
    rays: int = 4096                         # contacts p1 drawn, each with one cone axis
    approaches_per_pair: int = 4             # hand orientations around each finger axis (more for few pairs)
    depth_range: tuple[float, float] = (-0.006, 0.008)   # m, TCP offset along the approach
    max_retract: float = 0.008               # m: deepest pull-back allowed to clear the table
    table_clearance: float = 0.001           # m above the fitted table top for the open hand's lowest point
    collision_margin: float = 0.0            # m added to the hand boxes in the cloud check
    max_penetrating_points: int = 0          # observed points the open hand may hold (sensor outliers)
    approach_from_camera: bool = True        # approaches from the camera's half-space of the pair
    pool_factor: int = 4                     # hand poses checked per candidate asked for

    def __post_init__(self):
        self.check_contact_settings()
        if self.ray_radius is not None and not (0 < self.ray_radius < self.min_width):
            raise InvalidInputError(f"ray_radius {self.ray_radius} m must be positive and below min_width",
                                    hint="leave it None to follow the cloud's point spacing")
        for name, lo_ in (("normal_neighbours", 5), ("rays", 1), ("approaches_per_pair", 1), ("pool_factor", 1)):
            if getattr(self, name) < lo_:
                raise InvalidInputError(f"{name} must be at least {lo_}, got {getattr(self, name)}")


@dataclass(frozen=True, eq=False)
class AntipodalResult:
    """K world hand poses (float32, the convention of gripper.py and sample_grasps) and their checks."""

    poses: np.ndarray          # (K, 4, 4)
    kept: np.ndarray           # (K,) bool: no observed point in the open hand and above the table
    penetration: np.ndarray    # (K,) int64 observed points inside the open hand
    clears_table: np.ndarray   # (K,) bool
    contacts: np.ndarray       # (K, 2, 3) float32 p1, p2 (p2 - p1 along the hand's +y)
    width: np.ndarray          # (K,) float32 |p2 - p1|
    seed: int
    stats: dict                # rays, pairs, poses checked, below_table, collisions, collision_free, returned
    timings_s: dict = field(default_factory=dict)


def _check_int(name: str, value, lo: int, hi: int, hint: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise InvalidInputError(f"{name} = {value!r} is not an integer in {lo}..{hi}", hint)
    return int(value)


def _check_point(name: str, value, hint: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.asarray(value, np.float64)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} must be a finite 3-vector in the cloud's frame, got {value!r}", hint)
    return arr


def cloud_normals(points: np.ndarray, camera: np.ndarray | None = None, neighbours: int = 24) -> np.ndarray:
    """(N, 3) unit normals, oriented towards ``camera`` when given, else away from the centroid."""
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(int(min(neighbours, len(points)))))
    normals = np.asarray(pc.normals, np.float64).copy()
    outward = camera[None] - points if camera is not None else points - points.mean(axis=0)
    normals[(normals * outward).sum(axis=1) < 0] *= -1.0
    return normals


def ray_radius(points: np.ndarray, config: AntipodalCloudConfig) -> float:
    """How far off the ray a cloud point may lie and still be its hit: 1.5 point spacings (the
    gaps of the sampled surface), 2 mm to just below min_width."""
    if config.ray_radius is not None:
        return float(config.ray_radius)
    from scipy.spatial import cKDTree

    # a disk through the k-th neighbour holds k points: area per point pi r_k^2 / k (grounding/normals.py's
    # point_spacing, which generation may not import: the branches meet only in the ranking)
    k = int(min(8, len(points) - 1))
    r_k = cKDTree(points).query(points, k=k + 1)[0][:, k]
    spacing = float(np.median(r_k) * math.sqrt(math.pi / k))
    return float(np.clip(1.5 * spacing, 0.002, 0.95 * config.min_width))


def contact_pairs(points: np.ndarray, normals: np.ndarray, rng: np.random.Generator, config: AntipodalCloudConfig,
                  radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Antipodal pairs (i1 (P,), i2 (P,)) of cloud indices from ``config.rays`` drawn contacts."""
    from scipy.spatial import cKDTree

    n = len(points)
    i1 = rng.integers(0, n, config.rays)
    axis = sample_in_cone(-normals[i1], config.cone_half_angle, rng)
    steps = np.arange(config.min_width, config.max_contact_width + radius, radius)       # (S,) along the ray
    samples = points[i1, None] + steps[None, :, None] * axis[:, None]                   # (R, S, 3)
    dist, hit = cKDTree(points).query(samples.reshape(-1, 3), k=1, distance_upper_bound=radius)
    found = np.isfinite(dist).reshape(len(i1), len(steps))
    hit = np.where(found, hit.reshape(found.shape), 0)
    along = np.einsum("rsk,rk->rs", points[hit] - points[i1, None], axis)
    found &= along >= config.min_width                  # a neighbour of p1 behind the step is not the exit
    has = found.any(axis=1)
    i1, i2 = i1[has], hit[has, np.argmax(found[has], axis=1)]
    y = points[i2] - points[i1]
    width = np.linalg.norm(y, axis=1)
    y /= np.maximum(width, 1e-12)[:, None]
    cos = math.cos(config.cone_half_angle)
    ok = ((width >= config.min_width) & (width <= config.max_contact_width)
          & ((-normals[i1] * y).sum(1) >= cos) & ((normals[i2] * y).sum(1) >= cos))
    return i1[ok], i2[ok]


def _approach_angles(p1, p2, camera, rng, config) -> np.ndarray:
    """theta of hand_poses_on_pairs: uniform on the circle, or on the half facing away from the
    camera (z . (midpoint - camera) >= 0: the hand comes from where the sensor saw free space)."""
    if camera is None or not config.approach_from_camera:
        return rng.uniform(0.0, 2 * math.pi, len(p1))
    y = (p2 - p1) / np.linalg.norm(p2 - p1, axis=1, keepdims=True)
    u, v = perpendicular_basis(y)
    view = 0.5 * (p1 + p2) - camera[None]
    centre = np.arctan2((view * v).sum(1), (view * u).sum(1))
    return centre + rng.uniform(-0.5 * math.pi, 0.5 * math.pi, len(p1))


def sample_antipodal(points, *, num_candidates: int = 100, seed: int = 0, table_z: float | None = None,
                     camera=None, config: AntipodalCloudConfig = AntipodalCloudConfig()) -> AntipodalResult:
    """K = num_candidates antipodal grasps for the observed world cloud (N, 3).

    ``table_z``: the fitted table top (None: no table check); ``camera``: the sensor's position in
    the cloud's frame (None: a cloud of unknown origin; normals then point away from its centroid
    and approaches are not restricted). Same seed and inputs give the same result. Raises
    OvgraspError when the cloud holds no antipodal pair at all (e.g. one face of a box).
    """
    import open3d  # noqa: F401  (~1 s the first time: a load, like the model's, not the sampling's time)

    clock = time.perf_counter()
    k = _check_int("num_candidates", num_candidates, 1, MAX_CANDIDATES, "ask for 1 to 10000 candidates (default 100)")
    seed = _check_int("seed", seed, 0, 2**63 - 1, "pass a non-negative integer seed")
    if not isinstance(config, AntipodalCloudConfig):
        raise InvalidInputError(f"config must be an AntipodalCloudConfig, got {type(config).__name__}")
    cloud = validate_cloud(points).astype(np.float64)
    camera = _check_point("camera", camera, "pass the sensor's position (x, y, z) in metres, or None")
    if table_z is not None and (isinstance(table_z, bool) or not isinstance(table_z, (int, float, np.number))
                                or not math.isfinite(table_z)):
        raise InvalidInputError(f"table_z must be a finite height in metres or None, got {table_z!r}",
                                hint="pass the fitted table top (StageFiles.table_z), or None without a table")
    rng = np.random.default_rng(seed)

    normals = cloud_normals(cloud, camera, config.normal_neighbours)
    t_normals = time.perf_counter()
    radius = ray_radius(cloud, config)
    i1, i2 = contact_pairs(cloud, normals, rng, config, radius)
    t_pairs = time.perf_counter()
    if len(i1) == 0:
        raise NoAntipodalPairError(f"no antipodal contact pair in the observed cloud ({len(cloud)} points, "
                           f"{config.rays} rays in the friction cone)",
                           hint="the view may show no two opposite faces that fit the hand (one side of a box); "
                                "use the diffusion generator, or a view that sees the object's sides")

    # the pool: enough pairs x approaches for pool_factor * K hand poses
    pool = config.pool_factor * k
    per_pair = int(min(max(config.approaches_per_pair, math.ceil(pool / len(i1))), MAX_APPROACHES))
    chosen = rng.permutation(len(i1))[:max(1, math.ceil(pool / per_pair))]
    p1 = np.repeat(cloud[i1[chosen]], per_pair, axis=0)
    p2 = np.repeat(cloud[i2[chosen]], per_pair, axis=0)
    theta = _approach_angles(p1, p2, camera, rng, config)
    depth = rng.uniform(*config.depth_range, len(p1))
    poses = hand_poses_on_pairs(p1, p2, theta, depth)
    clears = np.ones(len(poses), bool)
    if table_z is not None:
        poses, clears = retract_to_clear_table(poses, depth, table_z=float(table_z), clearance=config.table_clearance,
                                               max_retract=config.max_retract)
    t_poses = time.perf_counter()
    penetration = gripper.count_points_in_hand(poses, cloud, gripper.MAX_WIDTH, config.collision_margin)
    free = penetration <= config.max_penetrating_points
    kept = free & clears
    # collision-free first, each group in random order; the first K are returned
    order = np.concatenate([rng.permutation(np.flatnonzero(kept)), rng.permutation(np.flatnonzero(~kept))])[:k]
    done = time.perf_counter()
    contacts = np.stack([p1, p2], axis=1)[order]
    stats = {"rays": int(config.rays), "ray_radius_m": round(radius, 5), "pairs": int(len(i1)),
             "pairs_used": int(len(chosen)), "approaches_per_pair": per_pair, "poses": int(len(poses)),
             "below_table": int((~clears).sum()), "collisions": int((clears & ~free).sum()),
             "collision_free": int(kept.sum()), "returned": int(len(order)), "returned_kept": int(kept[order].sum())}
    return AntipodalResult(
        poses=poses[order].astype(np.float32), kept=kept[order], penetration=penetration[order],
        clears_table=clears[order], contacts=contacts.astype(np.float32),
        width=np.linalg.norm(contacts[:, 1] - contacts[:, 0], axis=1).astype(np.float32), seed=seed, stats=stats,
        timings_s={"normals": t_normals - clock, "pairs": t_pairs - t_normals, "poses": t_poses - t_pairs,
                   "filter": done - t_poses, "total": done - clock})
