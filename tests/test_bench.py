"""bench: a tiny real suite end to end (real models, K = 8, T = 3, 2 views), resume, methods,
tables, what-if and sweep, and the bad inputs. The run is built once per test module."""

import json
import shutil

import numpy as np
import pytest

from ovgrasp_studio.bench import BenchConfig, ResultsFolder, build_trials, run_bench
from ovgrasp_studio.bench.executor import SerialExecutor, make_executor
from ovgrasp_studio.bench.methods import METHODS, method_ranking, resolve_methods
from ovgrasp_studio.bench.results import RunIncompleteError
from ovgrasp_studio.bench.suite import GRID_KINDS, INSTRUCTIONS
from ovgrasp_studio.bench.sweep import pareto
from ovgrasp_studio.bench.tables import table2, table3
from ovgrasp_studio.errors import InvalidInputError, OvgraspError

TINY = BenchConfig(categories=("hammer", "box"), suites=("seen", "unseen"), trials_per_category=1, antipodal=True,
                   pipeline=BenchConfig().pipeline_params(candidates=8, steps=3, n_views=2),
                   steps_trials=1, steps_grid=(3,), robustness_trials=1, visible_ratios=(0.5,), densities=(),
                   noise_levels=(2.0,))


# --- fast: the suite, the schema and the statistics ---------------------------------------
def test_every_category_has_an_instruction_naming_a_labelled_part():
    from ovgrasp_studio.grounding.instruction import make_parser
    from ovgrasp_studio.objects.library import list_objects

    parser = make_parser("rules")
    for category, (part, instruction) in INSTRUCTIONS.items():
        infos = list_objects(category=category, split="test")
        assert len(infos) >= 10 and all(part in i.parts for i in infos)
        target = parser.parse(instruction)
        assert (target.object, target.part) == (category, part)


def test_the_bank_asks_every_labelled_part_and_the_whole_object_in_split_phrasings():
    from ovgrasp_studio.bench.instructions import DEV_TEMPLATES, TEST_TEMPLATES
    from ovgrasp_studio.objects.library import categories
    from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES

    everything = build_trials(BenchConfig(trials_per_category=10))
    assert {t.suite for t in everything} == {"seen", "unseen", "real", "clutter"}      # every suite by default
    test = [t for t in everything if t.suite in ("seen", "unseen")]
    assert {t.category for t in test} == set(categories())
    for category, parts in categories().items():
        asked = [t for t in test if t.category == category]
        assert {t.part for t in asked} == {*parts, None}               # every part, and the whole object
        assert len({t.object for t in asked}) == 10                    # each trial on its own instance
    dev_stems = {t.split("{")[0] for t in DEV_TEMPLATES}
    assert not any(t.instruction.startswith(tuple(s for s in dev_stems if s)) for t in test if t.part)
    val = build_trials(BenchConfig(suite="val", suites=("seen",), trials_per_category=4))
    assert not {t.category for t in val} & set(HELDOUT_CATEGORIES)
    assert all(t.object.endswith(tuple(f"/{i:03d}" for i in range(20, 40))) for t in val)
    test_stems = {t.split("{")[0] for t in TEST_TEMPLATES}
    assert not any(t.instruction.startswith(tuple(test_stems)) for t in val)
    unseen = BenchConfig(suites=("unseen",))
    assert set(unseen.chosen_categories) == set(HELDOUT_CATEGORIES)
    fixed = BenchConfig.from_dict({"categories": ["mug"], "trials_per_category": 2}, version=2)   # a v1 run
    assert fixed.instructions == "fixed" and {t.instruction for t in build_trials(fixed)} == {INSTRUCTIONS["mug"][1]}
    v2 = BenchConfig.from_dict({"trials_per_category": 2}, version=3)        # a run before the scene suites
    assert v2.suites == ("seen", "unseen") and {t.suite for t in build_trials(v2)} == {"seen", "unseen"}


def test_a_run_may_grow_but_never_change_a_trial_it_has():
    from dataclasses import replace

    from ovgrasp_studio.bench.results import extends

    assert extends(TINY, replace(TINY, robustness_trials=3, steps_trials=2, trials_per_category=2))
    assert extends(TINY, replace(TINY, suites=("seen", "unseen", "clutter")))
    assert not extends(TINY, replace(TINY, trials_per_category=1, steps_trials=0))       # it would lose trials
    assert extends(TINY, replace(TINY, categories=("hammer", "box", "mug")))            # its one grid trial stays
    three = replace(TINY, steps_trials=3)                        # the third grid trial would change category
    assert not extends(three, replace(three, categories=("hammer", "box", "mug")))
    assert not extends(TINY, replace(TINY, seed=1))


def test_clutter_scenes_put_the_asked_object_among_others_and_a_namesake_needs_a_relation():
    from ovgrasp_studio.grounding.instruction import make_parser
    from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES

    trials = build_trials(BenchConfig(suites=("clutter",), trials_per_category=12, antipodal=True))
    main = [t for t in trials if t.kind == "main"]
    assert {t.suite for t in main} == {"clutter"} and not {t.category for t in main} & set(HELDOUT_CATEGORIES)
    parser = make_parser()
    sizes = set()
    for t in main:
        cats = [n.split("/")[0] for n in t.scene]
        assert t.scene[0] == t.object and cats[0] == t.category and len(set(t.scene)) == len(t.scene)
        assert all(n.endswith(tuple(f"/{i:03d}" for i in range(40, 60))) for n in t.scene)    # test instances
        relation = t.meant["relation"]
        assert (cats.count(t.category) > 1) == (relation is not None)      # a namesake: told apart by a relation
        assert parser.parse(t.instruction).relation == relation
        sizes.add(len(t.scene))
    assert sizes == {2, 3, 4} and sum(t.meant["relation"] is not None for t in main) >= len(main) // 3
    pairs = {t.id: t for t in trials}
    for t in main:
        twin = pairs[t.id.replace("main-", "antipodal-", 1)]
        assert (twin.scene, twin.instruction, twin.seed, twin.meant) == (t.scene, t.instruction, t.seed, t.meant)


def test_the_real_suite_asks_every_part_of_each_packaged_mesh_and_a_mesh_folder(tmp_path):
    import trimesh

    from ovgrasp_studio.objects.packaged import available

    folder = tmp_path / "meshes" / "kettle_01"
    (folder / "parts").mkdir(parents=True)
    handle = trimesh.creation.box(extents=(0.03, 0.02, 0.08)).apply_translation((0.07, 0, 0))
    trimesh.util.concatenate([trimesh.creation.cylinder(radius=0.06, height=0.15), handle]).export(folder / "mesh.stl")
    handle.export(folder / "parts" / "handle.stl")
    config = BenchConfig(suites=("real",), trials_per_category=4, mesh_dir=str(tmp_path / "meshes"))
    trials = build_trials(config)
    names = {t.object for t in trials}
    assert names == {s.name for s in available()} | {"user/kettle_01"}
    user = [t for t in trials if t.object == "user/kettle_01"]
    assert {t.category for t in user} == {"kettle"} and user[0].mesh["parts"] == {"handle": str(folder / "parts" / "handle.stl")}
    assert {t.part for t in user} == {"handle", "body", None}                    # the catch-all part too
    mug = [t for t in trials if t.object == "packaged/pybullet_mug"]
    assert {t.part for t in mug} == {"handle", "body", "rim", None}
    with pytest.raises(InvalidInputError, match="real"):
        BenchConfig(suites=("seen",), mesh_dir=str(tmp_path))
    (tmp_path / "meshes" / "broken").mkdir()
    with pytest.raises(InvalidInputError, match="broken.*mesh"):
        build_trials(config)


def test_trials_cycle_over_instances_and_seeds_and_pair_the_grid_levels():
    config = BenchConfig(categories=("mug", "pan"), suites=("seen",), trials_per_category=25, steps_trials=3, steps_grid=(5, 10),
                         robustness_trials=2, visible_ratios=(1.0, 0.6), densities=(512, 128), noise_levels=(1.0, 3.0))
    trials = build_trials(config)
    ids = [t.id for t in trials]
    assert len(ids) == len(set(ids)) == 50 + 2 * 2 * 3 + 2 * 2 + 2 * 2 + 2 * 2
    mugs = [t for t in trials if t.kind == "main" and t.category == "mug"]
    assert mugs[0].object == mugs[20].object == "mug/040" and mugs[1].object == "mug/041"
    assert [t.seed for t in mugs[:3]] == [0, 1, 2] and all(t.params["seed"] == t.seed for t in trials)
    cells = {}
    for t in trials:
        if t.kind == "steps":
            cells.setdefault(t.id.rsplit("-", 1)[1], set()).add((t.object, t.seed))
            assert t.params["steps"] == t.level["steps"] and t.params["sampler"] == t.level["sampler"]
    assert all(len(v) == 1 for v in cells.values())          # same object and seed at every level
    assert {t.params["n_points"] for t in trials if t.kind == "density"} == {512, 128}
    assert {t.params["depth_noise_scale"] for t in trials if t.kind == "noise"} == set(config.noise_levels)
    from ovgrasp_studio.bench.run import running_order

    order = [t.id for t in running_order(trials)]               # every category's i-th trial before any (i+1)-th
    assert order[:4] == ["main-mug-0000", "main-pan-0000", "main-mug-0001", "main-pan-0001"]
    assert sorted(order) == sorted(ids)


@pytest.mark.parametrize("bad, text", [(dict(categories=("mugg",)), "did you mean mug"),
                                       (dict(suite="paper"), "unknown suite"),
                                       (dict(instructions="free"), "unknown instruction set"),
                                       (dict(suites=("zoo",)), "unknown suite 'zoo'"),
                                       (dict(instructions="fixed", categories=("kettle",)), "unknown category"),
                                       (dict(trials_per_category=-1), "trials_per_category"),
                                       (dict(pipeline={"candidates": 0}), "candidates"),
                                       (dict(pipeline={"sampler": "euler"}), "unknown sampler"),
                                       (dict(pipeline={"colour": "red"}), "unknown keys"),
                                       (dict(candidates=8), "unknown keys")])
def test_bad_settings_are_clear_errors(bad, text):
    with pytest.raises(InvalidInputError, match=text):
        BenchConfig.from_dict(bad)


def test_methods_are_validated_and_ours_comes_first():
    assert resolve_methods("hard-filter-0.5, ours")[:2] == ("ours", "hard-filter-0.5")
    assert {"hard-filter-0.25+fallback", "hard-filter-0.75", "antipodal+qgeo", "antipodal+ours"} <= set(METHODS)
    with pytest.raises(InvalidInputError, match="unknown method 'geometry'.*geometry-only"):
        resolve_methods(["geometry"])
    with pytest.raises(InvalidInputError, match="unknown executor"):
        make_executor("slurm")


def _row(i, category, part, ours, other, chance=(10, 3, 7)):
    def verdict(strict, paper=True, held=True):
        return {"best": 0, "success": held, "strict": held and strict, "paper": held and paper, "mode": "semantic",
                "failure_type": "success" if held and strict else ("semantic_miss" if held else "geometric_miss")}

    return {"trial": f"main-{category}-{i:04d}", "category": category, "object": f"{category}/{40 + i % 20:03d}",
            "suite": "unseen" if category == "kettle" else "seen", "part": part,
            "methods": {"ours": verdict(*ours), "geometry-only": verdict(*other)},
            "chance": dict(zip(("held", "strict", "paper"), chance))}


def test_table2_is_strict_first_per_suite_with_intervals_chance_and_paired_tests():
    rows = [_row(i, "mug", "handle", (True,), (False,)) for i in range(30)]            # ours on the part, other off
    rows += [_row(i, "mug", None, (True,), (True,)) for i in range(30, 40)]              # whole object: apart
    rows += [_row(i, "kettle", "spout", (False, True), (False, False)) for i in range(6)]
    t2 = table2(rows, ("ours", "geometry-only"))
    seen, unseen = t2["suites"]["seen"], t2["suites"]["unseen"]
    ours, other = seen["methods"]["ours"], seen["methods"]["geometry-only"]
    assert seen["n_trials"] == 30 and seen["whole_object"]["ours"]["n"] == 10          # whole asks never lift SAR
    assert (ours["sar_strict"], other["sar_strict"], other["sar_2cm"]) == (1.0, 0.0, 1.0)
    lo, hi = other["ci"]["hmean_strict"]
    assert lo == hi == 0.0 and ours["ci"]["gsr"] == [1.0, 1.0]
    assert seen["p_values"]["geometry-only"] < 0.01 and seen["chance"] == {"held_candidates": 300, "strict": 0.3,
                                                                           "2cm": 0.7}
    assert unseen["methods"]["ours"]["sar_strict"] == 0.0 and unseen["methods"]["ours"]["sar_2cm"] == 1.0
    assert t2["targets"]["seen"]["sar_strict"]["met"] and not t2["targets"]["unseen"]["sar_strict"]["met"]
    assert t2["targets"]["seen_beats_every_row"]["geometry-only"]["met"]
    for r in rows[:12]:                        # a row only partly run (the antipodal trials of a run still going)
        r["methods"]["antipodal+ours"] = r["methods"]["geometry-only"]
    partial = table2(rows, ("ours", "geometry-only", "antipodal+ours"))["suites"]["seen"]
    assert partial["methods"]["antipodal+ours"]["n"] == 12 and partial["tests"]["antipodal+ours"]["n"] == 12
    t3 = table3(rows, ("ours", "geometry-only"))
    assert [(r["category"], r["part"], r["n"]) for r in t3["rows"]] == [
        ("mug", "(whole object)", 10), ("mug", "handle", 30), ("kettle", "spout", 6)]


def test_a_trial_that_found_no_table_counts_as_no_grasp_for_every_row():
    from ovgrasp_studio.bench.run import _no_candidate_row

    record = {"trial": "main-clutter-pan-0002", "category": "pan", "suite": "clutter", "object": "pan/042",
              "part": "handle", "instruction": "grasp the pan by its handle", "no_candidates": True}
    rows = [_no_candidate_row(record, ("ours", "geometry-only"), None)]
    rows += [_row(i, "pan", "handle", (True,), (True,)) for i in range(3)]
    for r in rows[1:]:
        r["suite"] = "clutter"
    clutter = table2(rows, ("ours", "geometry-only"))["suites"]["clutter"]
    assert clutter["n_trials"] == 4 and clutter["methods"]["ours"]["gsr"] == 0.75          # counted, as a miss
    assert clutter["methods"]["ours"]["failure_types"]["no_grasp"] == 1


def test_pareto():
    pts = [{"gsr": 0.9, "sar": 0.5}, {"gsr": 0.8, "sar": 0.8}, {"gsr": 0.7, "sar": 0.7}, {"gsr": 0.8, "sar": 0.8}]
    assert pareto(pts) == [{"gsr": 0.8, "sar": 0.8}, {"gsr": 0.9, "sar": 0.5}]


# --- the tiny real run ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    out, store = root / "results", root / "sessions"
    result = run_bench(TINY, out, store_root=store, executor=SerialExecutor(), command="pytest tiny", progress=False)
    return out, store, result


def _sessions(store):
    return sorted(p.name for p in store.iterdir() if (p / "session.json").exists())


@pytest.mark.slow
def test_a_tiny_run_writes_every_table_and_each_trial_is_a_session(tiny_run):
    from ovgrasp_studio.report.cases import resolve_targets
    from ovgrasp_studio.session import SessionStore

    out, store, result = tiny_run
    assert result["trials"] == {"total": 8, "ok": 8, "errors": 0}, json.dumps(result)
    run = json.loads((out / "run.json").read_text())
    ids = resolve_targets(out)                                  # `ovgrasp-studio report RUN` reads it
    with_session = [r for r in ResultsFolder.open(out).ok_records() if r["session"]]
    grid = [r for r in with_session if r["kind"] in GRID_KINDS]
    assert len(ids) == len(with_session) - len(grid) >= 2 and set(ids) <= set(_sessions(store))
    assert all(SessionStore(store).open(i).status == "complete" for i in ids)
    # a grid trial ran the method alone and simulated g* by itself: its verdict is in the session
    assert len(grid) == 4 and [e["session"] for e in run["grid_sessions"]] == [r["session"] for r in grid]
    for r in grid:
        session = SessionStore(store).open(r["session"])
        assert session.status == "partial" and session.stage_status("simulate") != "complete"
        if r["best"] is not None:
            (note,) = session.annotations("bench_g_star")
            assert note["data"]["candidate"] == r["best"] and note["data"]["verdict"] == r["asked"]
    assert run["status"] == "complete" and run["command"] == "pytest tiny" and run["machine"]["cpu_count"]
    t2 = json.loads((out / "table2.json").read_text())
    seen = t2["suites"]["seen"]                                   # hammer and box are training categories
    assert set(t2["suites"]) == {"seen"} and set(seen["methods"]) == set(METHODS)
    assert all(set(m) >= {"gsr", "sar_strict", "sar_2cm", "hmean_strict", "ci", "n"} and m["n"] == 2
               for m in seen["methods"].values())
    assert set(seen["p_values"]) == set(METHODS) - {"ours"} and seen["chance"]["held_candidates"] >= 0
    assert set(t2["targets"]["seen"]) == {"gsr", "sar_strict", "hmean_strict"} and "paper" in t2
    t3 = json.loads((out / "table3.json").read_text())
    assert {(r["category"], r["part"]) for r in t3["rows"]} == {("hammer", "handle"), ("box", "lid")}
    t4 = json.loads((out / "table4.json").read_text())
    assert {(c["sampler"], c["steps"]) for c in t4["cells"]} == {("ddpm", 3), ("ddim", 3)}
    assert all(c["denoise_ms"] > 0 for c in t4["cells"])
    rob = json.loads((out / "robustness.json").read_text())
    assert [r["visible_ratio"] for r in rob["visible_surface"]] == [0.5]
    assert rob["visible_surface"][0]["kept_fraction"] == pytest.approx(0.5, abs=0.01)
    assert [(r["depth_noise_scale"], r["n"]) for r in rob["depth_noise"]] == [(2.0, 1)]
    whatif = json.loads((out / "whatif.json").read_text())
    assert whatif["whatif_ms_1000"] < 1000 and whatif["timing"]["trials"] == 1000
    for name in ("table2.png", "table4.png", "robustness.png", "tables.md", "evaluator.json", "latency.json"):
        assert (out / name).stat().st_size > 100
    assert "Table II" in (out / "tables.md").read_text()


@pytest.mark.slow
def test_antipodal_rows_come_from_their_own_paired_sessions(tiny_run):
    from ovgrasp_studio.pipeline.live import LiveSession

    out, store, _ = tiny_run
    for row in json.loads((out / "verdicts.json").read_text())["trials"]:
        pair = json.loads((out / "trials" / f"{row['trial'].replace('main-', 'antipodal-', 1)}.json").read_text())
        assert (pair["object"], pair["instruction"], pair["seed"]) == \
            (row["object"], row["instruction"], json.loads((out / "trials" / f"{row['trial']}.json").read_text())["seed"])
        if pair.get("no_candidates"):          # no contact pair in the view: the baseline's "no grasp"
            assert pair["session"] is None and row["methods"]["antipodal+ours"]["failure_type"] == "no_grasp"
            continue
        live = LiveSession.load(pair["session"], store)
        assert live.params.generator == "antipodal" and row["antipodal_session"] == pair["session"]
        assert row["methods"]["antipodal+ours"] == pair["asked"]        # the pipeline's own choice there


@pytest.mark.slow
def test_the_occluded_trial_saw_the_cut_cloud(tiny_run):
    from ovgrasp_studio.session import SessionStore

    out, store, _ = tiny_run
    record = json.loads((out / "trials" / "visible-050-0000.json").read_text())
    session = SessionStore(store).open(record["session"])
    points = session.load_array("segment_scene", "points")
    assert len(points) == record["occlusion"]["kept"] == session.load_array("segment_scene", "part_id").shape[0]
    assert session.load_json("observe", "occlusion")["visible_ratio"] == 0.5
    assert session.annotations("occlusion")
    assert session.load_array("contacts", "contact_dist").shape[1] == len(points)   # later stages used it


@pytest.mark.slow
def test_methods_are_re_rankings_of_the_same_session(tiny_run):
    from ovgrasp_studio.pipeline.live import LiveSession

    out, store, _ = tiny_run
    verdicts = json.loads((out / "verdicts.json").read_text())["trials"]
    for row in verdicts:
        record = json.loads((out / "trials" / f"{row['trial']}.json").read_text())
        ours = row["methods"]["ours"]                           # = the pipeline's own choice, judged by the ask
        assert ours == record["asked"] and ours["best"] == record["best"]
        live = LiveSession.load(row["session"], store)
        kept, q = live.files.kept(), live.files.q_geo()
        geo = method_ranking(live, "geometry-only")
        assert geo.best == int(np.flatnonzero(kept)[np.argmax(q[kept])])
        assert method_ranking(live, "no-opt").best == int(np.flatnonzero(kept)[0])
        hard, soft = method_ranking(live, "hard-filter-0.5"), method_ranking(live, "hard-filter-0.5+fallback")
        # the hard filter: the best-Q_geo candidate among those with Score_sem >= 0.5, or none
        passing = np.flatnonzero(kept & (hard.score_sem >= 0.5))
        assert hard.best == (int(passing[np.argmax(q[passing])]) if len(passing) else None)
        if hard.best is None:
            assert "hard filter kept no candidate" in hard.failure
            assert soft.best == geo.best and soft.mode == "geometry_only"   # the stated fallback
        else:
            assert soft.best == hard.best


@pytest.mark.slow
def test_resuming_skips_finished_trials_and_never_double_counts(tiny_run, tmp_path):
    out, store, _ = tiny_run
    copy = tmp_path / "results"
    shutil.copytree(out, copy)
    before = _sessions(store)
    (copy / "trials" / "main-box-0000.json").unlink()          # as if the run died before recording it
    errored = json.loads((copy / "trials" / "main-hammer-0000.json").read_text())
    calls = []

    def fake_trial(spec, store_root):                          # records what would re-run, runs nothing
        calls.append(spec["id"])
        return errored | {"trial": spec["id"], "category": spec["category"]}

    result = run_bench(TINY, copy, store_root=store, executor=SerialExecutor(), trial_fn=fake_trial,
                       progress=False, whatif_timing=False)
    assert calls == ["main-box-0000"] and result["skipped"] == 7
    assert _sessions(store) == before
    again = run_bench(TINY, copy, store_root=store, executor=SerialExecutor(), trial_fn=fake_trial,
                      progress=False, whatif_timing=False)
    assert calls == ["main-box-0000"] and again["skipped"] == 8
    t2 = json.loads((copy / "table2.json").read_text())
    assert t2["suites"]["seen"]["methods"]["ours"]["n"] == 2
    run = json.loads((copy / "run.json").read_text())
    assert len(run["sessions"]) + len(run["grid_sessions"]) == len(
        [r for r in ResultsFolder.open(copy).ok_records() if r["session"]])


@pytest.mark.slow
def test_an_interrupted_or_older_or_different_run_is_a_clear_error(tiny_run, tmp_path):
    out, store, _ = tiny_run
    copy = tmp_path / "results"
    shutil.copytree(out, copy)
    run = json.loads((copy / "run.json").read_text())
    (copy / "run.json").write_text(json.dumps(run | {"status": "running"}))
    with pytest.raises(RunIncompleteError, match="was interrupted: 8 of 8 trials finished") as info:
        ResultsFolder.open(copy)
    assert "resume" in info.value.hint
    assert ResultsFolder.open(copy, allow_partial=True).status() == "interrupted"
    with pytest.raises(InvalidInputError, match="other settings.*candidates"):
        run_bench(BenchConfig.from_dict(TINY.to_dict() | {"pipeline": TINY.to_dict()["pipeline"] | {"candidates": 16}}),
                  copy, store_root=store, executor=SerialExecutor(), progress=False)
    held = ResultsFolder.for_run(copy, TINY, store, command="x", machine={"date": "now"})
    try:
        with pytest.raises(OvgraspError, match="another `bench run` is writing"):
            ResultsFolder.for_run(copy, TINY, store, command="x", machine={"date": "now"})
        assert ResultsFolder.open(copy, allow_partial=True).status() == "running"
    finally:
        held.release()
    (copy / "run.json").write_text(json.dumps(run | {"schema": 0}))
    with pytest.raises(InvalidInputError, match="older benchmark.*schema 0"):
        ResultsFolder.open(copy)
    (copy / "run.json").write_text(json.dumps(run))
    trial = copy / "trials" / "main-box-0000.json"
    trial.write_text(json.dumps(json.loads(trial.read_text()) | {"schema": 0}))
    with pytest.raises(InvalidInputError, match="older benchmark"):
        ResultsFolder.open(copy).records()


@pytest.mark.slow
def test_whatif_and_sweep_use_the_studio_engine(tiny_run):
    from ovgrasp_studio.bench.methods import method_verdicts
    from ovgrasp_studio.bench.sweep import sweep
    from ovgrasp_studio.bench.tables import metrics
    from ovgrasp_studio.bench.whatif import load_engine, whatif
    from ovgrasp_studio.pipeline.live import LiveSession

    out, store, _ = tiny_run
    folder = ResultsFolder.open(out)
    engine = load_engine(folder)
    got = whatif(engine, w_sem=0.8, delta=0.03)
    # the engine's SAR is Table II's: strict, against the asked part
    expected = metrics([method_verdicts(LiveSession.load(r["session"], store), r["part"], ["ours"],
                                        {"w_sem": 0.8, "delta": 0.03})["ours"] for r in folder.ok_records("main")])
    assert (got["metrics"]["gsr"], got["metrics"]["sar"]) == (expected["gsr"], expected["sar_strict"])
    result = sweep(engine, taus=[0.4, 0.55])
    assert len(result["points"]) == 2 * 21 and result["pareto"]
    assert all(0 <= p["gsr"] <= 1 for p in result["points"])


@pytest.mark.slow
def test_cli_bench_commands(tiny_run, tmp_path, capsys):
    from ovgrasp_studio.cli import main

    out, store, _ = tiny_run
    copy = tmp_path / "results"
    shutil.copytree(out, copy)
    assert main(["report", str(copy), "--store", str(store), "-o", str(tmp_path / "r.html")]) == 0   # every trial
    assert (tmp_path / "r.html").stat().st_size > 1000
    capsys.readouterr()
    assert main(["bench", "whatif", str(copy), "--w-sem", "0.9", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["params"]["w_sem"] == 0.9 and payload["whatif_ms_1000"] < 1000
    assert main(["bench", "sweep", str(copy), "--tau-s", "0.5,0.6"]) == 0
    assert (copy / "sweep.png").stat().st_size > 100 and (copy / "sweep.json").exists()
    assert main(["bench", "tables", str(copy), "--methods", "ours,hard-filter-0.5", "--json"]) == 0
    assert set(json.loads((copy / "table2.json").read_text())["suites"]["seen"]["methods"]) == {"ours", "hard-filter-0.5"}
    # re-ranked at w_sem = 1, ours is the semantics-only ablation trial by trial, or its stated fallback
    assert main(["bench", "tables", str(copy), "--w-sem", "1", "--json"]) == 0
    rows = json.loads((copy / "verdicts.json").read_text())["trials"]
    for r in rows:
        ours = r["methods"]["ours"]
        same = r["methods"]["semantics-only" if ours["mode"] == "semantic" else "geometry-only"]
        assert {k: v for k, v in ours.items() if k != "mode"} == {k: v for k, v in same.items() if k != "mode"}
    table2 = json.loads((copy / "table2.json").read_text())
    assert table2["ranking_changes"] == {"w_sem": 1.0} and "--w-sem 1" in table2["tables_command"]
    assert "re-rank the run's sessions at w_sem = 1" in (copy / "tables.md").read_text()
    capsys.readouterr()
    assert main(["bench", "tables", str(copy), "--w-sem", "2"]) == 2
    assert "w_sem" in capsys.readouterr().err
    assert main(["bench", "run", "--out", str(tmp_path / "x"), "--methods", "magic"]) == 2
    assert "unknown method 'magic'" in capsys.readouterr().err
    assert main(["bench", "tables", str(tmp_path / "missing")]) == 2
    assert "not a benchmark results folder" in capsys.readouterr().err


# --- the scene suites, end to end ----------------------------------------------------------
SCENES = BenchConfig(suites=("real", "clutter"), categories=("mug",), trials_per_category=4,
                     pipeline=BenchConfig().pipeline_params(candidates=8, steps=3, n_views=2))


@pytest.mark.slow
def test_real_and_clutter_trials_are_reported_apart_and_a_grasp_on_another_object_fails(tmp_path):
    from ovgrasp_studio.bench.judging import AskJudge
    from ovgrasp_studio.pipeline.live import LiveSession

    out, store = tmp_path / "results", tmp_path / "sessions"
    result = run_bench(SCENES, out, store_root=store, executor=SerialExecutor(), command="pytest scenes",
                       progress=False, whatif_timing=False)
    assert result["trials"] == {"total": 8, "ok": 8, "errors": 0}, json.dumps(result)
    records = ResultsFolder.open(out).ok_records("main")
    assert {r["suite"] for r in records} == {"real", "clutter"}
    t2 = json.loads((out / "table2.json").read_text())
    assert set(t2["suites"]) == {"real", "clutter"} and t2["suites"]["clutter"]["methods"]["ours"]["n"] >= 3
    t3 = json.loads((out / "table3.json").read_text())
    assert {r["suite"] for r in t3["rows"]} == {"real", "clutter"}
    assert sum(r["n"] for r in t3["rows"]) == 8                        # a mug of each suite, never both in one row
    clutter = [r for r in records if r["suite"] == "clutter"]
    assert any(r["meant"]["relation"] for r in clutter)                 # trial 3 tells two mugs apart
    for r in clutter:
        live = LiveSession.load(r["session"], store)
        assert live.files.observation()["object_names"] == r["scene"]
        picked = r["scene"][live.files.judged_object()]
        asked = r["asked"]
        assert asked["wrong_object"] == (picked != asked["meant_object"])
        if r["meant"]["relation"] is None:
            assert asked["meant_object"] == r["scene"][0]               # the only mug on the table
        # asked for another object of the scene, the same grasps are aligned by no rule
        other = next(n for n in r["scene"] if n != picked).split("/")[0]
        if other != "mug":
            judge = AskJudge.of(live, None, {"category": other, "relation": None})
            assert judge.wrong_object and not any(a.any() for a in judge.aligned.values())
            best = live.rank().best
            if best is not None:
                assert judge.verdict(best)["failure_type"] == "wrong_object"
