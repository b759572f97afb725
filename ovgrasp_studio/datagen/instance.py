"""Label one object instance: antipodal candidates verified in MuJoCo, then perturbed negatives.

Candidates are drawn in rounds (each round sized from the feasibility and success rates seen
so far) and simulated one at a time until ``config.positives`` antipodal candidates have held,
or the trial or contact budget runs out (the record then says ``short``). Every verified
positive is perturbed ``perturb.per_positive`` times and each perturbed pose is simulated too:
its label is the trial's verdict. The result depends only on the instance, the seed and the
config, never on the worker that ran it.
"""

from __future__ import annotations

import functools
import importlib.metadata
import platform
import subprocess
import time
import zlib
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ovgrasp_studio.datagen.antipodal import sample_antipodal
from ovgrasp_studio.datagen.config import DATASET_VERSION, DatagenConfig
from ovgrasp_studio.datagen.dataset import KINDS, InstanceGrasps, check_split
from ovgrasp_studio.datagen.negatives import perturbed_candidates
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.simulation.outcome import REASONS, TrialOutcome
from ovgrasp_studio.simulation.trial import run_trial, scene_for

MAX_ROUND_CONTACTS = 50_000   # one sampling round's contacts (bounds the round's memory and time)


def instance_seed_sequence(name: str, seed: int) -> np.random.SeedSequence:
    """The instance's own random stream: independent of which other instances a run includes."""
    return np.random.SeedSequence([int(seed), zlib.crc32(name.encode())])


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The source checkout's commit (labels depend on the trial code, not only its parameters)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def software_versions() -> dict:
    out = {"python": platform.python_version(), "git_commit": git_commit()}
    for package in ("ovgrasp-studio", "numpy", "mujoco", "trimesh", "coacd"):
        try:
            out[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            out[package] = None
    return out


class _Rows:
    """Trial results accumulated row by row."""

    def __init__(self, obj: ObjectModel):
        self.obj = obj
        self.poses, self.label, self.reason, self.kind, self.source = [], [], [], [], []
        self.parts, self.contacts, self.drift, self.seed = [], [], [], []

    def part_id(self, part: str | None) -> int:
        return -1 if part is None else self.obj.part_names.index(part)

    def add(self, pose, outcome: TrialOutcome, kind: str, seed: int, source: int = -1, contacts=None) -> None:
        self.poses.append(np.asarray(pose, np.float32))
        self.label.append(int(outcome.success))
        self.reason.append(REASONS.index(outcome.reason))
        self.kind.append(KINDS.index(kind))
        self.source.append(source)
        self.parts.append([self.part_id(p) for p in outcome.finger_parts])
        self.contacts.append(np.full((2, 3), np.nan, np.float32) if contacts is None else np.asarray(contacts, np.float32))
        self.drift.append(outcome.drift_m)
        self.seed.append(seed)

    def arrays(self) -> dict[str, np.ndarray]:
        m = len(self.poses)
        return {
            "poses": np.asarray(self.poses, np.float32).reshape(m, 4, 4),
            "label": np.asarray(self.label, np.uint8),
            "reason": np.asarray(self.reason, np.int8),
            "kind": np.asarray(self.kind, np.int8),
            "source": np.asarray(self.source, np.int32),
            "finger_parts": np.asarray(self.parts, np.int8).reshape(m, 2),
            "contacts": np.asarray(self.contacts, np.float32).reshape(m, 2, 3),
            "drift": np.asarray(self.drift, np.float32),
            "trial_seed": np.asarray(self.seed, np.int32),
        }


def _round_size(first: int, used: int, feasible: int, trials: int, successes: int, needed: int, budget: int) -> int:
    """Contacts for the next round: enough for ~1.5x the candidates the missing positives need."""
    if used == 0:
        n = first
    else:
        success_rate = max(successes / trials, 0.1) if trials else 0.5
        feasible_rate = max(feasible / used, 1e-4)
        n = int(np.ceil(1.5 * needed / success_rate / feasible_rate))
    return int(min(max(n, first), MAX_ROUND_CONTACTS, budget))


def generate_instance(name: str, split: str, config: DatagenConfig = DatagenConfig(), seed: int = 0) -> InstanceGrasps:
    """Labelled grasps of the library object ``name`` (see the module docstring)."""
    check_split(split)
    t_start = time.perf_counter()
    obj = load_object(name)
    if obj.split != split:
        raise InvalidInputError(f"{name} belongs to the {obj.split!r} split, not {split!r}",
                                hint="train instances are 000-039, held-out test instances 040-059")
    t_loaded = time.perf_counter()
    scene_for(obj, config.trial)            # convex decomposition + compile, cached per process
    t_scene = time.perf_counter()

    rng = np.random.default_rng(instance_seed_sequence(name, seed))
    surface, _, _ = obj.sample_surface(config.sampler.collision_samples, seed=int(rng.integers(2**31)))
    rows = _Rows(obj)
    stats = Counter()
    sampling_s = trials_s = 0.0
    target, max_trials = config.positives, config.positives * config.max_trials_per_positive
    positives = trials = 0
    pool: list[int] = []
    cands = None
    while positives < target and trials < max_trials:
        if not pool:
            budget = config.max_contacts - stats["contacts"]
            if budget <= 0:
                break
            t0 = time.perf_counter()
            n = _round_size(config.first_round_contacts, stats["contacts"], stats["feasible"], trials, positives,
                            target - positives, budget)
            cands = sample_antipodal(obj, n, rng, config.sampler, surface)
            stats.update(cands.stats)
            stats["rounds"] += 1
            pool = list(rng.permutation(len(cands))[::-1])     # pop() from the end takes them in permuted order
            sampling_s += time.perf_counter() - t0
            continue
        i = pool.pop()
        trial_seed = int(rng.integers(2**31))
        t0 = time.perf_counter()
        outcome = run_trial(obj, cands.poses[i], seed=trial_seed, params=config.trial)
        trials_s += time.perf_counter() - t0
        rows.add(cands.poses[i], outcome, "antipodal", trial_seed, contacts=cands.contacts[i])
        trials += 1
        positives += int(outcome.success)

    antipodal = rows.arrays()
    pos_rows = np.flatnonzero(antipodal["label"] == 1)
    t0 = time.perf_counter()
    perturbed, source = perturbed_candidates(antipodal["poses"][pos_rows], rng, config.perturb)
    sampling_s += time.perf_counter() - t0
    t0 = time.perf_counter()
    for pose, src in zip(perturbed, source):
        trial_seed = int(rng.integers(2**31))
        rows.add(pose, run_trial(obj, pose, seed=trial_seed, params=config.trial), "perturbed", trial_seed,
                 source=int(pos_rows[src]))
    perturbed_s = time.perf_counter() - t0

    arrays = rows.arrays()
    is_perturbed = arrays["kind"] == KINDS.index("perturbed")
    counts = {
        "grasps": int(len(arrays["label"])),
        "positives": int(arrays["label"].sum()),
        "negatives": int((arrays["label"] == 0).sum()),
        "antipodal_trials": trials,
        "antipodal_positives": positives,
        "perturbed_trials": int(is_perturbed.sum()),
        "perturbed_positives": int(arrays["label"][is_perturbed].sum()),
        "perturbed_negatives": int((arrays["label"][is_perturbed] == 0).sum()),
        "trials": int(len(arrays["label"])),
        "reasons": {r: int((arrays["reason"] == k).sum()) for k, r in enumerate(REASONS)},
    }
    total_s = time.perf_counter() - t_start
    record = {
        "dataset_version": DATASET_VERSION,
        "name": name,
        "split": split,
        "category": obj.category,
        "mesh_hash": obj.mesh_hash,
        "part_names": list(obj.part_names),
        "seed": int(seed),
        "config_digest": config.digest(),
        "target_positives": target,
        "short": positives < target,
        "counts": counts,
        "sampler": {k: int(v) for k, v in sorted(stats.items())},
        "timing": {"load_s": round(t_loaded - t_start, 3), "scene_s": round(t_scene - t_loaded, 3),
                   "sampling_s": round(sampling_s, 3), "antipodal_trials_s": round(trials_s, 3),
                   "perturbed_trials_s": round(perturbed_s, 3), "total_s": round(total_s, 3)},
        "software": software_versions(),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine()},
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    return InstanceGrasps(name=name, split=split, part_names=tuple(obj.part_names), record=record, **arrays)
