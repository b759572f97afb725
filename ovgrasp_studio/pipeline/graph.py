"""The stage graph: which stage needs which stages and which parameters.

A stage's input hash covers its declared parameters, the session's inputs and the hashes of
the stages it depends on, so a change anywhere invalidates exactly what lies downstream.
A stage whose stored hash matches is not re-run: that is how `run --resume` continues after
a crash and how a ranking change re-runs only rank → judge, never generation or MuJoCo.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

from ovgrasp_studio import progress as progress_lines
from ovgrasp_studio.pipeline.files import StageFiles
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.session import Session
from ovgrasp_studio.session.manifest import input_hash


@dataclass(frozen=True)
class Stage:
    name: str
    run: Callable[["RunContext"], dict | None]   # computes, saves its files, returns a small summary
    deps: tuple[str, ...] = ()
    params: tuple[str, ...] = ()
    needs_ground_truth: bool = False            # skipped for sensor clouds (no mesh, no MuJoCo)
    extra_inputs: Callable[["RunContext"], object] | None = None   # e.g. the mask corrections fuse reads


@dataclass
class RunContext:
    """What a stage sees: the session, its stage files (``files``: typed and cached, so a stage
    reads its upstream files once), the parameters, the inputs, loaded models, and a memo of
    what was computed from them (the ranking cache, the alignment, ...)."""

    session: Session
    params: PipelineParams
    inputs: dict
    models: "object"               # pipeline.models.ModelRegistry
    source: "object"               # pipeline.source.Source
    progress: bool = True
    memo: dict = field(default_factory=dict)
    timings_ms: dict = field(default_factory=dict)
    files: StageFiles | None = None
    lines: "progress_lines.StageLines | None" = None     # the terminal's stage lines (run_stages sets it)

    def __post_init__(self):
        if self.files is None:
            self.files = StageFiles(self.session)

    def remember(self, key: str, load: Callable[[], object]):
        if key not in self.memo:
            self.memo[key] = load()
        return self.memo[key]

    def time(self, key: str, started: float) -> None:
        self.timings_ms[key] = round((time.perf_counter() - started) * 1e3, 3)

    def bar(self, total: int | None, what: str = "", unit: str = "it"):
        """A progress bar for the running stage's long loop (silent unless a terminal watches)."""
        if not self.progress or self.lines is None:
            return progress_lines.NullBar(total)
        return self.lines.bar(total, what, unit)


def stage_hashes(stages: list[Stage], ctx: "RunContext") -> dict[str, str]:
    hashes: dict[str, str] = {}
    values = ctx.params.to_dict()
    for stage in stages:
        extra = stage.extra_inputs(ctx) if stage.extra_inputs else None
        hashes[stage.name] = input_hash(stage.name, ctx.inputs, {p: values[p] for p in stage.params},
                                        [hashes[d] for d in stage.deps], extra)
    return hashes


def run_stages(ctx: RunContext, stages: list[Stage], *, has_ground_truth: bool,
               progress: "progress_lines.StageLines | Callable[[str], None] | None" = None) -> dict[str, str]:
    """Run every stage that is not current; returns {stage: "ran" | "cached" | "skipped"}.

    ``progress``: StageLines (a line per stage that ends with its time, and ``ctx.bar`` for the
    stage's long loops), or a callable told each stage's name as it starts."""
    session, values = ctx.session, ctx.params.to_dict()
    lines = progress if isinstance(progress, progress_lines.StageLines) else None
    ctx.lines = lines
    hashes = stage_hashes(stages, ctx)
    done: dict[str, str] = {}
    for stage in stages:
        if stage.needs_ground_truth and not has_ground_truth:
            session.manifest["stages"][stage.name] = {
                "status": "skipped", "input_hash": hashes[stage.name], "params": {}, "outputs": [],
                "error": None, "summary": {"reason": "sensor cloud: no mesh, no simulation, no ground truth"},
                "started": None, "finished": None, "duration_ms": 0.0}
            session.save_manifest()
            done[stage.name] = "skipped"
            continue
        if session.stage_is_current(stage.name, hashes[stage.name]):
            done[stage.name] = "cached"
            continue
        if lines is not None:
            lines.start(stage.name)
        elif progress:
            progress(stage.name)
        started = time.perf_counter()
        try:
            with session.stage(stage.name, input_hash=hashes[stage.name],
                               params={p: values[p] for p in stage.params}) as record:
                summary = stage.run(ctx)
                ctx.timings_ms.setdefault(stage.name, round((time.perf_counter() - started) * 1e3, 3))
                record["summary"] = summary or {}
        except BaseException:
            if lines is not None:
                lines.fail(stage.name)
            raise
        if lines is not None:
            lines.end(stage.name, (time.perf_counter() - started) * 1e3)
        done[stage.name] = "ran"
    return done
