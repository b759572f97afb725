"""`ovgrasp-studio train generator|discriminator|scorer`: the shipped weights come from these.
Every TrainConfig field is a flag (generator and discriminator)."""

from __future__ import annotations

import json

from ovgrasp_studio.cli.common import add_command, emit
from ovgrasp_studio.cli.flags import add_flags, given


def cmd_train(args) -> None:
    if args.model == "scorer":
        from ovgrasp_studio.grounding.scorer.train import WEIGHTS_DIR, train_scorer

        out = args.out or WEIGHTS_DIR
        kwargs = {} if args.steps is None else {"steps": args.steps}
        seed = args.seed if args.seed is not None else 0
        record = train_scorer(out, seed=seed, progress=not args.json, **kwargs)
        payload = json.loads(json.dumps(record, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))
        emit(args, payload, f"scorer: {record.get('steps', args.steps)} steps -> {out}")
        return
    from ovgrasp_studio.generation.train_config import TrainConfig
    from ovgrasp_studio.training import train

    config = TrainConfig(**given(args, TrainConfig))
    record = train(args.model, args.data, config=config, out=args.out, steps=args.steps,
                   views_per_instance=args.views, init=args.init, part_balance=args.part_balance,
                   progress=not args.json)
    text = (f"{args.model}: {record['steps']} steps in {record['seconds']:.0f} s, final loss {record['final_loss']:.4f}"
            f" -> {record['weights']} ({record['weights_bytes'] / 1e6:.1f} MB), loss curve {record['loss_plot']}")
    if isinstance(record.get("held_out"), dict) and record["held_out"].get("accuracy") is not None:
        text += f"\nheld-out accuracy {record['held_out']['accuracy']:.3f} on {record['held_out']['n']} grasps"
    emit(args, record, text)


def register(sub) -> None:
    from ovgrasp_studio.generation.train_config import TrainConfig

    p = add_command(sub, "train", cmd_train, "train the generator, Q_geo (discriminator) or the offline scorer")
    p.add_argument("model", choices=["generator", "discriminator", "scorer"])
    p.add_argument("--data", default="data/grasps", help="datagen output (generator, discriminator)")
    p.add_argument("--out", help="weights path (default the shipped location under ovgrasp_studio/assets)")
    p.add_argument("--steps", type=int, help="optimiser steps (default: generator 3000, discriminator 2000, scorer 3000)")
    p.add_argument("--views", type=int, default=4, help="rendered views per training instance")
    p.add_argument("--init", help="continue from these weights (generator, discriminator)")
    p.add_argument("--part-balance", type=float, default=0.0,
                   help="generator: weight each view's grasps by count(part under the fingers) ** -this "
                        "(0 uniform, default; 1 every part equally often)")
    add_flags(p, TrainConfig)
