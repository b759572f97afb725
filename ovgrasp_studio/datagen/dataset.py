"""The on-disk format of the grasp dataset (version ``grasps-v1``) and its raw reader.

Layout under the dataset root::

    manifest.json                    version, config, one entry per finished instance, totals
    <split>/<category>/<NNN>.npz     the labels of one instance (object frame, compressed)
    <split>/<category>/<NNN>.json    counts, timing, seed, config hash, software versions

Arrays of ``<NNN>.npz`` (M grasps; nothing is pickled, names are unicode arrays):

    poses         (M, 4, 4) float32  hand pose in the object frame (gripper.py convention;
                                     the object rests on the table plane z = 0)
    label         (M,) uint8         1 = held in the MuJoCo trial, 0 = failed
    reason        (M,) int8          index into reason_names (simulation.outcome.REASONS)
    kind          (M,) int8          index into kind_names: antipodal | perturbed
    source        (M,) int32         for perturbed poses the row of the positive they came from, else -1
    finger_parts  (M, 2) int8        part under the (left, right) finger after closing, -1 = none
    contacts      (M, 2, 3) float32  antipodal contact points p1, p2 (NaN for perturbed poses)
    drift         (M,) float32       object motion in the hand when judged (m)
    trial_seed    (M,) int32         the seed of the trial (reproduces the outcome bit for bit)
    reason_names, kind_names, part_names   (unicode arrays)

The JSON is written after the npz, both atomically: an instance is finished when its JSON exists.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ovgrasp_studio.atomic import load_npz, save_npz, write_json
from ovgrasp_studio.datagen.config import DATASET_VERSION
from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.simulation.outcome import REASONS

KINDS = ("antipodal", "perturbed")
SPLITS = ("train", "test")
MANIFEST = "manifest.json"
ARRAYS = ("poses", "label", "reason", "kind", "source", "finger_parts", "contacts", "drift", "trial_seed")


@dataclass(frozen=True, eq=False)
class InstanceGrasps:
    """The labelled grasps of one object instance (object frame)."""

    name: str
    split: str
    poses: np.ndarray
    label: np.ndarray
    reason: np.ndarray
    kind: np.ndarray
    source: np.ndarray
    finger_parts: np.ndarray
    contacts: np.ndarray
    drift: np.ndarray
    trial_seed: np.ndarray
    part_names: tuple[str, ...]
    record: dict

    def __post_init__(self):
        m = len(self.poses)
        shapes = {"poses": (m, 4, 4), "label": (m,), "reason": (m,), "kind": (m,), "source": (m,),
                  "finger_parts": (m, 2), "contacts": (m, 2, 3), "drift": (m,), "trial_seed": (m,)}
        for key, shape in shapes.items():
            if getattr(self, key).shape != shape:
                raise InvalidInputError(f"instance {self.name!r}: {key} has shape {getattr(self, key).shape}, expected {shape}",
                                        hint="the file is damaged or was not written by datagen: regenerate it")
        if not np.isfinite(self.poses).all():
            raise InvalidInputError(f"instance {self.name!r}: poses contain NaN or inf", hint="regenerate the instance")

    @property
    def category(self) -> str:
        return self.name.split("/")[0]

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def n_positive(self) -> int:
        return int(self.label.sum())

    @property
    def n_negative(self) -> int:
        return int(len(self.label) - self.label.sum())

    def reason_names(self) -> list[str]:
        return [REASONS[i] for i in self.reason]

    def to_arrays(self) -> dict[str, np.ndarray]:
        out = {key: getattr(self, key) for key in ARRAYS}
        out["reason_names"] = np.array(REASONS)
        out["kind_names"] = np.array(KINDS)
        out["part_names"] = np.array(self.part_names)
        return out


def check_split(split: str) -> str:
    if split not in SPLITS:
        raise InvalidInputError(f"unknown dataset split {split!r}", hint=f"use one of {', '.join(SPLITS)}")
    return split


def instance_stem(root: str | os.PathLike, split: str, name: str) -> Path:
    """``root/<split>/<category>/<NNN>`` (no suffix) for a library name ``category/NNN``."""
    category, _, index = name.partition("/")
    if not category or not index or "/" in index or ".." in name:
        raise InvalidInputError(f"instance name {name!r} is not of the form category/NNN")
    return Path(root) / check_split(split) / category / index


def is_finished(root, split: str, name: str) -> bool:
    stem = instance_stem(root, split, name)
    return stem.with_suffix(".json").exists() and stem.with_suffix(".npz").exists()


def read_record(root, split: str, name: str) -> dict:
    path = instance_stem(root, split, name).with_suffix(".json")
    if not path.exists():
        raise NotFoundError(f"no grasp labels for {name!r} ({split}) under {root}",
                            hint="run `ovgrasp-studio datagen` to generate them")
    record = json.loads(path.read_text())
    if record.get("dataset_version") != DATASET_VERSION:
        raise InvalidInputError(f"{path} is dataset version {record.get('dataset_version')!r}, not {DATASET_VERSION!r}",
                                hint="regenerate the dataset with this version of ovgrasp-studio")
    return record


def write_instance(root, grasps: InstanceGrasps) -> None:
    """npz first, then the JSON that marks the instance finished (both atomic)."""
    stem = instance_stem(root, grasps.split, grasps.name)
    save_npz(stem.with_suffix(".npz"), **grasps.to_arrays())
    write_json(stem.with_suffix(".json"), grasps.record)


def read_instance(root, split: str, name: str) -> InstanceGrasps:
    record = read_record(root, split, name)
    stem = instance_stem(root, split, name)
    arrays = load_npz(stem.with_suffix(".npz"))
    missing = [k for k in (*ARRAYS, "reason_names", "kind_names", "part_names") if k not in arrays]
    if missing:
        raise InvalidInputError(f"{stem}.npz lacks {', '.join(missing)}", hint="regenerate the instance")
    stored = tuple(arrays["reason_names"].tolist())
    if not set(stored) <= set(REASONS) or tuple(arrays["kind_names"].tolist()) != KINDS:
        raise InvalidInputError(f"{stem}.npz uses other reason or kind codes than this version",
                                hint="regenerate the dataset with this version of ovgrasp-studio")
    if stored != REASONS:     # written when the taxonomy had fewer reasons: the same names, other codes
        arrays["reason"] = np.array([REASONS.index(r) for r in stored], np.int8)[arrays["reason"]]
    return InstanceGrasps(name=name, split=split, part_names=tuple(arrays["part_names"].tolist()), record=record,
                          **{k: arrays[k] for k in ARRAYS})


def finished_instances(root, split: str | None = None) -> list[tuple[str, str]]:
    """(split, name) of every finished instance under root, sorted."""
    out = []
    for s in SPLITS if split is None else (check_split(split),):
        for path in sorted((Path(root) / s).glob("*/*.json")):
            if path.name.startswith(".") or not path.with_suffix(".npz").exists():
                continue
            out.append((s, f"{path.parent.name}/{path.stem}"))
    return out


def build_manifest(root, config: dict | None = None) -> dict:
    """The manifest of everything finished under root: per-instance entries and per-category totals."""
    entries, totals = [], {}
    for split, name in finished_instances(root):
        rec = read_record(root, split, name)
        c = rec["counts"]
        entries.append({"name": name, "split": split, "file": f"{split}/{name}.npz", "config_digest": rec["config_digest"],
                        "positives": c["positives"], "negatives": c["negatives"], "grasps": c["grasps"],
                        "antipodal_positives": c["antipodal_positives"], "trials": c["trials"],
                        "seconds": rec["timing"]["total_s"], "short": rec["short"]})
        t = totals.setdefault(split, {}).setdefault(name.split("/")[0], {"instances": 0, "positives": 0, "negatives": 0,
                                                                         "trials": 0, "seconds": 0.0, "short": 0})
        t["instances"] += 1
        t["positives"] += c["positives"]
        t["negatives"] += c["negatives"]
        t["trials"] += c["trials"]
        t["seconds"] = round(t["seconds"] + rec["timing"]["total_s"], 3)
        t["short"] += int(rec["short"])
    return {"dataset_version": DATASET_VERSION, "config": config, "instances": entries, "totals": totals}


def write_manifest(root, config: dict | None = None, extra: dict | None = None) -> dict:
    manifest = build_manifest(root, config)
    if extra:
        manifest.update(extra)
    write_json(Path(root) / MANIFEST, manifest)
    return manifest


def read_manifest(root) -> dict:
    path = Path(root) / MANIFEST
    if not path.exists():
        raise NotFoundError(f"no grasp dataset manifest at {path}", hint="run `ovgrasp-studio datagen` first")
    manifest = json.loads(path.read_text())
    if manifest.get("dataset_version") != DATASET_VERSION:
        raise InvalidInputError(f"{path} is dataset version {manifest.get('dataset_version')!r}, not {DATASET_VERSION!r}",
                                hint="regenerate the dataset with this version of ovgrasp-studio")
    return manifest
