"""Executors: a crashed worker loses only its trial; the same trial function runs as Ray tasks."""

import os
from pathlib import Path

import pytest

from ovgrasp_studio.bench.executor import LocalExecutor, RayExecutor


def fake_trial(spec, store_root):
    """Stands in for bench.trial.run_trial (importable by spawned workers and Ray)."""
    if spec["id"] == "boom":
        os._exit(7)                        # a segfault, as far as the parent can tell
    if spec["id"] == "slow":
        import time

        time.sleep(120)
    if spec["id"] == "raise":
        raise RuntimeError("never escapes run_trial in real use")
    if spec["id"] == "child":                 # CoACD's crash guard starts a child process inside a trial
        import concurrent.futures as cf
        import multiprocessing as mp

        with cf.ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
            return {"trial": spec["id"], "status": "ok", "child_pid": pool.submit(os.getpid).result(),
                    "pid": os.getpid()}
    return {"trial": spec["id"], "status": "ok", "pid": os.getpid(), "store": store_root}


def spec(tid):
    return {"id": tid, "kind": "main", "category": "mug", "object": "mug/040", "instruction": "grasp the mug",
            "part": "handle", "seed": 0, "params": {}, "level": {}}


def test_a_crashed_local_worker_loses_only_its_trial():
    records = list(LocalExecutor(workers=2).map([spec(t) for t in ("a", "boom", "b", "c", "d")], "/tmp/s", fake_trial))
    by_id = {r["trial"]: r for r in records}
    assert sorted(by_id) == ["a", "b", "boom", "c", "d"] and len(records) == 5
    assert by_id["boom"]["status"] == "error" and "exit code 7" in by_id["boom"]["error"]
    assert all(by_id[t]["status"] == "ok" and by_id[t]["store"] == "/tmp/s" for t in "abcd")
    assert by_id["a"]["pid"] != os.getpid()


def test_a_trial_may_start_a_child_process():
    """Workers are not daemonic (a daemonic process may not have children): PDEATHSIG stops them."""
    (record,) = LocalExecutor(workers=1).map([spec("child")], "/tmp/s", fake_trial)
    assert record["status"] == "ok" and record["child_pid"] not in (record["pid"], os.getpid())


def test_an_interrupted_map_stops_busy_workers_at_once():
    """Ctrl-C (or any error) in the caller: busy workers are terminated, not waited for."""
    import time

    records = LocalExecutor(workers=2).map([spec("slow"), spec("a")], "/tmp/s", fake_trial)
    first = next(records)
    assert first["trial"] == "a"
    started = time.perf_counter()
    records.close()                       # what an exception in the consuming loop does
    assert time.perf_counter() - started < 8


@pytest.mark.slow
def test_ray_runs_the_same_trials_on_a_local_instance(tmp_path):
    """A local Ray (one CPU): a lost task is its trial's error; the real run_trial makes a session."""
    ray = pytest.importorskip("ray")
    from ovgrasp_studio.bench import BenchConfig, build_trials
    from ovgrasp_studio.session import SessionStore

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(Path(__file__).parent)}})   # fake_trial's module
    try:
        records = list(RayExecutor().map([spec("a"), spec("boom"), spec("b")], "/tmp/s", fake_trial))
        by_id = {r["trial"]: r for r in records}
        assert by_id["a"]["status"] == by_id["b"]["status"] == "ok", records
        assert by_id["a"]["pid"] != os.getpid()
        assert by_id["boom"]["status"] == "error" and "ray task failed" in by_id["boom"]["error"]
        tiny = BenchConfig(categories=("box",), suites=("seen",), trials_per_category=1,
                           pipeline=BenchConfig().pipeline_params(candidates=8, steps=3, n_views=2))
        (real,) = RayExecutor().map([t.to_dict() for t in build_trials(tiny)], str(tmp_path))
        assert real["status"] == "ok", real.get("traceback")
        assert SessionStore(tmp_path).open(real["session"]).status == "complete"
    finally:
        ray.shutdown()
