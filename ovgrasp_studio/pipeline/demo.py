"""`ovgrasp-studio demo`: the default object end to end, as far as the pipeline reaches today.

Today that is the observation stage (render → partial cloud with part labels → session).
Grasp generation, grounding and ranking join here as they land; nothing is printed that
was not computed.
"""

from __future__ import annotations

from ovgrasp_studio.pipeline.observe import observe_into_session

DEFAULT_OBJECT = "mug/003"
DEFAULT_INSTRUCTION = "grasp the mug by its handle"


def run_demo(store_root=None) -> dict:
    result = observe_into_session(DEFAULT_OBJECT, seed=0, store_root=store_root)
    parts = ", ".join(f"{name} {count}" for name, count in result["parts"].items())
    result["instruction"] = DEFAULT_INSTRUCTION
    result["stages_run"] = ["observe"]
    result["_text"] = "\n".join([
        f"object       {result['object']} (seed {result['seed']})",
        f"observation  {result['points']} points from a {result['image_size'][0]}x{result['image_size'][1]} "
        f"RGB-D render in {result['observe_ms']:.0f} ms; ground-truth parts: {parts}",
        f"session      {result['path']}",
        f"rgb          {result['path']}/stages/observe/rgb.png",
        "next         grasp generation, grounding and ranking are not built yet (issues 3-5)",
    ])
    return result
