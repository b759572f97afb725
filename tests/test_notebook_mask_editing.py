"""The mask editor's engine (notebook/editing.py, mask_guard.py), no widgets: undo/redo, SAM's
candidates for a click, box prompts, "not visible in this view", the background guard."""

from __future__ import annotations

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.notebook.editing import EditableMask
from ovgrasp_studio.notebook.mask_guard import MAX_BACKGROUND_SHARE, MAX_IMAGE_SHARE, coverage

H, W = 20, 30


class FakeView:
    """A 30 × 20 view whose object (the cloud's drawn pixels) is the block rows 5-14, columns 5-19."""
    size = (H, W)
    rgb = np.zeros((H, W, 3), np.uint8)
    index = np.full((H, W), -1)
    index[5:15, 5:20] = 1


def disks(view, positive, negative, box=None):
    """SAM's three answers to a click, smallest first (SAM's order), and one answer to a box."""
    yy, xx = np.mgrid[0:H, 0:W]
    if box is not None:
        x0, y0, x1, y1 = box
        return ((xx >= x0) & (xx <= x1) & (yy >= y0) & (yy <= y1)), np.array([0.9])
    (x, y), = positive[:1]
    masks = np.stack([np.hypot(xx - x, yy - y) <= r for r in (2, 4, 40)])
    for nx, ny in negative:
        masks &= np.hypot(xx - nx, yy - ny) > 1.5
    return (masks, np.array([0.7, 0.95, 0.8])) if len(positive) == 1 else (masks[1:2], np.array([0.9]))


def editable(initial=None, **kw):
    return EditableMask(FakeView(), np.zeros((0, H, W), bool),
                        np.zeros((H, W), bool) if initial is None else initial, segment=disks, **kw)


def test_undo_and_redo_walk_the_edits_both_ways_and_a_new_edit_drops_the_redo():
    edit = editable()
    edit.stroke([(2, 2)], radius=1)
    edit.stroke([(25, 2)], radius=1)
    after_two = edit.mask.copy()
    assert edit.undo() and edit.undo() and not edit.mask.any() and edit.ops == []
    assert edit.redo() and edit.mask[2, 2] and not edit.mask[2, 25] and len(edit.ops) == 1
    assert edit.redo() and (edit.mask == after_two).all() and not edit.redo()
    edit.undo()
    edit.stroke([(10, 18)], radius=1)            # a new edit: the undone one cannot come back
    assert not edit.redo() and edit.mask[18, 10] and not edit.mask[2, 25]
    assert [op["op"] for op in edit.ops] == ["paint", "paint"]


def test_a_click_offers_sams_three_candidates_and_choose_takes_another():
    base = np.zeros((H, W), bool)
    base[0, 0] = True
    edit = editable(base)
    edit.add_point(10, 10)
    assert edit.candidates.shape == (3, H, W) and edit.choice == 1          # the highest predicted IoU
    assert edit.mask.sum() == edit.candidates[1].sum() + 1                  # added to the mask before the click
    edit.choose(0)
    assert edit.choice == 0 and edit.mask.sum() == edit.candidates[0].sum() + 1 and edit.mask[0, 0]
    assert edit.undo() and edit.choice == 1                                  # undo steps back to SAM's pick
    edit.add_point(12, 10)                                                   # a second click: one answer
    assert len(edit.candidates) == 1 and edit.positive == [(10.0, 10.0), (12.0, 10.0)]
    with pytest.raises(InvalidInputError, match="no candidate 3"):
        edit.choose(3)
    edit.stroke([(29, 19)], radius=1)                                        # another edit ends the prompt
    with pytest.raises(InvalidInputError, match="no prompt"):
        edit.choose(0)


def test_a_box_prompt_segments_inside_the_box_and_points_refine_it():
    edit = editable()
    edit.set_box(25, 12, 6, 4)                                # corners in any order
    assert edit.box == (6.0, 4.0, 25.0, 12.0)
    assert edit.mask[4:13, 6:26].all() and edit.mask.sum() == 9 * 20
    assert edit.ops[-1] == {"op": "box", "box": [6.0, 4.0, 25.0, 12.0]}
    edit.add_point(15, 8, positive=False)                     # a negative point needs a box or a positive
    assert edit.box is not None and edit.negative == [(15.0, 8.0)]
    edit.set_box(-10, -10, 3, 3)                              # partly off the image: clipped
    assert edit.box == (0.0, 0.0, 3.0, 3.0)
    for bad, match in (((40, 30, 50, 40), "entirely off"), ((3, 3, 4, 4), "too small")):
        with pytest.raises(InvalidInputError, match=match):
            edit.set_box(*bad)


def test_not_visible_empties_the_mask_undoably_and_a_later_edit_takes_it_back():
    initial = np.zeros((H, W), bool)
    initial[6:9, 6:9] = True
    edit = editable(initial)
    assert not edit.changed
    edit.mark_not_visible()
    assert edit.not_visible and edit.changed and not edit.mask.any()
    edit.undo()
    assert not edit.not_visible and (edit.mask == initial).all() and not edit.changed
    edit.redo()
    assert edit.not_visible
    edit.stroke([(10, 10)], radius=1)                         # painting says the view shows something
    assert not edit.not_visible and edit.mask[10, 10]
    # a view already marked not visible opens unchanged, and reset returns to that mark
    marked = editable(np.zeros((H, W), bool), initial_not_visible=True)
    assert marked.not_visible and not marked.changed
    marked.stroke([(3, 3)], radius=1)
    marked.reset()
    assert marked.not_visible and not marked.changed


def test_the_guard_flags_a_mask_that_swallows_the_background_until_the_user_keeps_it():
    edit = editable()
    edit.add_point(10, 10)
    assert edit.warning is None                               # a disk of radius 4: a plausible part
    edit.choose(2)                                            # the "whole" answer: the whole image
    assert edit.warning and "of the image" in edit.warning and edit.needs_confirmation
    edit.confirm_background()
    assert edit.warning and not edit.needs_confirmation       # kept by the user ...
    edit.stroke([(0, 0)], radius=1, erase=True)
    assert edit.needs_confirmation                            # ... this very mask only
    edit.undo(), edit.undo()
    assert edit.warning is None


def test_coverage_counts_the_image_and_the_pixels_off_the_object():
    on_object = FakeView.index >= 0
    whole_object = on_object.copy()
    assert not coverage(whole_object, on_object).swallows_background          # 25 % of the image, no background
    for rows, swallows in ((slice(0, 3), False), (slice(0, 20), True)):
        m = np.zeros((H, W), bool)
        m[rows] = True                                       # 3 rows: 24 % of the background; all: 100 %
        c = coverage(m, on_object)
        assert c.background_share == pytest.approx((m & ~on_object).sum() / (~on_object).sum())
        assert c.swallows_background == swallows == (c.background_share > MAX_BACKGROUND_SHARE)
    big = np.ones((H, W), bool)
    big[:, : int(W * (1 - MAX_IMAGE_SHARE)) - 1] = False
    assert coverage(big, None).swallows_background and coverage(big, None).background_share is None
