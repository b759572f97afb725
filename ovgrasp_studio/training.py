"""`ovgrasp-studio train generator|discriminator`: datagen output → trained, shipped weights.

Glue only: the dataset reader (datagen.reader), the training loops (generation.train), the
checkpoint format (generation.checkpoint) and the loss plot (generation.plots). Weights go to
ovgrasp_studio/assets/models/ by default (committed, so a fresh clone samples grasps at once);
the loss curve PNG and a JSON training record go beside them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ovgrasp_studio.atomic import write_json
from ovgrasp_studio.errors import InvalidInputError

KINDS = {"generator": "generator", "discriminator": "qgeo"}
DEFAULT_STEPS = {"generator": 3000, "discriminator": 2000}


def _datasets(data_dir, split_views: int, seed: int, positives_only: bool, part_balance: float = 0.0):
    from ovgrasp_studio.datagen.reader import load_split

    # One sample per rendered view holding all its grasps: each step draws grasps_per_cloud of
    # them per cloud, so one encoding serves several modes (generator) or labels (Q_geo).
    return load_split(data_dir, "train", views_per_instance=split_views, positives_only=positives_only, seed=seed,
                      per_view=True, part_balance=part_balance)


def qgeo_accuracy(model, data_dir, *, views_per_instance: int = 1, seed: int = 0, limit: int | None = 4000) -> dict:
    """Classification accuracy of Q_geo on the held-out (test split) instances, threshold 0.5."""
    import torch

    from ovgrasp_studio.datagen.reader import load_split
    from ovgrasp_studio.generation.qgeo import score_grasps

    test = load_split(data_dir, "test", views_per_instance=views_per_instance, augment=None, seed=seed)
    rng = np.random.default_rng(seed)
    idx = np.arange(len(test)) if limit is None or len(test) <= limit else np.sort(rng.choice(len(test), limit, replace=False))
    by_view: dict[tuple[int, int], list[int]] = {}
    for i in idx:
        inst, view, _ = test.locate(int(i))
        by_view.setdefault((inst, view), []).append(int(i))
    correct = positives = negatives = true_pos = true_neg = 0
    with torch.inference_mode():
        for members in by_view.values():
            samples = [test[i] for i in members]
            scores = score_grasps(model, samples[0].cloud, np.stack([s.grasp for s in samples]), seed=seed)
            labels = np.array([s.label for s in samples]) > 0.5
            predicted = scores > 0.5
            correct += int((predicted == labels).sum())
            positives += int(labels.sum())
            negatives += int((~labels).sum())
            true_pos += int((predicted & labels).sum())
            true_neg += int((~predicted & ~labels).sum())
    n = positives + negatives
    return {"accuracy": correct / n if n else None, "n": n, "positives": positives, "negatives": negatives,
            "true_positive_rate": true_pos / positives if positives else None,
            "true_negative_rate": true_neg / negatives if negatives else None}


def train(kind: str, data_dir="data/grasps", *, config=None, out=None, steps: int | None = None,
          views_per_instance: int = 4, init=None, part_balance: float = 0.0, progress: bool = True) -> dict:
    """Train ``kind`` ("generator" or "discriminator") with ``config`` (a TrainConfig; default
    TrainConfig()) and write weights, loss plot and record.

    Every ``checkpoint_every`` steps the weights so far are written too (record ``"partial"``),
    so an interrupted run leaves the last checkpoint instead of nothing. ``init`` continues
    from saved weights (a new warm-up + cosine over ``steps``); the record keeps the history.
    """
    from ovgrasp_studio.datagen.config import DATASET_VERSION
    from ovgrasp_studio.generation.checkpoint import default_checkpoint, save_checkpoint
    from ovgrasp_studio.generation.plots import save_loss_curve
    from ovgrasp_studio.generation.train import TrainConfig, train_discriminator, train_generator

    if kind not in KINDS:
        raise InvalidInputError(f"unknown model kind {kind!r}", f"choose one of {', '.join(KINDS)}")
    model_kind = KINDS[kind]
    steps = DEFAULT_STEPS[kind] if steps is None else int(steps)
    config = TrainConfig() if config is None else config
    seed, device = config.seed, config.device
    if part_balance and kind != "generator":
        raise InvalidInputError("part balancing applies to the generator's draws only",
                                "Q_geo trains on every positive and negative; drop --part-balance")
    dataset = _datasets(data_dir, views_per_instance, seed, positives_only=kind == "generator",
                        part_balance=part_balance)
    dataset.prerender(progress=progress)
    out = Path(out) if out else default_checkpoint(model_kind)
    model, earlier = None, None
    if init is not None:
        from ovgrasp_studio.generation.checkpoint import load_checkpoint

        model, info = load_checkpoint(init, model_kind)
        earlier = {"from": str(init), "sha256": info.weights_sha256, "training": info.training}
    base = {"data": str(data_dir), "seed": seed, "batch_size": config.batch_size, "grasps_per_cloud": config.grasps_per_cloud,
            "lr": config.lr, "warmup_steps": config.warmup_steps, "views_per_instance": views_per_instance,
            "part_balance": part_balance, "device": device,
            "train_instances": len(dataset.instances), "samples": len(dataset), "steps_planned": steps}
    if earlier is not None:
        base["continued"] = earlier

    def save(result, final: bool) -> dict:
        record = base | {"steps": result.steps, "seconds": round(result.seconds, 1),
                         "final_loss": float(np.mean(result.history["loss"][-100:]))}
        if not final:
            record["partial"] = f"checkpoint after {result.steps} of {steps} steps (the run did not finish yet)"
        elif kind == "discriminator":
            try:
                record["held_out"] = qgeo_accuracy(result.model, data_dir, seed=seed)
            except Exception as exc:  # no test split yet: say so in the record, keep the weights
                record["held_out"] = {"error": f"{type(exc).__name__}: {exc}"}
        weights = save_checkpoint(out, result.model, data_version=DATASET_VERSION, training=record)
        plot = save_loss_curve(result.history, out.with_name(f"{model_kind}_loss.png"), title=f"{kind} training loss")
        record |= {"weights": str(weights), "weights_bytes": weights.stat().st_size, "loss_plot": str(plot)}
        write_json(out.with_name(f"{model_kind}_training.json"), record)
        return record

    fit = train_generator if kind == "generator" else train_discriminator
    result = fit(dataset, train=config, steps=steps, progress=progress, model=model,
                 on_checkpoint=lambda r: save(r, final=False))
    return save(result, final=True)
