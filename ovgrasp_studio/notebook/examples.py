"""Sessions for the walkthrough notebooks: the ones named in $OVGRASP_STUDIO_SESSIONS, else the
store's finished runs, else fresh runs of the default object and instruction (pipeline.demo).

    ids = example_sessions(3)      # three finished sessions, running the pipeline if needed
"""

from __future__ import annotations

import os

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.pipeline.sessions import complete_session_ids

ENV = "OVGRASP_STUDIO_SESSIONS"


def example_sessions(count: int = 1, store_root=None, *, run_missing: bool = True) -> list[str]:
    if count < 1:
        raise InvalidInputError(f"count must be at least 1, got {count}")
    named = [s.strip() for s in os.environ.get(ENV, "").split(",") if s.strip()]
    if named:
        return named[:count]
    ids = complete_session_ids(store_root)[-count:]
    if len(ids) < count and run_missing:
        from ovgrasp_studio.pipeline.demo import DEFAULT_INSTRUCTION, DEFAULT_OBJECT
        from ovgrasp_studio.pipeline.params import PipelineParams
        from ovgrasp_studio.pipeline.run import run_pipeline
        from ovgrasp_studio.pipeline.source import Source
        from ovgrasp_studio.recording import record_result

        for seed in range(len(ids), count):
            record = record_result(run_pipeline(Source.library(DEFAULT_OBJECT), DEFAULT_INSTRUCTION,
                                                PipelineParams(seed=seed), store_root=store_root, progress=False),
                                   store_root=store_root, progress=False)
            ids.append(record["session"])
    return ids
