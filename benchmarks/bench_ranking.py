"""Re-ranking speed: the cached Eq. (5)–(9) against the straightforward per-candidate loop.

    .venv/bin/python benchmarks/bench_ranking.py [--candidates 100] [--repeats 200]

On a real observed cloud (mug/003, 4096 points) with K grasps around it and S(p) taking one
value per view as fusion produces it. Both paths run in this one process, side by side, on
the same inputs and parameter changes; the ratio is what to compare across machines.
Writes benchmarks/results/ranking.json and ranking.md.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio import gripper  # noqa: E402
from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402
from ovgrasp_studio.lie.so3 import random_rotations  # noqa: E402
from ovgrasp_studio.perception.observe import observe  # noqa: E402
from ovgrasp_studio.ranking import RankingParams, build_cache, rank, rank_naive  # noqa: E402


def inputs(k: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    cloud = observe(["mug/003"], seed=0).cloud
    points = cloud.points
    centre = points.mean(0)
    rot = random_rotations(k, rng)
    poses = np.tile(np.eye(4, dtype=np.float32), (k, 1, 1))
    poses[:, :3, :3] = rot
    tcp = points[rng.integers(0, len(points), k)] + rng.normal(0, 0.01, (k, 3))
    poses[:, :3, 3] = tcp - rot[:, :, 2] * gripper.TCP_Z
    view_scores = np.array([0.35, 0.5, 0.62, 0.71, 0.78, 0.84, -np.inf])
    point_scores = view_scores[rng.integers(0, len(view_scores), len(points))]
    point_scores[np.linalg.norm(points - centre, axis=1) > 0.06] = -np.inf
    return points, poses, point_scores, rng.random(k)


def param_sweep(n: int, seed: int = 1) -> list[RankingParams]:
    rng = np.random.default_rng(seed)
    return [RankingParams(tau_s=float(rng.uniform(0.3, 0.8)), delta=float(rng.uniform(0.005, 0.04)),
                          r_grip=float(rng.uniform(0.02, 0.08)), w_sem=float(rng.uniform(0, 1))) for _ in range(n)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--naive-repeats", type=int, default=5)
    args = parser.parse_args()

    points, poses, scores, geo = inputs(args.candidates)
    t0 = time.perf_counter()
    cache = build_cache(points, poses, scores)
    cache_ms = (time.perf_counter() - t0) * 1e3
    sweep = param_sweep(args.repeats)
    fast, naive = [], []
    for i, params in enumerate(sweep):
        t0 = time.perf_counter()
        ranked = rank(cache, geo, params, scores)
        fast.append((time.perf_counter() - t0) * 1e3)
        if i < args.naive_repeats:   # interleaved, so both see the same machine load
            t0 = time.perf_counter()
            reference = rank_naive(points, poses, scores, geo, params)
            naive.append((time.perf_counter() - t0) * 1e3)
            assert np.array_equal(ranked.order, reference.order), "cached and naive rankings differ"
    result = {
        "candidates": args.candidates, "points": len(points),
        "rerank_ms": round(statistics.median(fast), 3),
        "rerank_ms_p90": round(float(np.percentile(fast, 90)), 3),
        "rerank_naive_ms": round(statistics.median(naive), 1),
        "speedup": round(statistics.median(naive) / statistics.median(fast), 1),
        "cache_build_ms": round(cache_ms, 1),
        "target_ms": 10.0,
        "command": command_line(), "machine": machine_info(),
    }
    RESULTS.mkdir(exist_ok=True)
    write_json(RESULTS / "ranking.json", result)
    write_text(RESULTS / "ranking.md", "\n".join([
        "# Re-ranking speed (Eq. 5–9)", "",
        f"K = {args.candidates} candidates over a {len(points)}-point observed cloud (mug/003), "
        f"{args.repeats} random parameter changes; the naive loop on the first {args.naive_repeats}, interleaved.", "",
        "| path | median ms |", "| --- | --- |",
        f"| cached (`ranking.rank`) | {result['rerank_ms']} (p90 {result['rerank_ms_p90']}) |",
        f"| per-candidate loop (`ranking.rank_naive`) | {result['rerank_naive_ms']} |",
        f"| speed-up | {result['speedup']}× |",
        f"| one-off cache build (`build_cache`) | {result['cache_build_ms']} |", "",
        f"Target: re-rank ≤ 10 ms. Command: `{result['command']}`; machine: {result['machine']['cpu']}, "
        f"{result['machine']['cpu_count']} cores, load {result['machine']['load_average_1m']}.", "",
    ]))
    print(f"rerank {result['rerank_ms']} ms vs naive {result['rerank_naive_ms']} ms ({result['speedup']}x)")


if __name__ == "__main__":
    main()
