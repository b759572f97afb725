"""The training-side view of the dataset: (partial cloud, grasp, label) samples of one split.

``GraspViewDataset`` is a ``generation.dataset.GraspDataset``: sample ``i`` is one grasp of one
instance seen in one of ``views_per_instance`` rendered views (instance-major, then view,
then grasp). With ``per_view=True`` sample ``i`` is one view with all its grasps (G, 4, 4) and
labels (G,) instead: the training loops then draw several grasps of one cloud per step, so a
step sees several modes of the object for one encoding. Clouds come from the ViewCache
(rendered on first use); each sample then gets its own online augmentation from
perception.augment (yaw + small tilt, dropout, a planar crop, noise), seeded by (seed, index,
epoch), and the grasp is moved by the same rigid transform. ``part_balance`` (per_view only)
gives the grasps of a view draw weights that even out the parts under the fingers; ``exclude``
leaves instances out by name. Clouds are
resampled back to ``n_points`` so every sample has the same shape.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from ovgrasp_studio.datagen.dataset import InstanceGrasps, check_split, read_instance, read_manifest
from ovgrasp_studio.datagen.views import N_POINTS, GraspView, ViewCache, prerender, view_seed
from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.generation.dataset import GraspSample
from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES
from ovgrasp_studio.perception.augment import AugmentConfig, augment_cloud
from ovgrasp_studio.perception.cloud import PointCloud

# The paper's online augmentations minus the random camera, which is chosen at render time.
ONLINE_AUGMENT = AugmentConfig(random_view=False, rotate_z=True, max_tilt=math.radians(5), dropout=0.1,
                               crop_probability=0.3, max_crop_fraction=0.25, noise_std=0.002)


def part_balanced_weights(finger_parts: np.ndarray, exponent: float) -> np.ndarray:
    """(G,) draw weights that even out the parts under the fingers of G grasps of one object.

    Each grasp stands for the rarest part it touches (a finger on no part, -1, counts as a part
    of its own) and weighs count(part) ** -exponent: 0 draws grasps uniformly, 1 draws every
    part equally often. Why: a generator trained on the raw draw under-samples small parts
    (mug handles: 22 % of held data grasps, 5.6 % of held samples), and the ranking can only
    choose among what was sampled.
    """
    parts = np.asarray(finger_parts).reshape(-1, 2)
    if exponent == 0 or len(parts) == 0:
        return np.ones(len(parts))
    # grasps touching each part (a grasp on two parts counts for both; it represents the rarer one)
    keys, counts = np.unique(np.concatenate([parts[:, 0], parts[parts[:, 1] != parts[:, 0], 1]]),
                             return_counts=True)
    count = dict(zip(keys.tolist(), counts.tolist()))
    rarest = np.array([min(count[a], count[b]) for a, b in parts.tolist()], np.float64)
    weights = rarest ** -float(exponent)
    return weights / weights.mean()


def resample_points(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Exactly n points: a random subset when there are more, all plus random repeats when fewer."""
    m = len(points)
    if m == n:
        return points
    if m > n:
        return points[np.sort(rng.choice(m, n, replace=False))]
    return np.concatenate([points, points[rng.integers(0, m, n - m)]])


class GraspViewDataset:
    """Samples of one split of the dataset at ``root`` (see the module docstring)."""

    def __init__(self, root, split: str = "train", *, views_per_instance: int = 4, positives_only: bool = False,
                 augment: AugmentConfig | None = ONLINE_AUGMENT, categories=None, seed: int = 0,
                 n_points: int = N_POINTS, cache: ViewCache | None = None, memory_views: int = 4096,
                 per_view: bool = False, part_balance: float = 0.0, exclude=()):
        check_split(split)
        if views_per_instance < 1 or n_points < 1:
            raise InvalidInputError("views_per_instance and n_points must be positive")
        if not 0 <= part_balance <= 1:
            raise InvalidInputError(f"part_balance {part_balance} is outside [0, 1]",
                                    "0 draws grasps uniformly, 1 draws every part equally often")
        if part_balance and not per_view:
            raise InvalidInputError("part_balance weights the grasps of one view, so it needs per_view=True")
        if augment is not None and augment.random_view:
            raise InvalidInputError("the reader's augment must not ask for random views (they are chosen at render time)",
                                    hint="use datagen.reader.ONLINE_AUGMENT or AugmentConfig(random_view=False, ...)")
        manifest = read_manifest(root)
        names = [e["name"] for e in manifest["instances"] if e["split"] == split
                 and (categories is None or e["name"].split("/")[0] in categories) and e["name"] not in set(exclude)]
        held = sorted({n.split("/")[0] for n in names} & set(HELDOUT_CATEGORIES))
        if split == "train" and held:
            raise InvalidInputError(f"the training split at {root} holds held-out (zero-shot) categories: {', '.join(held)}",
                                    hint="no weights may train on them (objects/splits.py); regenerate the data without them")
        if not names:
            raise NotFoundError(f"the dataset at {root} has no {split} instances"
                                + (f" of {', '.join(categories)}" if categories else ""),
                                hint="run `ovgrasp-studio datagen` for these categories first")
        self.root, self.split, self.seed, self.epoch = root, split, int(seed), 0
        self.views_per_instance, self.n_points, self.augment = int(views_per_instance), int(n_points), augment
        self.cache = cache or ViewCache()
        self.instances: list[InstanceGrasps] = [read_instance(root, split, n) for n in names]
        self._rows = [np.flatnonzero(g.label == 1) if positives_only else np.arange(len(g)) for g in self.instances]
        if positives_only and not all(len(r) for r in self._rows):
            empty = [g.name for g, r in zip(self.instances, self._rows) if not len(r)]
            self.instances = [g for g, r in zip(self.instances, self._rows) if len(r)]
            self._rows = [r for r in self._rows if len(r)]
            if not self.instances:
                raise NotFoundError(f"no {split} instance has a positive grasp ({', '.join(empty[:5])} ...)",
                                    hint="run `ovgrasp-studio datagen` again; every instance should have verified grasps")
        self.per_view, self.part_balance = bool(per_view), float(part_balance)
        self._weights = [part_balanced_weights(g.finger_parts[r], self.part_balance) if self.part_balance
                         else None for g, r in zip(self.instances, self._rows)]
        per_instance = np.array([(1 if self.per_view else len(r)) * self.views_per_instance for r in self._rows])
        self._offsets = np.concatenate([[0], np.cumsum(per_instance)])
        if self.per_view:   # 1 if the view has any positive
            self.labels = np.repeat([float((g.label[r] == 1).any()) for g, r in zip(self.instances, self._rows)],
                                    self.views_per_instance).astype(np.float32)
        else:
            self.labels = np.concatenate([np.tile(g.label[r], self.views_per_instance).astype(np.float32)
                                          for g, r in zip(self.instances, self._rows)])
        self._views: OrderedDict = OrderedDict()
        self._memory_views = int(memory_views)

    def __len__(self) -> int:
        return int(self._offsets[-1])

    def set_epoch(self, epoch: int) -> None:
        """Change the augmentation draw of every sample (the same epoch gives the same samples)."""
        self.epoch = int(epoch)

    def locate(self, index: int) -> tuple[int, int, int]:
        """(instance number, view number, row in the instance file) of sample ``index``
        (row -1 with ``per_view``: the sample holds all rows)."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"sample {index} is out of range for {len(self)} samples")
        index = int(index) % len(self)
        inst = int(np.searchsorted(self._offsets, index, side="right") - 1)
        local = index - int(self._offsets[inst])
        if self.per_view:
            return inst, local, -1
        rows = self._rows[inst]
        return inst, local // len(rows), int(rows[local % len(rows)])

    def view(self, inst: int, view: int) -> GraspView:
        key = (inst, view)
        cached = self._views.get(key)
        if cached is None:
            grasps = self.instances[inst]
            cached = self.cache.view(grasps, view_seed(grasps.name, view, self.seed))
            self._views[key] = cached
            while len(self._views) > self._memory_views:
                self._views.popitem(last=False)
        else:
            self._views.move_to_end(key)
        return cached

    def __getitem__(self, index: int) -> GraspSample:
        inst, v, row = self.locate(index)
        view = self.view(inst, v)
        rows = self._rows[inst] if self.per_view else row
        cloud, grasp = view.cloud, view.grasps[rows].astype(np.float64)
        rng = np.random.default_rng([self.seed, int(index) % len(self), self.epoch])
        if self.augment is not None:
            moved, T = augment_cloud(PointCloud(points=cloud), self.augment, rng)
            cloud, grasp = moved.points, T @ grasp
        cloud = resample_points(np.asarray(cloud, np.float32), self.n_points, rng)
        labels = view.labels[rows].astype(np.float32) if self.per_view else float(view.labels[row])
        weight = self._weights[inst] if self.per_view else None
        return GraspSample(cloud=cloud, grasp=grasp.astype(np.float32), label=labels, weight=weight)

    def prerender(self, workers: int | None = None, progress: bool = True, skip_stale: bool = False) -> int:
        """Render every view of this split into the disk cache now, on ``workers`` processes
        (default all cores); returns how many had to be rendered. ``skip_stale``: see
        ``unrendered_instances``."""
        tasks = [(g.name, view_seed(g.name, v, self.seed), g.record["mesh_hash"])
                 for g in self.instances for v in range(self.views_per_instance)]
        return prerender(tasks, self.cache, workers=workers, progress=progress, skip_stale=skip_stale)

    def unrendered_instances(self) -> list[str]:
        """Instances with a view missing from the disk cache: after ``prerender(skip_stale=True)``,
        those whose library mesh changed since labelling (pass them as ``exclude``)."""
        return [g.name for g in self.instances
                if not all(self.cache.path(g.name, view_seed(g.name, v, self.seed)).exists()
                           for v in range(self.views_per_instance))]


def load_split(root, split: str = "train", **kwargs) -> GraspViewDataset:
    """The samples of ``split`` ("train" or "test"); keyword arguments go to GraspViewDataset."""
    return GraspViewDataset(root, split, **kwargs)
