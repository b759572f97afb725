"""Models loaded once per process and shared by every run (SAM, scorer, generator, Q_geo).

Latency figures are taken with models loaded, as the paper's Sec. IV-G does; loading is
timed apart (`load_ms`).
"""

from __future__ import annotations

import time

from ovgrasp_studio.pipeline.params import PipelineParams


class ModelRegistry:
    def __init__(self):
        self._models: dict[tuple, object] = {}
        self.load_ms: dict[str, float] = {}

    def _get(self, key: tuple, load):
        if key not in self._models:
            started = time.perf_counter()
            self._models[key] = load()
            self.load_ms[key[0]] = round((time.perf_counter() - started) * 1e3, 1)
        return self._models[key]

    def parser(self):
        from ovgrasp_studio.grounding.instruction import make_parser

        return self._get(("parser",), lambda: make_parser("rules"))

    def sam(self, params: PipelineParams):
        from ovgrasp_studio.grounding.sam import make_sam

        return self._get(("sam", params.sam_model, params.sam_checkpoint),
                         lambda: make_sam(params.sam_model, params.sam_checkpoint))

    def scorer(self, params: PipelineParams):
        from ovgrasp_studio.grounding.scorer import make_scorer

        kwargs = {"checkpoint": params.scorer_checkpoint} if params.scorer_checkpoint else {}
        return self._get(("scorer", params.scorer, params.scorer_checkpoint),
                         lambda: make_scorer(params.scorer, **kwargs))

    def generator(self):
        from ovgrasp_studio.generation.checkpoint import load_generator

        return self._get(("generator",), load_generator)

    def qgeo(self):
        from ovgrasp_studio.generation.checkpoint import load_qgeo

        return self._get(("qgeo",), load_qgeo)


_DEFAULT: ModelRegistry | None = None


def default_models() -> ModelRegistry:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = ModelRegistry()
    return _DEFAULT
