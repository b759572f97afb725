"""Table II's plot takes the figures as tables.py writes them: intervals rounded to 4 places."""

from ovgrasp_studio.bench.plots import plot_table2


def test_an_interval_rounded_inside_its_estimate_still_plots(tmp_path):
    third = 1 / 3                                  # ci95 [0.0, 0.3333]: the upper bound sits below it
    row = {"gsr": third, "sar_strict": third, "hmean_strict": third,
           "ci": {k: [0.0, 0.3333] for k in ("gsr", "sar_strict", "hmean_strict")}}
    t2 = {"suites": {"seen": {"methods": {"ours": row, "geometry-only": row}, "chance": {"strict": 0.4},
                              "n_trials": 3, "instances": 3}}}
    path = plot_table2(t2, tmp_path / "table2.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
