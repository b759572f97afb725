"""Many trials of one object on all local cores.

Each worker process holds one compiled scene for the object (compiled in the parent and
inherited where processes fork, compiled once in the worker otherwise) and runs its share
of the grasps; results come back in input order. A trial's outcome depends only on the
object, its grasp, its seed and the parameters, never on the batch or the worker.
"""

from __future__ import annotations

import multiprocessing as mp
import os

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.progress import ticker
from ovgrasp_studio.simulation.outcome import TrialOutcome
from ovgrasp_studio.simulation.params import TrialParams
from ovgrasp_studio.simulation.trial import check_pose, run_trial, scene_for

_WORKER: dict = {}


def _init_worker(obj: ObjectModel, params: TrialParams, object_pose: np.ndarray, record: bool) -> None:
    scene_for(obj, params)   # a cache hit under fork; one compile per worker under spawn
    _WORKER.update(obj=obj, params=params, object_pose=object_pose, record=record)


def _work(task: tuple[int, np.ndarray, int]) -> tuple[int, TrialOutcome]:
    index, grasp, seed = task
    w = _WORKER
    return index, run_trial(w["obj"], grasp, object_pose=w["object_pose"], seed=seed, record=w["record"], params=w["params"])


def _check_grasps(grasps) -> np.ndarray:
    grasps = np.asarray(grasps, dtype=np.float64)
    if grasps.ndim == 2:
        grasps = grasps[None]
    if grasps.ndim != 3 or grasps.shape[1:] != (4, 4):
        raise InvalidInputError(f"grasps must have shape (K, 4, 4), got {grasps.shape}", hint="stack K hand poses (world frame)")
    for i, g in enumerate(grasps):
        check_pose(g, f"grasp {i}")
    return grasps


def _check_seeds(seeds, k: int) -> list[int]:
    if seeds is None:
        return [0] * k          # one seed for all: a candidate's outcome does not depend on its index
    if np.isscalar(seeds):
        return [int(seeds)] * k
    seeds = [int(s) for s in seeds]
    if len(seeds) != k:
        raise InvalidInputError(f"got {len(seeds)} seeds for {k} grasps", hint="pass one seed per grasp, one int, or None")
    return seeds


WORKERS_ENV = "OVGRASP_TRIAL_WORKERS"   # set to 1 inside a process that must not fork (a Ray task)


def default_workers() -> int:
    if os.environ.get(WORKERS_ENV):
        return max(1, int(os.environ[WORKERS_ENV]))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def run_trials(
    obj: ObjectModel,
    grasps,
    *,
    object_pose=None,
    seeds=None,
    workers: int | None = None,
    progress=True,
    record: bool = False,
    params: TrialParams = TrialParams(),
) -> list[TrialOutcome]:
    """Simulate K grasps (K, 4, 4) on obj; outcomes in input order. workers=None uses every core.
    ``progress``: True (a bar, on a terminal only), False, or the caller's bar to tick."""
    grasps = _check_grasps(grasps)
    k = len(grasps)
    seeds = _check_seeds(seeds, k)
    object_pose = np.eye(4) if object_pose is None else check_pose(object_pose, "object pose")
    if workers is not None and int(workers) < 1:
        raise InvalidInputError(f"workers must be at least 1, got {workers}", hint="or None for every core")
    workers = min(default_workers() if workers is None else int(workers), max(k, 1))
    if mp.current_process().daemon:
        workers = 1              # a daemonic process (a pool worker) may not start children

    scene_for(obj, params)       # compile once here: forked workers inherit it
    outcomes: list[TrialOutcome | None] = [None] * k
    tasks = [(i, grasps[i], seeds[i]) for i in range(k)]
    with ticker(progress, k, f"simulating {obj.name}", "trial") as bar:   # a bar only on a terminal
        if workers <= 1:
            _init_worker(obj, params, object_pose, record)
            for task in tasks:
                i, outcome = _work(task)
                outcomes[i] = outcome
                bar.update(1)
        else:
            method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
            ctx = mp.get_context(method)
            chunk = max(1, k // (workers * 8))
            with ctx.Pool(workers, initializer=_init_worker, initargs=(obj, params, object_pose, record)) as pool:
                for i, outcome in pool.imap_unordered(_work, tasks, chunksize=chunk):
                    outcomes[i] = outcome
                    bar.update(1)
    return outcomes  # type: ignore[return-value]
