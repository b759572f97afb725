"""The stage graph of one run, in execution order (each stage's deps come before it).

    observe ─ segment_scene ─┬─ parse ─────────────┐
                             ├─ views ─ segment ─ score ─ fuse ─┐
                             └─ generate ─┬─ assess ────────────┼─ rank ─ judge ─ rollouts
                                          ├─ contacts ──────────┤
                                          └─ simulate ──────────┘

segment_scene fits the table, clusters what stands on it and picks the target instance (its
cloud is what every later stage reads; pipeline/segment_scene.py); it reads the instruction's
relation itself, so parse keeps no upstream stage.

tau_s, delta, r_grip and w_sem enter at rank: changing them re-runs rank, judge and
rollouts (which reuses every rollout it already has), nothing upstream. simulate runs after rank
in the list (it needs only generate), so ``stop_after="rank"`` is the method alone: a benchmark
grid trial judges g* by one trial of its own instead of simulating all K (bench/trial.py).
"""

from __future__ import annotations

from ovgrasp_studio.pipeline import evaluation, geometric, semantic
from ovgrasp_studio.pipeline.graph import Stage
from ovgrasp_studio.pipeline.observe import run_observe
from ovgrasp_studio.pipeline.segment_scene import naming_inputs, run_segment_scene

RANKING = ("tau_s", "delta", "r_grip", "w_sem", "unknown_target")


def _mask_corrections(ctx):
    return [note["file"] for note in ctx.files.correction_notes()]


def _noise_level(ctx):
    """The depth-noise scale enters observe's hash only when it is not the documented model's 1,
    so every session made before the knob keeps its hash (a resume re-renders nothing)."""
    scale = ctx.params.depth_noise_scale
    return None if scale == 1.0 else {"depth_noise_scale": float(scale)}


def _generator(ctx):
    """The generator enters generate's hash only when it is not the diffusion model, so every
    diffusion session keeps the hash it had before the choice existed (a resume re-samples and
    re-simulates nothing); an antipodal run hashes its sampler's settings too."""
    return geometric.generator_inputs(ctx.params)


STAGES: list[Stage] = [
    Stage("observe", run_observe, params=("seed", "n_points", "appearance", "clean_depth"),
          extra_inputs=_noise_level),
    Stage("segment_scene", run_segment_scene, deps=("observe",), params=("seed", "n_points"),
          extra_inputs=naming_inputs),
    Stage("parse", semantic.run_parse),
    Stage("views", semantic.run_views, deps=("segment_scene",), params=("n_views", "view_size")),
    Stage("segment", semantic.run_segment, deps=("views",), params=("sam_model", "sam_checkpoint", "sam_mode",
                                                                          "top_band_m", "waist")),
    Stage("score", semantic.run_score, deps=("segment", "parse"), params=("scorer", "scorer_checkpoint")),
    Stage("fuse", semantic.run_fuse, deps=("score",), extra_inputs=_mask_corrections),
    Stage("generate", geometric.run_generate, deps=("segment_scene",),
          params=("candidates", "steps", "sampler", "temperature", "seed", "collision_filter"),
          extra_inputs=_generator),
    Stage("assess", geometric.run_assess, deps=("generate",)),
    Stage("contacts", geometric.run_contacts, deps=("generate",)),
    Stage("rank", evaluation.run_rank, deps=("fuse", "assess", "contacts"), params=RANKING),
    Stage("simulate", evaluation.run_simulate, deps=("generate",), needs_ground_truth=True),
    Stage("judge", evaluation.run_judge, deps=("rank", "simulate"), needs_ground_truth=True),
    Stage("rollouts", evaluation.run_rollouts, deps=("rank", "simulate"), params=("record_rollouts",),
          needs_ground_truth=True),
]

# The --json timings keys, in the paper's Sec. IV-G order, and the stage each comes from.
TIMING_KEYS = ("parse", "render", "segment", "score", "fuse", "encode", "generate", "assess", "rank", "simulate")
TIMING_STAGE = {"render": "views"}
