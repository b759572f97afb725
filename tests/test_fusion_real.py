"""Fusion on the real path: observed cloud → views → SAM masks → committed scorer → P_target, and a
point-prompt correction through the SAM package (slow; skipped without the weights)."""

import numpy as np
import pytest

from ovgrasp_studio.grounding.scorer.dual_encoder import WEIGHTS_DIR, WEIGHTS_NAME


def _sam_or_skip():
    from ovgrasp_studio.errors import NotFoundError
    from ovgrasp_studio.grounding.sam import default_sam

    try:
        return default_sam()
    except NotFoundError as e:
        pytest.skip(f"no SAM weights: {e}")


pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not (WEIGHTS_DIR / WEIGHTS_NAME).is_file(), reason="no committed scorer")]


@pytest.fixture(scope="module")
def hammer():
    from ovgrasp_studio.grounding.scorer.triton_guard import block_triton_after_mujoco

    block_triton_after_mujoco()   # a MuJoCo render earlier in the session + triton = segfault (see there)
    import torch._dynamo  # noqa: F401  SAM's filters pull it in; safe now either way

    from ovgrasp_studio.grounding.views import render_views
    from ovgrasp_studio.objects import load_object
    from ovgrasp_studio.perception.observe import observe

    obj = load_object("hammer/050")
    cloud = observe([obj], seed=0).cloud
    return obj, cloud, render_views(cloud.points, cloud.colors, 6, 256)


def iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


def test_grounds_the_hammer_head_and_a_click_corrects_a_view(hammer):
    from ovgrasp_studio.grounding.fusion import apply_correction, ground_views
    from ovgrasp_studio.grounding.instruction import parse_instruction
    from ovgrasp_studio.grounding.sam import segment_views_fast
    from ovgrasp_studio.grounding.scorer import make_scorer

    obj, cloud, views = hammer
    sam = _sam_or_skip()
    masks = segment_views_fast(sam, views, cloud.points)
    scorer = make_scorer("offline")
    target = parse_instruction("pick up the hammer by the head")
    res = ground_views(cloud.points, views, masks, target, scorer)
    head = cloud.part_id == obj.part_id("head")
    assert res.ok and iou(res.target, head) > 0.7
    assert res.tau_s == scorer.default_tau_s and len(res.mask_scores) == 6

    # a user clicks on the handle in view 0: SAM's point prompt turns it into that view's mask
    handle = cloud.part_id == obj.part_id("handle")
    v = 0
    idx = views[v].index
    ys, xs = np.nonzero((idx >= 0) & handle[np.maximum(idx, 0)])
    k = len(ys) // 2
    fixed = apply_correction(res, v, positive=[(xs[k], ys[k])], reason="wrong part on purpose")
    assert fixed.corrected[v] and fixed.corrections[0]["kind"] == "points"
    assert (fixed.target & handle).sum() > (res.target & handle).sum()
    assert fixed.members[v][handle].sum() > 0.5 * fixed.members[v].sum()
