"""Continue training the generator for a fixed wall time (scripts/gpu_train_generator.sh).

Made for a borrowed GPU with minutes on the clock, and runnable on a CPU with a tiny step
count (tested). A few pilot steps measure the step time on this device; the run then plans
as many steps as fit in what is left of ``minutes``, so its warm-up + cosine schedule ends
on time instead of being cut off half-way; a hard stop still ends it at the deadline if the
machine slows down. Weights, the loss curve (JSON + PNG) and the record are written to
``out`` every ``save_every_s`` seconds and at the end, so a run killed from outside leaves
its last checkpoint behind.

The dataset is the caller's (any ``GraspDataset``): generation sits below datagen, so
``scripts/gpu_train_generator.py`` builds the view dataset and calls ``continue_training``.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np
import torch

from ovgrasp_studio.errors import InvalidInputError


def pick_device(device: str) -> str:
    """"auto" -> "cuda" when torch sees a GPU, else "cpu"; anything else as given."""
    return ("cuda" if torch.cuda.is_available() else "cpu") if device == "auto" else device


def planned_steps(seconds_left: float, step_s: float, *, max_steps: int | None, margin: float = 0.9) -> int:
    """How many steps of ``step_s`` fit in ``margin`` of ``seconds_left`` (at least 1, at most max_steps)."""
    fit = int(margin * seconds_left / max(step_s, 1e-6))
    return max(1, fit if max_steps is None else min(fit, int(max_steps)))


def steps_so_far(training: dict) -> int:
    """Steps behind a checkpoint: its own plus those of the chain it ``continued`` from."""
    earlier = training.get("continued") or {}
    return int(training.get("steps", 0)) + (steps_so_far(earlier["training"]) if "training" in earlier else 0)


def continue_training(dataset, out, *, data_version: str, init=None, minutes: float = 6.0, device: str = "auto",
                      max_steps: int | None = None, pilot_steps: int = 3, batch_size: int = 16,
                      grasps_per_cloud: int = 32, lr: float = 1e-4, warmup_steps: int = 25, seed: int = 2,
                      save_every_s: float = 120.0, record: dict | None = None) -> dict:
    """Train the generator at ``init`` (default: the shipped weights) on ``dataset`` on ``device``
    for about ``minutes`` (the pilot included) and write it under ``out``:
    generator.safetensors + .json, generator_loss.json (per-step history), generator_loss.png
    and generator_training.json (with ``record``'s entries, e.g. how the data was made).
    ``data_version`` is saved with the weights. Returns the record."""
    from ovgrasp_studio.atomic import write_json
    from ovgrasp_studio.generation.checkpoint import default_checkpoint, load_checkpoint, save_checkpoint
    from ovgrasp_studio.generation.plots import save_loss_curve
    from ovgrasp_studio.generation.train import TrainConfig, generator_steps

    if minutes <= 0:
        raise InvalidInputError(f"minutes must be positive, got {minutes}", "e.g. --minutes 6 on a 10-minute lease")
    device = pick_device(device)
    init = Path(init) if init is not None else default_checkpoint("generator")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    deadline = start + 60.0 * minutes
    model, info = load_checkpoint(init, "generator")

    def config(steps: int) -> TrainConfig:
        return TrainConfig(batch_size=batch_size, grasps_per_cloud=grasps_per_cloud, lr=lr,
                           warmup_steps=min(warmup_steps, max(steps - 1, 0)), seed=seed, device=device)

    # Pilot on a copy (its steps are not kept): the first step pays for allocation and kernel
    # selection, so the step time is the median of the rest.
    pilot_times = []
    pilot = generator_steps(dataset, train=config(pilot_steps + 1), steps=pilot_steps + 1, model=copy.deepcopy(model))
    for _ in range(pilot_steps + 1):
        t0 = time.perf_counter()
        next(pilot)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        pilot_times.append(time.perf_counter() - t0)
    step_s = float(np.median(pilot_times[1:])) if pilot_steps else pilot_times[0]
    steps = planned_steps(deadline - time.perf_counter(), step_s, max_steps=max_steps)

    device_name = torch.cuda.get_device_name() if device.startswith("cuda") else "cpu"
    base = {"init": str(init), "device": device, "device_name": device_name,
            "minutes": minutes, "pilot_step_s": round(step_s, 4), "steps_planned": steps, "batch_size": batch_size,
            "grasps_per_cloud": grasps_per_cloud, "lr": lr, "warmup_steps": config(steps).warmup_steps,
            "seed": seed, "samples": len(dataset), **(record or {}),
            "continued": {"from": str(init), "sha256": info.weights_sha256, "training": info.training}}

    def save(history, done: int, final: bool) -> dict:
        loss = np.asarray(history["loss"], np.float32)
        record = base | {"steps": done, "seconds": round(time.perf_counter() - start, 1),
                         "final_loss": float(loss[-100:].mean()) if len(loss) else None,
                         "total_steps": steps_so_far(info.training) + done}
        if not final:
            record["partial"] = f"checkpoint after {done} of {steps} steps"
        model.eval()
        save_checkpoint(out / "generator.safetensors", model, data_version=data_version, training=record)
        model.train()
        write_json(out / "generator_loss.json", {k: [float(x) for x in v] for k, v in history.items()})
        if len(loss):
            save_loss_curve({k: np.asarray(v, np.float32) for k, v in history.items()}, out / "generator_loss.png",
                            title=f"generator, {done} more steps on {base['device_name']}")
        write_json(out / "generator_training.json", record)
        return record

    history, done, last_save = {"loss": [], "lr": []}, 0, time.perf_counter()
    for history in generator_steps(dataset, train=config(steps), steps=steps, model=model):
        done += 1
        now = time.perf_counter()
        if now >= deadline and done < steps:
            base["stopped"] = f"at the {minutes}-minute deadline after {done} of {steps} planned steps"
            break
        if now - last_save >= save_every_s and done < steps:
            save(history, done, final=False)
            last_save = now
    return save(history, done, final=True)
