"""The mask editor: fix a view's grounding mask by hand, see what it changes, record it.

    editor = MaskEditor.open(session_id, view=2)
    editor.mode.value = "select";   editor.click(120, 88)     # toggle the SAM mask under the click
    editor.mode.value = "positive"; editor.click(60, 40)      # SAM point prompt (negative: carve)
    editor.choose(2)                                          # another of SAM's 3 candidates
    editor.mode.value = "box";      editor.drag_box(20, 30, 90, 100)   # SAM box prompt
    editor.mode.value = "paint";    editor.stroke([(10, 10), (30, 12)])   # brush (erase likewise)
    editor.not_visible()                                      # this view does not see the part
    editor.undo(); editor.redo()
    editor.apply("the handle, not the body")   # annotation → re-fuse → re-rank → re-judge → refresh

Once an edit exists, it previews Eq. (3)–(9) (|P_target|, g*, its cached outcome) without
writing. A mask that swallows the background (notebook/mask_guard.py) shows a warning and is
applied only after "keep this mask". Apply records the mask and an append-only annotation,
then re-runs the pipeline from fuse. Bad input (a click or stroke off the image, an empty
mask, a session that is running or gone) shows a message in the editor and records nothing.
"""

from __future__ import annotations

import time

import ipywidgets as W

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.notebook import corrections
from ovgrasp_studio.notebook import html as H
from ovgrasp_studio.notebook import mask_preview as P
from ovgrasp_studio.notebook.canvas import ImageCanvas
from ovgrasp_studio.notebook.editing import EditableMask
from ovgrasp_studio.pipeline.sessions import open_live
from ovgrasp_studio.pipeline.wording import verdict_words
from ovgrasp_studio.report import figures

MODES = ("select", "positive", "negative", "box", "paint", "erase")
CANVAS_MODE = {"paint": "brush", "erase": "brush", "box": "box"}     # the rest are clicks


class MaskEditor:
    def __init__(self, live, view: int = 0, *, segment=None, rerun=None, viewer: bool = False, scale: int = 2):
        self.live = live
        self._segment, self._rerun = segment, rerun
        self._viewer_enabled = viewer
        self.viewer = None
        self.preview = None
        self._refreshing = False            # refresh() sets the candidate picker: not a user's choice
        self.last_apply_ms: float | None = None
        n_views = len(live.files.views())
        self.view_select = W.Dropdown(options=[(f"view {v}", v) for v in range(n_views)], value=int(view),
                                      description="view")
        self.mode = W.ToggleButtons(options=MODES, value="select")
        self.brush = W.IntSlider(value=4, min=1, max=30, description="brush px")
        self.reason = W.Text(placeholder="why this correction (kept with it)", description="reason",
                             layout=W.Layout(width="420px"))
        self.canvas = ImageCanvas(scale=scale)
        self.candidate_pick = W.ToggleButtons(options=[], description="candidate")
        self.candidates_html = W.HTML()
        self.guard_html = W.HTML()
        self.message = W.HTML()
        self.preview_html = W.HTML()
        self.target_html = W.HTML()
        buttons = {"undo": self.undo, "redo": self.redo, "reset": self.reset,
                   "not visible in this view": self.not_visible, "keep this mask": self.keep_mask,
                   "apply": lambda: self.apply(), "revert last applied": self.revert_last,
                   "export PNG": lambda: self.export_png(), "export COCO": lambda: self.export_coco()}
        self.buttons = {}
        for name, fn in buttons.items():
            b = W.Button(description=name, layout=W.Layout(width="auto"))
            b.on_click(lambda _b, fn=fn: self._guard(fn))
            self.buttons[name] = b
        self.buttons["keep this mask"].button_style = "warning"
        self.canvas.on_event(self.handle)
        self.mode.observe(lambda c: setattr(self.canvas, "mode", CANVAS_MODE.get(c["new"], "click")), names="value")
        self.brush.observe(lambda c: setattr(self.canvas, "brush_radius", float(c["new"])), names="value")
        self.view_select.observe(lambda c: self._guard(lambda: self.load_view(c["new"])), names="value")
        self.candidate_pick.observe(self._picked, names="value")
        self.viewer_box = W.VBox()
        self.widget = W.VBox([
            W.HTML(f"<b>Mask editor</b> · session {H.esc(live.id)} · "
                   f"{H.esc(live.session.manifest['inputs'].get('instruction', ''))}"),
            W.HBox([self.view_select, self.brush]), self.mode,
            W.HBox([self.canvas, W.VBox([self.preview_html, self.target_html])]),
            self.candidates_html, self.candidate_pick, self.guard_html,
            self.reason, W.HBox(list(self.buttons.values())), self.message, self.viewer_box])
        self.widget.add_class("ovgrasp-mask-editor")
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
                                 segment=self._segment, initial_not_visible=corrections.marked_not_visible(ctx, v))
        self.refresh()

    def _guard(self, fn):
        try:
            return fn()
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None

    # --- input ----------------------------------------------------------------------------
    def handle(self, event: dict) -> None:
        """A canvas event ({"type": "click", x, y}, {"type": "stroke", points} or {"type": "box",
        x0, y0, x1, y1}) in the current mode."""
        self.message.value = ""
        self._guard(lambda: self._handle(event))

    def _handle(self, event: dict) -> None:
        mode, kind = self.mode.value, event.get("type")
        if kind == "click" and mode in ("select", "positive", "negative"):
            x, y = float(event["x"]), float(event["y"])
            if mode == "select":
                k, added = self.edit.toggle_at(x, y)
                self.message.value = H.message("info", f"{'selected' if added else 'deselected'} SAM mask {k}")
            else:
                self.edit.add_point(x, y, positive=mode == "positive")
        elif kind == "box" and mode == "box":
            self.edit.set_box(float(event["x0"]), float(event["y0"]), float(event["x1"]), float(event["y1"]))
        elif kind == "stroke" and mode in ("paint", "erase"):
            off = self.edit.stroke(event["points"], float(self.brush.value), erase=mode == "erase")
            if off:
                self.message.value = H.message("warning", f"{off} point(s) of the stroke were off the image "
                                               "and were ignored")
        else:
            return
        self.refresh()

    def _edit(self, fn) -> None:
        self.message.value = ""
        if self._guard(fn) is not None:
            self.refresh()

    def toggle_mask(self, k: int) -> None:
        """Select or deselect SAM mask k of the view (what a click on it does)."""
        self._edit(lambda: self.edit.toggle_mask(k))

    def choose(self, i: int) -> None:
        """Take SAM's candidate i (0-based) for the current click instead."""
        self._edit(lambda: self.edit.choose(i))

    def _picked(self, change) -> None:
        if not self._refreshing and change["new"] is not None and change["new"] != self.edit.choice:
            self.choose(int(change["new"]))

    def not_visible(self) -> None:
        """Mark this view as not seeing the part: fusion will leave it out."""
        self._edit(lambda: self.edit.mark_not_visible() or True)

    def keep_mask(self) -> None:
        """Keep the working mask although the background guard warned about it."""
        if self.edit.warning is None:
            self.message.value = H.message("info", "the guard has nothing against this mask")
            return
        self.edit.confirm_background()
        self.refresh()

    def click(self, x: float, y: float) -> None:
        self.handle({"type": "click", "x": x, "y": y})

    def drag_box(self, x0: float, y0: float, x1: float, y1: float) -> None:
        self.handle({"type": "box", "x0": x0, "y0": y0, "x1": x1, "y1": y1})

    def stroke(self, points) -> None:
        self.handle({"type": "stroke", "points": [list(p) for p in points]})

    def undo(self) -> None:
        if not self.edit.undo():
            self.message.value = H.message("info", "nothing to undo")
        self.refresh()

    def redo(self) -> None:
        if not self.edit.redo():
            self.message.value = H.message("info", "nothing to redo")
        self.refresh()

    def reset(self) -> None:
        self.edit.reset()
        self.refresh()

    # --- display --------------------------------------------------------------------------
    def refresh(self) -> None:
        edit = self.edit
        self.canvas.image = figures.png_base64(P.editor_image(self._view, edit))
        self.candidates_html.value = P.candidates_html(self._view, edit)
        labels = P.candidate_labels(edit) if edit.candidates is not None and len(edit.candidates) > 1 else []
        self._refreshing = True
        try:
            self.candidate_pick.options = labels
            self.candidate_pick.value = edit.choice if labels else None
        finally:
            self._refreshing = False
        self.candidate_pick.layout.display = None if labels else "none"
        warning = edit.warning
        self.guard_html.value = "" if warning is None else H.message(
            "warning" if edit.needs_confirmation else "info",
            warning + (": press 'keep this mask' to apply it anyway" if edit.needs_confirmation
                       else " (kept by you)"))
        self.buttons["keep this mask"].layout.display = None if edit.needs_confirmation else "none"
        self.preview = None
        ranking = self.live.rank()
        before = self.live.verdict(ranking)
        if not edit.changed:
            self.preview_html.value = P.now_html(self.live, before, ranking.target_size)
            self.target_html.value = ""
            return
        if not edit.not_visible and not edit.mask.any():
            self.preview_html.value = H.message("warning", "the mask is empty: apply is refused until it holds "
                                                "pixels (or mark the view 'not visible in this view')")
            self.target_html.value = ""
            return
        p = corrections.preview(self.live, self.view, edit.mask, not_visible=edit.not_visible)
        self.preview = p
        self.preview_html.value = P.before_after_html(
            self.live, before, ranking.target_size, p, int(edit.initial.sum()), int(edit.mask.sum()), edit.not_visible)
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
        """Record the edit, re-run fuse → rank → judge, reload the session, refresh everything."""
        reason = self.reason.value if reason is None else reason
        edit = self.edit
        if not edit.changed:
            self.message.value = H.message("info", "no edit to apply: the view's mask is as it was")
            return None
        if edit.needs_confirmation:
            self.message.value = H.message("error", f"{edit.warning}: nothing was recorded",
                                           "check the mask, or press 'keep this mask' to apply it anyway")
            return None
        before = self.live.verdict(self.live.rank())
        details = {"ops": edit.ops, "positive": [list(p) for p in edit.positive],
                   "negative": [list(p) for p in edit.negative]} | ({"box": list(edit.box)} if edit.box else {})
        where = dict(reason=reason, details=details, store_root=self.live.session.store.root, rerun=self._rerun)
        started = time.perf_counter()
        try:
            if edit.not_visible:
                record = corrections.mark_not_visible(self.live.id, self.view, **where)
            else:
                record = corrections.apply_mask(self.live.id, self.view, edit.mask,
                                                confirm_background=edit.warning is not None, **where)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self._reload()
        self.last_apply_ms = (time.perf_counter() - started) * 1e3
        after = self.live.verdict(self.live.rank())
        part = self.live.target_part
        self.message.value = H.message("info", f"recorded {record['annotation']} in {self.last_apply_ms:.0f} ms; "
                                       f"g* {before.get('best')} → {after.get('best')}, "
                                       f"{verdict_words(before, part)} → {verdict_words(after, part)} "
                                       f"({before['failure_type']} → {after['failure_type']})")
        record["before"], record["after"], record["apply_ms"] = before, after, self.last_apply_ms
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
        from IPython.display import HTML, display

        display(HTML(H.reload_note("the editor reopens on the mask in force; applied corrections are in the "
                                   "session's annotations")))
        display(self.widget)
