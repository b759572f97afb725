"""The words for a judged grasp, the same on every surface (terminal, panels, browser rows,
mask-editor preview, recording, report).

MuJoCo's own reason for a held grasp is "success" (simulation.outcome.REASONS): it knows
nothing of the asked-for part. Shown as it is, a grasp held by the body when the handle was
asked for read "success". So the simulator's reason is never shown alone: a held grasp always
says whether it is on the asked part, by the paper's 2 cm rule (pipeline/alignment.py).
"""

from __future__ import annotations

NOT_SIMULATED = "not simulated"


def outcome_words(outcome: dict | None, semantic_ok: bool | None, part: str | None) -> str:
    """"held, on the handle" / "held, off the asked part (handle)" / "not held: slipped_during_lift"
    for one candidate's cached outcome (a TrialOutcome dict) and its semantic check."""
    if outcome is None:
        return NOT_SIMULATED
    return held_words(outcome.get("success"), outcome.get("reason"), semantic_ok, part)


def held_words(success: bool | None, reason: str | None, semantic_ok: bool | None, part: str | None) -> str:
    if success is None:
        return NOT_SIMULATED if reason in (None, NOT_SIMULATED, "success") else str(reason)
    if not success:
        return f"not held: {reason}" if reason else "not held"
    if part is None:
        return "held"                                   # no part asked for: any hold is the goal
    if semantic_ok is None:
        return f"held (on the {part}: not judged)"
    return f"held, on the {part}" if semantic_ok else f"held, off the asked part ({part})"


def verdict_words(verdict: dict, part: str | None) -> str:
    """The same for g*'s verdict (pipeline.evaluation.best_verdict / LiveSession.verdict); a
    grounding failure (no g*) says its own reason."""
    if verdict.get("best") is None:
        return f"no grasp chosen: {verdict.get('reason') or 'grounding failed'}"
    return held_words(verdict.get("success"), verdict.get("reason"), verdict.get("semantic_ok"), part)


def no_steps_words(generator: str | None) -> str:
    """What every surface that shows the denoising steps says for a session generated without
    any (the recording, the tuning panel): "no denoising steps: antipodal generator"."""
    return f"no denoising steps: {generator or 'unknown'} generator"
