"""Training crops for the offline scorer, made on the real inference path (no domain gap).

For each library object of a seen category (objects/splits.py: held-out categories are refused):
``observe`` with the label-free materials (redrawn per observation), the depth sensor's noise,
a random camera and the usual cloud augmentations → ``render_views`` (6 views, 256 px, as at
inference) → per view a pool of masks labelled by the ground truth that rides along the cloud
(``part_id``, read here and only here, for labels):

- every visible part's exact mask (pixel → point → part id) and the whole object;
- imperfect versions, as SAM makes them: eroded/dilated parts, partial parts (a half-plane
  cut), unions of two parts, blobs (over-segmentation fragments), the object with its
  silhouette bled into the background, and the geometric patches the fast SAM mode seeds
  its prompts with (single patches, and the union of one part's patches);
- optionally real SAM masks (fast mode) for a fraction of the objects.

Each mask's label is its pixel IoU with every part and with the whole object, so training can
tell a perfect handle mask from a half one. The hard negatives are the other parts of the same
object: they are in the same view's pool and compete with the right mask in the loss. Crops
carry the view's normals and relative depth when the config asks for them (geometry.py). Each
observation is rendered once into ``cache_dir()/scorer/obs-<recipe>/<name>-<k>-<mesh>.npz`` and
reused, so a larger library renders only its new objects and a killed run resumes where it
stopped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from ovgrasp_studio.atomic import load_npz, save_npz
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.scorer.dual_encoder import DualEncoderConfig, tower_input
from ovgrasp_studio.paths import cache_dir
from ovgrasp_studio.progress import bar as progress_bar

DATA_VERSION = 5          # bump when the recipe changes: the cache key includes it
MAX_PARTS = 4             # relevance columns: parts 0..3, then the whole object
WHOLE = MAX_PARTS


@dataclass(frozen=True)
class CropDatasetSpec:
    instances: tuple[str, ...]           # library names, e.g. ("mug/000", ...)
    observations: int = 1               # observations (random cameras) per instance
    n_views: int = 6
    image_size: int = 256
    sam_fraction: float = 0.0           # share of observations that also get real SAM (fast mode) masks
    sensor_depth: bool = True           # the depth sensor's noise model, as every observation the method sees
    min_pixels: int = 30                # a part smaller than this in a view gets no exact mask
    seed: int = 0

    def key(self, config: DualEncoderConfig) -> str:
        """The recipe of one observation's crops (everything but which instances and how many)."""
        d = dataclasses.asdict(self)
        for k in ("instances", "observations"):
            d.pop(k)
        d["crop"] = [config.crop_size, config.local_margin, config.context_margin, config.min_side, config.geometry]
        d["version"] = DATA_VERSION
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def train_instances(categories=None, indices=range(0, 20)) -> tuple[str, ...]:
    """Instances of the seen categories (default: every seen library category) at ``indices``."""
    from ovgrasp_studio.objects.library import categories as all_categories
    from ovgrasp_studio.objects.splits import seen_categories

    cats = seen_categories(all_categories()) if categories is None else list(categories)
    refuse_heldout(cats)
    return tuple(f"{c}/{i:03d}" for c in cats for i in indices)


def refuse_heldout(categories) -> None:
    from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES

    held = sorted(set(categories) & set(HELDOUT_CATEGORIES))
    if held:
        raise InvalidInputError(f"{', '.join(held)} are held-out (zero-shot) categories: the scorer never trains on them",
                                hint="see objects/splits.py; train on the seen categories")


def seen_training_categories() -> list[str]:
    """The categories the crop sets index: every seen library category, sorted."""
    from ovgrasp_studio.objects.library import categories
    from ovgrasp_studio.objects.splits import seen_categories

    return sorted(seen_categories(categories()))


# --------------------------------------------------------------------------- mask pools

def _disk(r: int) -> np.ndarray:
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    return x * x + y * y <= r * r


def imperfect_masks(part_masks: list[np.ndarray], whole: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """SAM-like variants of the exact masks (see module docstring)."""
    out = []
    for m in part_masks:
        kind = rng.integers(4)
        if kind == 0:
            v = ndimage.binary_erosion(m, _disk(int(rng.integers(1, 4))))
        elif kind == 1:
            v = ndimage.binary_dilation(m, _disk(int(rng.integers(1, 5))))
        else:                                        # keep one side of a random line through the part
            ys, xs = np.nonzero(m)
            c = np.array([xs.mean(), ys.mean()])
            a = rng.uniform(0, 2 * np.pi)
            d = (xs - c[0]) * np.cos(a) + (ys - c[1]) * np.sin(a)
            cut = np.quantile(d, rng.uniform(0.3, 0.7))
            v = np.zeros_like(m)
            keep = d >= cut if kind == 2 else d <= cut
            v[ys[keep], xs[keep]] = True
        out.append(v)
    if len(part_masks) >= 2:
        i, j = rng.choice(len(part_masks), 2, replace=False)
        out.append(part_masks[i] | part_masks[j])
    ys, xs = np.nonzero(whole)
    k = rng.integers(len(ys))
    r = rng.uniform(0.15, 0.4) * np.sqrt(len(ys))                 # a blob of a few % to ~half the object
    yy, xx = np.mgrid[:whole.shape[0], :whole.shape[1]]
    out.append(whole & ((yy - ys[k]) ** 2 + (xx - xs[k]) ** 2 <= r * r))
    out.append(ndimage.binary_dilation(whole, _disk(int(rng.integers(2, 6)))))
    return [v for v in out if v.sum() >= 10]


def patch_masks(patch_map: np.ndarray, part_of_patch: np.ndarray, rng: np.random.Generator,
                min_pixels: int = 30) -> list[np.ndarray]:
    """Masks like the fast SAM mode's: single geometric patches, and the union of the patches of one part."""
    ids, counts = np.unique(patch_map[patch_map >= 0], return_counts=True)
    ids = ids[counts >= min_pixels]
    if len(ids) == 0:
        return []
    out = [patch_map == j for j in rng.choice(ids, size=min(2, len(ids)), replace=False)]
    j = rng.choice(ids)
    same = [k for k in ids if part_of_patch[k] == part_of_patch[j]]
    if len(same) > 1:
        out.append(np.isin(patch_map, same))
    return out


def relevance(masks: np.ndarray, part_map: np.ndarray, n_parts: int) -> np.ndarray:
    """(M, MAX_PARTS + 1) float32 pixel IoU of each mask with parts 0..n-1 and the whole object (col WHOLE)."""
    rel = np.zeros((len(masks), MAX_PARTS + 1), np.float32)
    regions = [part_map == p for p in range(n_parts)] + [None] * (MAX_PARTS - n_parts) + [part_map >= 0]
    flat = masks.reshape(len(masks), -1)
    for c, region in enumerate(regions):
        if region is None or not region.any():
            continue
        r = region.ravel()
        inter = (flat & r).sum(axis=1)
        union = (flat | r).sum(axis=1)
        rel[:, c] = inter / np.maximum(union, 1)
    return rel


# --------------------------------------------------------------------------- one observation

def observation_crops(name: str, seed: int, spec: CropDatasetSpec, config: DualEncoderConfig,
                      use_sam: bool = False) -> dict[str, np.ndarray]:
    """Crops and labels of one observation of one object (every view's pool)."""
    from ovgrasp_studio.grounding.sam.seeds import segment_cloud
    from ovgrasp_studio.grounding.scorer.geometry import geometry_image
    from ovgrasp_studio.grounding.views import render_views
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.perception.augment import AugmentConfig
    from ovgrasp_studio.perception.depth_noise import SENSOR
    from ovgrasp_studio.perception.observe import observe

    refuse_heldout([name.split("/")[0]])                 # before anything of it is built
    rng = np.random.default_rng([spec.seed, seed, int(hashlib.sha256(name.encode()).hexdigest()[:8], 16)])
    obj = load_object(name)
    # another draw of the label-free materials for each observation: more looks per shape
    obj = dataclasses.replace(obj, meta={**obj.meta, "material_salt": int(rng.integers(1, 1 << 30))})
    obs = observe([obj], seed=int(rng.integers(1 << 31)), augment=AugmentConfig(random_view=True), allow_repeats=True,
                  depth_noise=SENSOR if spec.sensor_depth else None)
    cloud = obs.cloud
    views = render_views(cloud.points, cloud.colors, spec.n_views, spec.image_size)
    patches = segment_cloud(cloud.points, n_segments=12)           # the fast SAM mode's seed patches
    part_of_patch = np.array([np.bincount(cloud.part_id[patches == j]).argmax() if (patches == j).any() else -1
                              for j in range(int(patches.max()) + 1)])
    sam_masks = None
    if use_sam:
        from ovgrasp_studio.grounding.sam import default_sam, segment_views_fast
        sam_masks = [vm.masks for vm in segment_views_fast(default_sam(), views, cloud.points)]
    n_parts = len(obj.part_names)
    xs, rels, view_ids, sources = [], [], [], []
    for v, view in enumerate(views):
        part_map = np.where(view.index >= 0, cloud.part_id[np.maximum(view.index, 0)], -1)
        whole = part_map >= 0
        if whole.sum() < spec.min_pixels:
            continue
        exact = [part_map == p for p in range(n_parts) if (part_map == p).sum() >= spec.min_pixels]
        patch_map = np.where(view.index >= 0, patches[np.maximum(view.index, 0)], -1)
        pool = exact + [whole] + imperfect_masks(exact, whole, rng) + patch_masks(patch_map, part_of_patch, rng,
                                                                                  spec.min_pixels)
        source = [0] * (len(exact) + 1) + [1] * (len(pool) - len(exact) - 1)
        if sam_masks is not None and len(sam_masks[v]):
            pool += list(sam_masks[v])
            source += [2] * len(sam_masks[v])
        masks = np.stack(pool)
        geometry = geometry_image(view) if config.geometry else None
        xs.append(tower_input(view.rgb, masks, config, geometry))
        rels.append(relevance(masks, part_map, n_parts))
        view_ids += [v] * len(masks)
        sources += source
    if obj.category not in seen_training_categories():
        raise InvalidInputError(f"{name} is not of a library category", hint="train on procedural instances")
    return {"x": np.concatenate(xs), "rel": np.concatenate(rels),
            "view": np.asarray(view_ids, np.int16), "source": np.asarray(sources, np.int8),
            "category": np.array(obj.category)}


def _worker(args) -> tuple[Path, dict[str, np.ndarray]]:
    name, seed, spec, config, use_sam, root, path = args
    import torch
    torch.set_num_threads(1)
    out = observation_crops(name, seed, spec, config, use_sam)
    out["name"] = np.array(name)
    save_npz(path, root=root, **out)        # below root only through real folders (safepath)
    return path, out


def _cached(path: Path) -> dict[str, np.ndarray] | None:
    """An observation's cached crops; None (render it again) when missing, damaged or a link."""
    if path.is_symlink() or not path.is_file():
        return None
    try:
        return load_npz(path)
    except (OSError, ValueError, zipfile.BadZipFile):
        return None


# --------------------------------------------------------------------------- the cached set

@dataclass(frozen=True, eq=False)
class CropDataset:
    x: np.ndarray            # (N, C, S, S) uint8 tower inputs
    rel: np.ndarray          # (N, MAX_PARTS + 1) float32 IoU with parts 0..MAX_PARTS-1 and the whole object
    category: np.ndarray     # (N,) int16 index into sorted category names
    group: np.ndarray        # (N,) int32 one id per (observation, view): the masks that compete at inference
    instance: np.ndarray     # (N,) int32 index into names
    source: np.ndarray       # (N,) int8 0 exact, 1 imperfect, 2 SAM
    names: tuple[str, ...]
    categories: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.x)

    def subset(self, keep: np.ndarray) -> "CropDataset":
        return dataclasses.replace(self, **{f: getattr(self, f)[keep] for f in
                                            ("x", "rel", "category", "group", "instance", "source")})

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"x": self.x, "rel": self.rel, "category": self.category, "group": self.group,
                "instance": self.instance, "source": self.source, "names": np.array(self.names, dtype=np.str_),
                "categories": np.array(self.categories, dtype=np.str_)}

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> "CropDataset":
        return cls(x=a["x"], rel=a["rel"].astype(np.float32), category=a["category"], group=a["group"],
                   instance=a["instance"], source=a["source"], names=tuple(a["names"].tolist()),
                   categories=tuple(a["categories"].tolist()))


def build_crop_dataset(spec: CropDatasetSpec, config: DualEncoderConfig = DualEncoderConfig(), *,
                       workers: int = 1, progress: bool = True, cache: bool = True,
                       path: str | Path | None = None) -> CropDataset:
    """Render (or load from the per-observation cache) the crop set of ``spec``.

    ``path``: the folder of the observation files (default ``cache_dir()/scorer/obs-<recipe>``);
    ``cache=False`` renders into a temporary folder and keeps nothing.
    """
    import tempfile

    if not spec.instances:
        raise InvalidInputError("the crop dataset needs at least one instance", hint="e.g. train_instances()")
    refuse_heldout({n.split("/")[0] for n in spec.instances})
    scratch = None if cache else tempfile.TemporaryDirectory(prefix="ovgrasp-crops-")
    # root: the folder trusted as it is; below it no write follows a link (a planted one is refused)
    if scratch is not None:
        folder = root = Path(scratch.name)
    elif path:
        folder = root = Path(path)
    else:
        root = cache_dir()
        folder = root / "scorer" / f"obs-{spec.key(config)}"
    from ovgrasp_studio.objects.library import load_object

    # the mesh's hash names the file: a library change re-renders what it changed, never reuses it
    shapes = {name: load_object(name).mesh_hash[:12] for name in spec.instances}
    jobs = []
    every = int(round(1 / spec.sam_fraction)) if spec.sam_fraction > 0 else 0
    for i, name in enumerate(spec.instances):
        for o in range(spec.observations):
            k = i * spec.observations + o
            file = folder / f"{name.replace('/', '_')}-{o}-{shapes[name]}.npz"
            jobs.append((name, o, spec, config, bool(every) and k % every == 0, root, file))
    done = {job[-1]: r for job in jobs if (r := _cached(job[-1])) is not None}
    todo = [job for job in jobs if job[-1] not in done]
    bar = progress_bar(len(todo), "rendering scorer crops", unit="obs", enabled=progress and bool(todo))
    if workers > 1 and len(todo) > 1:
        import multiprocessing as mp
        with mp.get_context("spawn").Pool(workers) as pool:
            for file, r in pool.imap(_worker, todo):
                done[file] = r
                bar.update(1)
    else:
        for job in todo:
            file, r = _worker(job)
            done[file] = r
            bar.update(1)
    bar.close()
    results = [done[job[-1]] for job in jobs]
    if scratch is not None:
        scratch.cleanup()
    category_ids = seen_training_categories()
    names = tuple(dict.fromkeys(str(r["name"]) for r in results))
    groups, offset = [], 0
    for r in results:
        groups.append(r["view"].astype(np.int32) + offset)
        offset += spec.n_views
    ds = CropDataset(x=np.concatenate([r["x"] for r in results]), rel=np.concatenate([r["rel"] for r in results]),
                     category=np.concatenate([np.full(len(r["view"]), category_ids.index(str(r["category"])), np.int16)
                                              for r in results]), group=np.concatenate(groups),
                     instance=np.concatenate([np.full(len(r["view"]), names.index(str(r["name"])), np.int32)
                                              for r in results]),
                     source=np.concatenate([r["source"] for r in results]), names=names,
                     categories=tuple(category_ids))
    return ds
