"""The benchmark: the paper's Sec. IV protocol on this project's suite (docs/bench.md).

    suite.py      BenchConfig and the trial list (benchmark v2's bank, or v1's fixed table)
    instructions.py  the template bank: every part, many phrasings, test-only templates
    scenes.py     what the real and clutter suites put on the table
    mesh_dir.py   a folder of the user's own meshes for the real suite (--mesh-dir)
    judging.py    g* judged against the asked part (and object): strict 5 mm and 2 cm, chance counts
    stats.py      instance-clustered bootstrap intervals and paired sign-flip tests
    trial.py      one trial = one pipeline session (what every executor runs)
    executor.py   serial, local processes (default), Ray
    results.py    the results folder: run.json, one JSON file per trial, resume, lock
    methods.py    Table II's rows: ablations re-ranking the same cached session, the antipodal generator
    tables.py     Tables II (per suite) to IV, Fig. 2 data, Q_geo accuracy, latency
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
