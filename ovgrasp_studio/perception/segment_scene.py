"""The scene is segmented by the method: support plane, what stands on it, the target instance.

Input: the whole cloud the camera saw (table, objects, anything else inside the working
volume), no labels. Output: the fitted plane, a cluster label per point and the chosen
instance. Nothing here reads ground truth; ``evaluate`` (below, for the judge and the
benchmarks only) compares a result with the simulator's labels.

1. **Support plane**: open3d's RANSAC ``segment_plane`` (``plane_threshold_m``), refitted by
   least squares on its inliers; the normal is oriented towards the camera (when known), else
   towards the side most off-plane points lie on (what stands on a table is above it). A plane
   is refused as a support when it holds under ``min_plane_fraction`` of the cloud or when it
   does not surround what stands on it (after 3., it must reach past the largest cluster in at
   least ``min_support_sectors`` of 8 directions in the plane: a box's top face or a mug's flat
   side is no table; the extent is taken per direction, so a long hammer filling the image's
   width still has its table: object-only clouds of ten categories reached past the rest of
   the object in at most 3 directions, the 48 scenes of benchmarks/bench_segmentation.py in 8).
2. **Removal**: every point closer to the plane than ``max(min_height_m, 4 sigma)`` (sigma: the
   inliers' robust residual spread, i.e. the sensor's noise on the table) or below it.
   With the colours, the flat parts of objects in that band are given back
   (``recover_flat_parts``: chromaticity unlike the table's, joined to the cluster they touch;
   a spatula's blade lying flat on the table is within a few mm of it: without this step the
   chosen spatula/030 kept 35 % of its points, with it 99.6 %).
3. **Clusters**: open3d's DBSCAN ``cluster_dbscan`` on a ``voxel_m`` downsample (eps
   ``cluster_eps_m``), labels carried back to every point by its nearest voxel point; clusters
   under ``min_cluster_points`` points are noise (label -1). Then ``merge_fragments`` joins a
   cluster under ``fragment_ratio`` of a neighbour's size and within ``fragment_gap_m`` of it to
   that neighbour (a pan's handle seen apart from its body, a bowl's rim cut in two by a nearer
   object): on the validation scenes mean instance IoU 0.940 -> 0.954, every-object IoU
   0.929 -> 0.937.
4. **The target instance** (``pick``): with a relation from the instruction, the cluster it
   names: left / right (smallest / largest camera x of the centroid; the cloud's own x without
   a camera), front / nearest (closest centroid to the camera; without one, to the origin),
   back (farthest), largest / smallest (most / fewest points). Without a relation: the largest
   cluster; when several clusters hold at least half its points, the most central of those
   (closest to the camera's optical axis, else to the cloud's centroid), and the record says
   several objects stood there and the instruction named none.
5. **By name** (``namer``, the pipeline's grounding/naming.py): where several objects may stand
   there, each cluster is scored against the instruction's object word; without a relation the
   best score is the target, with one the relation chooses among the two best and any within
   NAME_MARGIN of the best ("the mug on the left" among two mugs and a bowl: the two mugs, then
   the left one). Rendering each cluster as the views stage renders an instance and scoring its
   silhouettes picked the named object in 89.4 % of 189 asks on 80 validation scenes of 2-4
   objects (chance 26 %), and the relation's object in 86 % of 200 namesake asks
   (benchmarks/results/naming.md); projecting a cluster onto the camera image and scoring that
   crop, tried before, got 10 of 35.

``table_z`` is the plane's height under the chosen instance's centroid (the world z at which
the generator's table filter cuts), ``table_normal`` its unit normal.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

class NoSupportPlaneError(InvalidInputError):
    """The cloud shows no table the objects stand on (require_plane): the rule's answer on this
    view, which a benchmark counts as the method giving no grasp, not as a broken trial."""


PLANE_LABEL = -2      # per-point label of the support plane (and what lies below it)
NOISE_LABEL = -1      # above the plane, in no cluster
RELATIONS = ("left", "right", "front", "back", "nearest", "largest", "smallest")
NAME_MARGIN = 0.05    # with a relation: name scores this close to the best count as the named kind (naming.md)


@dataclass(frozen=True)
class SegmentationParams:
    plane_threshold_m: float = 0.005      # RANSAC inlier distance (sensor sigma ~1.5-2.5 mm at 0.5-0.9 m)
    ransac_iterations: int = 1000
    min_plane_fraction: float = 0.15
    min_support_sectors: int = 5          # of 8 directions around the objects the table reaches past them
    min_height_m: float = 0.004
    max_height_m: float = 0.6             # above the plane: taller is not on the table top
    voxel_m: float = 0.002
    cluster_eps_m: float = 0.01
    cluster_min_points: int = 8           # DBSCAN's min_points on the voxel cloud
    min_cluster_points: int = 150         # full-resolution points of a kept cluster
    fragment_ratio: float = 0.3           # a cluster this much smaller than a neighbour ...
    fragment_gap_m: float = 0.025         # ... and this close to it is a fragment of it
    chroma_min: float = 0.02              # a band point is not table when its chromaticity is this far off
    chroma_sigmas: float = 6.0            # ... and this many robust spreads of the table's own


@dataclass(frozen=True, eq=False)
class SceneSegmentation:
    labels: np.ndarray                    # (N,) int32: PLANE_LABEL, NOISE_LABEL or cluster index
    plane: np.ndarray | None              # (4,) a, b, c, d with (a, b, c) the unit normal: n.x + d = 0
    table_z: float | None
    clusters: list[dict]                  # per cluster: points, centroid, extent, height_m
    chosen: int | None                    # cluster index of the target instance
    rule: str                             # how it was chosen
    warnings: list[str] = field(default_factory=list)
    plane_inliers: int = 0
    plane_sigma_m: float | None = None
    support_sectors: int | None = None    # directions the plane reaches past the largest cluster

    @property
    def table_normal(self) -> list[float] | None:
        return None if self.plane is None else [float(v) for v in self.plane[:3]]

    def chosen_mask(self) -> np.ndarray:
        if self.chosen is None:
            return np.zeros(len(self.labels), bool)
        return self.labels == self.chosen

    def to_record(self) -> dict:
        return {"plane": None if self.plane is None else [float(v) for v in self.plane],
                "table_z": self.table_z, "table_normal": self.table_normal, "plane_inliers": int(self.plane_inliers),
                "plane_sigma_m": self.plane_sigma_m, "support_sectors": self.support_sectors, "clusters": self.clusters, "chosen": self.chosen,
                "rule": self.rule, "warnings": list(self.warnings)}


def _o3d_cloud(points: np.ndarray):
    import open3d as o3d

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    a = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(normal, a)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


SECTORS = 8


def surrounding_sectors(plane_2d: np.ndarray, above_2d: np.ndarray, margin_m: float = 0.01,
                        min_points: int = 20) -> int:
    """In how many of 8 directions (in the plane, about what stands on it) the plane reaches past
    it: has at least ``min_points`` points beyond its extent in that direction (95th percentile,
    plus ``margin_m``), within the direction's 45 deg sector. A table surrounds its objects (an
    elongated one too: the extent is taken per direction); a face of an object does not reach
    past the rest of the object."""
    c = np.median(above_2d, axis=0)
    off_plane, off_above = plane_2d - c, above_2d - c
    angle = np.arctan2(off_plane[:, 1], off_plane[:, 0])
    count = 0
    for k in range(SECTORS):
        theta = -np.pi + (k + 0.5) * 2 * np.pi / SECTORS
        u = np.array([np.cos(theta), np.sin(theta)])
        extent = np.percentile(off_above @ u, 95)
        in_sector = np.abs((angle - theta + np.pi) % (2 * np.pi) - np.pi) <= np.pi / SECTORS
        count += int(((off_plane[in_sector] @ u) > extent + margin_m).sum() >= min_points)
    return count


def fit_support_plane(points: np.ndarray, params: SegmentationParams, camera_position=None, seed: int = 0):
    """(plane (4,), inlier mask, residual sigma) of the support, or (None, None, reason)."""
    import open3d as o3d

    if len(points) < 3 * 100:
        return None, None, f"the cloud holds {len(points)} points, too few to find a table in"
    o3d.utility.random.seed(int(seed))
    pc = _o3d_cloud(points)
    model, inliers = pc.segment_plane(distance_threshold=params.plane_threshold_m, ransac_n=3,
                                      num_iterations=params.ransac_iterations)
    model = np.asarray(model, np.float64)
    model /= np.linalg.norm(model[:3])
    pts = np.asarray(points, np.float64)
    inlier = np.abs(pts @ model[:3] + model[3]) < params.plane_threshold_m
    # least squares on the inliers (RANSAC's three points are noisy)
    sel = pts[inlier]
    centre = sel.mean(axis=0)
    normal = np.linalg.svd(sel - centre, full_matrices=False)[2][-1]
    dist = (pts - centre) @ normal
    if camera_position is not None:
        if float(np.dot(np.asarray(camera_position, np.float64) - centre, normal)) < 0:
            normal = -normal
    else:
        off = dist[np.abs(dist) > 3 * params.plane_threshold_m]
        off = off[np.abs(off) < params.max_height_m]
        if (off < 0).sum() > (off > 0).sum():
            normal = -normal
    plane = np.append(normal, -float(normal @ centre))
    dist = pts @ plane[:3] + plane[3]
    inlier = np.abs(dist) < params.plane_threshold_m
    resid = dist[inlier]
    sigma = float(1.4826 * np.median(np.abs(resid - np.median(resid)))) if inlier.any() else 0.0
    fraction = float(inlier.mean())
    if fraction < params.min_plane_fraction:
        return None, None, (f"no support plane: the largest plane holds {fraction:.0%} of the points "
                            f"(at least {params.min_plane_fraction:.0%} needed)")
    near_below = ((dist < -3 * params.plane_threshold_m) & (dist > -params.max_height_m)).sum()
    near_above = ((dist > 3 * params.plane_threshold_m) & (dist < params.max_height_m)).sum()
    if camera_position is not None and near_below > max(near_above, 0.05 * len(pts)):
        return None, None, (f"no support plane: the largest plane ({fraction:.0%} of the points) has more of the "
                            "cloud behind it than in front of it as the camera sees it; it looks like a face of the "
                            "object, not a table")
    return plane, inlier, sigma


def cluster_above(points: np.ndarray, params: SegmentationParams) -> np.ndarray:
    """(M,) cluster label per point (NOISE_LABEL for none), clusters ordered by size."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0, np.int32)
    voxel = _o3d_cloud(points).voxel_down_sample(params.voxel_m)
    vpts = np.asarray(voxel.points)
    vlab = np.asarray(voxel.cluster_dbscan(eps=params.cluster_eps_m, min_points=params.cluster_min_points),
                      np.int64)
    _, nearest = cKDTree(vpts).query(points, k=1)
    labels = vlab[nearest]
    out = np.full(len(points), NOISE_LABEL, np.int32)
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    order = np.argsort(-counts, kind="stable")
    k = 0
    for i in order:
        if counts[i] < params.min_cluster_points:
            continue
        out[labels == ids[i]] = k
        k += 1
    return out


def _chroma(colors: np.ndarray) -> np.ndarray:
    c = np.asarray(colors, np.float64) + 1.0
    return (c / c.sum(axis=1, keepdims=True))[:, :2]


def recover_flat_parts(pts: np.ndarray, colors: np.ndarray, dist: np.ndarray, labels: np.ndarray, band_m: float,
                       params: SegmentationParams) -> np.ndarray:
    """Labels with the flat parts of objects given back: points in the removal band (closer to
    the plane than ``band_m``, not below it) whose chromaticity is not the table's (a shadow keeps
    the table's chromaticity; a steel blade or a white handle does not), joined to the cluster
    they touch (DBSCAN over them and the clusters), or a new cluster when they touch none (a knife
    lying flat)."""
    table = labels == PLANE_LABEL
    band = table & (dist > -params.plane_threshold_m) & (dist < band_m)
    ref = _chroma(colors[table & (np.abs(dist) < band_m)][:: max(1, int(table.sum()) // 50_000)])
    centre = np.median(ref, axis=0)
    spread = 1.4826 * np.median(np.linalg.norm(ref - centre, axis=1))
    off = np.linalg.norm(_chroma(colors[band]) - centre, axis=1) > max(params.chroma_min, params.chroma_sigmas * spread)
    cand = np.flatnonzero(band)[off]
    if len(cand) < params.min_cluster_points // 3:
        return labels
    kept = np.flatnonzero(labels >= 0)
    both = np.concatenate([kept, cand])
    sub = cluster_above(pts[both], replace(params, min_cluster_points=1))
    out = labels.copy()
    is_cand = np.zeros(len(both), bool)
    is_cand[len(kept):] = True
    n_old = int(labels.max()) + 1 if len(kept) else 0
    new = n_old
    for comp in np.unique(sub[sub >= 0]):
        members = sub == comp
        old = labels[both[members & ~is_cand]]
        if len(old):
            values, counts = np.unique(old, return_counts=True)
            out[both[members & is_cand]] = values[np.argmax(counts)]
        elif (members & is_cand).sum() >= params.min_cluster_points:
            out[both[members & is_cand]] = new
            new += 1
    return out


def merge_fragments(pts: np.ndarray, labels: np.ndarray, params: SegmentationParams) -> np.ndarray:
    """Clusters relabelled with each small fragment (under ``fragment_ratio`` of a neighbour's
    points, within ``fragment_gap_m`` of it) joined to that neighbour: a pan's handle seen apart
    from its body, the two sides of a bowl's rim cut by a nearer object. Relabelled 0.. by size."""
    from scipy.spatial import cKDTree

    n = int(labels.max()) + 1 if (labels >= 0).any() else 0
    if n < 2:
        return labels
    step = max(1, int((labels >= 0).sum()) // 40_000)
    idx = np.flatnonzero(labels >= 0)[::step]
    trees = {k: cKDTree(pts[idx[labels[idx] == k]]) for k in range(n)}
    sizes = np.bincount(labels[labels >= 0], minlength=n)
    parent = list(range(n))
    for small in np.argsort(sizes, kind="stable"):
        best, gap = None, params.fragment_gap_m
        for big in range(n):
            if big == small or sizes[small] > params.fragment_ratio * sizes[big]:
                continue
            d, _ = trees[big].query(trees[small].data, k=1, distance_upper_bound=gap)
            if np.isfinite(d).any() and d.min() < gap:
                best, gap = big, float(d.min())
        if best is not None:
            parent[small] = best
    root = lambda k: k if parent[k] == k else root(parent[k])  # noqa: E731
    merged = np.array([root(k) for k in range(n)])
    out = labels.copy()
    out[labels >= 0] = merged[labels[labels >= 0]]
    ids, counts = np.unique(out[out >= 0], return_counts=True)
    remap = {int(i): r for r, i in enumerate(ids[np.argsort(-counts, kind="stable")])}
    out[out >= 0] = [remap[int(v)] for v in out[out >= 0]]
    return out


def _describe(points: np.ndarray, plane: np.ndarray | None) -> dict:
    lo, hi = points.min(axis=0), points.max(axis=0)
    record = {"points": int(len(points)), "centroid": [round(float(v), 5) for v in points.mean(axis=0)],
              "extent": [round(float(v), 5) for v in hi - lo]}
    if plane is not None:
        record["height_m"] = round(float((points @ plane[:3] + plane[3]).max()), 5)
    return record


def named_group(names: np.ndarray, margin: float = NAME_MARGIN) -> list[int]:
    """The clusters a relation chooses among: the two best name scores (a relation says several
    objects of the kind stand there) and any other within ``margin`` of the best."""
    names = np.asarray(names, np.float64)
    top = set(np.argsort(-names, kind="stable")[:2].tolist())
    return sorted(top | set(np.flatnonzero(names >= names.max() - margin).tolist()))


def pick(clusters: list[dict], relation: str | None, camera_pose=None,
         names: np.ndarray | None = None, margin: float = NAME_MARGIN) -> tuple[int | None, str, list[str]]:
    """(index, rule, warnings) of the target instance among ``clusters`` (module docstring, 4.-5.).
    ``names``: each cluster's score against the instruction's object word (grounding.naming):
    without a relation the best of them is the target; with one, the relation chooses among
    named_group's clusters."""
    if names is not None and len(clusters) > 1:
        names = np.asarray(names, np.float64)
        listed = ", ".join(f"{s:.3f}" for s in names)
        if relation is None:
            return int(np.argmax(names)), f"by name: the best name score ({listed})", []
        named = named_group(names, margin)
        i, rule, warnings = pick([clusters[k] for k in named], relation, camera_pose)
        return named[i], (f"by name: {len(named)} of {len(clusters)} clusters named ({listed}); "
                          f"then {rule}"), warnings
    if not clusters:
        return None, "none", []
    c = np.array([cl["centroid"] for cl in clusters], np.float64)
    n = np.array([cl["points"] for cl in clusters])
    if camera_pose is not None:
        T = np.asarray(camera_pose, np.float64)
        cam = (c - T[:3, 3]) @ T[:3, :3]          # centroids in the camera frame (OpenCV: x right, z forward)
        origin = T[:3, 3]
    else:
        cam, origin = c, np.zeros(3)
    dist = np.linalg.norm(c - origin, axis=1)
    warnings = []
    if relation in ("left", "right"):
        i = int(np.argmin(cam[:, 0]) if relation == "left" else np.argmax(cam[:, 0]))
        return i, f"relation {relation}: the cluster with the {'smallest' if relation == 'left' else 'largest'} camera x", warnings
    if relation in ("front", "nearest"):
        return int(np.argmin(dist)), f"relation {relation}: the cluster nearest the camera", warnings
    if relation == "back":
        return int(np.argmax(dist)), "relation back: the cluster farthest from the camera", warnings
    if relation == "largest":
        return int(np.argmax(n)), "relation largest: the cluster with the most points", warnings
    if relation == "smallest":
        return int(np.argmin(n)), "relation smallest: the cluster with the fewest points", warnings
    if relation is not None:
        warnings.append(f"relation {relation!r} is not one the scene segmentation knows; the default rule applies")
    big = np.flatnonzero(n >= 0.5 * n.max())
    if len(big) == 1:
        return int(big[0]), "default: the largest cluster", warnings
    if camera_pose is not None:
        off_axis = np.linalg.norm(cam[big, :2] / np.maximum(cam[big, 2:3], 1e-6), axis=1)
    else:
        off_axis = np.linalg.norm(c[big] - c.mean(axis=0), axis=1)
    i = int(big[np.argmin(off_axis)])
    warnings.append(f"{len(clusters)} objects stand on the table and the instruction names no relation "
                    f"(left, right, front, back, nearest, largest): took the most central of the "
                    f"{len(big)} largest")
    return i, "default: the most central of the clusters with at least half the largest's points", warnings


def _whole(pts: np.ndarray, reason: str) -> SceneSegmentation:
    return SceneSegmentation(labels=np.zeros(len(pts), np.int32), plane=None, table_z=None,
                             clusters=[_describe(pts, None)], chosen=0,
                             rule="no support plane: the whole cloud is the object",
                             warnings=[reason + "; the whole cloud is taken as the object and no table filter applies"])


def segment_scene(points: np.ndarray, *, relation: str | None = None, camera_pose=None, seed: int = 0,
                  params: SegmentationParams = SegmentationParams(), require_plane: bool = True,
                  colors: np.ndarray | None = None, namer=None) -> SceneSegmentation:
    """Plane, clusters and the chosen instance of a scene cloud (module docstring).

    Without a support plane: ``require_plane`` raises with a hint; otherwise the whole cloud is
    one cluster (a cloud of the object alone), table_z is None and a warning says so.
    ``namer``: a callable scoring a list of (points, colors) clusters against the instruction's
    object word ((C,) scores; grounding.naming.name_scores bound to a scorer and a word), used
    when several clusters stand on the table and colours are known.
    """
    pts = np.asarray(points, np.float64)
    camera_position = None if camera_pose is None else np.asarray(camera_pose, np.float64)[:3, 3]
    plane, inlier, sigma = fit_support_plane(pts, SegmentationParams() if params is None else params,
                                             camera_position, seed)
    if plane is None:
        reason = sigma
        if require_plane:
            raise NoSupportPlaneError(reason, hint="aim the camera so the table shows around the objects, or pass "
                                                 "a cloud of the object alone (it is then used whole)")
        return _whole(pts, reason)
    dist = pts @ plane[:3] + plane[3]
    height = max(params.min_height_m, 4.0 * sigma)
    above = (dist > height) & (dist < params.max_height_m)
    labels = np.full(len(pts), PLANE_LABEL, np.int32)
    labels[dist >= params.max_height_m] = NOISE_LABEL
    labels[above] = cluster_above(pts[above], params)
    if colors is not None:
        labels = recover_flat_parts(pts, np.asarray(colors), dist, labels, height, params)
    labels = merge_fragments(pts, labels, params)
    sectors = None
    if (labels >= 0).sum() >= 50:
        basis = _plane_basis(plane[:3])
        sectors = surrounding_sectors(pts[labels == PLANE_LABEL] @ basis.T, pts[labels == 0] @ basis.T)
        if sectors < params.min_support_sectors:
            reason = (f"no support plane: the largest plane ({float(inlier.mean()):.0%} of the points) reaches past "
                      f"what stands on it in {sectors} of {SECTORS} directions (at least "
                      f"{params.min_support_sectors} needed); it looks like a face of the object, not a table")
            if require_plane:
                raise NoSupportPlaneError(reason, hint="aim the camera so the table shows around the objects, or "
                                                     "pass a cloud of the object alone (it is then used whole)")
            return _whole(pts, reason)
    n_clusters = int(labels.max()) + 1 if (labels >= 0).any() else 0
    clusters = [_describe(pts[labels == k], plane) for k in range(n_clusters)]
    names = None
    if namer is not None and colors is not None and n_clusters > 1:
        cols = np.asarray(colors)
        names = np.asarray(namer([(pts[labels == k], cols[labels == k]) for k in range(n_clusters)]), np.float64)
        for cluster, score in zip(clusters, names):
            cluster["name_score"] = round(float(score), 4)
    chosen, rule, warnings = pick(clusters, relation, camera_pose, names)
    table_z = None
    if chosen is None:
        warnings.append("the table holds nothing: no cluster of at least "
                        f"{params.min_cluster_points} points stands on the plane")
    if abs(plane[2]) < np.cos(np.radians(20)):
        warnings.append(f"the table's normal is {np.degrees(np.arccos(abs(plane[2]))):.0f} deg off the cloud's z "
                        "axis: no table height in this frame, the generator's table filter is off")
    else:
        at = np.asarray(clusters[chosen]["centroid"]) if chosen is not None else pts[labels == PLANE_LABEL].mean(0)
        table_z = float(-(plane[0] * at[0] + plane[1] * at[1] + plane[3]) / plane[2])
    return SceneSegmentation(labels=labels, plane=plane, table_z=table_z, clusters=clusters, chosen=chosen,
                             rule=rule, warnings=warnings, plane_inliers=int(inlier.sum()),
                             plane_sigma_m=round(float(sigma), 6), support_sectors=sectors)


# --- evaluation only (reads ground truth) ---------------------------------------------------
def instance_of(object_id: np.ndarray, mask: np.ndarray) -> int | None:
    """The ground-truth object a set of points mostly is (majority id, objects only)."""
    ids = np.asarray(object_id)[np.asarray(mask, bool)]
    ids = ids[ids >= 0]
    if len(ids) == 0:
        return None
    values, counts = np.unique(ids, return_counts=True)
    return int(values[np.argmax(counts)])


def evaluate(seg: SceneSegmentation, object_id: np.ndarray, table_id: int = -2) -> dict:
    """The chosen instance against ground truth: which object it is, IoU, table points kept."""
    chosen = seg.chosen_mask()
    obj = instance_of(object_id, chosen)
    truth = np.asarray(object_id) == obj if obj is not None else np.zeros(len(chosen), bool)
    inter, union = int((chosen & truth).sum()), int((chosen | truth).sum())
    return {"object_index": obj, "instance_iou": inter / union if union else 0.0,
            "precision": inter / max(int(chosen.sum()), 1), "recall": inter / max(int(truth.sum()), 1),
            "table_points_in_instance": int((chosen & (np.asarray(object_id) == table_id)).sum())}
