"""Images of one case, as uint8 arrays and PNG bytes: views with their SAM masks, the target
points seen from a view, and a rollout plot. Shared by the reports and the notebook widgets.

Colours follow recording.colors, so a report reads like the recording: P_target magenta,
the chosen mask m_v* red, S(p) below tau_s blue-grey, points in no chosen mask grey.
"""

from __future__ import annotations

import base64
import io

import numpy as np

from ovgrasp_studio.recording import colors as C

MASK_ALPHA = 0.35
CORRECTION = (40, 220, 90)        # a hand-corrected mask: the studio's green


def png_bytes(image: np.ndarray) -> bytes:
    from PIL import Image

    image = np.asarray(image)
    if image.dtype == bool:
        image = image.astype(np.uint8) * 255
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def png_base64(image: np.ndarray) -> str:
    return base64.b64encode(png_bytes(image)).decode("ascii")


def outline(mask: np.ndarray, width: int = 1) -> np.ndarray:
    """The pixels of ``mask`` that touch a pixel outside it."""
    from scipy.ndimage import binary_erosion

    mask = np.asarray(mask, bool)
    return mask & ~binary_erosion(mask, iterations=width, border_value=0)


def view_with_masks(rgb: np.ndarray, masks: np.ndarray, chosen: int | None = None,
                    corrected: np.ndarray | None = None, selected=()) -> np.ndarray:
    """The view image with every SAM mask tinted (distinct colours), m_v* outlined red,
    ``selected`` masks filled brighter, and a corrected mask outlined green."""
    out = np.asarray(rgb, np.float32).copy()
    masks = np.asarray(masks, bool).reshape(-1, *out.shape[:2])
    palette = C.distinct(len(masks))[:, :3].astype(np.float32)
    for k, m in enumerate(masks):
        alpha = 0.6 if k in selected else MASK_ALPHA
        out[m] = (1 - alpha) * out[m] + alpha * palette[k]
    if chosen is not None and 0 <= chosen < len(masks):
        out[outline(masks[chosen], 2)] = C.CHOSEN_MASK
    if corrected is not None:
        corrected = np.asarray(corrected, bool)
        out[corrected] = 0.55 * out[corrected] + 0.45 * np.asarray(CORRECTION, np.float32)
        out[outline(corrected, 2)] = CORRECTION
    return out.round().clip(0, 255).astype(np.uint8)


def splat_points(view, points: np.ndarray, colors: np.ndarray, radius: int = 1,
                 background=(255, 255, 255)) -> np.ndarray:
    """Points drawn as small squares through a View's camera, nearest on top."""
    h, w = view.size
    image = np.empty((h, w, 3), np.uint8)
    image[:] = background
    uv, z, ok = view.project(np.asarray(points, np.float64))
    order = np.flatnonzero(ok)[np.argsort(-z[ok])]              # far first, near drawn last
    px = np.rint(uv[order]).astype(np.int64)
    cols = np.asarray(colors, np.uint8)[order]
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            x, y = px[:, 0] + dx, px[:, 1] + dy
            inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
            image[y[inside], x[inside]] = cols[inside]
    return image


def target_colors(point_scores: np.ndarray, tau_s: float) -> np.ndarray:
    scores = np.asarray(point_scores, np.float64)
    out = np.tile(np.asarray(C.NO_SCORE, np.uint8), (len(scores), 1))
    finite = np.isfinite(scores)
    out[finite] = (110, 140, 190)
    out[finite & (scores > tau_s)] = C.TARGET
    return out


def target_points_image(view, points: np.ndarray, point_scores: np.ndarray, tau_s: float) -> np.ndarray:
    """P_target = {S(p) > tau_s} (magenta) among the cloud, seen through ``view``'s camera."""
    return splat_points(view, points, target_colors(point_scores, tau_s), radius=1)


ROLLOUT_SERIES = (("object Δz (cm)", (207, 34, 46)), ("hand Δz (cm)", (9, 105, 218)), ("opening (cm)", (87, 96, 106)))


def rollout_plot(rollout: dict, title: str = "", size: tuple[int, int] = (360, 216)) -> np.ndarray:
    """Heights of the object and the hand and the finger opening against sim time, drawn with
    PIL (a matplotlib figure costs ~0.5 s; a report draws three per case). Text is 12 px (a
    scalable font), so two plots side by side on an A4 page read at 8 pt."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=12)
    t = np.asarray(rollout["times"], np.float64)
    obj_z = np.asarray(rollout["object_poses"], np.float64)[:, 2, 3]
    hand_z = np.asarray(rollout["hand_poses"], np.float64)[:, 2, 3]
    series = [(obj_z - obj_z[0]) * 100, (hand_z - hand_z[0]) * 100, np.asarray(rollout["width"], np.float64) * 100]
    w, h = size
    left, right, top, bottom = 30, 14, 20 if title else 8, 34
    lo = min(0.0, min(float(s.min()) for s in series))
    hi = max(1.0, max(float(s.max()) for s in series))
    t0, t1 = float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0
    sx = lambda x: left + (x - t0) / (t1 - t0) * (w - left - right)          # noqa: E731
    sy = lambda y: h - bottom - (y - lo) / (hi - lo) * (h - top - bottom)    # noqa: E731
    image = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(image)
    grey, ink = (87, 96, 106), (31, 35, 40)
    for y in np.linspace(lo, hi, 5):
        draw.line([(left, sy(y)), (w - right, sy(y))], fill=(230, 230, 230))
        draw.text((left - 4, sy(y)), f"{y:.0f}", fill=grey, font=font, anchor="rm")
    for x in np.linspace(t0, t1, 5):
        draw.text((sx(x), h - bottom + 3), f"{x:.1f}", fill=grey, font=font, anchor="ma")
    draw.text((w // 2, h - 2), "sim time (s); heights and opening in cm", fill=grey, font=font, anchor="md")
    draw.rectangle([left, top, w - right, h - bottom], outline=(180, 180, 180))
    for (label, color), values in zip(ROLLOUT_SERIES, series):
        draw.line([(sx(a), sy(b)) for a, b in zip(t, values)], fill=color, width=2)
    for i, (label, color) in enumerate(ROLLOUT_SERIES):
        y = top + 9 + 14 * i
        draw.line([(left + 6, y), (left + 20, y)], fill=color, width=2)
        draw.text((left + 24, y), label, fill=ink, font=font, anchor="lm")
    if title:                                   # names from the session: drawn as escapes, on one line
        from ovgrasp_studio.escape import for_terminal

        draw.text((left, 3), for_terminal(title), fill=ink, font=font)
    return np.asarray(image)
