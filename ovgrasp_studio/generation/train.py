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
from tqdm.auto import tqdm

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.clouds import resample_cloud
from ovgrasp_studio.generation.dataset import GraspDataset, GraspSample, check_sample
from ovgrasp_studio.generation.diffusion import diffusion_loss
from ovgrasp_studio.generation.frames import NormalisedFrame
from ovgrasp_studio.generation.model import GeneratorConfig, GraspDiffusionModel
from ovgrasp_studio.generation.qgeo import QGeo, QGeoConfig, qgeo_inputs, qgeo_loss


@dataclass(frozen=True)
class TrainConfig:
    lr: float = 1e-4              # the paper's
    weight_decay: float = 1e-4
    batch_size: int = 16          # clouds per step
    noise_draws: int = 4          # generator: noisy copies of each grasp per step, sharing one encoding
    min_lr_ratio: float = 0.0     # cosine decays lr to lr * min_lr_ratio
    grad_clip: float = 1.0
    augment_yaw: bool = True      # generator: rotate cloud + grasp about the vertical through the centroid
    seed: int = 0
    device: str = "cpu"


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
        labels = np.asarray(labels) if labels is not None else np.array([dataset[i].label for i in range(n)])
        idx = np.flatnonzero(labels == 1)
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


def _batches(idx: np.ndarray, batch_size: int, rng: np.random.Generator):
    """Endless shuffled batches; each epoch is one permutation."""
    while True:
        perm = rng.permutation(idx)
        for i in range(0, len(perm), batch_size):
            yield perm[i : i + batch_size]


def _optimiser(model: nn.Module, cfg: TrainConfig, total: int):
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, foreach=True)
    floor = cfg.min_lr_ratio

    def cosine(step: int) -> float:
        return floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * min(step, total) / total))

    return opt, torch.optim.lr_scheduler.LambdaLR(opt, cosine)


def _yaw(sample: GraspSample, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Cloud and grasp rotated by ``angle`` about the world z axis through the cloud centroid."""
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32)
    centre = sample.cloud.mean(0)
    cloud = (sample.cloud - centre) @ rot.T + centre
    grasp = np.array(sample.grasp, np.float32, copy=True)
    grasp[:3, :3] = rot @ grasp[:3, :3]
    grasp[:3, 3] = rot @ (grasp[:3, 3] - centre) + centre
    return cloud.astype(np.float32), grasp


def generator_batch(samples: list[GraspSample], config: GeneratorConfig, rng: np.random.Generator,
                    augment_yaw: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, N, 3) normalised clouds and (B, 1, 4, 4) normalised TCP poses, each in its cloud's frame."""
    clouds, poses = [], []
    for sample in samples:
        cloud, grasp = (_yaw(sample, rng.uniform(0, 2 * math.pi)) if augment_yaw
                        else (np.asarray(sample.cloud, np.float32), np.asarray(sample.grasp, np.float32)))
        frame = NormalisedFrame.from_cloud(cloud, config.scale_m)
        clouds.append(frame.points_to_normalised(resample_cloud(cloud, config.num_points, rng)))
        poses.append(frame.poses_to_normalised(torch.from_numpy(grasp)))
    return torch.from_numpy(np.stack(clouds)).float(), torch.stack(poses)[:, None].float()


def _run(model: nn.Module, loss_fn, dataset: GraspDataset, idx: np.ndarray, cfg: TrainConfig, total: int,
         progress: bool, desc: str) -> TrainResult:
    rng = np.random.default_rng(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    model.to(cfg.device).train()
    opt, sched = _optimiser(model, cfg, total)
    history: dict[str, list[float]] = {"loss": [], "lr": []}
    start = time.perf_counter()
    batches = _batches(idx, cfg.batch_size, rng)
    bar = tqdm(range(total), desc=desc, disable=not progress, dynamic_ncols=True)
    for _ in bar:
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
        bar.set_postfix(loss=f"{history['loss'][-1]:.4f}", refresh=False)
    model.eval()
    return TrainResult(model=model, history={k: np.asarray(v, np.float32) for k, v in history.items()},
                       steps=total, seconds=time.perf_counter() - start, config=cfg)


def train_generator(dataset: GraspDataset, config: GeneratorConfig | None = None, train: TrainConfig = TrainConfig(),
                    *, steps: int | None = None, epochs: float | None = None,
                    model: GraspDiffusionModel | None = None, progress: bool = True) -> TrainResult:
    """Fit the SE(3) diffusion generator with Eq. (1) on the dataset's positive grasps.

    ``model`` continues training an existing generator (its config wins); otherwise a new one
    is built from ``config`` (default architecture) with torch seeded by ``train.seed``.
    """
    torch.manual_seed(train.seed)
    model = model if model is not None else GraspDiffusionModel(config or GeneratorConfig())
    idx = _indices(dataset, positives_only=True)
    total = _total_steps(len(idx), train.batch_size, steps, epochs)
    device = torch.device(train.device)

    def loss_fn(samples, rng, generator):
        clouds, poses = generator_batch(samples, model.config, rng, train.augment_yaw)
        poses = poses.expand(-1, train.noise_draws, -1, -1)
        return diffusion_loss(model, clouds.to(device), poses.to(device), generator)

    return _run(model, loss_fn, dataset, idx, train, total, progress, "train generator")


def qgeo_batch(samples: list[GraspSample], config: QGeoConfig, generator: torch.Generator):
    """Stacked Q_geo inputs and labels of a list of samples (each with its own cloud)."""
    points, feats = zip(*(qgeo_inputs(torch.as_tensor(s.grasp, dtype=torch.float32)[None],
                                      torch.as_tensor(s.cloud, dtype=torch.float32), config, generator)
                          for s in samples))
    labels = torch.tensor([float(s.label) for s in samples])
    return torch.cat(points), torch.cat(feats), labels


def train_discriminator(dataset: GraspDataset, config: QGeoConfig | None = None, train: TrainConfig = TrainConfig(),
                        *, steps: int | None = None, epochs: float | None = None,
                        model: QGeo | None = None, progress: bool = True) -> TrainResult:
    """Fit Q_geo with BCE on verified positives (label 1) and negatives (label 0)."""
    torch.manual_seed(train.seed)
    model = model if model is not None else QGeo(config or QGeoConfig())
    idx = _indices(dataset, positives_only=False)
    total = _total_steps(len(idx), train.batch_size, steps, epochs)
    device = torch.device(train.device)

    def loss_fn(samples, rng, generator):
        points, feats, labels = qgeo_batch(samples, model.config, generator)
        logits = model(points.to(device), feats.to(device))
        labels = labels.to(device)
        accuracy = ((logits > 0).float() == labels).float().mean()
        return qgeo_loss(logits, labels), {"accuracy": accuracy.detach()}

    return _run(model, loss_fn, dataset, idx, train, total, progress, "train discriminator")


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
