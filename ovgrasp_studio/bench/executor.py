"""Executors run trial functions and yield their records as they finish (in any order).

- ``serial``: in this process, one after another (tests, debugging; models load once).
- ``local`` (the default): one worker process per core, each building its ModelRegistry on
  its first trial and keeping it, with one torch thread. A worker that dies (a segfault, the OOM killer) loses only
  the trial it held: that trial is recorded as an error with the exit code, and a fresh
  worker takes the next trial. Processes are spawned, never forked (torch and OpenMP state
  do not survive a fork safely).
- ``ray``: the same trial function as Ray tasks (``ray.init(address=...)``; no address is
  refused unless ``allow_local``, which starts a local Ray with token authentication and
  stops it at the end: bench/ray_setup.py). One CPU per task, no retries: a lost task is its
  trial's error. On a cluster every node needs this package and the session store on a shared path.

Local workers die with the bench (PR_SET_PDEATHSIG), so a killed `bench run` leaves none
finishing trials into sessions that no run references.

Trial specs and records are plain JSON-able dicts; results are stored as JSON by the caller.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from collections import deque
from multiprocessing.connection import wait
from typing import Callable, Iterable, Iterator

from ovgrasp_studio.bench import ray_setup
from ovgrasp_studio.bench.trial import error_record, run_trial
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.simulation.batch import WORKERS_ENV

EXECUTORS = ("local", "serial", "ray")
TrialFn = Callable[[dict, str], dict]


class SerialExecutor:
    name = "serial"
    workers = 1

    def map(self, specs: Iterable[dict], store_root: str, fn: TrialFn = run_trial) -> Iterator[dict]:
        for spec in specs:
            yield fn(spec, store_root)


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGKILL this worker when the bench process dies, however it dies."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):                                    # not Linux: pipes still close
        pass
    if os.getppid() != parent_pid:                                       # it died before we asked
        os._exit(1)


def _worker_main(conn, fn: TrialFn, store_root: str, threads: int, parent_pid: int | None = None) -> None:
    if parent_pid is not None:
        _die_with_parent(parent_pid)
    os.environ["OMP_NUM_THREADS"] = str(threads)
    import torch

    torch.set_num_threads(threads)
    while True:
        spec = conn.recv()
        if spec is None:
            return
        conn.send(fn(spec, store_root))


class LocalExecutor:
    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        # One torch thread per worker: the processes are the parallelism, and two OpenMP threads
        # spin-waiting on a loaded 2-core machine made generation 15x slower (12 s vs 0.8 s a trial).
        self.threads = 1

    def _start(self, ctx, fn, store_root):
        parent, child = ctx.Pipe()
        # Not daemonic: a trial may start a child of its own (CoACD's crash guard in objects/collision.py);
        # PR_SET_PDEATHSIG and map()'s finally block stop the workers instead.
        proc = ctx.Process(target=_worker_main, args=(child, fn, store_root, self.threads, os.getpid()), daemon=False)
        proc.start()
        child.close()
        return proc, parent

    def map(self, specs: Iterable[dict], store_root: str, fn: TrialFn = run_trial) -> Iterator[dict]:
        queue = deque(specs)
        if not queue:
            return
        ctx = mp.get_context("spawn")
        workers = [self._start(ctx, fn, store_root) for _ in range(min(self.workers, len(queue)))]
        busy: dict[int, tuple[dict, float]] = {}          # worker slot -> (spec, started)
        finished = False
        try:
            while queue or busy:
                for slot, (proc, conn) in enumerate(workers):
                    if slot not in busy and queue:
                        spec = queue.popleft()
                        conn.send(spec)
                        busy[slot] = (spec, time.perf_counter())
                watch = {}
                for slot in busy:
                    proc, conn = workers[slot]
                    watch[conn], watch[proc.sentinel] = slot, slot
                for ready in wait(list(watch)):
                    slot = watch[ready]
                    if slot not in busy:
                        continue
                    proc, conn = workers[slot]
                    spec, started = busy[slot]
                    record = None
                    if ready is conn or conn.poll():
                        try:
                            record = conn.recv()
                        except (EOFError, OSError):
                            record = None
                    if record is None:
                        proc.join(timeout=5)
                        record = error_record(spec, f"worker process died (exit code {proc.exitcode}) while running "
                                                    f"this trial", round(time.perf_counter() - started, 3))
                        workers[slot] = self._start(ctx, fn, store_root)
                    del busy[slot]
                    yield record
            finished = True
        finally:
            # Done: idle workers exit on None. Interrupted (Ctrl-C, an error in the caller): stop
            # the busy ones now; their trials have no record, so a resumed run re-runs them.
            for proc, conn in workers:
                try:
                    conn.send(None)
                except (BrokenPipeError, OSError):
                    pass
                if not finished and proc.is_alive():
                    proc.terminate()
            for proc, conn in workers:
                proc.join(timeout=10)
                if proc.is_alive():
                    proc.terminate()
                    proc.join(timeout=5)
                conn.close()


def _ray_initialized() -> bool:
    import sys

    return "ray" in sys.modules and sys.modules["ray"].is_initialized()


class RayExecutor:
    name = "ray"

    def __init__(self, address: str | None = None, *, allow_local: bool = False, **init_kwargs):
        self.address = address
        self.allow_local = allow_local
        self.init_kwargs = init_kwargs
        self.workers = None
        # decided now, so a refusal (no address, an unreachable one) comes before any results folder
        self.plan = None if _ray_initialized() else ray_setup.plan(address, allow_local)

    def map(self, specs: Iterable[dict], store_root: str, fn: TrialFn = run_trial) -> Iterator[dict]:
        plan = None
        if not _ray_initialized():                                       # a Ray the caller started is used as is
            plan = self.plan or ray_setup.plan(self.address, self.allow_local)
        saved = {k: os.environ.get(k) for k in (plan.env if plan else {})}
        os.environ.update(plan.env if plan else {})                     # read when Ray starts its processes
        try:
            try:
                import ray
            except ImportError:
                raise InvalidInputError("--executor ray needs the ray package",
                                        hint="pip install -r requirements.lock (it pins ray)") from None
            reaper = ray_setup.start_reaper(plan.env[ray_setup.RUN_MARK]) if plan and plan.owns_cluster else None
            try:
                if plan is not None:
                    ray_setup.connect(ray, plan, **self.init_kwargs)   # bounded for an existing cluster
                yield from self._map(ray, specs, store_root, fn)
            finally:
                if plan is not None and plan.owns_cluster:
                    ray.shutdown()                                       # the local Ray ends with the bench
                if reaper is not None:
                    ray_setup.stop_reaper(reaper)                        # ... and nothing of it outlives it
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value

    def _map(self, ray, specs: Iterable[dict], store_root: str, fn: TrialFn) -> Iterator[dict]:
        self.workers = int(ray.cluster_resources().get("CPU", 1))
        # A Ray worker is multi-threaded: a fork there (run_trials' pool) can deadlock the child
        # on a lock another thread held (seen in a fresh-clone test), so its trials run in-process.
        env = {"env_vars": {WORKERS_ENV: "1", "OMP_NUM_THREADS": "1"}}
        task = ray.remote(num_cpus=1, max_retries=0, runtime_env=env)(fn)
        refs = {task.remote(spec, store_root): (spec, time.perf_counter()) for spec in specs}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                spec, started = refs.pop(ref)
                try:
                    record = ray.get(ref)
                except Exception as exc:                    # noqa: BLE001 - a lost task is its trial's error
                    record = error_record(spec, f"ray task failed: {type(exc).__name__}: {str(exc)[:500]}",
                                          round(time.perf_counter() - started, 3))
                yield record


def make_executor(name: str = "local", *, workers: int | None = None, ray_address: str | None = None,
                  ray_local: bool = False, **ray_kwargs):
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidInputError(f"--workers {workers!r} must be a whole number of at least 1",
                                hint="omit it for one worker per core")
    if name == "local":
        return LocalExecutor(workers)
    if name == "serial":
        return SerialExecutor()
    if name == "ray":
        return RayExecutor(ray_address, allow_local=ray_local, **ray_kwargs)
    raise InvalidInputError(f"unknown executor {name!r}", hint=f"executors: {', '.join(EXECUTORS)}")
