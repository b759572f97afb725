"""The terminal text of a run, a resume, a demo or a re-rank (the --json document is the record itself)."""

from __future__ import annotations


def format_result(result: dict) -> str:
    from ovgrasp_studio.pipeline.alignment import distance_text

    lines = [f"instruction  {result['instruction']!r} -> {result['target']['prompt']!r}"]
    best = result["best"]
    if best is None:
        lines.append(f"no grasp     {result['failure']}")
    else:
        lines.append(f"best grasp   #{best['index']} of {result['candidates']}: Score_final {best['score_final']:.3f} "
                     f"(Score_sem {best['score_sem']:.3f}, Score_geo {best['score_geo']:.3f})")
        outcome = best["outcome"]
        if outcome is None:
            lines.append("outcome      not simulated (sensor cloud: no mesh, no ground truth)")
        else:
            held = "held" if outcome["success"] else f"failed: {outcome['reason']}"
            parts = " / ".join(p or "-" for p in outcome["finger_parts"])
            part = result["target"].get("part")
            away = distance_text(outcome.get("contact_dist_m"), part) if part else None
            if away:
                parts += f" ({away})"
            lines.append(f"MuJoCo       {held}; fingers on {parts}; {result['failure_type']}")
    if result.get("grounding"):
        g = result["grounding"]
        lines.append(f"grounding    |P_target| {g.get('target_points', 0)}, on the part: precision {g['precision']:.2f}, "
                     f"IoU {g['iou']:.2f}")
    t = result["timings_ms"]
    apart = ("total", "record", "load", "import", "wall")
    shown = [f"{k} {v:.0f}" for k, v in t.items() if v is not None and k not in apart]
    lines.append("timings ms   " + ", ".join(shown) + (f"; total {t['total']:.0f}" if t.get("total") else ""))
    around = [f"{label} {t[k]:.0f}" for k, label in (("import", "imports"), ("load", "model loading"),
                                                     ("record", "recording"), ("wall", "wall")) if t.get(k) is not None]
    if around:
        lines.append("around ms    " + ", ".join(around))
    lines.append(f"session      {result['path']}")
    lines.append(f"recording    {result['recording'] or 'not written (ovgrasp-studio record SESSION)'}")
    return "\n".join(lines)
