"""The stage graph's bookkeeping: what re-runs after a parameter change or a crash."""

from dataclasses import replace

import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.pipeline.graph import RunContext, Stage, run_stages
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.stages import STAGES
from ovgrasp_studio.session import SessionStore


def counting_stages(calls, crash_at=None):
    def make(name):
        def run(ctx):
            if name == crash_at:
                raise RuntimeError(f"crash in {name}")
            calls.append(name)
            ctx.session.save_json(name, "out", {"seed": ctx.params.seed, "w": ctx.params.w_sem})
            return {"ok": True}
        return run
    return [Stage("observe", make("observe"), params=("seed",)),
            Stage("generate", make("generate"), deps=("observe",), params=("candidates",)),
            Stage("simulate", make("simulate"), deps=("generate",), needs_ground_truth=True),
            Stage("rank", make("rank"), deps=("generate",), params=("w_sem", "tau_s")),
            Stage("judge", make("judge"), deps=("rank", "simulate"), needs_ground_truth=True)]


@pytest.fixture
def session(tmp_path):
    s = SessionStore(tmp_path).create("pipeline", {"object": "box/000"}, {})
    yield s
    s.close()


def ctx_for(session, params):
    return RunContext(session=session, params=params, inputs=session.manifest["inputs"], models=None, source=None)


def test_only_downstream_stages_rerun_after_a_ranking_change(session):
    calls = []
    stages = counting_stages(calls)
    first = run_stages(ctx_for(session, PipelineParams()), stages, has_ground_truth=True)
    assert set(first.values()) == {"ran"} and calls == ["observe", "generate", "simulate", "rank", "judge"]
    calls.clear()
    again = run_stages(ctx_for(session, PipelineParams(w_sem=0.9)), stages, has_ground_truth=True)
    assert calls == ["rank", "judge"]
    assert again["simulate"] == "cached" and again["generate"] == "cached"
    calls.clear()
    run_stages(ctx_for(session, PipelineParams(w_sem=0.9, seed=3)), stages, has_ground_truth=True)
    assert calls == ["observe", "generate", "simulate", "rank", "judge"]


def test_resume_continues_after_a_crash(session):
    calls = []
    with pytest.raises(RuntimeError):
        run_stages(ctx_for(session, PipelineParams()), counting_stages(calls, crash_at="rank"), has_ground_truth=True)
    assert session.manifest["stages"]["rank"]["status"] == "failed"
    calls.clear()
    run_stages(ctx_for(session, PipelineParams()), counting_stages(calls), has_ground_truth=True)
    assert calls == ["rank", "judge"]


def test_sensor_clouds_skip_ground_truth_stages(session):
    calls = []
    done = run_stages(ctx_for(session, PipelineParams()), counting_stages(calls), has_ground_truth=False)
    assert done["simulate"] == "skipped" and done["judge"] == "skipped"
    assert session.manifest["stages"]["simulate"]["status"] == "skipped"
    assert "simulate" not in calls


def test_real_graph_keeps_simulation_upstream_of_every_ranking_knob():
    by_name = {s.name: s for s in STAGES}
    names = [s.name for s in STAGES]
    for stage in STAGES:                      # topological order
        assert all(names.index(d) < names.index(stage.name) for d in stage.deps)

    def upstream(name):
        seen, todo = set(), [name]
        while todo:
            for d in by_name[todo.pop()].deps:
                if d not in seen:
                    seen.add(d)
                    todo.append(d)
        return seen

    knobs = {"tau_s", "delta", "r_grip", "w_sem"}
    for name in ("simulate", "generate", "segment", "score", "fuse", "assess"):
        assert not knobs & set(by_name[name].params)
        assert not any(knobs & set(by_name[u].params) for u in upstream(name))


def test_params_validate_and_only_ranking_knobs_change_in_rerank():
    with pytest.raises(Exception):
        PipelineParams(sampler="euler")
    with pytest.raises(Exception):
        PipelineParams(candidates=0)
    p = PipelineParams().with_ranking(w_sem=0.2, tau_s=None)
    assert p.w_sem == 0.2 and p.tau_s == PipelineParams().tau_s
    with pytest.raises(Exception):
        PipelineParams().with_ranking(steps=5)
    assert PipelineParams.from_dict(replace(PipelineParams(), seed=4).to_dict()).seed == 4


def test_an_empty_record_is_todays_defaults_and_schema_1_migrates():
    """One serialiser (configs.py): {} means today's defaults; legacy defaults live in the migration."""
    from ovgrasp_studio.bench.suite import BenchConfig

    assert PipelineParams.from_dict({}) == PipelineParams()
    assert BenchConfig.from_dict({}) == BenchConfig()
    assert PipelineParams.from_dict({}, version=1).temperature == 1.0
    assert PipelineParams.from_dict(PipelineParams(seed=3).to_dict(), version=1) == PipelineParams(seed=3)
    assert BenchConfig.from_dict(BenchConfig(seed=5).to_dict()) == BenchConfig(seed=5)


def test_a_session_says_which_schema_its_params_have():
    manifest = {"params": PipelineParams().to_dict(), "params_version": PipelineParams.SCHEMA_VERSION}
    assert PipelineParams.of_session(manifest) == PipelineParams()
    older = {"params": {k: v for k, v in PipelineParams().to_dict().items() if k != "waist"}}
    assert PipelineParams.of_session(older).waist is False        # no params_version: schema 1
    newer = PipelineParams.SCHEMA_VERSION + 1
    with pytest.raises(InvalidInputError, match=f"schema version {newer}"):
        PipelineParams.from_dict({}, version=newer)


def test_schema_4_sessions_were_generated_by_the_diffusion_model():
    old = {k: v for k, v in PipelineParams().to_dict().items() if k != "generator"}
    assert PipelineParams.from_dict(old, version=4).generator == "diffusion"
    assert PipelineParams.of_session({"params": old, "params_version": 4}) == PipelineParams()
    given = PipelineParams.from_dict({"generator": "antipodal"}, version=4)
    assert given.generator == "antipodal"                            # the migration fills in, never overwrites
    with pytest.raises(InvalidInputError, match="generator"):
        PipelineParams(generator="gan")
    with pytest.raises(InvalidInputError):
        PipelineParams().with_ranking(generator="antipodal")      # a new generator means new candidates


def test_the_generator_choice_leaves_every_diffusion_sessions_generate_hash_as_it_was(session):
    """generate's hash takes the generator only when it is not the diffusion model, so sessions
    made before the choice (and every diffusion run) stay current: `run --resume` re-samples nothing."""
    from ovgrasp_studio.pipeline.graph import stage_hashes
    from ovgrasp_studio.session.manifest import input_hash

    generate = next(s for s in STAGES if s.name == "generate")
    diffusion = ctx_for(session, PipelineParams())
    hashes = stage_hashes(STAGES, diffusion)
    values = PipelineParams().to_dict()
    before = input_hash("generate", diffusion.inputs, {p: values[p] for p in generate.params},
                        [hashes["segment_scene"]], None)           # the formula when generate had no extra inputs
    assert hashes["generate"] == before
    antipodal = stage_hashes(STAGES, ctx_for(session, PipelineParams(generator="antipodal")))
    assert antipodal["generate"] != hashes["generate"] and antipodal["segment_scene"] == hashes["segment_scene"]
    assert antipodal["simulate"] != hashes["simulate"] and antipodal["fuse"] == hashes["fuse"]


def test_schema_5_sessions_saw_the_documented_sensor_and_observe_keeps_its_hash(session):
    """depth_noise_scale (Fig. 2c's levels) enters observe's hash only off the documented 1, so
    every session made before the knob stays current; another level re-renders everything."""
    from ovgrasp_studio.pipeline.graph import stage_hashes
    from ovgrasp_studio.session.manifest import input_hash

    old = {k: v for k, v in PipelineParams().to_dict().items() if k != "depth_noise_scale"}
    assert PipelineParams.from_dict(old, version=5).depth_noise_scale == 1.0
    with pytest.raises(InvalidInputError, match="depth_noise_scale"):
        PipelineParams(depth_noise_scale=-1.0)
    observe = next(s for s in STAGES if s.name == "observe")
    ctx = ctx_for(session, PipelineParams())
    hashes = stage_hashes(STAGES, ctx)
    values = PipelineParams().to_dict()
    assert hashes["observe"] == input_hash("observe", ctx.inputs, {p: values[p] for p in observe.params}, [], None)
    noisier = stage_hashes(STAGES, ctx_for(session, PipelineParams(depth_noise_scale=2.0)))
    assert noisier["observe"] != hashes["observe"] and noisier["parse"] == hashes["parse"]
    assert noisier["rank"] != hashes["rank"]
