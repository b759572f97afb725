"""Every verb of the command line through ``main([...])`` on small fixtures, and every config
field reachable from a flag (the flags are made from the dataclasses: cli/flags.py)."""

from __future__ import annotations

import argparse
import json

import pytest

from ovgrasp_studio.bench.suite import BenchConfig
from ovgrasp_studio.cli import build_parser, main
from ovgrasp_studio.cli.flags import unreachable
from ovgrasp_studio.generation.train_config import TrainConfig
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.ranking import RankingParams

CONFIGS = {("run",): PipelineParams, ("rerank",): RankingParams, ("bench", "run"): BenchConfig,
           ("train",): TrainConfig, ("bench", "tables"): RankingParams, ("bench", "whatif"): RankingParams}


def subparser(*path: str) -> argparse.ArgumentParser:
    parser = build_parser()
    for name in path:
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = action.choices[name]
    return parser


@pytest.mark.parametrize("path", list(CONFIGS), ids=" ".join)
def test_every_field_of_every_config_has_a_flag(path):
    assert unreachable(CONFIGS[path], subparser(*path)) == []


def test_a_flag_left_out_keeps_the_dataclass_default_and_help_shows_it():
    args = subparser("run").parse_args(["--object", "mug/003", "--views", "3", "--no-waist"])
    from ovgrasp_studio.cli.run import params_from

    assert params_from(args) == PipelineParams(n_views=3, waist=False)
    assert "(default 0.85)" in subparser("run").format_help().replace("\n", " ").replace("  ", " ")
    bench = subparser("bench", "run").parse_args(["--candidates", "8", "--categories", "box,mug", "--seed", "4"])
    from ovgrasp_studio.cli.bench import config_from

    config = config_from(bench)
    assert config.pipeline == BenchConfig().pipeline_params(candidates=8)
    assert config.categories == ("box", "mug") and config.seed == 4


def test_a_bad_flag_value_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "run", "--steps-grid", "5,ten"])
    assert exit_.value.code == 2 and "comma-separated list of ints" in capsys.readouterr().err


def _json(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_run_resume_rerank_record_report_on_one_small_session(tmp_path, capsys):
    store = str(tmp_path / "s")
    small = ["--candidates", "6", "--steps", "2", "--views", "2", "--view-size", "96", "--n-points", "1024",
             "--record-rollouts", "1"]
    assert main(["run", "--object", "mug/003", "--instruction", "grasp the mug by its handle", *small,
                 "--store", store, "--json"]) == 0
    run = _json(capsys)
    assert run["candidates"] == 6 and run["recording"] and run["timings_ms"]["record"] > 0
    assert main(["run", "--resume", run["session"], "--store", store, "--json"]) == 0
    assert _json(capsys)["session"] == run["session"]                 # every stage current: nothing re-ran
    assert main(["rerank", run["session"], "--w-sem", "0.9", "--store", store, "--json"]) == 0
    assert _json(capsys)["params"]["w_sem"] == 0.9
    assert main(["record", run["session"], "--store", store, "--json"]) == 0
    assert _json(capsys)["bytes"] > 10_000
    # --pdf is a switch: the session id after it is a target, not the PDF's path
    assert main(["report", "--pdf", run["session"], "-o", str(tmp_path / "r.html"), "--store", store, "--json"]) == 0
    report = _json(capsys)
    assert report["pdf"].endswith("r.pdf") and (tmp_path / "r.pdf").stat().st_size > 1000


@pytest.mark.slow
def test_datagen_then_train_one_step_then_a_tiny_bench(tmp_path, capsys):
    data = str(tmp_path / "grasps")
    assert main(["datagen", "--out", data, "--categories", "box", "--train-instances", "1", "--test-instances", "0",
                 "--grasps", "4", "--workers", "1", "--json"]) == 0
    assert _json(capsys)["generated"]
    weights = tmp_path / "w" / "generator.safetensors"
    assert main(["train", "generator", "--data", data, "--out", str(weights), "--steps", "1", "--views", "1",
                 "--batch-size", "1", "--grasps-per-cloud", "2", "--warmup", "0", "--json"]) == 0
    record = _json(capsys)
    assert record["steps"] == 1 and weights.exists() and record["batch_size"] == 1
    out = str(tmp_path / "bench")
    assert main(["bench", "run", "--out", out, "--categories", "box", "--suites", "seen", "--trials-per-category", "1",
                 "--candidates", "4", "--steps", "2", "--views", "2", "--executor", "serial",
                 "--store", str(tmp_path / "s"), "--json"]) == 0
    assert _json(capsys)["trials"]["ok"] == 1
    assert main(["bench", "tables", out, "--w-sem", "0.5", "--json"]) == 0
    assert "table2" in json.dumps(_json(capsys)["outputs"])


def test_parse_prints_what_was_read_and_which_words_passed_through(capsys):
    assert main(["parse", "lift the samovar using its tap", "--json"]) == 0
    out = _json(capsys)
    assert (out["object"], out["part"], out["object_known"], out["part_known"]) == ("samovar", "tap", False, False)
    assert main(["parse", "lift the kettle using its handle", "--json"]) == 0
    assert _json(capsys)["object_known"] is True                 # a library category since session 8
    assert main(["parse", "hold the skillet by its long grip"]) == 0
    text = capsys.readouterr().out
    assert "'pan' (vocabulary)" in text and "long" in text
    assert main(["parse", "hello robot"]) == 2 and "no object or part named" in capsys.readouterr().err


@pytest.mark.slow
def test_a_packaged_mesh_is_stored_under_its_own_category(tmp_path, capsys):
    store = str(tmp_path / "s")
    assert main(["run", "--object", "packaged/pybullet_mug", "--instruction", "grasp the mug by its handle",
                 "--candidates", "4", "--steps", "2", "--views", "2", "--view-size", "96", "--n-points", "1024",
                 "--record-rollouts", "0", "--store", store, "--json"]) == 0
    from ovgrasp_studio.session import SessionStore

    (row,) = SessionStore(store).list()
    with SessionStore(store).open(row.id) as session:
        assert session.manifest["inputs"]["category"] == "mug"
    assert "packaged" not in capsys.readouterr().err        # no "the scene holds a packaged" warning
