"""Entry of scripts/gpu_train_generator.sh: the training views of data/grasps-v2 -> timed_training.

Builds the part-balanced view dataset (views of seed 0, rendered first where missing, on all
cores), leaves out instances whose library mesh changed since labelling (their views cannot be
rendered), and continues the generator for ``--minutes`` (ovgrasp_studio/generation/timed_training.py).
It lives here, not in the package, because generation sits below datagen (docs/architecture.md).
"""

from __future__ import annotations

import argparse
import json
import time


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description="continue training the generator for a fixed wall time")
    ap.add_argument("--data", default="data/grasps-v2")
    ap.add_argument("--out", default="out/gpu_train")
    ap.add_argument("--init", default=None, help="weights to continue (default: the shipped generator)")
    ap.add_argument("--minutes", type=float, default=6.0, help="training wall time, pilot included (<= 10 on a lease)")
    ap.add_argument("--device", default="auto", help="auto (cuda if present), cuda, cpu")
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--pilot-steps", type=int, default=3)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--grasps-per-cloud", type=int, default=32)
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--warmup", type=int, default=25)
    ap.add_argument("--part-balance", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=2, help="the training's draws")
    ap.add_argument("--views-seed", type=int, default=0, help="which rendered views (seed 0: the ones training used)")
    ap.add_argument("--categories", nargs="+", default=None)
    ap.add_argument("--save-every", type=float, default=120.0, help="seconds between checkpoints")
    args = ap.parse_args(argv)

    from ovgrasp_studio.datagen.config import DATASET_VERSION
    from ovgrasp_studio.datagen.reader import load_split
    from ovgrasp_studio.generation.timed_training import continue_training

    def views(exclude=()):
        return load_split(args.data, "train", views_per_instance=4, positives_only=True, seed=args.views_seed,
                          per_view=True, part_balance=args.part_balance, categories=args.categories, exclude=exclude)

    t0 = time.perf_counter()
    dataset = views()
    dataset.prerender(progress=False, skip_stale=True)
    stale = dataset.unrendered_instances()
    if stale:
        dataset = views(stale)
    made = {"part_balance": args.part_balance, "views_seed": args.views_seed, "views_per_instance": 4,
            "excluded_stale_instances": stale, "render_s": round(time.perf_counter() - t0, 1),
            "train_instances": len(dataset.instances)}
    record = continue_training(dataset, args.out, data_version=DATASET_VERSION, init=args.init, minutes=args.minutes,
                               device=args.device, max_steps=args.max_steps, pilot_steps=args.pilot_steps,
                               batch_size=args.batch_size, grasps_per_cloud=args.grasps_per_cloud, lr=args.lr,
                               warmup_steps=args.warmup, seed=args.seed, save_every_s=args.save_every, record=made)
    print(json.dumps({k: v for k, v in record.items() if k != "continued"}, indent=1))
    return record


if __name__ == "__main__":   # spawned render workers re-import this file: keep the guard
    main()
