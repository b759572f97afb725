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
"""

from ovgrasp_studio.bench.methods import METHODS
from ovgrasp_studio.bench.results import ResultsFolder
from ovgrasp_studio.bench.run import run_bench, tables_for, write_outputs
from ovgrasp_studio.bench.suite import INSTRUCTIONS, BenchConfig, build_trials

__all__ = ["METHODS", "INSTRUCTIONS", "BenchConfig", "ResultsFolder", "build_trials", "run_bench", "tables_for",
           "write_outputs"]
