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

KINDS = {"generator": "generator", "discriminator": "qgeo"}


def _datasets(data_dir, split_views: int, seed: int, positives_only: bool):
    from ovgrasp_studio.datagen.reader import load_split

    return load_split(data_dir, "train", views_per_instance=split_views, positives_only=positives_only, seed=seed)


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


def train(kind: str, data_dir="data/grasps", *, out=None, steps: int = 2000, batch_size: int | None = None,
          views_per_instance: int = 4, seed: int = 0, progress: bool = True) -> dict:
    from ovgrasp_studio.datagen.config import DATASET_VERSION
    from ovgrasp_studio.generation.checkpoint import default_checkpoint, save_checkpoint
    from ovgrasp_studio.generation.plots import save_loss_curve
    from ovgrasp_studio.generation.train import TrainConfig, train_discriminator, train_generator

    model_kind = KINDS[kind]
    config = TrainConfig(seed=seed) if batch_size is None else TrainConfig(seed=seed, batch_size=batch_size)
    dataset = _datasets(data_dir, views_per_instance, seed, positives_only=kind == "generator")
    dataset.prerender(progress=progress)
    fit = train_generator if kind == "generator" else train_discriminator
    result = fit(dataset, train=config, steps=steps, progress=progress)
    out = Path(out) if out else default_checkpoint(model_kind)
    record = {"steps": result.steps, "seconds": round(result.seconds, 1), "seed": seed,
              "batch_size": config.batch_size, "lr": config.lr, "views_per_instance": views_per_instance,
              "train_instances": len(dataset.instances), "samples": len(dataset),
              "final_loss": float(np.mean(result.history["loss"][-100:]))}
    if kind == "discriminator":
        try:
            record["held_out"] = qgeo_accuracy(result.model, data_dir, seed=seed)
        except Exception as exc:  # no test split yet: say so in the record, keep the weights
            record["held_out"] = {"error": f"{type(exc).__name__}: {exc}"}
    weights = save_checkpoint(out, result.model, data_version=DATASET_VERSION, training=record)
    plot = save_loss_curve(result.history, out.with_name(f"{model_kind}_loss.png"), title=f"{kind} training loss")
    record |= {"weights": str(weights), "weights_bytes": weights.stat().st_size, "loss_plot": str(plot)}
    write_json(out.with_name(f"{model_kind}_training.json"), record)
    return record
