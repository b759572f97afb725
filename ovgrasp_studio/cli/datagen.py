"""`ovgrasp-studio datagen`: generate (or resume) the grasp dataset verified in MuJoCo."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_command, emit


def cmd_datagen(args) -> None:
    from ovgrasp_studio.datagen import generate_dataset

    summary = generate_dataset(args.out, categories=args.categories.split(",") if args.categories else None,
                               train_instances=args.train_instances, test_instances=args.test_instances,
                               grasps_per_instance=args.grasps, workers=args.workers, seed=args.seed,
                               progress=not args.json)
    payload = summary.to_dict()
    text = (f"{len(summary.generated)} instances generated, {len(summary.skipped)} already done, "
            f"{len(summary.failed)} failed, {len(summary.short)} short of {args.grasps} positives "
            f"in {summary.seconds:.0f} s on {summary.workers} workers -> {summary.out_dir}")
    from ovgrasp_studio.escape import for_terminal as t

    for name, error in summary.failed.items():
        text += f"\n  failed {t(name)}: {t(error)}"
    emit(args, payload, text)


def register(sub) -> None:
    p = add_command(sub, "datagen", cmd_datagen, "generate (or resume) the grasp dataset verified in MuJoCo")
    p.add_argument("--out", default="data/grasps", help="dataset folder (default data/grasps)")
    p.add_argument("--categories", help="comma-separated (default the 10 procedural categories)")
    p.add_argument("--train-instances", type=int, default=20)
    p.add_argument("--test-instances", type=int, default=5)
    p.add_argument("--grasps", type=int, default=100, help="verified positives sought per instance")
    p.add_argument("--workers", type=int, help="processes (default: every core)")
    p.add_argument("--seed", type=int, default=0)
