"""The terminal text of a run, a resume, a demo or a re-rank (the --json document is the record itself).
Values read from the session (instruction, names, notes, paths) are escaped one by one (``safe``)."""

from __future__ import annotations

from ovgrasp_studio.escape import for_terminal as safe


def format_result(result: dict) -> str:
    from ovgrasp_studio.pipeline.alignment import distance_text
    from ovgrasp_studio.pipeline.wording import held_words

    lines = [f"instruction  {result['instruction']!r} -> {result['target']['prompt']!r}"]
    seg = result.get("segmentation")
    if seg:
        table = "no table found" if seg.get("table_z") is None else f"table z {seg['table_z']:.4f} m"
        lines.append(f"scene        {table}, {safe(seg.get('clusters', 0))} object(s) on it; chose "
                     f"#{safe(seg.get('chosen'))} ({safe(seg.get('rule'))})")
        lines += [f"warning      {safe(w)}" for w in seg.get("warnings") or []]
    inst = result.get("instance") or {}
    if inst.get("wrong_object"):
        lines.append(f"wrong object {safe(inst['note'])}")
    best = result["best"]
    if best is None:
        lines.append(f"no grasp     {safe(result['failure'])}")
    else:
        ranked = f"rank 1 of {result['ranked']} ranked, " if result.get("ranked") else ""
        lines.append(f"best grasp   #{best['index']} of {result['candidates']} ({ranked}g*): Score_final "
                     f"{best['score_final']:.3f} (Score_sem {best['score_sem']:.3f}, Score_geo {best['score_geo']:.3f})")
        outcome = best["outcome"]
        if outcome is None:
            lines.append("outcome      not simulated (sensor cloud: no mesh, no ground truth)")
        else:
            part = result["target"].get("part")
            held = held_words(outcome["success"], outcome["reason"], outcome.get("semantic_ok"), part)
            parts = " / ".join(safe(p) or "-" for p in outcome["finger_parts"])
            away = distance_text(outcome.get("contact_dist_m"), part) if part else None
            if away:
                parts += f" ({safe(away)})"
            lines.append(f"MuJoCo       {safe(held)}; fingers on {parts}")
            if outcome["success"] and part:
                yes = lambda v: "?" if v is None else ("yes" if v else "no")  # noqa: E731
                lines.append(f"verdict      {safe(result['failure_type'])}: both fingers on the {safe(part)} (strict) "
                             f"{yes(outcome.get('fingers_on_part'))}, within 2 cm {yes(outcome.get('semantic_ok'))}")
            else:
                lines.append(f"verdict      {safe(result['failure_type'])}")
    g = result.get("grounding") or {}
    if g.get("evaluable") is False:
        lines.append(f"grounding    not judged: {safe(g['reason'])}")
    elif "precision" in g:
        lines.append(f"grounding    |P_target| {g.get('target_points', 0)}, on the part: precision {g['precision']:.2f}, "
                     f"IoU {g['iou']:.2f}")
    if g.get("status") == "unfamiliar":
        near = ", ".join(f"{n['concept']!r} {n['similarity']:.2f}" for n in g["familiarity"]["nearest"])
        lines.append(f"warning      the offline scorer never learned anything near {result['target']['prompt']!r} "
                     f"(nearest: {near}; familiar from {g['familiarity']['threshold']:.2f}): its masks are a guess")
    elif g.get("status") == "no_target":
        best = g.get("best_point_score")
        lines.append("grounding    no point clears tau_s " + f"{g['tau_s']:.3f}"
                     + (f"; the best S(p) is {best:.3f}: `rerank SESSION --tau-s {best - 0.005:.3f}` would admit it"
                        if best is not None else "; no view has a scored mask"))
    ranking = result.get("ranking_mode") or {}
    if ranking.get("mode") == "geometry_only":
        lines.append(f"ranking      geometry only: {safe(ranking['note'])}")
    t = result["timings_ms"]
    apart = ("total", "record", "load", "import", "wall")
    shown = [f"{k} {v:.0f}" for k, v in t.items() if v is not None and k not in apart]
    lines.append("timings ms   " + ", ".join(shown) + (f"; total {t['total']:.0f}" if t.get("total") else ""))
    around = [f"{label} {t[k]:.0f}" for k, label in (("import", "imports"), ("load", "model loading"),
                                                     ("record", "recording"), ("wall", "wall")) if t.get(k) is not None]
    if around:
        lines.append("around ms    " + ", ".join(around))
    lines.append(f"session      {safe(result['path'])}")
    lines.append(f"recording    {safe(result['recording']) or 'not written (ovgrasp-studio record SESSION)'}")
    return "\n".join(lines)
