"""The text panel (instruction, parsed target, parameters, verdict, grounding check) and the
text log that says what the recording leaves out and why.

Every value is the session's (or its author's) text: control characters, ANSI escapes and bidi
controls are shown as escapes (escape.for_terminal) before the markdown escaping, and the log
entries likewise."""

from __future__ import annotations

import re

import rerun as rr

from ovgrasp_studio.escape import for_terminal
from ovgrasp_studio.pipeline.geometric import UNUSED_BY_ANTIPODAL
from ovgrasp_studio.pipeline.wording import verdict_words
from ovgrasp_studio.recording.data import SessionData

SUMMARY = "/info/summary"
LOG = "/info/log"
SHOWN_PARAMS = ("tau_s", "delta", "r_grip", "w_sem", "generator", "candidates", "steps", "sampler", "temperature",
                "seed", "n_points", "n_views", "view_size", "sam_model", "sam_mode", "scorer", "collision_filter",
                "record_rollouts")
_MARKDOWN = re.compile(r"([\\`*_{}\[\]()<>#+\-.!|~])")


def escape(text) -> str:
    """Text shown literally in markdown (an instruction may hold any character)."""
    return _MARKDOWN.sub(r"\\\1", for_terminal(text))


def _num(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def field(name: str, text: str) -> str:
    """One bullet: a bold name and a plain-text value (escaped here, once)."""
    return f"- **{escape(name)}:** {escape(text)}"


def _target_fields(data: SessionData) -> list[str]:
    target = data.files.target(required=False)
    if target is None:
        return [field("Parsed target", "not parsed")]
    text = f"object {target.get('object')}, part {target.get('part')}"
    if target.get("relation"):
        text += f", relation {target['relation']}"
    out = [field("Parsed target", text), field("Scorer prompt", f"“{target.get('prompt')}”")]
    if target.get("warning"):
        out.append(field("Warning", target["warning"]))
    return out


def verdict_fields(data: SessionData, rank_stage: str = "rank", judge_stage: str | None = "judge") -> list[str]:
    s = data.session
    if s.stage_status(rank_stage) != "complete" or not s.has(rank_stage, "best.json"):
        return [field("Verdict", "not ranked")]
    best = data.files.best(rank_stage)
    if best.get("best") is None:
        out = [field("Verdict", f"no grasp chosen, a grounding failure: {best.get('failure')}")]
    else:
        out = [field("g*", f"candidate {best['best']}, best of {best.get('ranked')} ranked: Score_final "
                           f"{best['score_final']:.3f} from Score_sem {best['score_sem']:.3f} and Score_geo "
                           f"{best['score_geo']:.3f}; |P_target| = {best.get('target_size')} points")]
    if judge_stage and s.stage_status(judge_stage) == "complete" and s.has(judge_stage, "verdict.json"):
        v = data.files.verdict(judge_stage)
        if v.get("best") is not None:
            outcome = verdict_words(v, (data.files.target(required=False) or {}).get("part"))
            out.append(field("Simulated outcome", f"{outcome}; failure type {v.get('failure_type')}"
                             + (f"; {v['detail']}" if v.get("detail") else "")))
        g = v.get("grounding") or {}
        if g:
            check = "on the part" if g.get("ok") else f"off target ({g.get('reason')})"
            out.append(field("Grounding check (ground truth)", f"{check}; precision {g.get('precision', 0):.2f}, "
                             f"recall {g.get('recall', 0):.2f}, IoU {g.get('iou', 0):.2f}"))
    elif data.inputs.get("source") == "points":
        out.append(field("Simulated outcome", "none: a sensor cloud has no mesh, no simulation, no ground truth"))
    return out


def _table(header: list[str], rows: list[list]) -> list[str]:
    return ["| " + " | ".join(escape(h) for h in header) + " |", "|" + "---|" * len(header)] + \
        ["| " + " | ".join(escape(_num(c)) for c in row) + " |" for row in rows]


def _variant_lines(data: SessionData) -> list[str]:
    rows = []
    for name, info in data.variants().items():
        p = info.get("params", {})
        best, outcome = "—", "—"
        rank_stage, judge_stage = info.get("rank_stage"), info.get("judge_stage")
        if rank_stage and data.session.has(rank_stage, "best.json"):
            b = data.files.best(rank_stage).get("best")
            best = "none" if b is None else b
        if judge_stage and data.session.has(judge_stage, "verdict.json"):
            outcome = data.files.verdict(judge_stage).get("failure_type")
        rows.append([name] + [p.get(k, "—") for k in ("tau_s", "delta", "r_grip", "w_sem")] + [best, outcome])
    if not rows:
        return []
    return ["", "### Re-rank variants", ""] + _table(["variant", "tau_s", "delta", "r_grip", "w_sem", "g*", "outcome"],
                                                    rows)


def _stage_lines(data: SessionData) -> list[str]:
    rows = [[name, r.get("status"), "" if r.get("duration_ms") is None else f"{r['duration_ms']:.0f}"]
            for name, r in data.manifest["stages"].items()]
    return ["", "### Stages", ""] + _table(["stage", "status", "ms"], rows)


def _param(data: SessionData, name: str):
    value = data.params[name]
    generator = data.params.get("generator", "diffusion")
    if generator != "diffusion" and name in UNUSED_BY_ANTIPODAL:
        return f"{_num(value)} (unused: {generator} generator)"
    return value


def summary_markdown(data: SessionData) -> str:
    source = data.inputs.get("object") or data.inputs.get("mesh") or data.inputs.get("points") or "?"
    lines = [f"## Session {escape(data.manifest['id'])}", "",
             field("Instruction", f"“{data.inputs.get('instruction', '—')}”"),
             field("Source", f"{data.inputs.get('source', '?')} {source}; session {data.session.status}")]
    lines += _target_fields(data) + verdict_fields(data)
    lines += ["", "### Parameters", ""] + _table(["parameter", "value"],
                                                [[k, _param(data, k)] for k in SHOWN_PARAMS if k in data.params])
    lines += _variant_lines(data) + _stage_lines(data)
    if data.notes:
        lines += ["", "### Not in this recording", ""] + [f"- {escape(n.text)}" for n in data.notes]
    return "\n".join(lines) + "\n"


def log_summary(rec: rr.RecordingStream, data: SessionData) -> None:
    rec.log(SUMMARY, rr.TextDocument(summary_markdown(data), media_type=rr.MediaType.MARKDOWN), static=True)


def log_notes(rec: rr.RecordingStream, data: SessionData) -> None:
    """One static TextLog entity per note, so the log reads the same on every timeline
    (a static entity keeps one value, hence one entity each)."""
    if not data.notes:
        data.note("INFO", "every stage of this session is in the recording")
    for i, note in enumerate(data.notes):
        rec.log(f"{LOG}/{i:03d}", rr.TextLog(for_terminal(note.text), level=note.level), static=True)
