"""The datagen driver: many instances on all cores, resumable, with a progress bar.

One instance is one task in a process pool (map_unordered); each worker runs its instance's trials
sequentially (no nested pools) and writes the instance's files itself, atomically, so a
killed run loses at most the instances in flight. A finished instance whose config digest
matches is skipped on the next run; one made with another config stops the run (or is
redone with ``regenerate_stale=True``) so labels of two calibrations never mix.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
import traceback
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from ovgrasp_studio.datagen.config import DATASET_VERSION, DatagenConfig
from ovgrasp_studio.datagen.dataset import is_finished, read_record, write_instance, write_manifest
from ovgrasp_studio.datagen.instance import generate_instance, software_versions
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.library import categories as library_categories
from ovgrasp_studio.objects.library import list_objects, load_object
from ovgrasp_studio.objects.splits import is_heldout
from ovgrasp_studio.progress import bar as progress_bar

CAT10 = ("bottle", "bowl", "box", "mug", "hammer", "scissors", "tshape", "pan", "spatula", "knife")


@dataclass
class DatasetSummary:
    out_dir: str
    dataset_version: str
    generated: list[str] = field(default_factory=list)     # "split:name" made by this run
    skipped: list[str] = field(default_factory=list)       # already finished with the same config
    failed: dict[str, str] = field(default_factory=dict)   # "split:name" -> error text
    short: list[str] = field(default_factory=list)         # finished below the positive target
    totals: dict = field(default_factory=dict)             # split -> category -> counts (whole dataset)
    seconds: float = 0.0
    workers: int = 1

    def to_dict(self) -> dict:
        return asdict(self)


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def select_instances(categories, train_instances: int, test_instances: int) -> list[tuple[str, str]]:
    """(split, name) pairs: the first N train and M test instances of each category, interleaved
    by index so that a partial run already covers every category."""
    known = library_categories()
    cats = list(CAT10 if categories is None else categories)
    unknown = [c for c in cats if c not in known]
    if unknown or not cats:
        raise InvalidInputError(f"unknown or no categories: {unknown or cats}", hint=f"categories are {', '.join(known)}")
    held = [c for c in cats if is_heldout(c)]
    if held and train_instances:
        raise InvalidInputError(f"{', '.join(held)} are held-out (zero-shot) categories: no training labels are made for them",
                                hint="ask for test instances only (--train-instances 0), or leave them out")
    per_split = {}
    for split, n in (("train", train_instances), ("test", test_instances)):
        if not isinstance(n, int) or n < 0:
            raise InvalidInputError(f"{split}_instances must be a non-negative integer, got {n!r}")
        for cat in cats:
            names = [info.name for info in list_objects(cat, split=split)]
            if n > len(names):
                raise InvalidInputError(f"{cat} has only {len(names)} {split} instances, {n} asked",
                                        hint=f"use {split}_instances <= {len(names)}")
            per_split[(split, cat)] = names[:n]
    out = []
    for split, n in (("train", train_instances), ("test", test_instances)):
        for i in range(n):
            out.extend((split, per_split[(split, cat)][i]) for cat in cats)
    if not out:
        raise InvalidInputError("nothing to generate: 0 train and 0 test instances", hint="ask for at least one instance")
    return out


def _work(task: tuple[str, str, str, DatagenConfig, int]) -> tuple[str, str, dict | None, str | None]:
    out_dir, split, name, config, seed = task
    try:
        grasps = generate_instance(name, split, config, seed)
        write_instance(out_dir, grasps)
        return split, name, grasps.record, None
    except Exception:   # keep the other instances going; the summary names this one
        return split, name, None, traceback.format_exc(limit=8)


def map_unordered(fn, tasks: list, workers: int):
    """``fn`` over ``tasks`` in ``workers`` processes, results as they finish. The workers are not
    daemonic (concurrent.futures, not multiprocessing.Pool): an instance's first trial may start a
    child of its own (CoACD's crash guard in objects/collision.py), which a daemonic pool worker
    may not, so every instance without a cached hull failed there."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    pool = ProcessPoolExecutor(workers, mp_context=ctx)
    try:
        for future in as_completed([pool.submit(fn, task) for task in tasks]):
            yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def generate_dataset(
    out_dir,
    *,
    categories=None,
    train_instances: int = 20,
    test_instances: int = 5,
    grasps_per_instance: int = 100,
    test_grasps_per_instance: int | None = None,
    workers: int | None = None,
    seed: int = 0,
    progress: bool = True,
    config: DatagenConfig | None = None,
    regenerate_stale: bool = False,
) -> DatasetSummary:
    """Generate (or resume) the grasp dataset under ``out_dir``; see data/grasps/README.md.

    ``grasps_per_instance`` verified antipodal positives are sought per train instance
    (``test_grasps_per_instance``, default the same, per test instance); ``config`` overrides
    the sampler, perturbation and trial settings (its ``positives`` is replaced by those counts).
    """
    started = time.perf_counter()
    out_dir = Path(out_dir)
    base = config or DatagenConfig()
    configs = {"train": replace(base, positives=int(grasps_per_instance)),
               "test": replace(base, positives=int(test_grasps_per_instance or grasps_per_instance))}
    chosen = select_instances(categories, train_instances, test_instances)
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise InvalidInputError(f"workers must be at least 1, got {workers}", hint="or None for every core")

    summary = DatasetSummary(out_dir=str(out_dir), dataset_version=DATASET_VERSION)
    todo = []
    for split, name in chosen:
        key = f"{split}:{name}"
        if is_finished(out_dir, split, name):
            record = read_record(out_dir, split, name)
            digest, mesh_hash = record.get("config_digest"), record.get("mesh_hash")
            if digest == configs[split].digest() and mesh_hash == load_object(name).mesh_hash:
                summary.skipped.append(key)
                continue
            if not regenerate_stale:
                what = (f"another datagen config ({digest}, now {configs[split].digest()})" if digest != configs[split].digest()
                        else "another version of its mesh (the object library changed)")
                raise InvalidInputError(f"{out_dir / split / name}.json was made with {what}",
                                        hint="use a fresh out_dir, or regenerate_stale=True (--regenerate-stale) to redo such instances")
        todo.append((str(out_dir), split, name, configs[split], int(seed)))

    workers = max(1, min(workers, len(todo)))
    summary.workers = workers
    bar = progress_bar(len(todo), "datagen", unit="instance", enabled=progress)     # drawn on a terminal only
    positives = 0

    def collect(result) -> None:
        nonlocal positives
        split, name, record, error = result
        key = f"{split}:{name}"
        if error is not None:
            summary.failed[key] = error
            bar.write(f"datagen: {key} failed:\n{error}", file=sys.stderr)
        else:
            summary.generated.append(key)
            positives += record["counts"]["positives"]
            if record["short"]:
                summary.short.append(key)
        bar.set_postfix(positives=positives, short=len(summary.short), failed=len(summary.failed), refresh=False)
        bar.update(1)

    try:
        if workers == 1:
            for task in todo:
                collect(_work(task))
        elif todo:
            for result in map_unordered(_work, todo, workers):
                collect(result)
    finally:
        bar.close()
        summary.seconds = round(time.perf_counter() - started, 3)
        manifest = write_manifest(out_dir, config={s: c.to_dict() for s, c in configs.items()}, extra={
            "config_digest": {s: c.digest() for s, c in configs.items()},
            "last_run": {"seconds": summary.seconds, "workers": workers, "seed": int(seed),
                         "generated": len(summary.generated), "skipped": len(summary.skipped),
                         "failed": sorted(summary.failed), "software": software_versions()},
        })
        summary.totals = manifest["totals"]
    return summary
