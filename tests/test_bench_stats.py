"""Benchmark v2's statistics: instance-clustered bootstrap intervals, paired sign-flip test, SAR rules."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ovgrasp_studio.bench.stats import aligned, cluster_bootstrap, paired_sign_flip


def test_the_strict_and_paper_rules():
    assert aligned([0.001, 0.004]) and not aligned([0.001, 0.006])
    assert aligned([0.001, 0.019], "paper") and not aligned([0.001, 0.021], "paper")
    assert not aligned(None) and not aligned([0.001]) and not aligned([np.nan, 0.0])


def test_point_values_are_the_plain_rates_and_intervals_contain_them():
    held = np.array([1, 1, 1, 0, 1, 0, 1, 1], bool)
    on = np.array([1, 0, 1, 1, 1, 0, 0, 1], bool)                   # the 4th is not held: not counted
    clusters = np.repeat(np.arange(4), 2)
    ci = cluster_bootstrap(held, on, clusters, n_boot=500)
    assert ci["gsr"].value == pytest.approx(6 / 8) and ci["sar"].value == pytest.approx(4 / 6)
    assert ci["hmean"].value == pytest.approx(2 * 0.75 * (4 / 6) / (0.75 + 4 / 6))
    for v in ci.values():
        assert v.low <= v.value <= v.high


def test_clustering_widens_the_interval_when_instances_differ():
    """Ten instances that either always hold or never: trials within one are no new evidence."""
    held = np.repeat(np.arange(10) % 2 == 0, 20)
    iid = cluster_bootstrap(held, held, np.arange(len(held)), n_boot=1000)
    clustered = cluster_bootstrap(held, held, np.repeat(np.arange(10), 20), n_boot=1000)
    width = lambda i: i.high - i.low  # noqa: E731
    assert width(clustered["gsr"]) > 2 * width(iid["gsr"])


def test_sign_flip_finds_a_real_difference_and_not_a_fake_one():
    rng = np.random.default_rng(0)
    clusters = np.repeat(np.arange(30), 5)
    ours = (rng.random(150) < 0.8).astype(int)
    worse = ours * (rng.random(150) < 0.6)
    assert paired_sign_flip(ours, worse, clusters, n_perm=4000)["p"] < 0.01
    same = paired_sign_flip(ours, ours, clusters)
    assert same["p"] == 1.0 and same["note"] == "no instance differs"
    with pytest.raises(ValueError):
        paired_sign_flip([1, 0], [1], [0, 0])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.booleans(), st.integers(0, 5)), min_size=1, max_size=40))
def test_rates_stay_in_the_unit_interval(rows):
    held, on, clusters = (np.array(c) for c in zip(*rows))
    ci = cluster_bootstrap(held, on, clusters, n_boot=50)
    for v in ci.values():
        assert 0.0 <= v.low <= v.high <= 1.0 and 0.0 <= v.value <= 1.0


def test_the_asked_part_judge_types_failures_and_counts_chance():
    from ovgrasp_studio.bench.judging import AskJudge

    held = np.array([True, True, True, False])
    strict = np.array([True, False, False, False])
    paper = np.array([True, True, False, False])
    judge = AskJudge(part="handle", held=held, aligned={"strict": strict, "paper": paper}, grounding_precision=0.8)
    assert judge.verdict(0)["failure_type"] == "success"
    assert judge.verdict(1) | {} == {"best": 1, "success": True, "strict": False, "paper": True, "mode": None,
                                     "failure_type": "semantic_miss"}     # P_target was on the part: the ranking
    assert judge.verdict(3)["failure_type"] == "geometric_miss" and judge.verdict(None)["failure_type"] == "no_grasp"
    off = AskJudge(part="handle", held=held, aligned={"strict": strict, "paper": paper}, grounding_precision=0.2)
    assert off.verdict(2)["failure_type"] == "grounding_miss"             # P_target mostly off the part
    assert judge.chance() == {"held": 3, "strict": 1, "paper": 2}
