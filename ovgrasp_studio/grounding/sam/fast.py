"""The fast mode: prompts seeded by the cloud's geometry, one encoder pass for all views.

Instead of a 16 × 16 grid per view (256 prompts, one encoder pass each view), every view
gets one prompt per visible surface patch of the cloud (seeds.py, ~6–12 per view), and the
views share one encoder pass, cropped to the cloud and tiled on a 1024² canvas (tiling.py).
Each view's prompts are decoded on the embedding tokens under its own tile and a margin of
context (6 tokens, about half the decoder's cost for six views: measured on 20 held-out objects,
recall 0.820 with every patch prompted in every view, vs 0.808 for the whole canvas and each
patch in its 4 best views, in 55 % of the time; with no margin recall fell to ~0.80); each prompt's
low-res mask tokens are resampled straight into its view's pixels, and the same filters as the
automatic mode apply. The mask pool then has the masks of the parts the geometry separates,
at a fraction of the decoder calls.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.sam.backend import SamBackend, select_tokens
from ovgrasp_studio.grounding.sam.masks import PRED_IOU_THRESH, STABILITY_THRESH, ViewMasks, filter_logits, nms
from ovgrasp_studio.grounding.sam.seeds import best_views, segment_cloud, view_prompts
from ovgrasp_studio.grounding.sam.tiling import TileLayout, cloud_crop
from ovgrasp_studio.grounding.sam.transforms import FULL_WINDOW, sample_logits, token_window, window_frame

WINDOW_MARGIN = 6       # tokens of context around a view's tile (benchmarks/results/sam_quality.md)


def segment_views_fast(sam: SamBackend, views: list, points: np.ndarray, normals: np.ndarray | None = None, *,
                       segments: np.ndarray | None = None, n_segments: int = 12, min_pixels: int = 30,
                       views_per_segment: int | None = None,
                       views_per_image: int | None = None, crop: bool = True, tile_windows: bool = True, window_margin: int = WINDOW_MARGIN,
                       pred_iou_thresh: float = PRED_IOU_THRESH,
                       stability_thresh: float = STABILITY_THRESH, stability_offset: float = 1.0, box_nms_thresh: float = 0.7,
                       min_on_cloud: float = 0.5, background=(255, 255, 255), progress=None) -> list[ViewMasks]:
    """Masks per view from geometry-seeded prompts. ``points`` is the cloud the views were rendered from;
    ``segments`` (N,) may give its patch labels (else k-means, seeds.segment_cloud).
    views_per_segment: prompt each patch only in the views that show most of it (fewer decodes;
    None prompts it wherever it has min_pixels); tile_windows: decode each view on its tile's tokens
    and ``window_margin`` tokens of context around it (False: on the whole canvas, as SAM would).
    ``progress``: a bar ticked once per view (progress.bar / a stage's ctx.bar)."""
    if not views:
        raise InvalidInputError("no views to segment", hint="render views first (grounding.views.render_views)")
    labels = segment_cloud(points, normals, n_segments) if segments is None else np.asarray(segments, np.int32)
    if len(labels) != len(points) or labels.min() < 0:
        raise InvalidInputError(f"segments must be one non-negative label per point ({len(points)}), got {labels.shape}",
                                hint="pass None to cut the cloud by k-means")
    per = len(views) if views_per_image is None else int(views_per_image)
    allowed = None if views_per_segment is None else best_views([v.index for v in views], labels, views_per_segment)
    results: list[ViewMasks] = []
    for start in range(0, len(views), per):
        group = views[start:start + per]
        crops = [cloud_crop(v.index) for v in group] if crop else None
        layout = TileLayout.grid(len(group), group[0].size, crops)
        sam.set_image(layout.compose([v.rgb for v in group], background))
        for k, view in enumerate(group):
            h, w = view.size
            xy, seg = view_prompts(view.index, labels, min_pixels, None if allowed is None else allowed[start + k])
            if len(xy) == 0:
                results.append(ViewMasks.empty(h, w))
                if progress is not None:
                    progress.update(1)
                continue
            window = token_window(layout.tiles[k], window_margin) if tile_windows else FULL_WINDOW
            low, iou = select_tokens(*sam.predict_low_res(layout.view_to_canvas(k, xy)[:, None, :],
                                                          np.ones((len(xy), 1), np.float32), window), multimask=True)
            logits = sample_logits(low, layout.region(k), (h, w), window_frame(window))   # (S, 3, h, w)
            logits[..., ~layout.shown(k)] = -np.inf                        # outside the crop SAM saw nothing
            m = logits.shape[1]
            found = filter_logits(logits.reshape(-1, h, w), iou.reshape(-1), np.repeat(xy, m, axis=0),
                                  np.repeat(seg, m), pred_iou_thresh=pred_iou_thresh,
                                  stability_thresh=stability_thresh, stability_offset=stability_offset,
                                  on_cloud=view.index >= 0, min_on_cloud=min_on_cloud)
            results.append(nms(found, box_nms_thresh))
            if progress is not None:
                progress.update(1)
    return results
