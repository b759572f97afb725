"""Wall-clock time of sample_grasps on this machine: ``python -m ovgrasp_studio.generation.timing``.

Uses an untrained model of the default size (the cost does not depend on the weights) and a
synthetic 4096-point cloud of a 10 cm object, so it runs on a fresh clone. Reports the median
of several repeats after a warm-up, with the encoder / denoising split.
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np
import torch

from ovgrasp_studio.generation.model import GeneratorConfig, GraspDiffusionModel
from ovgrasp_studio.generation.sampling import sample_grasps


def synthetic_cloud(num_points: int = 4096, seed: int = 0) -> np.ndarray:
    """Points on the upper half of a 10 cm sphere standing on a table at (0.5, 0, 0)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(num_points, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2])
    return (d * 0.05 + [0.5, 0.0, 0.0]).astype(np.float32)


def time_sample_grasps(num_candidates: int = 100, num_steps: int = 25, sampler: str = "ddpm", repeats: int = 5,
                       model: GraspDiffusionModel | None = None, collision_filter: bool = False) -> dict:
    """Median milliseconds of ``sample_grasps`` (total, encode, denoise, filter) over ``repeats`` runs."""
    torch.manual_seed(0)
    model = model or GraspDiffusionModel(GeneratorConfig()).eval()
    cloud = synthetic_cloud(model.config.num_points)
    kwargs = dict(num_candidates=num_candidates, num_steps=num_steps, sampler=sampler, collision_filter=collision_filter)
    sample_grasps(model, cloud, **kwargs)  # warm-up: IGSO(3) table, allocator
    runs = [sample_grasps(model, cloud, seed=i, **kwargs).timings_s for i in range(repeats)]
    med = {k: 1000 * statistics.median(r[k] for r in runs) for k in runs[0]}
    return {"num_candidates": num_candidates, "num_steps": num_steps, "sampler": sampler,
            "threads": torch.get_num_threads(), "repeats": repeats,
            **{f"{k}_ms": round(v, 1) for k, v in med.items()}}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--candidates", type=int, default=100)
    p.add_argument("--steps", type=int, default=25)
    p.add_argument("--sampler", default="ddpm")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--filter", action="store_true", help="include the collision-aware filter")
    p.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's choice)")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    print(json.dumps(time_sample_grasps(args.candidates, args.steps, args.sampler, args.repeats,
                                        collision_filter=args.filter), indent=2))


if __name__ == "__main__":
    main()
