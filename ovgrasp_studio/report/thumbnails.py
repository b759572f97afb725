"""Small PNG thumbnails of one session for the studio's browser: g*'s close-up (the hand and
its two contact points, render3d.render_closeup) and the view that best shows the asked part
with the mask in force (m_v* red, a hand correction green; best_view.py).

They are cached in the session's own folder, ``<session>/thumbnails/<kind>-<key>.png``, written
atomically through the store (never through a link). The key hashes what the picture shows
(g*, the fuse and generate stages' input hashes, which cover the corrections and the poses,
tau_s), so a correction or a re-rank gets a new file and a stale one is never shown. Reading a
cached one opens nothing else of the session; making one reads only the files it draws.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio import atomic, safepath
from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.session.manifest import input_hash

VERSION = 1                # bump when a thumbnail's drawing changes
SIZE = 112                 # pixels, square
FOLDER = "thumbnails"
KINDS = ("closeup", "view")


def key(manifest: dict, kind: str, best: int | None, tau_s: float | None) -> str:
    stages = manifest.get("stages") or {}
    return input_hash(VERSION, kind, best, tau_s, SIZE, (stages.get("fuse") or {}).get("input_hash"),
                      (stages.get("generate") or {}).get("input_hash"))


def path_of(session, kind: str, best: int | None, tau_s: float | None):
    return session.path / FOLDER / f"{kind}-{key(session.manifest, kind, best, tau_s)}.png"


def fit(image: np.ndarray, size: int = SIZE, background=(255, 255, 255)) -> np.ndarray:
    """``image`` scaled to fit a size × size square, centred on ``background``."""
    from PIL import Image

    im = Image.fromarray(np.ascontiguousarray(image))
    scale = size / max(im.width, im.height)
    im = im.resize((max(1, round(im.width * scale)), max(1, round(im.height * scale))), Image.LANCZOS)
    out = Image.new("RGB", (size, size), background)
    out.paste(im, ((size - im.width) // 2, (size - im.height) // 2))
    return np.asarray(out)


def crop_to(image: np.ndarray, keep: np.ndarray, margin: float = 0.12) -> np.ndarray:
    """The square around the ``keep`` pixels (with a margin), or the whole image without any."""
    ys, xs = np.nonzero(keep)
    if not len(ys):
        return image
    h, w = keep.shape
    side = max(ys.max() - ys.min(), xs.max() - xs.min()) * (1 + 2 * margin) + 4
    cy, cx = (ys.max() + ys.min()) / 2, (xs.max() + xs.min()) / 2
    y0, x0 = int(max(0, cy - side / 2)), int(max(0, cx - side / 2))
    return image[y0:int(min(h, cy + side / 2)) + 1, x0:int(min(w, cx + side / 2)) + 1]


def view_thumbnail(files, tau_s: float) -> np.ndarray:
    """The best view of the asked part, cropped to the object, with the mask in force filled
    (m_v* outlined red, a hand correction green)."""
    from ovgrasp_studio.report import best_view, figures
    from ovgrasp_studio.report.cases import chosen_of

    views = files.views()
    points, _what = best_view.asked_points(files, files.point_scores(), tau_s)
    v = best_view.best_view(views, points)
    view = views[v]
    corrected = files.correction_masks().get(v)
    if corrected is not None:
        image = figures.view_with_masks(view.rgb, np.zeros((0, *view.size), bool), None, corrected)
    else:
        chosen = chosen_of(files, len(views))[v]
        masks = files.masks(v).masks
        one = masks[chosen:chosen + 1] if chosen is not None and chosen < len(masks) else masks[:0]
        image = figures.view_with_masks(view.rgb, one, 0 if len(one) else None, selected=(0,))
    return fit(crop_to(image, view.index >= 0))


def closeup_thumbnail(files, source, best: int) -> np.ndarray:
    """g* close up: the hand see-through, its contact points (or none: not held) as spheres."""
    from ovgrasp_studio.report.render3d import render_closeup

    obj = source.object_model(files.session.path)
    if obj is None:
        raise OvgraspError("no object mesh (a sensor cloud): no close-up")
    pose = files.poses()[best]
    object_pose = files.object_pose()
    outcomes = files.outcomes()
    points = (outcomes[best].get("finger_points") or ()) if outcomes else ()
    contacts = [None if p is None else object_pose[:3, :3] @ np.asarray(p, np.float64) + object_pose[:3, 3]
                for p in points]
    target = files.target(required=False) or {}
    return fit(render_closeup(obj, object_pose, pose, contacts, target.get("part"), size=(2 * SIZE, 2 * SIZE)))


def thumbnails(session, best: int | None, tau_s: float | None) -> dict[str, bytes | None]:
    """{"closeup": PNG bytes, "view": PNG bytes} of ``session`` for g* = ``best`` at ``tau_s``;
    None for a picture that cannot be drawn (no g*, no mesh): the browser shows a blank."""
    out = {}
    files = source = None
    for kind in KINDS:
        if kind == "closeup" and best is None:
            out[kind] = None
            continue
        path = path_of(session, kind, best, tau_s)
        try:
            safe = safepath.inside(session.store.root, path)
            if safe.is_file():
                out[kind] = safe.read_bytes()
                continue
        except (OvgraspError, OSError):
            pass
        try:
            from ovgrasp_studio.pipeline.files import StageFiles
            from ovgrasp_studio.pipeline.source import Source
            from ovgrasp_studio.report.figures import png_bytes

            files = files or StageFiles(session)
            if kind == "view":
                image = view_thumbnail(files, tau_s if tau_s is not None else float("inf"))
            else:
                source = source or Source.from_inputs(session.manifest["inputs"])
                image = closeup_thumbnail(files, source, int(best))
            data = png_bytes(image)
        except (OvgraspError, KeyError, ValueError, IndexError, OSError):
            out[kind] = None
            continue
        try:
            atomic.write_bytes(path, data, root=session.store.root)
        except (OvgraspError, OSError):
            pass                     # a read-only store still shows the picture, uncached
        out[kind] = data
    return out
