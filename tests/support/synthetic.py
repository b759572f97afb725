"""A small but complete session for the recording tests, without trained models.

The stages that need no learned model run for real through the pipeline's own stage graph
(observe: MuJoCo render of mug/003; parse: the rules parser; views; contacts; simulate:
MuJoCo trials; rank; judge; rollouts; a re-rank variant). The four that need weights
(segment, score, fuse's inputs, generate, assess) are replaced by stand-ins that write the
documented files through the pipeline's own writers (pipeline/files): SAM masks from the views' ground-truth part labels, CLIP-like scores that
favour the asked-for part, and grasps placed on the cloud with a trajectory that converges
onto them from noise. K = 8 candidates, T = 5 steps, 2 views.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ovgrasp_studio import gripper
from ovgrasp_studio.pipeline.files import BestMask, BestMasks
from ovgrasp_studio.pipeline.graph import RunContext, run_stages
from ovgrasp_studio.pipeline.models import ModelRegistry
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.pipeline.stages import STAGES
from ovgrasp_studio.session import SessionStore

K, T, VIEWS = 8, 5, 2
INSTRUCTION = "grasp the mug by its handle"
# The stand-ins are not the method: the fixture keeps the renderer's exact depth so the outcomes
# planted in its copies (support/studio.py) stay where the studio tests expect them.
PARAMS = PipelineParams(candidates=K, steps=T, n_views=VIEWS, view_size=128, n_points=1024, record_rollouts=3,
                        tau_s=0.25, clean_depth=True)
DROPPED = K - 1       # the stand-in collision filter drops the last candidate
DEMO_PARAMS = PipelineParams(tau_s=0.25, clean_depth=True)   # the demo's size: K = 100, T = 25, 6 views of 256², 4096 points, 5 rollouts


# --- stand-ins for the stages that need trained models ----------------------------------
def fake_segment(ctx):
    """One mask for the whole object and one per visible ground-truth part, per view."""
    from ovgrasp_studio.grounding.sam import ViewMasks

    pc = ctx.files.cloud()
    per_view = []
    for view in ctx.files.views():
        drawn = view.index >= 0
        part = np.where(drawn, pc.part_id[np.maximum(view.index, 0)], -1)
        masks = [drawn] + [part == p for p in np.unique(part[drawn]) if (part == p).sum() > 20]
        masks = np.stack(masks)
        prompts = np.array([np.argwhere(m).mean(axis=0)[::-1] for m in masks], np.float32)
        per_view.append(ViewMasks(masks, np.full(len(masks), 0.9, np.float32), np.full(len(masks), 0.95, np.float32),
                                  prompts, np.full(len(masks), -1, np.int32)))
    ctx.files.write_masks(per_view)
    return {}


def _mask_parts(ctx, v):
    pc, view = ctx.files.cloud(), ctx.files.views()[v]
    masks = ctx.files.masks(v).masks
    # the chosen instance may hold a few points the sensor model moved off the table's GT label
    # (a table pixel reading the object's depth): part_id -1, left out of the majority
    ids = lambda m: pc.part_id[view.index[m]][pc.part_id[view.index[m]] >= 0]  # noqa: E731
    parts = [np.bincount(ids(m)).argmax() if k and len(ids(m)) else -1 for k, m in enumerate(masks)]
    return masks, parts


def fake_score(ctx):
    """s_{v,k}: the handle scores highest, the whole mug next, the other parts lowest."""
    handle = ctx.source.object_model().part_names.index("handle")
    ctx.files.write_mask_scores([[(0.31 if p == handle else 0.22 if p == -1 else 0.18) - 0.01 * v
                                  for p in _mask_parts(ctx, v)[1]] for v in range(ctx.params.n_views)])
    return {}


def fake_fuse(ctx):
    """Eq. (3)-(4) on the views' pixel → point index maps."""
    table = ctx.files.mask_scores()
    n = len(ctx.files.cloud().points)
    scores, owner = np.full(n, -np.inf), np.full(n, -1, np.int32)
    best = []
    for v, view in enumerate(ctx.files.views()):
        sel = table.view == v
        k = int(table.mask[sel][np.argmax(table.score[sel])])
        s = float(table.score[sel].max())
        masks, _ = _mask_parts(ctx, v)
        pts = np.unique(view.index[masks[k]])
        better = scores[pts] < s
        scores[pts[better]], owner[pts[better]] = s, v
        best.append(BestMask(view=v, mask=k, score=s, status="ok" if s > ctx.params.tau_s else "below_tau"))
    ctx.files.write_point_scores(scores, owner)
    ctx.files.write_best_masks(BestMasks(views=tuple(best), tau_s=ctx.params.tau_s, status="ok"))
    return {}


def fake_generate(ctx):
    """K grasps whose pads straddle cloud points: half across the handle from the side, half
    across the rim from above,
    and a trajectory from noisy poses converging onto them (what the sampler stores)."""
    from scipy.spatial.transform import Rotation, Slerp

    pc = ctx.files.cloud()
    K, T = ctx.params.candidates, ctx.params.steps
    rng = np.random.default_rng(0)
    handle = ctx.source.object_model().part_names.index("handle")
    centre = pc.points.mean(axis=0)
    high = pc.points[:, 2] > 0.045                      # keeps the open hand above the table top
    on_handle = np.flatnonzero((pc.part_id == handle) & high)
    top = np.flatnonzero(pc.points[:, 2] > pc.points[:, 2].max() - 0.01)
    poses = []
    for i in rng.choice(on_handle, K // 2):              # from the side, closing across the handle
        out = pc.points[i] - centre
        out[2] = 0.0
        out /= np.linalg.norm(out)
        poses.append(gripper.pose_from_tcp(pc.points[i], -out, np.cross([0.0, 0.0, 1.0], out)))
    for i in rng.choice(top, K - K // 2):                # from above, closing across the rim
        out = pc.points[i] - centre
        out[2] = 0.0
        poses.append(gripper.pose_from_tcp(pc.points[i], [0.0, 0.0, -1.0], out / np.linalg.norm(out)))
    poses = np.stack(poses)
    start = Rotation.random(K, random_state=1)
    traj = np.zeros((T + 1, K, 4, 4), np.float32)
    u = np.linspace(0.0, 1.0, T + 1)
    for k in range(K):
        slerp = Slerp([0.0, 1.0], Rotation.concatenate([start[k], Rotation.from_matrix(poses[k, :3, :3])]))
        t0 = poses[k, :3, 3] + rng.normal(0, 0.15, 3)
        traj[:, k, :3, :3] = slerp(u).as_matrix()
        traj[:, k, :3, 3] = (1 - u)[:, None] * t0 + u[:, None] * poses[k, :3, 3]
        traj[:, k, 3, 3] = 1.0
    traj[-1] = poses
    kept = np.ones(K, bool)
    kept[K - 1] = False
    sigma = np.linspace(1.0, 0.0, T + 1, dtype=np.float32)
    norms = rng.uniform(0.5, 1.5, (3, T, K)).astype(np.float32) * sigma[:T, None]
    guesses = traj[1:].copy()                          # x̂₀ at step s: a guess as good as the next sample
    ctx.files.write_generation(poses, dict(trajectory=traj, pred_original=guesses, sigma_t=sigma, sigma_r=1.5 * sigma,
                                           eps_t_norm=norms[0], eps_r_norm=norms[1], score_r_norm=norms[2], kept=kept,
                                           penetration=np.where(kept, 0, 12)))
    return {"candidates": K}


def fake_assess(ctx):
    q = np.linspace(0.9, 0.3, ctx.params.candidates).astype(np.float32)
    ctx.files.write_q_geo(q.astype(np.float64))      # later stages rank from the stored float32 values
    return {}


FAKES = {"segment": fake_segment, "score": fake_score, "fuse": fake_fuse, "generate": fake_generate,
         "assess": fake_assess}
SYNTHETIC_STAGES = [dataclasses.replace(s, run=FAKES.get(s.name, s.run)) for s in STAGES]


def build_session(store_root, *, source: Source | None = None, stop_after: str | None = None,
                  variant: bool = True, params: PipelineParams = PARAMS) -> str:
    """A session in ``store_root`` through the real stage graph (stand-ins where weights are needed).

    stop_after: leave the run interrupted after that stage (the manifest says "running").
    """
    source = source or Source.library("mug/003")
    store = SessionStore(store_root)
    inputs = source.inputs | {"instruction": INSTRUCTION, "seed": params.seed}
    if source.kind == "object" and "object" in inputs:
        inputs["category"] = inputs["object"].split("/")[0]
    session = store.create("pipeline", inputs, params.to_dict(), label=source.label)
    try:
        source.copy_into(session)
        session.manifest["status"] = "running"
        session.save_manifest()
        stages = SYNTHETIC_STAGES
        if stop_after is not None:
            stages = stages[:[s.name for s in stages].index(stop_after) + 1]
        ctx = RunContext(session=session, params=params, inputs=session.manifest["inputs"], models=ModelRegistry(),
                         source=source, progress=False)
        run_stages(ctx, stages, has_ground_truth=source.has_ground_truth)
        if stop_after is None:
            session.finish("complete")
        sid = session.id
    finally:
        session.close()
    if variant and stop_after is None:
        from ovgrasp_studio.pipeline.run import rerank

        rerank(sid, variant="strict", store_root=store_root, tau_s=0.3, w_sem=0.8)
    return sid


# --- rendering checks shared by the recording and viewer tests ---------------------------
def headless_screenshot(source: str, out, size: str = "1280x800", timeout: float = 180) -> np.ndarray:
    """Render ``source`` (a .rrd or a rerun+http URL) with the headless native viewer (Vulkan
    lavapipe); returns the screenshot as an (H, W, 3) array and keeps the PNG at ``out``."""
    import os
    import subprocess

    from PIL import Image

    from ovgrasp_studio.recording.viewer import rerun_command

    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    proc = subprocess.run(rerun_command() + ["--headless", "--window-size", size, "--screenshot-to", str(out), source],
                          env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0 and os.path.exists(out), proc.stderr[-2000:]
    return np.asarray(Image.open(out).convert("RGB"))


def assert_screenshot_shows_scene(source: str, out, attempts: int = 3) -> None:
    """The headless viewer can save its screenshot before the stream has arrived on a loaded
    machine (seen under load 10 on 2 cores): take it again, up to ``attempts`` times."""
    for attempt in range(attempts):
        try:
            assert_scene_drawn(headless_screenshot(source, out))
            return
        except AssertionError:
            if attempt == attempts - 1:
                raise


def assert_scene_drawn(image: np.ndarray) -> None:
    """The 3D scene view (top left of the layout) shows the cloud, P_target and C(g*)."""
    from ovgrasp_studio.recording import colors

    h, w = image.shape[:2]
    region = image[int(0.08 * h):int(0.5 * h), int(0.01 * w):int(0.58 * w)].astype(int)
    assert region.std() > 20, "the 3D view is blank"
    for name, rgb in (("P_target", colors.TARGET), ("C(g*)", colors.CONTACTS), ("table", (200, 190, 175))):
        near = (np.abs(region - np.array(rgb)).max(axis=-1) < 25).sum()
        assert near > 200, f"no {name} pixels in the 3D view ({near})"
