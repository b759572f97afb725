"""Contrastive training of the offline scorer (``ovgrasp-studio train scorer``).

Data: crops of the train-split instances 000–019 of every seen category (data.py; the held-out
categories of objects/splits.py are refused), with validation instances 020–023 for the
validation curve and tau_s calibration; the rest of the validation split is the grounding
benchmark's, and the test split 040–059 is never seen here. A batch is a set of whole
views: every mask of each sampled view, so the masks that compete at inference compete here.

Loss (InfoNCE with a learnable temperature, targets from each mask's IoU r with a class's
ground-truth region, a target weight ∝ exp(r / 0.1) for r ≥ 0.5 and 0 below):
- image → text over all 32 classes (22 parts + 10 whole objects), one random phrasing each;
- text → image over every mask in the batch;
- text → image within each view (the ranking Eq. 2–3 actually needs: the right part's mask
  above a half mask, the whole object or another part), with a "none of these" option at a
  fixed cosine of 0.5 that is the target when the part is not in the view, so that s_v*
  clears tau_s ≈ 0.5 only where the part shows (Eq. 4's decision).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.scorer.data import WHOLE, CropDataset, CropDatasetSpec, build_crop_dataset, train_instances
from ovgrasp_studio.grounding.scorer.dual_encoder import (WEIGHTS_DIR, DualEncoderConfig, build_model, save_dual_encoder,
                                                          torch_threads)
from ovgrasp_studio.grounding.scorer.prompts import classes, inference_phrases, phrasings
from ovgrasp_studio.progress import bar as progress_bar

TARGET_TEMPERATURE = 0.1       # softness of the IoU → target weight map
MIN_IOU = 0.5                  # a mask "is" a class's region at IoU ≥ 0.5
NULL_SCORE = 0.5               # cosine of the within-view "none of these masks" option (see contrastive_loss)


@dataclass(frozen=True)
class TextBank:
    """MiniLM embeddings of every phrasing of every class (frozen, so computed once)."""
    embeddings: np.ndarray       # (P, 384)
    owner: np.ndarray            # (P,) class index
    n_classes: int

    @classmethod
    def build(cls, encoder, split: str = "train", max_per_class: int | None = None) -> "TextBank":
        phrases, owner = [], []
        for c, (cat, part) in enumerate(classes()):
            ph = phrasings(cat, part, split)
            if max_per_class is not None and len(ph) > max_per_class:     # an even, deterministic spread
                ph = [ph[i] for i in np.linspace(0, len(ph) - 1, max_per_class).round().astype(int)]
            phrases += ph
            owner += [c] * len(ph)
        return cls(encoder.embed(phrases), np.asarray(owner), len(classes()))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """(C, 384): one random phrasing per class."""
        starts = np.searchsorted(self.owner, np.arange(self.n_classes))
        counts = np.bincount(self.owner, minlength=self.n_classes)
        return self.embeddings[starts + (rng.random(self.n_classes) * counts).astype(int)]


def class_relevance(ds: CropDataset, idx: np.ndarray) -> np.ndarray:
    """(B, C) IoU of each crop with each class's region (0 for classes of other categories)."""
    cls = classes()
    out = np.zeros((len(idx), len(cls)), np.float32)
    from ovgrasp_studio.objects.library import categories

    parts = categories()
    for c, (cat, part) in enumerate(cls):
        col = WHOLE if part is None else parts[cat].index(part)
        rows = ds.category[idx] == ds.categories.index(cat)
        out[rows, c] = ds.rel[idx[rows], col]
    return out


def _targets(rel, dim: int):
    """Soft targets ∝ exp(r/T)·[r ≥ MIN_IOU] along ``dim`` and which rows/cols have any."""
    import torch

    w = torch.where(rel >= MIN_IOU, torch.exp((rel - 1) / TARGET_TEMPERATURE), torch.zeros_like(rel))
    total = w.sum(dim=dim, keepdim=True)
    return w / total.clamp(min=1e-12), (total > 0).squeeze(dim)


def class_applicable(ds: CropDataset, idx: np.ndarray) -> np.ndarray:
    """(B, C) bool: class c names the category of crop j's object (a question one may ask of its view)."""
    cls = classes()
    cat_of_class = np.array([ds.categories.index(c) for c, _ in cls])
    return ds.category[idx][:, None] == cat_of_class[None, :]


def contrastive_loss(img, txt, logit_scale, rel, groups, applicable=None, null_score: float | None = None) -> tuple:
    """(loss, parts dict) for image embeddings (B,D), class text embeddings (C,D), relevance (B,C).

    With ``null_score`` (and ``applicable``, (B,C) bool), each view's softmax also holds a
    "none of these masks" option with the fixed cosine ``null_score``: it is the target when
    the class's region is not among the view's masks (the handle hidden behind the mug), and a
    competitor the right mask must beat when it is. That is the decision Eq. 4 makes with
    tau_s, so the scores learn to sit above null_score exactly when the part is there.
    """
    import torch
    import torch.nn.functional as F

    scale = logit_scale.exp().clamp(max=100.0)
    logits = scale * img @ txt.T                                               # (B, C)
    t_i2t, has_i = _targets(rel, 1)
    i2t = -(t_i2t[has_i] * F.log_softmax(logits[has_i], dim=1)).sum(1).mean()
    t_t2i, has_t = _targets(rel, 0)
    t2i = -(t_t2i[:, has_t] * F.log_softmax(logits[:, has_t], dim=0)).sum(0).mean()
    # within each view: softmax over that view's masks only (plus the null option)
    uniq, gid = torch.unique(groups, return_inverse=True)
    member = gid[None, :] == torch.arange(len(uniq))[:, None]                   # (G, B)
    masked = logits[None].masked_fill(~member[:, :, None], float("-inf"))     # (G, B, C)
    w = torch.where(rel >= MIN_IOU, torch.exp((rel - 1) / TARGET_TEMPERATURE), torch.zeros_like(rel))
    wg = w[None] * member[:, :, None]                                          # (G, B, C)
    tot = wg.sum(1)                                                            # (G, C)
    present = tot > 0
    if null_score is None or applicable is None:
        lse = torch.logsumexp(masked, dim=1)
        absent = torch.zeros_like(present)
        null_logp = torch.zeros_like(lse)
    else:
        null = (scale * null_score).expand(masked.shape[0], 1, masked.shape[2])
        lse = torch.logsumexp(torch.cat([masked, null], dim=1), dim=1)         # (G, C)
        absent = (member[:, :, None] & applicable[None]).any(1) & ~present
        null_logp = null[:, 0] - lse
    logp = (masked - lse[:, None]).masked_fill(~member[:, :, None], 0.0)
    nll_present = -((wg / tot.clamp(min=1e-12)[:, None]) * logp).sum(1)
    view = torch.cat([nll_present[present], -null_logp[absent]]).mean()
    loss = 0.5 * (i2t + t2i) + view
    return loss, {"i2t": float(i2t.detach()), "t2i": float(t2i.detach()), "view": float(view.detach())}


def view_batches(ds: CropDataset, views_per_batch: int, rng: np.random.Generator):
    """Endless batches of crop indices, each all masks of ``views_per_batch`` random views."""
    order = np.argsort(ds.group, kind="stable")
    g_sorted = ds.group[order]
    starts = np.r_[0, np.flatnonzero(np.diff(g_sorted)) + 1]
    ends = np.r_[starts[1:], len(order)]
    while True:
        pick = rng.choice(len(starts), size=min(views_per_batch, len(starts)), replace=False)
        yield np.concatenate([order[starts[p]:ends[p]] for p in pick])


def augment_inputs(x, rng: np.random.Generator):
    """Random horizontal flips and RGB gain on a (B, C, S, S) uint8 batch → float tensor 0..255.
    A mirrored view mirrors its surface normals too: with geometry channels (C = 14, geometry.py)
    the normals' x (channels 8 and 11) change sign."""
    import torch

    x = torch.from_numpy(x).float()
    flip = torch.from_numpy(rng.random(len(x)) < 0.5)
    x[flip] = x[flip].flip(-1)
    if x.shape[1] == 14:
        normal_x = [8, 11]
        x[flip.nonzero(as_tuple=True)[0][:, None], torch.tensor(normal_x)] = \
            255.0 - x[flip.nonzero(as_tuple=True)[0][:, None], torch.tensor(normal_x)]
    gain = torch.from_numpy(rng.uniform(0.8, 1.2, (len(x), 1, 1, 1)).astype(np.float32))
    rgb = [0, 1, 2, 4, 5, 6]
    x[:, rgb] = (x[:, rgb] * gain).clamp(0, 255)
    return x


def evaluate(model, ds: CropDataset, text_encoder, batch: int = 512) -> dict:
    """Within-view ranking on ``ds`` with the inference prompt ensembles, and the best-mask scores.

    Returns top1 (chosen mask has IoU ≥ 0.5 with the class's region, over views where one
    exists), chosen_iou (mean IoU of the chosen mask there), and per (view, class of the
    object) the best score and whether the choice was right, for tau_s calibration.
    """
    import torch

    cls = classes()
    ens = []
    with torch.inference_mode():
        for cat, part in cls:
            e = model.text(torch.from_numpy(text_encoder.embed(inference_phrases(cat, part)))).numpy().mean(0)
            ens.append(e / np.linalg.norm(e))
        ens = np.stack(ens)
        emb = np.concatenate([model.image(torch.from_numpy(ds.x[i:i + batch])).numpy() for i in range(0, len(ds), batch)])
    scores = emb @ ens.T
    rel = class_relevance(ds, np.arange(len(ds)))
    top1, chosen_iou, best, right, kind = [], [], [], [], []
    for g in np.unique(ds.group):
        rows = np.flatnonzero(ds.group == g)
        cat = ds.categories[int(ds.category[rows[0]])]
        for c, (ccat, part) in enumerate(cls):
            if ccat != cat:
                continue
            k = rows[int(np.argmax(scores[rows, c]))]
            ok = rel[k, c] >= MIN_IOU
            best.append(scores[k, c])
            right.append(ok)
            kind.append(part is None)
            if rel[rows, c].max() >= MIN_IOU:
                top1.append(ok)
                chosen_iou.append(rel[k, c])
    best, right, kind = np.asarray(best), np.asarray(right), np.asarray(kind)
    return {"top1": float(np.mean(top1)), "chosen_iou": float(np.mean(chosen_iou)), "n": len(top1),
            "best_scores": best, "best_right": right, "best_is_whole": kind}


def calibrate_tau_s(best_scores: np.ndarray, best_right: np.ndarray) -> float:
    """The threshold on s_v* that best separates right from wrong best masks (max accuracy).

    Ties are broken towards the lower threshold (a kept view costs less than a lost one:
    the max over views still needs one right view per point).
    """
    s = np.sort(np.unique(best_scores))
    if len(s) < 2:
        return float(s[0] - 1e-3) if len(s) else 0.0
    cands = np.r_[s[0] - 1e-3, 0.5 * (s[1:] + s[:-1])]
    acc = [((best_scores > t) == best_right).mean() for t in cands]
    return float(cands[int(np.argmax(acc))])


def fit(model, ds: CropDataset, bank: TextBank, *, steps: int, batch_size: int = 160, lr: float = 2e-3,
        seed: int = 0, val: CropDataset | None = None, text_encoder=None, eval_every: int = 250,
        progress: bool = False, null_score: float | None = NULL_SCORE) -> dict:
    """The training loop (AdamW, warm-up + cosine schedule) on a crop set; returns the history."""
    import torch

    from ovgrasp_studio.grounding.scorer.triton_guard import block_triton_after_mujoco

    block_triton_after_mujoco()            # AdamW imports torch._dynamo → triton: a segfault after an EGL render
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    warm = max(1, steps // 20)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / warm) * 0.5 * (1 + math.cos(math.pi * min(s, steps) / steps)))
    mean_group = len(ds) / max(len(np.unique(ds.group)), 1)
    batches = view_batches(ds, max(2, int(round(batch_size / mean_group))), rng)
    history = {"step": [], "loss": [], "i2t": [], "t2i": [], "view": [], "temperature": [], "val": []}
    bar = progress_bar(steps, "training scorer", unit="step", enabled=progress)
    for step in range(steps):
        model.train()
        idx = next(batches)
        rel = torch.from_numpy(class_relevance(ds, idx))
        txt = model.text(torch.from_numpy(bank.sample(rng)))
        img = model.image(augment_inputs(ds.x[idx], rng))
        loss, parts = contrastive_loss(img, txt, model.logit_scale, rel, torch.from_numpy(ds.group[idx]),
                                       torch.from_numpy(class_applicable(ds, idx)), null_score)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        history["step"].append(step)
        history["loss"].append(float(loss.detach()))
        for k, v in parts.items():
            history[k].append(v)
        history["temperature"].append(float(1.0 / model.logit_scale.detach().exp().clamp(max=100.0)))
        if val is not None and ((step + 1) % eval_every == 0 or step + 1 == steps):
            model.eval()
            ev = evaluate(model, val, text_encoder)
            history["val"].append({"step": step + 1, "top1": ev["top1"], "chosen_iou": ev["chosen_iou"]})
            bar.set_postfix(loss=f"{float(loss.detach()):.3f}", val_top1=f"{ev['top1']:.3f}")
            bar.write(f"step {step + 1}/{steps}: loss {float(loss.detach()):.3f}, validation top-1 {ev['top1']:.3f}, "
                      f"chosen IoU {ev['chosen_iou']:.3f}")
        bar.update(1)
    bar.close()
    return history


def train_scorer(out_path: str | Path = WEIGHTS_DIR, *, steps: int = 3000, batch_size: int = 160, seed: int = 0,
                 progress: bool = True, observations: int = 2, sam_fraction: float = 0.0, workers: int = 2,
                 lr: float = 2e-3, train_indices=range(0, 20), val_indices=range(20, 24),
                 config: DualEncoderConfig = DualEncoderConfig(geometry=True), eval_every: int = 250,
                 threads: int | None = 1, null_score: float | None = NULL_SCORE) -> dict:
    """Render (once, cached) the crop set, train, calibrate tau_s, save weights + config + loss curve.

    ``out_path`` is the folder for dual_encoder.safetensors/.json, loss_curve.png and
    training_history.json. ``batch_size`` is crops per step (whole views of ~9 masks each).
    ``threads``: torch threads while training (1 measured 3-5× faster than 2 on the shared 2 cores).
    Returns the history: per-step loss parts, validation metrics, timings, tau_s.
    """
    from ovgrasp_studio.grounding.scorer.text_encoder import PROMPT_CACHE, shared_minilm, write_prompt_cache

    if steps < 1 or batch_size < 8:
        raise InvalidInputError(f"need steps >= 1 and batch_size >= 8, got {steps} and {batch_size}",
                                hint="e.g. steps=1500, batch_size=160")
    out = Path(out_path)
    t0 = time.time()
    train_spec = CropDatasetSpec(instances=train_instances(indices=train_indices), observations=observations,
                                 sam_fraction=sam_fraction, seed=seed)
    val_spec = CropDatasetSpec(instances=train_instances(indices=val_indices), observations=1, seed=seed + 1)
    ds = build_crop_dataset(train_spec, config, workers=workers, progress=progress)
    val = build_crop_dataset(val_spec, config, workers=workers, progress=progress)
    t_data = time.time() - t0
    encoder = shared_minilm()
    bank = TextBank.build(encoder, "train")
    t_text = time.time() - t0 - t_data
    model = build_model(config)
    t1 = time.time()
    with torch_threads(threads):
        history = fit(model, ds, bank, steps=steps, batch_size=batch_size, lr=lr, seed=seed, val=val,
                      text_encoder=encoder, eval_every=eval_every, progress=progress, null_score=null_score)
        t_train = time.time() - t1
        model.eval()
        ev = evaluate(model, val, encoder)
    tau = calibrate_tau_s(ev["best_scores"], ev["best_right"])
    meta = {"steps": steps, "batch_size": batch_size, "seed": seed, "lr": lr, "observations": observations,
            "categories": list(ds.categories), "geometry": config.geometry,
            "null_score": null_score,
            "sam_fraction": sam_fraction, "train_crops": len(ds), "train_views": int(len(np.unique(ds.group))),
            "val_crops": len(val), "val_top1": ev["top1"], "val_chosen_iou": ev["chosen_iou"],
            "train_instances": f"{train_indices.start:03d}-{train_indices.stop - 1:03d}",
            "val_instances": f"{val_indices.start:03d}-{val_indices.stop - 1:03d}",
            "seconds": {"data": round(t_data, 1), "text": round(t_text, 1), "train": round(t_train, 1)},
            "threads": threads, "load_average_at_end": round(os.getloadavg()[0], 1),
            "final_temperature": history["temperature"][-1]}
    final = DualEncoderConfig.from_dict({**config.to_dict(), "tau_s": round(tau, 4), "meta": meta})
    save_dual_encoder(model, final, out)
    write_prompt_cache(encoder, [p for c in classes() for p in inference_phrases(*c)], out / PROMPT_CACHE.name)
    history["meta"] = meta
    history["tau_s"] = tau
    _save_history(out, history)
    return history


def _save_history(out: Path, history: dict) -> None:
    from ovgrasp_studio.atomic import write_bytes, write_json

    write_json(out / "training_history.json", {k: v for k, v in history.items()})
    import io

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    steps = np.asarray(history["step"]) + 1
    k = max(1, len(steps) // 50)
    smooth = lambda v: np.convolve(v, np.ones(k) / k, mode="valid")  # noqa: E731
    for name in ("loss", "i2t", "t2i", "view"):
        ax[0].plot(steps[k - 1:], smooth(np.asarray(history[name])), label=name)
    ax[0].set_xlabel("step")
    ax[0].set_ylabel(f"loss (moving mean of {k})")
    ax[0].legend()
    ax[0].set_title("offline scorer: InfoNCE")
    if history["val"]:
        vs = [v["step"] for v in history["val"]]
        ax[1].plot(vs, [v["top1"] for v in history["val"]], "o-", label="val top-1 (right mask in view)")
        ax[1].plot(vs, [v["chosen_iou"] for v in history["val"]], "s-", label="val IoU of chosen mask")
        ax[1].set_ylim(0, 1)
        ax[1].set_xlabel("step")
        ax[1].legend(loc="lower right")
        ax[1].set_title(f"validation instances {history.get('meta', {}).get('val_instances', '')}")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes(out / "loss_curve.png", buf.getvalue())
