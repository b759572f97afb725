"""What the mask editor shows: the view with its prompts drawn in, SAM's candidates for the
current prompt, and the before → after table (only once an edit exists: before it there is
nothing to compare, and a lone "with this mask: ..." column would read as a claim)."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.notebook import html as H
from ovgrasp_studio.pipeline.wording import verdict_words
from ovgrasp_studio.report import figures

POSITIVE, NEGATIVE, BOX = (40, 220, 90), (230, 30, 30), (40, 220, 90)


def draw_points(image: np.ndarray, points, color, radius: int = 3) -> np.ndarray:
    out = image.copy()
    h, w = out.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    for x, y in points:
        ring = np.abs(np.hypot(xx - x, yy - y) - radius) < 1.0
        out[ring] = color
        out[int(round(y)), int(round(x))] = color
    return out


def draw_box(image: np.ndarray, box, color=BOX) -> np.ndarray:
    if box is None:
        return image
    out = image.copy()
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    out[y0, x0:x1 + 1] = out[y1, x0:x1 + 1] = color
    out[y0:y1 + 1, x0] = out[y0:y1 + 1, x1] = color
    return out


def editor_image(view, edit) -> np.ndarray:
    """The view, its SAM masks tinted, the working mask in green, the prompt's clicks and box."""
    image = figures.view_with_masks(view.rgb, edit.sam_masks, corrected=edit.mask)
    image = draw_points(draw_points(image, edit.positive, POSITIVE), edit.negative, NEGATIVE)
    return draw_box(image, edit.box)


def candidate_labels(edit) -> list[tuple[str, int]]:
    if edit.candidates is None:
        return []
    return [(f"{i + 1}: IoU {edit.candidate_iou[i]:.2f} · {int(m.sum())} px", i) for i, m in enumerate(edit.candidates)]


def candidates_html(view, edit, width: int = 96) -> str:
    """One thumbnail per SAM candidate of the current prompt (the chosen one framed)."""
    if edit.candidates is None or len(edit.candidates) < 2:
        return ""
    cells = []
    for i, m in enumerate(edit.candidates):
        thumb = figures.view_with_masks(view.rgb, np.zeros((0, *m.shape), bool), corrected=m)
        frame = "3px solid #1a7f37" if i == edit.choice else "3px solid transparent"
        cells.append(f"<div style='display:inline-block;margin:2px;text-align:center;border:{frame}'>"
                     + H.image_tag(figures.png_base64(thumb), alt=f"SAM candidate {i + 1}", width=width)
                     + f"<br><small>{i + 1}: IoU {edit.candidate_iou[i]:.2f}</small></div>")
    return "<div><small>SAM's candidates for this click (choose below)</small><br>" + "".join(cells) + "</div>"


def now_html(live, verdict: dict, target_size: int) -> str:
    """Before any edit: the verdict in force, and what an edit will show."""
    rows = [["|P_target|", target_size], ["g*", H.esc(verdict.get("best"))],
            ["outcome", H.esc(verdict_words(verdict, live.target_part))],     # a part name: the session's text
            ["failure type", H.badge(verdict["failure_type"])]]
    return (H.table(["", "now"], rows, raw_columns=(1,))
            + "<div style='color:#57606a;font-size:12px'>no edit yet: edit the mask to see what it would change</div>")


def before_after_html(live, before: dict, before_size: int, after: dict, mask_before: int, mask_after: int,
                      not_visible: bool) -> str:
    """The before → after table of an edit (``after``: corrections.preview's dict)."""
    e = H.esc                                   # columns 1-2 are raw for the badges: every other cell escaped
    rows = [["|P_target|", e(before_size), e(after["target_size"])],
            ["g*", e(before.get("best")), e(after["best"])],
            ["outcome", e(verdict_words(before, live.target_part)), e(after["outcome"])],
            ["failure type", H.badge(before["failure_type"]), H.badge(after["failure_type"])],
            ["mask pixels", e(mask_before), "view left out (not visible)" if not_visible else e(mask_after)]]
    return H.table(["", "now", "with this mask"], rows, raw_columns=(1, 2))
