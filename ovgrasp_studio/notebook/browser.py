"""The session browser: a sample grid over the store's sessions, in the manner of FiftyOne's.

    browser = FailureBrowser.open()                          # every finished session of the store
    browser = FailureBrowser.open(session_ids, store_root)   # only these
    browser.type_filter.value = "geometric_miss"             # filters combine: type, category, part,
    browser.category_filter.value = "mug"                    #   object / instruction text, parameter set
    browser.sort_by("score_final")                           # a header click (again: the other way)
    browser.next_page()
    browser.grid.selected = [id1, id2]                       # the checkboxes (kept across pages)
    browser.edit_selected()                                  # the mask editor over the selected sessions
    browser.report_selected()                                # an HTML report of them
    browser.select(0)                                        # open the page's first row: its case below

Rows come from the store's SQLite index (session/index.py; each session's verdict per parameter
set is its manifest's index_summary, pipeline/index_summary.py), so filtering, sorting and paging
are SQL over any number of sessions. A session is opened only when its row is shown (for its
thumbnails, cached in its own folder: report/thumbnails.py) or clicked (its case page, the
report's). Parameter sets are "as run" and every named variant the sessions hold.

The browser's state (filters, sort, page, selection, the open row) is saved in
``<store>/studio/<name>.json`` at every change and restored by ``open``: after a page reload,
running the cell again brings the same browser back (the note above the widget says so).
"""

from __future__ import annotations

import base64
import json

import ipywidgets as W

from ovgrasp_studio import atomic
from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.escape import for_terminal
from ovgrasp_studio.notebook import html as H
from ovgrasp_studio.notebook.grid import SampleGrid
from ovgrasp_studio.session import SessionStore
from ovgrasp_studio.session.index import AS_RUN

ALL = "all"
FAILURES = "all failures"
TYPES = (FAILURES, ALL, "grounding_miss", "semantic_miss", "geometric_miss", "success", "unjudged")
PAGE_SIZES = (12, 24, 48)
# (key, label, sortable): the grid's columns after the checkbox and the two thumbnails
COLUMNS = (("id", "session", True), ("category", "category", True), ("part", "part", True),
           ("failure_type", "failure type", True), ("words", "g* verdict", False), ("best", "g*", True),
           ("score_final", "Score_final", True), ("score_sem", "Score_sem", True), ("score_geo", "Score_geo", True),
           ("target_size", "|P_target|", True), ("tau_s", "tau_s", True), ("w_sem", "w_sem", True),
           ("delta", "delta", True), ("r_grip", "r_grip", True))
DESCENDING_FIRST = {"created", "score_final", "score_sem", "score_geo", "target_size"}


def _cell(value):
    """A grid cell: the grid sets it as text (no markup acts), and session text is escaped so no
    bidi control or terminal escape reorders what the row shows."""
    if value is None:
        return None
    return f"{value:.3f}" if isinstance(value, float) else for_terminal(value)


def shown(names) -> list[tuple[str, str]]:
    """Dropdown options for names from sessions: the label escaped (a plain-text option, where no
    bidi control or terminal escape may act), the value the session's own text."""
    return [(for_terminal(n), n) for n in names]


def _b64(data: bytes | None) -> str:
    return base64.b64encode(data).decode("ascii") if data else ""


class FailureBrowser:
    def __init__(self, store: SessionStore, session_ids=None, *, name: str = "browser", page_size: int = 12,
                 restore: bool = True):
        self.store = store
        self.ids = None if session_ids is None else [str(getattr(s, "id", s)) for s in session_ids]
        self.name = name
        self.page = 0
        self.total = 0
        self.shown: list[dict] = []          # the rows of the current page
        self._live: dict = {}                 # sessions opened for their case page, by id
        self._quiet = True                    # no refresh while the widgets are built or restored
        index = store.index
        categories = index.distinct("category", ids=self.ids)
        parts = index.distinct("part", ids=self.ids)
        variants = [p for p in index.distinct("parameter_set", ids=self.ids) if p != AS_RUN]
        self.type_filter = W.Dropdown(options=TYPES, value=FAILURES, description="type")
        self.category_filter = W.Dropdown(options=shown([ALL, *categories]), value=ALL, description="category")
        self.part_filter = W.Dropdown(options=shown([ALL, *parts]), value=ALL, description="part")
        self.search = W.Text(placeholder="object, instruction or id contains…", description="search",
                             continuous_update=False)
        self.param_filter = W.Dropdown(options=shown([AS_RUN, *variants]), value=AS_RUN, description="parameters")
        self.sort_menu = W.Dropdown(options=[("newest", "created")] + [(label, key) for key, label, s in COLUMNS if s],
                                    value="created", description="sort by")
        self.descending = W.ToggleButton(value=True, description="descending", icon="sort-amount-desc")
        self.page_size = W.Dropdown(options=PAGE_SIZES, value=page_size if page_size in PAGE_SIZES else 12,
                                    description="per page")
        self.prev_button = W.Button(description="◀ previous", layout=W.Layout(width="auto"))
        self.next_button = W.Button(description="next ▶", layout=W.Layout(width="auto"))
        self.page_label = W.HTML()
        self.count = W.HTML()
        self.message = W.HTML()
        self.grid = SampleGrid(columns=[{"key": k, "label": label, "sortable": s} for k, label, s in COLUMNS])
        self.grid.add_class("ovgrasp-browser-grid")
        self.detail = W.HTML()
        self.editor_box = W.VBox()
        actions = {"edit masks of selected": self.edit_selected, "report selected": self.report_selected,
                   "report listed": self.write_report, "clear selection": self.clear_selection,
                   "refresh": self.refresh}
        self.buttons = {}
        for label, fn in actions.items():
            b = W.Button(description=label, layout=W.Layout(width="auto"))
            b.on_click(lambda _b, fn=fn: fn())
            self.buttons[label] = b
        self.prev_button.on_click(lambda _b: self.previous_page())
        self.next_button.on_click(lambda _b: self.next_page())
        for w in (self.type_filter, self.category_filter, self.part_filter, self.search, self.param_filter,
                  self.page_size):
            w.observe(lambda _c: self._filters_changed(), names="value")
        self.sort_menu.observe(lambda _c: self._sort_changed(), names="value")
        self.descending.observe(lambda _c: self._sort_changed(), names="value")
        self.grid.observe(lambda _c: self._save(), names="selected")
        self.grid.on_event(self.handle)
        self.widget = W.VBox([
            W.HBox([self.type_filter, self.category_filter, self.part_filter]),
            W.HBox([self.search, self.param_filter]),
            W.HBox([self.sort_menu, self.descending, self.page_size]),
            W.HBox([self.prev_button, self.page_label, self.next_button, self.count]),
            self.grid, W.HBox(list(self.buttons.values())), self.message, self.detail, self.editor_box])
        self.widget.add_class("ovgrasp-browser")
        if self.ids is not None:
            known = set(index.distinct("id", ids=self.ids))
            missing = [i for i in self.ids if i not in known]
            if missing:
                self.message.value = H.message("warning", "left out (not in the store's index): "
                                               + ", ".join(missing[:10])
                                               + (f" and {len(missing) - 10} more" if len(missing) > 10 else ""),
                                               "`ovgrasp-studio sessions list` shows the sessions")
        if restore:
            self._restore()
        self._quiet = False
        self.refresh()
        if restore and self.grid.active:
            self.open_row(self.grid.active)

    @classmethod
    def open(cls, session_ids=None, store_root=None, **kwargs):
        """The browser over ``session_ids`` (default: every session in the store's index), or an
        HTML message when the store has nothing to show."""
        store = SessionStore(store_root)
        session_ids = None if session_ids is None else list(session_ids)
        try:
            store.listing()                  # brings the index up to the folders (rebuilt if stale)
            if session_ids is not None and not session_ids:
                raise OvgraspError("no session ids given",
                                   hint="pass finished session ids, or none for the whole store")
            browser = cls(store, session_ids, **kwargs)
            if browser.total == 0 and browser._all_count() == 0:
                raise OvgraspError("none of the sessions could be opened" if session_ids is not None
                                   else f"no finished session in {store.root}",
                                   hint="pass finished session ids (`ovgrasp-studio sessions list`)")
            return browser
        except OvgraspError as exc:
            return W.HTML(H.message("error", exc.message, exc.hint))

    # --- the query ------------------------------------------------------------------------
    def _query(self) -> dict:
        where = {"kind": "pipeline", "status": "complete"}
        exclude = {}
        if self.type_filter.value == FAILURES:
            exclude["failure_type"] = "success"
        elif self.type_filter.value != ALL:
            where["failure_type"] = self.type_filter.value
        if self.category_filter.value != ALL:
            where["category"] = self.category_filter.value
        if self.part_filter.value != ALL:
            where["part"] = self.part_filter.value
        return dict(parameter_set=self.param_filter.value, where=where, exclude=exclude,
                    text=self.search.value.strip() or None, ids=self.ids)

    def _all_count(self) -> int:
        return self.store.index.browse(where={"kind": "pipeline", "status": "complete"}, ids=self.ids, limit=0)[1]

    def refresh(self) -> None:
        """Re-run the query for the current page (clamped to the last page) and redraw it."""
        size = int(self.page_size.value)
        rows, self.total = self.store.index.browse(**self._query(), sort=self.sort_menu.value,
                                                   descending=self.descending.value, limit=size,
                                                   offset=self.page * size)
        pages = max(1, -(-self.total // size))
        if self.page >= pages:
            self.page = pages - 1
            return self.refresh()
        self.shown = rows
        self.grid.sort, self.grid.descending = self.sort_menu.value, bool(self.descending.value)
        self.grid.rows = [self._row(r) for r in rows]
        self.page_label.value = f"page <b>{self.page + 1}</b> of {pages}"
        self.prev_button.disabled, self.next_button.disabled = self.page == 0, self.page >= pages - 1
        lacking = self.store.index.browse(parameter_set=self.param_filter.value, where={"kind": "pipeline",
                                          "status": "complete"}, ids=self.ids, lacking=True, limit=0)[1]
        self.count.value = (f"<b>{self.total}</b> of {self._all_count()} sessions match · "
                            f"{len(self.grid.selected)} selected"
                            + (f" · <span style='color:#9a6700'>{lacking} without a verdict at "
                               f"{H.esc(self.param_filter.value)} (finished before the index kept one, or lacking "
                               "the variant): <code>browser.index_missing()</code> fills them</span>"
                               if lacking else ""))
        if not rows:
            self.detail.value = H.message("info", "no session matches these filters")
        self._save()

    def _row(self, r: dict) -> dict:
        """One grid row; its session is opened (read-only) for its thumbnails only."""
        from ovgrasp_studio.report.thumbnails import thumbnails

        row = {"id": r["id"], "cells": {key: _cell(r.get(key)) for key, _l, _s in COLUMNS},
               "sub": for_terminal(f"{r.get('object') or '?'} · {r.get('instruction') or ''}"), "closeup": "", "view": ""}
        row["cells"]["part"] = r.get("part") or "(whole object)"
        try:
            session = self.store.open(r["id"])
            pics = thumbnails(session, r.get("best"), r.get("tau_s"))
            row["closeup"], row["view"] = _b64(pics["closeup"]), _b64(pics["view"])
        except OvgraspError as exc:
            row["sub"] = f"cannot be opened: {exc.message}"
        return row

    # --- moving around ----------------------------------------------------------------------
    def _filters_changed(self) -> None:
        if self._quiet:
            return
        self.page = 0
        self.refresh()

    def _sort_changed(self) -> None:
        self.descending.icon = "sort-amount-desc" if self.descending.value else "sort-amount-asc"
        self.descending.description = "descending" if self.descending.value else "ascending"
        if not self._quiet:
            self.page = 0
            self.refresh()

    def sort_by(self, key: str) -> None:
        """What a header click does: sort by ``key``; the same key again turns the order round."""
        self._quiet = True
        try:
            if self.sort_menu.value == key:
                self.descending.value = not self.descending.value
            else:
                self.sort_menu.value = key
                self.descending.value = key in DESCENDING_FIRST
        finally:
            self._quiet = False
        self._sort_changed()

    def next_page(self) -> None:
        self.page += 1
        self.refresh()

    def previous_page(self) -> None:
        self.page = max(0, self.page - 1)
        self.refresh()

    def handle(self, event: dict) -> None:
        """A grid event: {"type": "sort", "key"} or {"type": "open", "id"}."""
        if event.get("type") == "sort" and event.get("key") in {k for k, _l, s in COLUMNS if s}:
            self.sort_by(event["key"])
        elif event.get("type") == "open" and isinstance(event.get("id"), str):
            self.open_row(event["id"])

    def select(self, i: int) -> None:
        """Open the i-th row of the page (what clicking it does)."""
        self.open_row(self.shown[i]["id"])

    def clear_selection(self) -> None:
        self.grid.selected = []
        self.refresh()

    # --- one session ----------------------------------------------------------------------------
    def live(self, session_id: str):
        from ovgrasp_studio.pipeline.sessions import open_live

        if session_id not in self._live:
            if len(self._live) >= 8:                          # a few open sessions, not a whole store
                self._live.pop(next(iter(self._live)))
            self._live[session_id] = open_live(session_id, self.store.root)
        return self._live[session_id]

    def params_of(self, live):
        """The RankingParams of the current parameter set for one session (None: it lacks it)."""
        if self.param_filter.value == AS_RUN:
            return live.params.ranking
        variant = (live.session.manifest.get("variants") or {}).get(self.param_filter.value)
        return None if variant is None else live.ranking_params(**variant["params"])

    def case(self, session_id: str):
        from ovgrasp_studio.report.cases import Case

        live = self.live(session_id)
        params = self.params_of(live)
        if params is None:
            raise OvgraspError(f"session {session_id} has no parameter set {self.param_filter.value!r}",
                               hint="choose 'as run' or one of its variants")
        return Case.load(live, params)

    def open_row(self, session_id: str) -> None:
        """Show a session's case page below the grid: the report's, plus every candidate in rank order."""
        from ovgrasp_studio.report import build, page
        from ovgrasp_studio.report.write import html_figures

        self.grid.active = session_id
        try:
            case = self.case(session_id)
            self.detail.value = (page.case_section(0, case, html_figures(build.case_figures(case), width=200))
                                 + every_candidate_table(case))
        except OvgraspError as exc:
            self.detail.value = H.message("error", exc.message, exc.hint)
        self._save()

    # --- many sessions ----------------------------------------------------------------------------
    def selection(self) -> list[str]:
        """The selected session ids, or the open row's when nothing is selected."""
        return list(self.grid.selected) or ([self.grid.active] if self.grid.active else [])

    def edit_selected(self):
        """The mask editor over the selected sessions: a dropdown picks the session, each opens
        at the view that shows the asked part best."""
        from ovgrasp_studio.notebook.mask_editor import MaskEditor

        ids = self.selection()
        if not ids:
            self.message.value = H.message("info", "select sessions (the checkboxes) or open a row first")
            return None
        chooser = W.Dropdown(options=ids, value=ids[0], description="edit")
        holder = W.VBox()

        def show(sid):
            view = self._best_view(sid)
            editor = MaskEditor.open(sid, view, self.store.root)
            holder.children = [editor.widget if isinstance(editor, MaskEditor) else editor]
            self.editor = editor

        chooser.observe(lambda c: show(c["new"]), names="value")
        show(ids[0])
        self.editor_box.children = [W.HTML(f"<b>Mask editor</b> · {len(ids)} session(s) selected"), chooser, holder]
        return self.editor

    def _best_view(self, session_id: str) -> int:
        from ovgrasp_studio.report.build import best_view

        try:
            return best_view(self.case(session_id))[0]
        except OvgraspError:
            return 0

    def report_selected(self, path=None):
        ids = self.selection()
        if not ids:
            self.message.value = H.message("info", "nothing selected: nothing to report")
            return None
        return self._report(ids, path)

    def write_report(self, path=None, limit: int = 200):
        """An HTML report of every listed session (all pages; the first ``limit``)."""
        rows, total = self.store.index.browse(**self._query(), sort=self.sort_menu.value,
                                              descending=self.descending.value, limit=limit)
        if not rows:
            self.message.value = H.message("info", "nothing listed: nothing to report")
            return None
        out = self._report([r["id"] for r in rows], path)
        if out is not None and total > limit:
            self.message.value += H.message("warning", f"only the first {limit} of {total} listed sessions")
        return out

    def _report(self, ids: list[str], path=None):
        from ovgrasp_studio.report import write_report

        params = None
        if self.param_filter.value != AS_RUN:
            params = self.params_of(self.live(ids[0]))
        try:
            out = write_report(ids, path, store_root=self.store.root, params=params)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self.message.value = H.message("info", f"report of {len(ids)} session(s) written: {out}")
        return out

    def index_missing(self) -> list[str]:
        """Compute the index summary of listed sessions that lack one (pipeline/index_summary.refresh)."""
        from ovgrasp_studio.pipeline.index_summary import refresh

        rows, _ = self.store.index.browse(parameter_set=self.param_filter.value, where={"kind": "pipeline",
                                          "status": "complete"}, ids=self.ids, lacking=True, limit=10_000)
        done = refresh([r["id"] for r in rows], self.store.root)
        self.message.value = H.message("info", f"indexed {len(done)} of {len(rows)} session(s)")
        self.refresh()
        return done

    # --- surviving a page reload ------------------------------------------------------------------
    @property
    def state_path(self):
        return self.store.root / "studio" / f"{self.name}.json"

    def state(self) -> dict:
        return {"type": self.type_filter.value, "category": self.category_filter.value, "part": self.part_filter.value,
                "search": self.search.value, "parameters": self.param_filter.value, "sort": self.sort_menu.value,
                "descending": bool(self.descending.value), "page_size": int(self.page_size.value), "page": self.page,
                "selected": list(self.grid.selected), "active": self.grid.active}

    def _save(self) -> None:
        if self._quiet:
            return
        try:
            atomic.write_json(self.state_path, self.state(), root=self.store.root)
        except (OvgraspError, OSError):
            pass                         # a read-only store: the browser works, it is not restored

    def _restore(self) -> None:
        try:
            state = json.loads(self.state_path.read_text())
        except (OSError, ValueError):
            return
        if not isinstance(state, dict):
            return
        for key, widget in (("type", self.type_filter), ("category", self.category_filter),
                            ("part", self.part_filter), ("parameters", self.param_filter),
                            ("sort", self.sort_menu), ("page_size", self.page_size)):
            values = [o[1] if isinstance(o, tuple) else o for o in widget.options]
            if state.get(key) in values:
                widget.value = state[key]
        if isinstance(state.get("search"), str):
            self.search.value = state["search"]
        if isinstance(state.get("descending"), bool):
            self.descending.value = state["descending"]
        if isinstance(state.get("page"), int) and state["page"] >= 0:
            self.page = state["page"]
        known = set(self.store.index.distinct("id", ids=self.ids))
        self.grid.selected = [s for s in state.get("selected") or [] if isinstance(s, str) and s in known]
        if isinstance(state.get("active"), str) and state["active"] in known:
            self.grid.active = state["active"]

    def _ipython_display_(self):
        from IPython.display import HTML, display

        display(HTML(H.reload_note(f"filters, sort, page, selection and the open row come back (kept in "
                                   f"{self.state_path})")))
        display(self.widget)


def every_candidate_table(case) -> str:
    """Every candidate, ranked first (in rank order), then the discarded, with its failure type."""
    ranking = case.ranking
    order = [int(k) for k in ranking.order]
    rest = [k for k in range(len(ranking.score_sem)) if k not in set(order)]
    grounding_ok = bool(case.verdict.get("grounding", {}).get("ok"))
    rows = [[rank + 1 if rank < len(order) else "discarded", k, H.num(float(ranking.score_final[k])),
             H.num(float(ranking.score_sem[k])), H.num(float(ranking.score_geo[k])), case.live.outcome_words(k),
             H.badge(case.live.failure_type(k, grounding_ok))] for rank, k in enumerate(order + rest)]
    return ("<h3>Every candidate (rank order)</h3>"
            + H.table(["rank", "candidate", "Score_final", "Score_sem", "Score_geo", "cached outcome", "type"], rows,
                      css_class="ovgrasp-candidates", raw_columns=(6,)))
