"""The Rerun recording written from a session, read back from the .rrd (rerun.chunk.RrdReader)."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from support.synthetic import DROPPED, K, T, VIEWS, build_session

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.recording import write_recording
from ovgrasp_studio.recording.log_grounding import label_image
from ovgrasp_studio.recording.viewer import rerun_command
from ovgrasp_studio.recording.wireframe import STRIPS_PER_GRASP, grasp_strips
from ovgrasp_studio.session import SessionStore


def read(path):
    from rerun.chunk import RrdReader

    return RrdReader(path).stream().collect()


def frame(store, contents, index=None):
    return store.reader(index=index, contents=contents).to_pandas()


def cell(df, column, row=0):
    """One logged batch (a Rerun cell is a list of component values)."""
    return df[column].iloc[row]


def entity_paths(store) -> set[str]:
    return {line.split(" rows=")[0] for line in str(store.summary()).splitlines()}


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("sessions")


@pytest.fixture(scope="module")
def sid(root):
    return build_session(root)


@pytest.fixture(scope="module")
def rrd(root, sid):
    return write_recording(sid, store_root=root)


@pytest.fixture(scope="module")
def rec(rrd):
    return read(rrd)


@pytest.fixture(scope="module")
def session(root, sid):
    with SessionStore(root).open(sid) as s:
        yield s


def test_written_atomically_into_the_session_folder(rrd, root, sid):
    assert rrd == SessionStore(root).path_of(sid) / "recording.rrd"
    assert rrd.stat().st_size > 10_000
    assert not list(rrd.parent.glob(".recording.rrd.tmp-*"))


def test_rerun_verifies_the_file(rrd):
    proc = subprocess.run(rerun_command() + ["rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_every_stage_has_its_entities(rec, session):
    paths = entity_paths(rec)
    expected = {"/world/cloud", "/world/table", "/camera/rgb", "/world/grounding/scores", "/world/grounding/target",
                "/world/generation/candidates", "/world/grasps/ranked", "/world/grasps/best",
                "/world/grasps/best/contacts", "/tables/ranking", "/plots/noise/sigma_t", "/plots/noise/sigma_r",
                "/plots/norms/eps_t_norm", "/info/summary", "/info/log/000",
                "/world/variants/strict/target", "/world/variants/strict/grasps/best", "/tables/variants/strict"}
    for v in range(VIEWS):
        expected |= {f"/views/{v}", f"/views/{v}/image", f"/views/{v}/masks", f"/views/{v}/chosen"}
    for k in [int(p.stem.split("_")[1]) for p in session.stage_dir("rollouts").glob("rollout_*.npz")]:
        expected |= {f"/world/rollouts/grasp_{k}/hand", f"/world/rollouts/grasp_{k}/hand/fingers",
                     f"/world/rollouts/grasp_{k}/object", f"/world/rollouts/grasp_{k}/object/mesh"}
    assert expected <= paths, expected - paths


def test_scene_context_is_static_and_matches_the_cloud(rec, session):
    df = frame(rec, "/world/cloud")
    positions = np.stack(cell(df, "/world/cloud:Points3D:positions"))
    np.testing.assert_allclose(positions, session.load_array("segment_scene", "points"), atol=1e-6)
    static = {line.split(" rows=")[0] for line in str(rec.summary()).splitlines() if "static=True" in line}
    assert {"/world/cloud", "/world/grounding/scores", "/world/grasps/ranked", "/views/0/masks"} <= static


def test_trajectory_is_one_batched_entity_per_denoise_step(rec, session):
    df = frame(rec, "/world/generation/candidates", index="denoise_step")
    strips_col = "/world/generation/candidates:LineStrips3D:strips"
    df = df[df[strips_col].notna()]
    assert sorted(df["denoise_step"].astype(int)) == list(range(T + 1))
    traj = session.load_npz("generate", "trajectory")["trajectory"]
    for step in (0, T):
        strips = cell(df, strips_col, int(np.flatnonzero(df["denoise_step"].to_numpy() == step)[0]))
        assert len(strips) == K * STRIPS_PER_GRASP
        expected = grasp_strips(traj[step])
        for got, want in zip(strips, expected):
            np.testing.assert_allclose(np.stack(got), want, atol=1e-5)
    # step 0 is the noise, step T the final candidates
    assert not np.allclose(traj[0], traj[T], atol=1e-3)
    np.testing.assert_allclose(traj[T], session.load_array("generate", "poses"), atol=1e-6)


def test_the_denoisers_guess_is_shown_at_each_step_beside_the_sample(rec, session):
    df = frame(rec, "/world/generation/predicted_clean", index="denoise_step")
    strips_col = "/world/generation/predicted_clean:LineStrips3D:strips"
    df = df[df[strips_col].notna()]
    assert sorted(df["denoise_step"].astype(int)) == list(range(T))     # a guess per step, none at T
    guesses = session.load_npz("generate", "trajectory")["pred_original"]
    for step in (0, T - 1):
        strips = cell(df, strips_col, int(np.flatnonzero(df["denoise_step"].to_numpy() == step)[0]))
        assert len(strips) == K * STRIPS_PER_GRASP
        for got, want in zip(strips, grasp_strips(guesses[step])):
            np.testing.assert_allclose(np.stack(got), want, atol=1e-5)


def test_trajectory_colours_mark_the_dropped_candidate(rec):
    from ovgrasp_studio.recording.colors import DROPPED as DROPPED_RGB, KEPT

    df = frame(rec, "/world/generation/candidates", index="denoise_step")
    col = "/world/generation/candidates:LineStrips3D:colors"
    packed = np.asarray(df[df[col].notna()][col].iloc[0], np.uint32)    # 0xRRGGBBAA
    rgb = np.stack([(packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255], 1)
    per_grasp = rgb[::STRIPS_PER_GRASP]
    assert tuple(per_grasp[DROPPED]) == DROPPED_RGB
    assert all(tuple(c) == KEPT for i, c in enumerate(per_grasp) if i != DROPPED)


def test_noise_levels_and_norms_are_time_series_on_denoise_step(rec, session):
    traj = session.load_npz("generate", "trajectory")
    df = frame(rec, "/plots/noise/sigma_t", index="denoise_step")
    values = np.array([v[0] for v in df["/plots/noise/sigma_t:Scalars:scalars"] if v is not None])
    np.testing.assert_allclose(values, traj["sigma_t"], atol=1e-6)
    df = frame(rec, "/plots/norms/eps_r_norm", index="denoise_step")
    values = np.array([v[0] for v in df["/plots/norms/eps_r_norm:Scalars:scalars"] if v is not None])
    np.testing.assert_allclose(values, traj["eps_r_norm"].mean(axis=1), atol=1e-5)


def test_ranking_table_has_one_row_per_candidate_in_rank_order(rec, session):
    df = frame(rec, "/tables/ranking", index="rank")
    assert len(df) == K
    col = lambda name: [v[0] for v in df[f"/tables/ranking:{name}"]]  # noqa: E731
    assert sorted(col("candidate")) == list(range(K))
    table = session.load_table("rank", "ranking")
    ranked = int((table["rank"] >= 0).sum())
    finals = col("Score_final")[:ranked]
    assert finals == sorted(finals, reverse=True)
    best = session.load_json("rank", "best")
    assert col("candidate")[0] == best["best"] and finals[0] == pytest.approx(best["score_final"], abs=1e-4)
    judged = session.load_table("judge", "candidates")
    for cand, outcome, ftype in zip(col("candidate"), col("outcome"), col("failure_type")):
        assert ftype == judged["failure_type"][cand]
        part = session.load_json("parse", "target")["part"]
        if not judged["success"][cand]:                      # MuJoCo's reason, said as a failure
            assert outcome == f"not held: {judged['reason'][cand]}"
        else:                                                # a hold says whether it is on the asked part
            assert outcome == (f"held, on the {part}" if judged["semantic_ok"][cand]
                               else f"held, off the asked part ({part})")
    statuses = dict(zip(col("candidate"), col("status")))
    assert statuses[DROPPED] == "dropped by the collision filter"


def test_best_grasp_is_its_own_entity_at_g_star(rec, session):
    best = session.load_json("rank", "best")["best"]
    strips = cell(frame(rec, "/world/grasps/best"), "/world/grasps/best:LineStrips3D:strips")
    want = grasp_strips(session.load_array("generate", "poses")[best:best + 1])
    np.testing.assert_allclose(np.stack(strips[0]), want[0], atol=1e-5)
    ranked = cell(frame(rec, "/world/grasps/ranked"), "/world/grasps/ranked:LineStrips3D:strips")
    table = session.load_table("rank", "ranking")
    assert len(ranked) == STRIPS_PER_GRASP * int((table["rank"] >= 0).sum())


def test_target_points_are_s_above_tau_s(rec, session):
    scores = session.load_array("fuse", "point_scores")
    tau = session.manifest["params"]["tau_s"]
    got = np.stack(cell(frame(rec, "/world/grounding/target"), "/world/grounding/target:Points3D:positions"))
    np.testing.assert_allclose(got, session.load_array("segment_scene", "points")[scores > tau], atol=1e-6)
    variant_tau = session.manifest["variants"]["strict"]["params"]["tau_s"]
    got = cell(frame(rec, "/world/variants/strict/target"), "/world/variants/strict/target:Points3D:positions")
    assert len(got) == int((scores > variant_tau).sum())


def test_masks_are_a_segmentation_image_named_by_clip_score(rec, session):
    masks = session.load_npz("segment", "masks_0")["masks"]
    df = frame(rec, "/views/0/masks")
    fmt = cell(df, "/views/0/masks:SegmentationImage:format")[0]
    image = np.asarray(cell(df, "/views/0/masks:SegmentationImage:buffer")[0]).reshape(fmt["height"], fmt["width"])
    np.testing.assert_array_equal(image, label_image(masks))
    context = cell(frame(rec, "/views/0"), "/views/0:AnnotationContext:context")[0]
    labels = {c["class_id"]: c["class_description"]["info"]["label"] for c in context}
    scores = session.load_table("score", "scores")
    first = float(scores["score"][(scores["view"] == 0) & (scores["mask"] == 0)][0])
    assert labels[1] == f"mask 0: s={first:.3f}"
    chosen = session.load_json("fuse", "best_masks")["views"][0]
    assert labels[len(masks) + 1].startswith(f"m_v* = mask {chosen['mask']}")
    df = frame(rec, "/views/0/chosen")
    buf = np.asarray(cell(df, "/views/0/chosen:SegmentationImage:buffer")[0]).reshape(image.shape)
    np.testing.assert_array_equal(buf > 0, masks[chosen["mask"]])


def test_rollouts_are_on_sim_time(rec, session):
    rollouts = sorted(session.stage_dir("rollouts").glob("rollout_*.npz"))
    assert len(rollouts) == session.manifest["params"]["record_rollouts"]     # the loop below cannot be empty
    for path in rollouts:
        k = int(path.stem.split("_")[1])
        r = session.load_npz("rollouts", path.stem)
        entity = f"/world/rollouts/grasp_{k}/hand"
        df = frame(rec, entity, index="sim_time")
        df = df[df[f"{entity}:Transform3D:translation"].notna()]
        assert len(df) == len(r["times"])
        np.testing.assert_allclose(df["sim_time"].dt.total_seconds().to_numpy(), r["times"], atol=1e-6)
        got = np.stack([v[0] for v in df[f"{entity}:Transform3D:translation"]])
        np.testing.assert_allclose(got, r["hand_poses"][:, :3, 3], atol=1e-5)


def test_summary_states_instruction_target_and_verdict(rec, session):
    text = cell(frame(rec, "/info/summary"), "/info/summary:TextDocument:text")[0]
    assert "grasp the mug by its handle" in text
    assert "part handle" in text
    verdict = session.load_json("judge", "verdict")
    assert f"failure type {verdict['failure_type']}" in text
    assert "Grounding check" in text and "strict" in text


def test_layout_holds_every_view(rrd):
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    assert len(reader.blueprints()) == 1


def test_a_sensor_cloud_session_says_what_it_lacks(tmp_path, session):
    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.perception.io import write_cloud
    from ovgrasp_studio.pipeline.source import Source

    ply = tmp_path / "scan.ply"
    write_cloud(ply, PointCloud(points=session.load_array("segment_scene", "points"),
                                colors=session.load_array("segment_scene", "colors")))
    # the stand-in SAM masks come from part labels a scan does not have: stop before segment
    sid = build_session(tmp_path / "store", source=Source.points(ply), stop_after="views")
    notes = []
    rec = read(write_recording(sid, store_root=tmp_path / "store", notes=notes))
    paths = entity_paths(rec)
    assert "/world/cloud" in paths and "/world/table" not in paths and "/camera/rgb" not in paths
    assert not any(p.startswith("/world/rollouts") or p.startswith("/world/grasps") for p in paths)
    texts = [n.text for n in notes]
    assert any("'segment' never ran" in t for t in texts)
    logged = [cell(frame(rec, p), f"{p}:TextLog:text")[0] for p in sorted(paths) if p.startswith("/info/log/")]
    assert logged == texts


def test_sensor_cloud_skips_are_named(tmp_path, session):
    """A complete sensor session: simulate, judge and rollouts are 'skipped', and the log says so."""
    from ovgrasp_studio.recording.data import SessionData

    store = SessionStore(tmp_path)
    with store.create("pipeline", {"source": "points", "instruction": "x"}, {"tau_s": 0.2}) as s:
        s.manifest["stages"]["simulate"] = {"status": "skipped", "summary": {"reason": "sensor cloud: no mesh"}}
        s.save_manifest()
        data = SessionData(s)
        assert not data.ready("simulate", "outcomes.json")
        assert not data.ready("rank", "ranking.parquet")
    assert [n.text for n in data.notes][0] == "stage 'simulate' skipped: sensor cloud: no mesh; not in this recording"
    assert data.notes[1].level == "WARN" and "'rank' never ran" in data.notes[1].text


def test_an_interrupted_run_records_what_it_has(tmp_path):
    sid = build_session(tmp_path, stop_after="generate")
    notes = []
    rec = read(write_recording(sid, store_root=tmp_path, notes=notes))
    paths = entity_paths(rec)
    assert {"/world/cloud", "/world/grounding/target", "/world/generation/candidates"} <= paths
    assert "/tables/ranking" not in paths
    texts = " ".join(n.text for n in notes)
    assert "'rank' never ran (the run was interrupted or failed before it)" in texts


def test_a_corrupt_stage_file_costs_only_its_part(tmp_path, root, sid):
    copy = tmp_path / sid
    shutil.copytree(SessionStore(root).path_of(sid), copy)
    (copy / "stages" / "rank" / "ranking.parquet").write_bytes(b"not parquet")
    (copy / "recording.rrd").unlink()
    notes = []
    rec = read(write_recording(sid, store_root=tmp_path, notes=notes))
    paths = entity_paths(rec)
    assert "/tables/ranking" not in paths and "/world/generation/candidates" in paths
    assert any(n.level == "ERROR" and "ranking left out" in n.text for n in notes)


def test_rewriting_replaces_the_recording_and_a_failure_keeps_the_old_one(tmp_path, root, sid, monkeypatch):
    from ovgrasp_studio.recording import write

    out = tmp_path / "custom" / "rec.rrd"
    assert write_recording(sid, out, store_root=root) == out
    before = out.read_bytes()

    def broken(*args):
        raise RuntimeError("disk full")

    monkeypatch.setattr(write, "log_session", broken)
    with pytest.raises(RuntimeError):
        write_recording(sid, out, store_root=root)
    assert out.read_bytes() == before
    assert not list(out.parent.glob(".rec.rrd.tmp-*"))


def test_bad_input_gets_a_clear_error(tmp_path, root):
    with pytest.raises(NotFoundError, match="no session"):
        write_recording("no-such-session", store_root=root)
    with pytest.raises(InvalidInputError):
        write_recording(42, store_root=root)


def test_label_image_keeps_small_masks_on_top():
    big = np.zeros((4, 4), bool)
    big[:, :] = True
    small = np.zeros((4, 4), bool)
    small[1, 1] = True
    image = label_image(np.stack([small, big]))
    assert image[1, 1] == 1 and image[0, 0] == 2 and image.dtype == np.uint8
    assert label_image(np.zeros((300, 2, 2), bool)).dtype == np.uint16


def test_the_recording_never_feeds_back_into_the_session(root, sid, rrd):
    manifest = json.loads((SessionStore(root).path_of(sid) / "session.json").read_text())
    assert "recording.rrd" not in json.dumps(manifest["stages"])


@pytest.mark.slow
def test_the_headless_viewer_draws_the_scene(rrd, tmp_path_factory):
    from support.synthetic import assert_screenshot_shows_scene

    out = tmp_path_factory.mktemp("screenshots") / "recording.png"
    assert_screenshot_shows_scene(str(rrd), out)


def test_one_recording_per_session_nothing_shared_between_writes(tmp_path, root, sid, rrd):
    from rerun.chunk import RrdReader

    other = build_session(tmp_path, stop_after="views")
    second = write_recording(other, store_root=tmp_path)
    for path, session_id in ((rrd, sid), (second, other)):
        recordings = RrdReader(path).recordings()
        assert [r.recording_id for r in recordings] == [session_id]
    assert "/world/grasps/best" not in entity_paths(read(second))


def test_a_hand_corrected_mask_is_the_one_shown(tmp_path, root, sid):
    shutil.copytree(SessionStore(root).path_of(sid), tmp_path / sid)
    with SessionStore(tmp_path).open(sid, write=True) as s:
        masks = s.load_npz("segment", "masks_1")["masks"]
        painted = masks[0] & ~masks[-1]
        s.save_array("corrections", "view1-0001", painted)
        s.add_annotation("mask_correction", {"view": 1, "mask_file": "view1-0001"}, reason="test")
    rec = read(write_recording(sid, store_root=tmp_path))
    context = cell(frame(rec, "/views/1"), "/views/1:AnnotationContext:context")[0]
    labels = {c["class_id"]: c["class_description"]["info"]["label"] for c in context}
    assert labels[len(masks) + 1].startswith("m_v* = hand-corrected")
    buf = np.asarray(cell(frame(rec, "/views/1/chosen"), "/views/1/chosen:SegmentationImage:buffer")[0])
    np.testing.assert_array_equal(buf.reshape(painted.shape) > 0, painted)


@pytest.mark.slow
def test_a_demo_sized_recording_stays_under_20_mb(tmp_path):
    from support.synthetic import DEMO_PARAMS

    sid = build_session(tmp_path, params=DEMO_PARAMS, variant=False)
    path = write_recording(sid, store_root=tmp_path)
    assert path.stat().st_size < 20e6
    df = frame(read(path), "/world/generation/candidates", index="denoise_step")
    strips = df["/world/generation/candidates:LineStrips3D:strips"].dropna()
    assert len(strips) == DEMO_PARAMS.steps + 1 and len(strips.iloc[-1]) == STRIPS_PER_GRASP * DEMO_PARAMS.candidates
