"""The benchmark: the paper's Sec. IV protocol on this project's suite (docs/bench.md).

    suite.py      the instruction table, BenchConfig and the trial list
    trial.py      one trial = one pipeline session (what every executor runs)
    executor.py   serial, local processes (default), Ray
    results.py    the results folder: run.json, one JSON file per trial, resume, lock
    methods.py    Table II's methods as re-rankings of the same cached session
    tables.py     Tables II-IV, Fig. 2 data, Q_geo accuracy, latency
    markdown.py   tables.md;   plots.py   the PNGs
    whatif.py     re-scoring a finished run (the studio's BatchEngine) and its timing
    sweep.py      the GSR-SAR Pareto curve over w_sem x tau_s
    run.py        `bench run` / `bench tables`

The names below load on first use, so the command line can read BenchConfig's fields for its
flags without importing MuJoCo, trimesh and the executors.
"""

from ovgrasp_studio.lazy import lazy_exports

_EXPORTS = {"METHODS": "methods", "ResultsFolder": "results", "run_bench": "run", "tables_for": "run",
            "write_outputs": "run", "INSTRUCTIONS": "suite", "BenchConfig": "suite", "build_trials": "suite"}
__all__ = sorted(_EXPORTS)

__getattr__ = lazy_exports(__name__, _EXPORTS)
