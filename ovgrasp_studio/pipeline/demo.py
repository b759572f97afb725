"""`ovgrasp-studio demo`: the default object and instruction through the pipeline.

With the shipped generator and Q_geo weights the whole graph runs (grounding, generation,
ranking, MuJoCo). Without them (they are trained by `ovgrasp-studio train generator|
discriminator`) the demo runs what exists — observation and the whole semantic branch — and
says plainly that generation is missing; `ovgrasp-studio run --resume SESSION` finishes the
same session once the weights are there. Nothing is printed that was not computed.
"""

from __future__ import annotations

from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.run import run_pipeline
from ovgrasp_studio.pipeline.source import Source

DEFAULT_OBJECT = "mug/003"
DEFAULT_INSTRUCTION = "grasp the mug by its handle"


def missing_weights() -> list[str]:
    from ovgrasp_studio.generation.checkpoint import default_checkpoint

    return [kind for kind in ("generator", "qgeo") if not default_checkpoint(kind).exists()]


def run_demo(store_root=None, progress: bool = True) -> dict:
    missing = missing_weights()
    result = run_pipeline(Source.library(DEFAULT_OBJECT), DEFAULT_INSTRUCTION, PipelineParams(),
                          store_root=store_root, progress=progress, stop_after="fuse" if missing else None)
    if missing:
        result["missing_weights"] = missing
    return result


def partial_text(result: dict, missing: list[str]) -> str:
    fusion, grounding = result["fusion"], result["grounding"]
    views = ", ".join(f"v{v['view']} {v['score']:.2f}" if v["score"] is not None else f"v{v['view']} -"
                      for v in fusion["views"])
    lines = [
        f"instruction  {result['instruction']!r} -> {result['target']['prompt']!r}",
        f"grounding    best mask score per view (s_v*): {views}; tau_s {result['params']['tau_s']:.3f}",
        f"P_target     {fusion['status']}: {grounding['target_points']} points; against the ground-truth "
        f"{result['target']['part']}: precision {grounding['precision']:.2f}, recall {grounding['recall']:.2f}, "
        f"IoU {grounding['iou']:.2f}" if grounding else f"P_target     {fusion['status']}: {fusion['reason']}",
        "timings ms   " + ", ".join(f"{k} {v:.0f}" for k, v in result["timings_ms"].items() if v is not None),
        f"generation   not run: no trained {' and '.join(missing)} weights are shipped yet "
        "(ovgrasp-studio train generator / train discriminator), so there are no grasps to rank or simulate",
        f"session      {result['path']} (partial; finish it with: ovgrasp-studio run --resume {result['session']})",
        f"recording    {result['recording'] or 'not written'}",
    ]
    return "\n".join(lines)
