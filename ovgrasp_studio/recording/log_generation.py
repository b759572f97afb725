"""Branch A in the recording: the diffusion trajectory on the ``denoise_step`` timeline.

Step s shows trajectory[s] (s = 0: the prior sample, s = T: the final candidates) as ONE
LineStrips3D batch holding all K grasps (Rerun slows down with many entities), coloured by
whether the collision filter kept the candidate. Beside it, ``predicted_clean`` shows the
denoiser's guess x̂₀ made at step s (thin, in its own colour): where each candidate is
heading while the sample is still noisy — the first thing to look at when a trajectory ends
somewhere wrong. The noise levels sigma_t/sigma_r (T + 1) and the norms of the prediction made
at step s (mean over the K candidates) are plotted on the same timeline.

A session of the antipodal baseline has no steps: its K candidates are logged once (static),
coloured the same way, and the panels that would show steps say "no denoising steps: antipodal
generator" (GENERATION_NOTE, and the recording's log).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from ovgrasp_studio.pipeline.wording import no_steps_words
from ovgrasp_studio.recording import colors
from ovgrasp_studio.recording.data import SessionData
from ovgrasp_studio.recording.wireframe import STRIPS_PER_GRASP, grasp_strips, per_strip

TIMELINE = "denoise_step"
CANDIDATES = "/world/generation/candidates"
PREDICTED_CLEAN = "/world/generation/predicted_clean"
GENERATION_NOTE = "/plots/generation"      # shown where the noise plots would be, for a session without steps
STRIP_RADIUS = 0.0004
GUESS_RADIUS = 0.00025
ALPHA = 170                  # a little see-through: K candidates read as one cloud of grasps
NORM_SERIES = {"eps_t_norm": "‖ε_t‖ (translation noise)", "eps_r_norm": "‖ε_r‖ (rotation noise)",
               "score_r_norm": "‖score_r‖ (rotation score)"}


def load_trajectory(data: SessionData) -> dict | None:
    if not data.ready("generate", "trajectory.npz", what="the denoising trajectory"):
        return None
    return data.files.trajectory()


def log_trajectory(rec: rr.RecordingStream, data: SessionData) -> None:
    traj = load_trajectory(data)
    if traj is None:
        return
    if "trajectory" not in traj:
        log_candidates_without_steps(rec, data, traj)
        return
    poses = np.asarray(traj["trajectory"], np.float32)        # (T + 1, K, 4, 4)
    steps, k = poses.shape[:2]
    kept = np.asarray(traj.get("kept", np.ones(k, bool)), bool)
    strips = [s for step in poses for s in grasp_strips(step)]
    rec.send_columns(CANDIDATES, indexes=[rr.TimeColumn(TIMELINE, sequence=np.arange(steps))],
                     columns=rr.LineStrips3D.columns(strips=strips).partition([k * STRIPS_PER_GRASP] * steps))
    # Colours and labels do not change along the trajectory: logged once at step 0, Rerun's
    # latest-at join carries them to every later step.
    rec.set_time(TIMELINE, sequence=0)
    rec.log(CANDIDATES, _candidate_style(kept))
    rec.log(CANDIDATES, rr.AnyValues(candidates=k, kept=int(kept.sum()), steps=steps - 1))
    rec.reset_time()
    if "pred_original" in traj:
        log_predicted_clean(rec, np.asarray(traj["pred_original"], np.float32))


def _candidate_style(kept: np.ndarray, strips: list | None = None) -> rr.LineStrips3D:
    """Colour (kept or dropped) and label per candidate; with ``strips``, the geometry too."""
    k = len(kept)
    labels = [f"candidate {i}" + ("" if kept[i] else " (dropped by the collision filter)") for i in range(k)]
    return rr.LineStrips3D.from_fields(
        strips=strips,
        colors=per_strip(np.concatenate([np.where(kept[:, None], colors.KEPT, colors.DROPPED),
                                         np.full((k, 1), ALPHA)], axis=1).astype(np.uint8)),
        radii=STRIP_RADIUS, labels=per_strip(np.asarray(labels)), show_labels=False)


def log_candidates_without_steps(rec: rr.RecordingStream, data: SessionData, traj: dict) -> None:
    """The K final candidates, static (there is no step to put them on), and a note saying why."""
    poses = np.asarray(data.files.poses(), np.float32)
    kept = np.asarray(traj.get("kept", np.ones(len(poses), bool)), bool)
    words = no_steps_words(data.files.generator())
    rec.log(CANDIDATES, _candidate_style(kept, grasp_strips(poses)), static=True)
    rec.log(CANDIDATES, rr.AnyValues(candidates=len(poses), kept=int(kept.sum()), steps=0), static=True)
    rec.log(GENERATION_NOTE, rr.TextDocument(f"{words}: its {len(poses)} candidates have no trajectory, no noise "
                                             "levels and no prediction norms."), static=True)
    data.note("INFO", words)


def log_predicted_clean(rec: rr.RecordingStream, guesses: np.ndarray) -> None:
    """x̂₀ (T, K, 4, 4): the guess made at step s is shown at step s; the last one stays at T."""
    steps, k = guesses.shape[:2]
    strips = [s for step in guesses for s in grasp_strips(step)]
    rec.send_columns(PREDICTED_CLEAN, indexes=[rr.TimeColumn(TIMELINE, sequence=np.arange(steps))],
                     columns=rr.LineStrips3D.columns(strips=strips).partition([k * STRIPS_PER_GRASP] * steps))
    rec.set_time(TIMELINE, sequence=0)
    rec.log(PREDICTED_CLEAN, rr.LineStrips3D.from_fields(
        colors=np.array([*colors.PREDICTED_CLEAN, 110], np.uint8), radii=GUESS_RADIUS,
        labels=per_strip(np.asarray([f"x̂₀ of candidate {i}" for i in range(k)])), show_labels=False))
    rec.reset_time()


def log_noise_plots(rec: rr.RecordingStream, data: SessionData) -> None:
    traj = load_trajectory(data)
    if traj is None:
        return
    for name in ("sigma_t", "sigma_r"):
        if name in traj:
            values = np.asarray(traj[name], np.float64)
            _series(rec, f"/plots/noise/{name}", name, np.arange(len(values)), values)
    for name, title in NORM_SERIES.items():
        if name in traj:
            norms = np.asarray(traj[name], np.float64)           # (T, K): the prediction made at step s
            _series(rec, f"/plots/norms/{name}", f"{title}, mean over K", np.arange(len(norms)), norms.mean(axis=1))


def _series(rec: rr.RecordingStream, path: str, name: str, steps: np.ndarray, values: np.ndarray) -> None:
    rec.log(path, rr.SeriesLines(names=name), static=True)
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, sequence=steps)], columns=rr.Scalars.columns(scalars=values))
