"""Geometric part proposals: the cloud's top band as a mask beside SAM's."""

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.mask_sources import GEOMETRY_SEGMENT
from ovgrasp_studio.grounding.proposals import proposal_masks, top_band, with_geometry_proposals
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


def test_the_top_band_is_a_pipeline_and_bench_parameter_old_records_read_without_it():
    from ovgrasp_studio.bench.suite import BenchConfig
    from ovgrasp_studio.pipeline.params import PipelineParams

    assert PipelineParams().top_band_m == BenchConfig().top_band_m == 0.01
    assert BenchConfig(top_band_m=0.02).pipeline_params().top_band_m == 0.02
    old, old_bench = PipelineParams().to_dict(), BenchConfig().to_dict()
    del old["top_band_m"], old_bench["top_band_m"]
    assert PipelineParams.from_dict(old).top_band_m == BenchConfig.from_dict(old_bench).top_band_m == 0.0
    for bad in (-0.01, 0.5, True, "1cm"):
        with pytest.raises(InvalidInputError, match="top_band_m"):
            PipelineParams(top_band_m=bad)


def test_the_recording_names_the_proposal_apart_from_sams_masks():
    from ovgrasp_studio.recording.log_grounding import annotation_context, mask_label

    assert mask_label(1, 0.8, GEOMETRY_SEGMENT) == "mask 1 (top band, not SAM): s=0.800"
    assert mask_label(0, 0.3, 4) == mask_label(0, 0.3) == "mask 0: s=0.300"
    assert mask_label(2, float("nan")) == "mask 2: not scored"
    annotation_context(np.array([0.3, 0.8]), None, np.array([4, GEOMETRY_SEGMENT], np.int32))   # builds
