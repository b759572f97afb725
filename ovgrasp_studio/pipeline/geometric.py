"""Branch A as stages: generate (encode + denoise, or the antipodal baseline) → assess (Q_geo) → contacts.

Files (``stages/<stage>/``):
  generate  poses.npy (K,4,4) world hand poses; trajectory.npz: trajectory (T+1,K,4,4),
            pred_original (T,K,4,4) the denoiser's x̂₀ at each step (absent in older sessions),
            sigma_t/sigma_r (T+1,), eps_t_norm/eps_r_norm/score_r_norm (T,K), kept/penetration (K,);
            with generator = "antipodal" (the classical baseline, generation/antipodal_cloud.py) it
            holds no steps: generator () "antipodal", kept/penetration/clears_table (K,),
            contacts (K,2,3), width (K,) (StageFiles.has_denoising_steps tells the two apart)
  assess    q_geo.npy (K,) Score_geo in [0, 1]
  contacts  contact_dist.npy (K,N) float16: distance from each cloud point to each candidate's
            finger surface, the parameter-free half of Eq. (5)
Candidates the collision filter drops stay in the arrays (kept = False) so the recording
can show them; ranking never selects them. Read and written through pipeline/files (``ctx.files``).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.pipeline.files import TRAJECTORY_FIELDS
from ovgrasp_studio.pipeline.graph import RunContext


UNUSED_BY_ANTIPODAL = ("steps", "sampler", "temperature")


def generator_inputs(params) -> dict | None:
    """What generate's hash adds for the chosen generator (None for the diffusion model; stages.py's _generator)."""
    if params.generator == "diffusion":
        return None
    from ovgrasp_studio.generation.antipodal_cloud import AntipodalCloudConfig

    return {"generator": params.generator, "config": AntipodalCloudConfig().to_dict()}


def run_generate(ctx: RunContext) -> dict:
    if ctx.params.generator == "antipodal":
        return run_generate_antipodal(ctx)
    from ovgrasp_studio.generation.sampling import sample_grasps

    p = ctx.params
    model = ctx.models.generator()            # loaded before the bar starts, so the bar is the denoising alone
    with ctx.bar(p.steps, "denoising", "step") as bar:
        result = sample_grasps(model, ctx.files.cloud().points, num_candidates=p.candidates,
                               num_steps=p.steps, sampler=p.sampler, temperature=p.temperature, seed=p.seed,
                               collision_filter=p.collision_filter, table_z=ctx.files.table_z(),   # the fitted table
                               progress=bar)
    ctx.files.write_generation(result.poses, {f: getattr(result, f) for f in TRAJECTORY_FIELDS})
    ctx.timings_ms["encode"] = round(result.timings_s["encode"] * 1e3, 3)
    ctx.timings_ms["generate"] = round((result.timings_s["total"] - result.timings_s["encode"]) * 1e3, 3)
    return {"generator": "diffusion", "candidates": int(len(result.poses)), "kept": int(result.kept.sum()),
            "steps": result.num_steps, "sampler": result.sampler, "temperature": result.temperature}


def camera_position(ctx: RunContext):
    """The sensor's position in the cloud's frame, from observation.json (None for a sensor cloud)."""
    record = ctx.files.observation()
    camera = record.get("camera")
    if not camera:
        return None
    position = np.asarray(camera["pose"], np.float64)[:3, 3]
    transform = np.asarray(record.get("cloud_transform", np.eye(4)), np.float64)     # world -> cloud frame
    return transform[:3, :3] @ position + transform[:3, 3]


def run_generate_antipodal(ctx: RunContext) -> dict:
    """The classical baseline: antipodal pairs on the observed cloud, the same K, the same files.

    ``kept`` is its collision check (open hand vs the cloud, and the fitted table) as it is the
    diffusion sampler's filter; with collision_filter off every candidate is kept, as there."""
    from ovgrasp_studio.generation.antipodal_cloud import AntipodalCloudConfig, sample_antipodal

    p = ctx.params
    result = sample_antipodal(ctx.files.cloud().points, num_candidates=p.candidates, seed=p.seed,
                              table_z=ctx.files.table_z(), camera=camera_position(ctx), config=AntipodalCloudConfig())
    kept = result.kept if p.collision_filter else np.ones(len(result.poses), bool)
    ctx.files.write_generation(result.poses, {
        "generator": np.array("antipodal"), "kept": kept, "penetration": result.penetration,
        "clears_table": result.clears_table, "contacts": result.contacts, "width": result.width})
    # normals play the encoder's part (once per cloud); the rest is the sampling proper
    ctx.timings_ms["encode"] = round(result.timings_s["normals"] * 1e3, 3)
    ctx.timings_ms["generate"] = round((result.timings_s["total"] - result.timings_s["normals"]) * 1e3, 3)
    return {"generator": "antipodal", "candidates": int(len(result.poses)), "kept": int(kept.sum()),
            "unused": list(UNUSED_BY_ANTIPODAL), "stats": result.stats}


def run_assess(ctx: RunContext) -> dict:
    from ovgrasp_studio.generation.qgeo import score_grasps

    q = score_grasps(ctx.models.qgeo(), ctx.files.cloud().points, ctx.files.poses(), seed=ctx.params.seed)
    ctx.files.write_q_geo(q)
    return {"q_geo_mean": float(np.mean(q)), "q_geo_max": float(np.max(q))}


def run_contacts(ctx: RunContext) -> dict:
    from ovgrasp_studio.ranking import contact_distances

    dist = contact_distances(ctx.files.cloud().points, ctx.files.poses())
    # stored as float16 (2 bytes a distance), and the run ranks from what is stored, so a later
    # re-ranking sees the same C(g) to the last point (float32 here and float16 there flipped a
    # near-tie of the studio's test sessions)
    ctx.files.write_contacts(dist)
    return {"shape": list(dist.shape)}
