"""Geometric part proposals beside SAM's masks: the cloud's top band and a tall object's waist."""

import numpy as np
import pytest

from support.configs import schema1_bench

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.mask_sources import GEOMETRY_SEGMENT, WAIST_SEGMENT
from ovgrasp_studio.grounding.proposals import proposal_masks, top_band, waist, with_geometry_proposals
from ovgrasp_studio.grounding.sam.masks import ViewMasks
from ovgrasp_studio.grounding.views import render_views


def cup(n=3000, height=0.08, radius=0.04, seed=0):
    """An open cylinder wall on the table, with its top 1 cm coloured apart (ground truth only)."""
    rng = np.random.default_rng(seed)
    a, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, height, n)
    points = np.stack([radius * np.cos(a), radius * np.sin(a), z], 1).astype(np.float32)
    colors = np.full((n, 3), 0.6, np.float32)
    return points, colors, z >= height - 0.01


def test_top_band_is_the_points_within_the_thickness_of_the_highest():
    points, _, truth = cup()
    band = top_band(points, 0.01)
    assert (band == (points[:, 2] >= points[:, 2].max() - 0.01)).all()
    assert (band & truth).sum() / (band | truth).sum() > 0.98
    for bad in (np.zeros((0, 3)), np.zeros((4, 2))):
        with pytest.raises(InvalidInputError, match="non-empty"):
            top_band(bad)
    with pytest.raises(InvalidInputError, match="positive"):
        top_band(points, 0.0)


def test_proposals_are_the_band_pixels_of_each_view_appended_after_sams_masks():
    points, colors, truth = cup()
    views = render_views(points, colors, n_views=3, image_size=96)
    band = top_band(points)
    found = proposal_masks(views, band)
    for view, vm in zip(views, found):
        assert len(vm) == 1 and vm.segment[0] == GEOMETRY_SEGMENT and vm.predicted_iou[0] == 1
        drawn = view.index >= 0
        assert (vm.masks[0] == (drawn & band[np.maximum(view.index, 0)])).all()
        x, y = vm.prompts[0].astype(int)
        assert vm.masks[0][y, x]                               # the prompt lies on the mask
    assert all(len(vm) == 0 for vm in proposal_masks(views, np.zeros(len(points), bool)))
    sam = [ViewMasks.empty(*v.size) for v in views]
    pooled = with_geometry_proposals(sam, views, points)
    assert [len(vm) for vm in pooled] == [1, 1, 1]
    assert with_geometry_proposals(sam, views, points, top_band_m=0) == sam
    with pytest.raises(InvalidInputError, match="mask sets"):
        with_geometry_proposals(sam[:2], views, points)


def lathe(profile, n=6000, seed=0, half=True):
    """Points on a surface of revolution about z, radius profile(z) (z in [0, top]); half=True
    keeps the side one camera sees. Returns points and each point's height."""
    rng = np.random.default_rng(seed)
    top = profile.top
    z = rng.uniform(0, top, n)
    a = rng.uniform(-np.pi / 2, np.pi / 2, n) if half else rng.uniform(0, 2 * np.pi, n)
    r = profile(z)
    return np.stack([r * np.cos(a), r * np.sin(a), z], 1).astype(np.float32), z


def bottle_profile(z):
    """Body r 3.5 cm to 15 cm, shoulder to 18.5 cm, neck r 1.4 cm to 20.5 cm, cap r 1.6 cm to 22.5 cm."""
    z = np.asarray(z)
    shoulder = 0.035 + (0.014 - 0.035) * np.clip((z - 0.15) / 0.035, 0, 1)
    return np.where(z < 0.185, shoulder, np.where(z < 0.205, 0.014, 0.016))


bottle_profile.top = 0.225


def test_the_waist_is_a_bottles_neck_and_nothing_on_squat_or_straight_objects():
    points, z = lathe(bottle_profile)
    found, neck = waist(points), (z >= 0.185) & (z < 0.205)
    assert (found & neck).sum() / (found | neck).sum() > 0.8
    cup_points, _, _ = cup()
    assert not waist(cup_points).any()                               # as tall as wide

    def straight(z):
        return np.full_like(np.asarray(z, float), 0.02)

    straight.top = 0.2
    assert not waist(lathe(straight)[0]).any()                       # tall, but no narrowing
    with pytest.raises(InvalidInputError):
        waist(np.zeros((0, 3)))


def test_the_waist_joins_the_pool_after_the_top_band():
    points, _ = lathe(bottle_profile, half=False)
    views = render_views(points, np.full((len(points), 3), 0.6, np.float32), n_views=2, image_size=128)
    sam = [ViewMasks.empty(*v.size) for v in views]
    pooled = with_geometry_proposals(sam, views, points)
    assert [vm.segment.tolist() for vm in pooled] == [[GEOMETRY_SEGMENT, WAIST_SEGMENT]] * 2
    only_band = with_geometry_proposals(sam, views, points, with_waist=False)
    assert [vm.segment.tolist() for vm in only_band] == [[GEOMETRY_SEGMENT]] * 2


def test_the_proposals_are_pipeline_and_bench_parameters_old_records_read_without_them():
    from ovgrasp_studio.bench.suite import BenchConfig
    from ovgrasp_studio.pipeline.params import PipelineParams

    assert PipelineParams().top_band_m == BenchConfig().pipeline.top_band_m == 0.01
    assert PipelineParams().waist and BenchConfig().pipeline.waist
    old, old_bench = PipelineParams().to_dict(), schema1_bench()
    del old["top_band_m"], old_bench["top_band_m"], old["waist"], old_bench["waist"]
    assert PipelineParams.from_dict(old, version=1).top_band_m == 0.0
    assert BenchConfig.from_dict(old_bench, version=1).pipeline.top_band_m == 0.0
    assert not PipelineParams.from_dict(old, version=1).waist
    assert not BenchConfig.from_dict(old_bench, version=1).pipeline.waist
    assert PipelineParams.from_dict(old).waist            # a record of today's schema: today's defaults
    for bad in (-0.01, 0.5, True, "1cm"):
        with pytest.raises(InvalidInputError, match="top_band_m"):
            PipelineParams(top_band_m=bad)
    with pytest.raises(InvalidInputError, match="waist"):
        PipelineParams(waist="yes")


def test_the_recording_names_the_proposal_apart_from_sams_masks():
    from ovgrasp_studio.recording.log_grounding import annotation_context, mask_label

    assert mask_label(1, 0.8, GEOMETRY_SEGMENT) == "mask 1 (top band, not SAM): s=0.800"
    assert mask_label(2, 0.7, WAIST_SEGMENT) == "mask 2 (waist, not SAM): s=0.700"
    assert mask_label(0, 0.3, 4) == mask_label(0, 0.3) == "mask 0: s=0.300"
    assert mask_label(2, float("nan")) == "mask 2: not scored"
    annotation_context(np.array([0.3, 0.8]), None, np.array([4, GEOMETRY_SEGMENT], np.int32))   # builds
