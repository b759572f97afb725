"""The mask editor: fix a view's grounding mask by hand, see what it changes, record it.

    editor = MaskEditor.open(session_id, view=2)
    editor.mode.value = "select";   editor.click(120, 88)     # toggle the SAM mask under the click
    editor.mode.value = "positive"; editor.click(60, 40)      # SAM point prompt (negative: carve)
    editor.mode.value = "paint";    editor.stroke([(10, 10), (30, 12)])   # brush (erase likewise)
    editor.undo()
    editor.apply("the handle, not the body")   # annotation → re-fuse → re-rank → re-judge → refresh

Every edit previews Eq. (3)–(9) at once (|P_target|, g*, its cached outcome) without writing.
Apply records the mask and an append-only annotation, then re-runs the pipeline from fuse.
Bad input (a click or stroke off the image, an empty mask, a session that is running or
gone) shows a message in the editor and records nothing.
"""

from __future__ import annotations

import ipywidgets as W
import numpy as np

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.notebook import corrections
from ovgrasp_studio.notebook import html as H
from ovgrasp_studio.notebook.canvas import ImageCanvas
from ovgrasp_studio.notebook.editing import EditableMask
from ovgrasp_studio.pipeline.sessions import open_live
from ovgrasp_studio.report import figures

MODES = ("select", "positive", "negative", "paint", "erase")
POSITIVE, NEGATIVE = (40, 220, 90), (230, 30, 30)


def draw_points(image: np.ndarray, points, color, radius: int = 3) -> np.ndarray:
    out = image.copy()
    h, w = out.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    for x, y in points:
        ring = np.abs(np.hypot(xx - x, yy - y) - radius) < 1.0
        out[ring] = color
        out[int(round(y)), int(round(x))] = color
    return out


class MaskEditor:
    def __init__(self, live, view: int = 0, *, segment=None, rerun=None, viewer: bool = False, scale: int = 2):
        self.live = live
        self._segment, self._rerun = segment, rerun
        self._viewer_enabled = viewer
        self.viewer = None
        n_views = len(live.files.views())
        self.view_select = W.Dropdown(options=[(f"view {v}", v) for v in range(n_views)], value=int(view),
                                      description="view")
        self.mode = W.ToggleButtons(options=MODES, value="select")
        self.brush = W.IntSlider(value=4, min=1, max=30, description="brush px")
        self.reason = W.Text(placeholder="why this correction (kept with it)", description="reason",
                             layout=W.Layout(width="420px"))
        self.canvas = ImageCanvas(scale=scale)
        self.message = W.HTML()
        self.preview_html = W.HTML()
        self.target_html = W.HTML()
        buttons = {"undo": self.undo, "reset": self.reset, "apply": lambda: self.apply(),
                   "revert last applied": self.revert_last, "export PNG": lambda: self.export_png(),
                   "export COCO": lambda: self.export_coco()}
        self.buttons = {}
        for name, fn in buttons.items():
            b = W.Button(description=name)
            b.on_click(lambda _b, fn=fn: self._guard(fn))
            self.buttons[name] = b
        self.canvas.on_event(self.handle)
        self.mode.observe(lambda c: self._mode_changed(c["new"]), names="value")
        self.brush.observe(lambda c: setattr(self.canvas, "brush_radius", float(c["new"])), names="value")
        self.view_select.observe(lambda c: self._guard(lambda: self.load_view(c["new"])), names="value")
        self.viewer_box = W.VBox()
        self.widget = W.VBox([
            W.HTML(f"<b>Mask editor</b> · session {H.esc(live.id)} · "
                   f"{H.esc(live.session.manifest['inputs'].get('instruction', ''))}"),
            W.HBox([self.view_select, self.brush]), self.mode,
            W.HBox([self.canvas, W.VBox([self.preview_html, self.target_html])]),
            self.reason, W.HBox(list(self.buttons.values())), self.message, self.viewer_box])
        self.load_view(int(view))
        self._open_viewer()

    @classmethod
    def open(cls, session_id: str, view: int = 0, store_root=None, **kwargs):
        try:
            return cls(open_live(session_id, store_root), view, **kwargs)
        except OvgraspError as exc:
            return W.HTML(H.message("error", exc.message, exc.hint))

    # --- state --------------------------------------------------------------------------
    @property
    def view(self) -> int:
        return int(self.view_select.value)

    def load_view(self, v: int) -> None:
        ctx = self.live.ctx
        self._view = ctx.files.views()[v]
        self.edit = EditableMask(self._view, ctx.files.masks(v).masks, corrections.current_mask(ctx, v),
                                 segment=self._segment)
        self.refresh()

    def _guard(self, fn):
        try:
            return fn()
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None

    def _mode_changed(self, mode: str) -> None:
        self.canvas.mode = "brush" if mode in ("paint", "erase") else "click"

    # --- input ----------------------------------------------------------------------------
    def handle(self, event: dict) -> None:
        """A canvas event ({"type": "click", x, y} or {"type": "stroke", points}) in the current mode."""
        self.message.value = ""
        self._guard(lambda: self._handle(event))

    def _handle(self, event: dict) -> None:
        mode = self.mode.value
        if event.get("type") == "click" and mode in ("select", "positive", "negative"):
            x, y = float(event["x"]), float(event["y"])
            if mode == "select":
                k, added = self.edit.toggle_at(x, y)
                self.message.value = H.message("info", f"{'selected' if added else 'deselected'} SAM mask {k}")
            else:
                self.edit.add_point(x, y, positive=mode == "positive")
        elif event.get("type") == "stroke" and mode in ("paint", "erase"):
            off = self.edit.stroke(event["points"], float(self.brush.value), erase=mode == "erase")
            if off:
                self.message.value = H.message("warning", f"{off} point(s) of the stroke were off the image "
                                               "and were ignored")
        else:
            return
        self.refresh()

    def toggle_mask(self, k: int) -> None:
        """Select or deselect SAM mask k of the view (what a click on it does)."""
        self.message.value = ""
        if self._guard(lambda: self.edit.toggle_mask(k)) is not None:
            self.refresh()

    def click(self, x: float, y: float) -> None:
        self.handle({"type": "click", "x": x, "y": y})

    def stroke(self, points) -> None:
        self.handle({"type": "stroke", "points": [list(p) for p in points]})

    def undo(self) -> None:
        if not self.edit.undo():
            self.message.value = H.message("info", "nothing to undo")
        self.refresh()

    def reset(self) -> None:
        self.edit.reset()
        self.refresh()

    # --- display --------------------------------------------------------------------------
    def refresh(self) -> None:
        image = figures.view_with_masks(self._view.rgb, self.edit.sam_masks, corrected=self.edit.mask)
        image = draw_points(draw_points(image, self.edit.positive, POSITIVE), self.edit.negative, NEGATIVE)
        self.canvas.image = figures.png_base64(image)
        self.preview = None
        if not self.edit.mask.any():
            self.preview_html.value = H.message("warning", "the mask is empty: apply is refused until it holds pixels")
            self.target_html.value = ""
            return
        p = corrections.preview(self.live, self.view, self.edit.mask)
        self.preview = p
        before = self.live.verdict(self.live.rank())
        self.preview_html.value = H.table(["", "now", "with this mask"], [
            ["|P_target|", self.live.rank().target_size, p["target_size"]],
            ["g*", before.get("best"), p["best"]],
            ["outcome", before.get("reason", "—"), p.get("reason")],
            ["failure type", H.badge(before["failure_type"]), H.badge(p["failure_type"])],
            ["mask pixels", int(corrections.current_mask(self.live.ctx, self.view).sum()), int(self.edit.mask.sum())],
        ], raw_columns=(1, 2))
        self.target_html.value = H.image_tag(figures.png_base64(figures.target_points_image(
            self._view, self.live.files.cloud().points, p["point_scores"], self.live.params.tau_s)),
            alt="P_target with this mask", width=self._view.size[1] * 2)

    def _open_viewer(self) -> None:
        if not self._viewer_enabled:
            return
        from ovgrasp_studio.notebook.tuning import make_viewer

        if self.viewer is not None:
            self.viewer.close()
        self.viewer, note = make_viewer(self.live.session, True)
        if note:
            self.message.value = note
        self.viewer_box.children = [self.viewer.widget] if self.viewer is not None else []

    # --- recording ------------------------------------------------------------------------
    def apply(self, reason: str | None = None) -> dict | None:
        """Record the mask, re-run fuse → rank → judge, reload the session, refresh everything."""
        reason = self.reason.value if reason is None else reason
        before = self.live.verdict(self.live.rank())
        details = {"ops": self.edit.ops, "positive": [list(p) for p in self.edit.positive],
                   "negative": [list(p) for p in self.edit.negative]}
        try:
            record = corrections.apply_mask(self.live.id, self.view, self.edit.mask, reason=reason, details=details,
                                            store_root=self.live.session.store.root, rerun=self._rerun)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self._reload()
        after = self.live.verdict(self.live.rank())
        self.message.value = H.message("info", f"recorded {record['annotation']}; g* {before.get('best')} → "
                                       f"{after.get('best')}, {before['failure_type']} → {after['failure_type']}")
        record["before"], record["after"] = before, after
        return record

    def revert_last(self) -> dict | None:
        try:
            record = corrections.revert_last(self.live.id, self.view, store_root=self.live.session.store.root,
                                             rerun=self._rerun)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self._reload()
        self.message.value = H.message("info", f"reverted with {record['annotation']}")
        return record

    def _reload(self) -> None:
        view = self.view
        self.live = open_live(self.live.id, self.live.session.store.root)
        self.load_view(view)
        self._open_viewer()

    def export_png(self, folder=None):
        folder = folder or self.live.session.path / "exports"
        paths = corrections.export_png(self.live.id, folder, store_root=self.live.session.store.root)
        self.message.value = H.message("info", f"wrote {len(paths)} PNG file(s) to {folder}")
        return paths

    def export_coco(self, path=None):
        path = path or self.live.session.path / "exports" / "corrections_coco.json"
        out = corrections.export_coco(self.live.id, path, store_root=self.live.session.store.root)
        self.message.value = H.message("info", f"wrote COCO annotations to {out}")
        return out

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)
