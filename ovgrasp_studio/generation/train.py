"""Training loops as library functions (the CLI's `train generator` / `train discriminator` call them).

Both follow the paper: AdamW, lr 1e-4, cosine decay over the run. They are seeded (sample
order, augmentation, diffusion noise), show a tqdm bar, and return the per-step loss history
for a loss-curve plot. Storage is not their business: they read any ``GraspDataset``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.clouds import resample_cloud
from ovgrasp_studio.generation.dataset import GraspDataset, GraspSample, check_sample
from ovgrasp_studio.generation.diffusion import diffusion_loss
from ovgrasp_studio.generation.frames import NormalisedFrame
from ovgrasp_studio.generation.model import GeneratorConfig, GraspDiffusionModel
from ovgrasp_studio.generation.qgeo import QGeo, QGeoConfig, qgeo_inputs, qgeo_loss
from ovgrasp_studio.generation.train_config import TrainConfig, check_device  # noqa: F401  (re-exported)
from ovgrasp_studio.progress import bar as progress_bar


@dataclass
class TrainResult:
    model: nn.Module
    history: dict[str, np.ndarray]   # per-step arrays: "loss", "lr" and the loss parts
    steps: int
    seconds: float
    config: TrainConfig = field(default_factory=TrainConfig)


def _indices(dataset: GraspDataset, positives_only: bool) -> np.ndarray:
    """Sample indices to train on; uses ``dataset.labels`` when the dataset has it (no cloud loads)."""
    n = len(dataset)
    if not positives_only:
        idx = np.arange(n)
    else:
        labels = getattr(dataset, "labels", None)
        if labels is None:
            labels = np.array([float((dataset[i].grasps_and_labels()[1] == 1).any()) for i in range(n)])
        idx = np.flatnonzero(np.asarray(labels) == 1)
    if idx.size == 0:
        what = "positive (label 1) samples" if positives_only else "samples"
        raise InvalidInputError(f"the dataset has no {what} to train on",
                                "run `ovgrasp-studio datagen` first, or point training at its output")
    return idx


def _total_steps(n: int, batch_size: int, steps: int | None, epochs: float | None) -> int:
    if (steps is None) == (epochs is None):
        raise InvalidInputError("give exactly one of steps or epochs", "e.g. steps=2000 or epochs=150")
    total = int(steps) if steps is not None else int(math.ceil(float(epochs) * n / batch_size))
    if total < 1:
        raise InvalidInputError(f"training would run {total} steps", "ask for at least one step or a positive epoch count")
    return total


def _batches(idx: np.ndarray, batch_size: int, rng: np.random.Generator, dataset: GraspDataset):
    """Endless shuffled batches; each epoch is one permutation and, for datasets with online
    augmentation (``set_epoch``), a new augmentation draw of every sample."""
    epoch = 0
    while True:
        if hasattr(dataset, "set_epoch"):
            dataset.set_epoch(epoch)
        perm = rng.permutation(idx)
        for i in range(0, len(perm), batch_size):
            yield perm[i : i + batch_size]
        epoch += 1


def _optimiser(model: nn.Module, cfg: TrainConfig, total: int):
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, foreach=True)
    floor, warm = cfg.min_lr_ratio, max(int(cfg.warmup_steps), 0)

    def cosine(step: int) -> float:
        ramp = min(1.0, (step + 1) / warm) if warm else 1.0
        return ramp * (floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * min(step, total) / total)))

    return opt, torch.optim.lr_scheduler.LambdaLR(opt, cosine)


def _yaw(cloud: np.ndarray, grasps: np.ndarray, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Cloud (N, 3) and grasps (G, 4, 4) rotated by ``angle`` about the world z axis through the centroid."""
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32)
    centre = cloud.mean(0)
    turned = np.array(grasps, np.float32, copy=True)
    turned[:, :3, :3] = rot @ turned[:, :3, :3]
    turned[:, :3, 3] = (turned[:, :3, 3] - centre) @ rot.T + centre
    return ((cloud - centre) @ rot.T + centre).astype(np.float32), turned


def _pick(n_available: int, n: int, rng: np.random.Generator, replace_if_short: bool,
          weights: np.ndarray | None = None) -> np.ndarray:
    if weights is not None:   # weighted draws repeat grasps: a rare part's few grasps keep their share
        return rng.choice(n_available, n, replace=True, p=weights / weights.sum())
    if n_available >= n:
        return rng.choice(n_available, n, replace=False)
    return rng.choice(n_available, n, replace=True) if replace_if_short else rng.permutation(n_available)


def generator_batch(samples: list[GraspSample], config: GeneratorConfig, rng: np.random.Generator,
                    augment_yaw: bool, grasps_per_cloud: int = 1) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, N, 3) normalised clouds and (B, grasps_per_cloud, 4, 4) normalised TCP poses of positive grasps."""
    clouds, poses = [], []
    for sample in samples:
        grasps, labels = sample.grasps_and_labels()
        weights = sample.draw_weights()
        positive = labels == 1
        grasps, weights = grasps[positive], None if weights is None else weights[positive]
        grasps = grasps[_pick(len(grasps), grasps_per_cloud, rng, replace_if_short=True, weights=weights)]
        cloud = np.asarray(sample.cloud, np.float32)
        if augment_yaw:
            cloud, grasps = _yaw(cloud, grasps, rng.uniform(0, 2 * math.pi))
        frame = NormalisedFrame.from_cloud(cloud, config.scale_m, config.canonical_yaw)
        clouds.append(frame.points_to_normalised(resample_cloud(cloud, config.num_points, rng)))
        poses.append(frame.poses_to_normalised(torch.from_numpy(grasps)))
    return torch.from_numpy(np.stack(clouds)).float(), torch.stack(poses).float()


def _history_arrays(history: dict[str, list[float]]) -> dict[str, np.ndarray]:
    return {k: np.asarray(v, np.float32) for k, v in history.items()}


def _steps(model: nn.Module, loss_fn, dataset: GraspDataset, idx: np.ndarray, cfg: TrainConfig, total: int):
    """The optimisation itself, one step per ``next``: yields the growing history after each step."""
    rng = np.random.default_rng(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    model.to(cfg.device).train()
    opt, sched = _optimiser(model, cfg, total)
    history: dict[str, list[float]] = {"loss": [], "lr": []}
    batches = _batches(idx, cfg.batch_size, rng, dataset)
    for _ in range(total):
        batch_idx = next(batches)
        samples = [dataset[int(i)] for i in batch_idx]
        for i, s in zip(batch_idx, samples):
            check_sample(s, int(i))
        loss, parts = loss_fn(samples, rng, generator)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip:
            nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        history["lr"].append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
        history["loss"].append(float(loss.detach()))
        for k, v in parts.items():
            history.setdefault(k, []).append(float(v))
        yield history


def _run(model: nn.Module, loss_fn, dataset: GraspDataset, idx: np.ndarray, cfg: TrainConfig, total: int,
         progress: bool, desc: str, on_checkpoint=None) -> TrainResult:
    start = time.perf_counter()
    history: dict[str, list[float]] = {"loss": [], "lr": []}
    bar = progress_bar(total, desc, unit="step", enabled=progress)   # a terminal's (or a notebook's) only
    for done, history in enumerate(_steps(model, loss_fn, dataset, idx, cfg, total), start=1):
        bar.update(1)
        bar.set_postfix(loss=f"{history['loss'][-1]:.4f}", refresh=False)
        if on_checkpoint is not None and cfg.checkpoint_every and done % cfg.checkpoint_every == 0 and done < total:
            model.eval()   # an interrupted run still leaves usable weights behind
            on_checkpoint(TrainResult(model=model, history=_history_arrays(history), steps=done,
                                      seconds=time.perf_counter() - start, config=cfg))
            model.train()
    bar.close()
    model.eval()
    return TrainResult(model=model, history=_history_arrays(history),
                       steps=total, seconds=time.perf_counter() - start, config=cfg)


def _generator_setup(dataset: GraspDataset, config: GeneratorConfig | None, train: TrainConfig,
                     steps: int | None, epochs: float | None, model: GraspDiffusionModel | None):
    torch.manual_seed(train.seed)
    model = model if model is not None else GraspDiffusionModel(config or GeneratorConfig())
    idx = _indices(dataset, positives_only=True)
    total = _total_steps(len(idx), train.batch_size, steps, epochs)
    device = torch.device(train.device)

    def loss_fn(samples, rng, generator):
        clouds, poses = generator_batch(samples, model.config, rng, train.augment_yaw, train.grasps_per_cloud)
        return diffusion_loss(model, clouds.to(device), poses.to(device), generator,
                              rotation_weighting=train.rotation_weighting)

    return model, loss_fn, idx, total


def train_generator(dataset: GraspDataset, config: GeneratorConfig | None = None, train: TrainConfig = TrainConfig(),
                    *, steps: int | None = None, epochs: float | None = None,
                    model: GraspDiffusionModel | None = None, progress: bool = True,
                    on_checkpoint=None) -> TrainResult:
    """Fit the SE(3) diffusion generator with Eq. (1) on the dataset's positive grasps.

    ``model`` continues training an existing generator (its config wins); otherwise a new one
    is built from ``config`` (default architecture) with torch seeded by ``train.seed``.
    ``on_checkpoint(partial_result)`` runs every ``train.checkpoint_every`` steps.
    """
    model, loss_fn, idx, total = _generator_setup(dataset, config, train, steps, epochs, model)
    return _run(model, loss_fn, dataset, idx, train, total, progress, "train generator", on_checkpoint)


def generator_steps(dataset: GraspDataset, config: GeneratorConfig | None = None, train: TrainConfig = TrainConfig(),
                    *, steps: int | None = None, epochs: float | None = None,
                    model: GraspDiffusionModel | None = None):
    """``train_generator`` one step per ``next``, yielding the history so far: lets a benchmark run
    two trainings in lockstep, so a busy machine slows both alike. Same seeds, same steps."""
    model, loss_fn, idx, total = _generator_setup(dataset, config, train, steps, epochs, model)
    yield from _steps(model, loss_fn, dataset, idx, train, total)
    model.eval()


def qgeo_batch(samples: list[GraspSample], config: QGeoConfig, generator: torch.Generator,
               rng: np.random.Generator | None = None, grasps_per_cloud: int | None = None):
    """Stacked Q_geo inputs and labels: every grasp of each sample, or up to ``grasps_per_cloud`` drawn by rng."""
    points, feats, labels = [], [], []
    for s in samples:
        grasps, lab = s.grasps_and_labels()
        if grasps_per_cloud is not None:
            keep = _pick(len(grasps), grasps_per_cloud, rng, replace_if_short=False)
            grasps, lab = grasps[keep], lab[keep]
        p, f = qgeo_inputs(torch.from_numpy(grasps), torch.as_tensor(s.cloud, dtype=torch.float32), config, generator)
        points.append(p)
        feats.append(f)
        labels.append(torch.from_numpy(np.ascontiguousarray(lab)))
    return torch.cat(points), torch.cat(feats), torch.cat(labels)


def train_discriminator(dataset: GraspDataset, config: QGeoConfig | None = None, train: TrainConfig = TrainConfig(),
                        *, steps: int | None = None, epochs: float | None = None,
                        model: QGeo | None = None, progress: bool = True, on_checkpoint=None) -> TrainResult:
    """Fit Q_geo with BCE on verified positives (label 1) and negatives (label 0)."""
    torch.manual_seed(train.seed)
    model = model if model is not None else QGeo(config or QGeoConfig())
    idx = _indices(dataset, positives_only=False)
    total = _total_steps(len(idx), train.batch_size, steps, epochs)
    device = torch.device(train.device)

    def loss_fn(samples, rng, generator):
        points, feats, labels = qgeo_batch(samples, model.config, generator, rng, train.grasps_per_cloud)
        logits = model(points.to(device), feats.to(device))
        labels = labels.to(device)
        accuracy = ((logits > 0).float() == labels).float().mean()
        return qgeo_loss(logits, labels), {"accuracy": accuracy.detach()}

    return _run(model, loss_fn, dataset, idx, train, total, progress, "train discriminator", on_checkpoint)


@torch.inference_mode()
def evaluate_qgeo(model: QGeo, dataset: GraspDataset, *, threshold: float = 0.5, batch_size: int = 64,
                  seed: int = 0) -> dict[str, float]:
    """Classification accuracy (the paper reports 83.56 %) plus precision/recall, on any dataset."""
    model.eval()
    device = next(model.parameters()).device
    generator = torch.Generator().manual_seed(seed)
    scores, labels = [], []
    for i in range(0, len(dataset), batch_size):
        samples = [dataset[j] for j in range(i, min(i + batch_size, len(dataset)))]
        points, feats, lab = qgeo_batch(samples, model.config, generator)
        scores.append(torch.sigmoid(model(points.to(device), feats.to(device))).cpu())
        labels.append(lab)
    if not scores:
        raise InvalidInputError("the evaluation dataset is empty", "pass held-out samples with labels 0 and 1")
    score, label = torch.cat(scores).numpy(), torch.cat(labels).numpy() == 1
    pred = score >= threshold
    tp = float((pred & label).sum())
    return {"accuracy": float((pred == label).mean()), "precision": tp / max(float(pred.sum()), 1.0),
            "recall": tp / max(float(label.sum()), 1.0), "n": int(label.size), "positives": int(label.sum())}
