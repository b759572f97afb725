"""Models loaded once per process and shared by every run (SAM, scorer, generator, Q_geo).

Latency figures are taken with models loaded, as the paper's Sec. IV-G does; loading is
timed apart (`load_ms`). A cold run starts loading the torch models in a background thread
(`prefetch`) while the torch-free stages (observe, views, SAM) run: importing torch alone is
~2 s of a cold `run`, and SAM's onnxruntime threads leave the interpreter free meanwhile.
"""

from __future__ import annotations

import threading
import time

from ovgrasp_studio.pipeline.params import PipelineParams


class ModelRegistry:
    """``generator`` / ``qgeo``: other weights than the shipped ones (a candidate being validated)."""

    def __init__(self, *, generator=None, qgeo=None):
        self._paths = {"generator": generator, "qgeo": qgeo}
        self._models: dict[tuple, object] = {}
        self._locks: dict[tuple, threading.Lock] = {}
        self._guard = threading.Lock()
        self.load_ms: dict[str, float] = {}
        self.prefetched: set[str] = set()          # loaded by prefetch's thread, not on the run's path
        self._prefetch: threading.Thread | None = None

    def _get(self, key: tuple, load):
        if key in self._models:
            return self._models[key]
        with self._guard:
            lock = self._locks.setdefault(key, threading.Lock())
        with lock:                                 # a second caller waits for the first load, never loads twice
            if key not in self._models:
                started = time.perf_counter()
                model = load()
                self.load_ms[key[0]] = round((time.perf_counter() - started) * 1e3, 1)
                if threading.current_thread().name == PREFETCH_THREAD:
                    self.prefetched.add(key[0])
                self._models[key] = model
        return self._models[key]

    def default_tau_s(self, params: PipelineParams) -> float:
        """The scorer's calibrated tau_s; the offline scorer's is read from its config (no torch)."""
        if params.scorer == "offline":
            from ovgrasp_studio.grounding.scorer.dual_encoder import read_config
            from ovgrasp_studio.grounding.scorer.factory import offline_directory

            return float(read_config(offline_directory(params.scorer_checkpoint)).tau_s)
        return float(self.scorer(params).default_tau_s)

    def prefetch(self, params: PipelineParams) -> threading.Thread:
        """Load the torch models (scorer, its text encoder, generator, Q_geo) and the modules the
        later stages import (pandas for tables, rerun for the recording) in a daemon thread.

        A load that fails there is simply not cached: the stage that needs the model loads it
        again on the run's own thread and reports the error as it always does.
        """
        # the antipodal baseline needs no generator weights, only open3d's normals (~1 s to import)
        generate = self.generator if params.generator == "diffusion" else (lambda: __import__("open3d"))

        def work():
            for load in (lambda: self.scorer(params).text_encoder, generate, self.qgeo,
                         lambda: __import__("pandas"), lambda: __import__("rerun")):
                try:
                    load()
                except Exception:  # noqa: BLE001 - re-raised by the stage that needs it, with its hint
                    pass

        thread = threading.Thread(target=work, name=PREFETCH_THREAD, daemon=True)
        thread.start()
        self._prefetch = thread
        return thread

    def settle(self) -> None:
        """Wait for prefetch's thread (before a fork: a child must not inherit a held import lock)."""
        thread = getattr(self, "_prefetch", None)
        if thread is not None:
            thread.join()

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

        return self._get(("generator",), lambda: load_generator(self._paths["generator"]))

    def qgeo(self):
        from ovgrasp_studio.generation.checkpoint import load_qgeo

        return self._get(("qgeo",), lambda: load_qgeo(self._paths["qgeo"]))


PREFETCH_THREAD = "ovgrasp-prefetch"


_DEFAULT: ModelRegistry | None = None


def default_models() -> ModelRegistry:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = ModelRegistry()
    return _DEFAULT
