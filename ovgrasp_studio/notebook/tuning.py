"""The tuning panel: drag tau_s, delta, r_grip, w_sem and watch the ranking, g*, its cached
MuJoCo outcome (one session) or GSR / SAR / H-Mean and the GSR–SAR curve (a batch) change.

    panel = SessionPanel.open("20261214-...-mug-003-ab12cd")     # or BatchPanel.open([...ids])
    panel                                                       # shows it in JupyterLab
    panel.sliders.w_sem.value = 0.8                             # the same as dragging it

Nothing is re-sampled, re-segmented or re-simulated: every move ranks from the session's
caches (pipeline.live, pipeline.whatif). Each move's wall time is kept in ``last_update_ms``.
A session that is missing, corrupt or still running shows a message in the panel instead.
"""

from __future__ import annotations

import time

import ipywidgets as W

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.notebook import html as H
from ovgrasp_studio.notebook.controls import RankingSliders
from ovgrasp_studio.notebook.denoise import DenoiseStepper
from ovgrasp_studio.pipeline.sessions import open_live, open_many
from ovgrasp_studio.pipeline.whatif import BatchEngine, BatchResult
from ovgrasp_studio.pipeline.alignment import distance_text
from ovgrasp_studio.pipeline.wording import no_steps_words, verdict_words
from ovgrasp_studio.ranking import Ranking, RankingParams

TOP_ROWS = 10


def _error_panel(exc: OvgraspError) -> W.HTML:
    return W.HTML(H.message("error", exc.message, exc.hint))


def make_viewer(session, enabled: bool):
    """(viewer or None, a message when it could not be made)."""
    if not enabled:
        return None, None
    from ovgrasp_studio.notebook.viewer import StudioViewer

    try:
        return StudioViewer(session), None
    except OvgraspError as exc:
        return None, H.message("warning", exc.message, exc.hint)


def ranking_rows(live, ranking: Ranking, top: int = TOP_ROWS) -> list[list]:
    """The ranked-grasp table: rank, candidate, scores, |C(g)|, cached outcome, failure type."""
    grounding_ok = bool(live.grounding(ranking.params.tau_s)["ok"])
    rows = []
    for r, k in enumerate(ranking.order[:top]):
        k = int(k)
        kind = live.failure_type(k, grounding_ok)
        rows.append([r + 1, k, H.num(float(ranking.score_final[k])), H.num(float(ranking.score_sem[k])),
                     H.num(float(ranking.score_geo[k])), int(ranking.contact_count[k]),
                     H.esc(live.outcome_words(k)), H.badge(kind)])
    return rows


RANKING_HEADER = ["rank", "cand.", "Score_final", "Score_sem", "Score_geo", "|C(g)|", "cached outcome", "type"]


def verdict_html(live, ranking: Ranking, verdict: dict) -> str:
    grounding = verdict.get("grounding") or {}
    items = []
    best = verdict.get("best")
    if best is None:
        items.append(("g*", "none: " + (ranking.failure or "no feasible candidate")))
    else:
        items += [("g*", f"candidate {best}"),
                  ("scores", f"final {ranking.score_final[best]:.3f} = {ranking.params.w_sem:.2f}·sem "
                             f"{ranking.score_sem[best]:.3f} + {ranking.params.w_geo:.2f}·geo "
                             f"{ranking.score_geo[best]:.3f}"),
                  ("MuJoCo outcome", verdict_words(verdict, live.target_part)
                   + (f" ({verdict['detail']})" if verdict.get("detail") else ""))]
        away = distance_text(verdict.get("contact_dist_m"), live.target_part or "part")
        if verdict.get("success") and away:
            items.append(("contacts", f"{away} ("
                          + ("both within 2 cm" if verdict.get("semantic_ok") else "not both within 2 cm") + ")"))
    items.append(("|P_target|", f"{ranking.target_size} points at tau_s = {ranking.params.tau_s:.3f}"))
    if grounding.get("ok") is not None:
        items.append(("grounding", ("on the part" if grounding["ok"] else f"miss: {grounding.get('reason')}")
                      + (f", precision {grounding['precision']:.2f}" if "precision" in grounding else "")))
    rows = [(k, H.esc(v)) for k, v in items] + [("failure type", H.badge(verdict["failure_type"]))]
    return H.definition_list(rows, raw=True)


def header_html(live) -> str:
    inputs = live.session.manifest["inputs"]
    target = live.files.target()
    return (f"<div style='font-size:14px'><b>{H.esc(inputs.get('instruction', ''))}</b><br>"
            f"<span style='color:#57606a'>session {H.esc(live.id)} · object {H.esc(inputs.get('object') or inputs.get('source'))}"
            f" · target {H.esc(target.get('object'))} / {H.esc(target.get('part') or '(whole object)')}</span></div>")


class SessionPanel:
    """Sliders over one finished session: ranking table, g*, cached outcome, viewer, steps."""

    def __init__(self, live, *, viewer: bool = True):
        self.live = live
        self.message = W.HTML()
        self.ranking_html = W.HTML()
        self.verdict_html = W.HTML()
        self.timing = W.HTML()
        self.last_update_ms: float | None = None
        self.ranking: Ranking | None = None
        self.verdict: dict | None = None
        self.sliders = RankingSliders(live.params.ranking, [live.ranking_inputs()[0].levels])
        self.viewer, note = make_viewer(live.session, viewer)
        if note:
            self.message.value = note
        traj = live.files.trajectory() if live.files.has_denoising_steps() else None
        self.stepper = DenoiseStepper(traj, self.viewer) if traj is not None else None
        # the antipodal baseline has no steps to slide over: say so where the slider would be
        self.no_steps = (W.HTML(f"<span style='color:#57606a'>{H.esc(no_steps_words(live.files.generator()))}</span>")
                         if traj is None and live.files.has_trajectory() else None)
        self.save_button = W.Button(description="Save as variant", tooltip="store this ranking as a named variant")
        self.save_button.on_click(lambda _b: self.save_variant())
        self.report_button = W.Button(description="Write report", tooltip="self-contained HTML report of this session")
        self.report_button.on_click(lambda _b: self.write_report())
        self.sliders.on_change(self.update)
        left = [W.HTML(header_html(live)), self.sliders.widget]
        if self.stepper is not None:
            left.append(self.stepper.widget)
        elif self.no_steps is not None:
            left.append(self.no_steps)
        left += [W.HBox([self.save_button, self.report_button]), self.message, self.verdict_html, self.timing]
        parts = [W.HBox([W.VBox(left), W.VBox([W.HTML("<b>Ranked grasps</b>"), self.ranking_html])])]
        if self.viewer is not None:
            parts.append(self.viewer.widget)
        self.widget = W.VBox(parts)
        self.widget.add_class("ovgrasp-session-panel")
        self.update(self.sliders.params)

    @classmethod
    def open(cls, session_id: str, store_root=None, **kwargs):
        """A SessionPanel, or an HTML message when the session cannot be opened."""
        try:
            return cls(open_live(session_id, store_root), **kwargs)
        except OvgraspError as exc:
            return _error_panel(exc)

    def update(self, params: RankingParams) -> None:
        started = time.perf_counter()
        try:
            ranking = self.live.rank(params)
            verdict = self.live.verdict(ranking)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return
        self.ranking, self.verdict = ranking, verdict
        table = (H.table(RANKING_HEADER, ranking_rows(self.live, ranking), raw_columns=(6, 7))
                 if len(ranking.order) else H.message("warning", ranking.failure or "no ranking"))
        # a geometry-only fallback says so above its table (ranking.rank_with_fallback)
        self.ranking_html.value = (H.message("warning", ranking.note) if ranking.note else "") + table
        self.verdict_html.value = verdict_html(self.live, ranking, verdict)
        if self.viewer is not None:
            best = verdict.get("best")
            pose = None if best is None else self.live.files.poses()[best]
            self.viewer.show_choice(pose, f"studio g* = candidate {best}")
        self.last_update_ms = (time.perf_counter() - started) * 1e3
        self.timing.value = f"<span style='color:#57606a;font-size:11px'>updated in {self.last_update_ms:.1f} ms</span>"

    def save_variant(self, name: str | None = None) -> dict | None:
        """Store the sliders' ranking as a named variant of the session (the original stays)."""
        from ovgrasp_studio.pipeline.run import rerank
        from ovgrasp_studio.recording import record_result

        try:
            record = rerank(self.live.id, variant=name, store_root=self.live.session.store.root,
                            **self.sliders.params.to_dict())
            record_result(record, store_root=self.live.session.store.root, progress=False)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self.message.value = H.message("info", f"saved as variant {record['variant']!r} of {self.live.id}")
        return record

    def write_report(self, path=None):
        from ovgrasp_studio.report import write_report

        try:
            out = write_report([self.live.id], path, store_root=self.live.session.store.root,
                               params=self.sliders.params)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self.message.value = H.message("info", f"report written: {out}")
        return out

    def _ipython_display_(self):
        from IPython.display import HTML, display

        display(HTML(H.reload_note()))
        display(self.widget)


def batch_rows(result: BatchResult, limit: int = 200) -> list[list]:
    rows = []
    for v in result.verdicts[:limit]:
        rows.append([v["session"], v["category"], "—" if v["best"] is None else v["best"],     # H.table escapes
                     "—" if v["best"] is None else verdict_words(v, v.get("part")),
                     H.badge(v["failure_type"])])
    return rows


def metrics_html(result: BatchResult) -> str:
    m = result.metrics
    counts = ", ".join(f"{H.esc(k)} {n}" for k, n in sorted(m.failure_types.items()))
    return (f"<div style='font-size:14px'><b>GSR {m.gsr:.1%} · SAR {m.sar:.1%} · H-Mean {m.hmean:.1%}</b>"
            f" over {m.n} sessions<br><span style='color:#57606a'>{counts}</span></div>")


def curve_html(result: BatchResult) -> str:
    points = [(p.sar, p.gsr) for p in result.curve]
    labels = [f"w_sem {p.w_sem:.2f}: GSR {p.gsr:.3f}, SAR {p.sar:.3f}, H-Mean {p.hmean:.3f}" for p in result.curve]
    return H.curve_svg(points, labels, marker=(result.metrics.sar, result.metrics.gsr),
                       title=f"GSR–SAR over w_sem (tau_s {result.params.tau_s:.3f})")


class BatchPanel:
    """Sliders over many sessions: GSR, SAR, H-Mean, the GSR–SAR curve over w_sem, per-session g*."""

    def __init__(self, sessions, problems=(), *, viewer: bool = True):
        if not sessions:
            raise OvgraspError("none of the sessions could be opened",
                               hint="; ".join(p.text() for p in problems) or "pass finished session ids")
        self.engine = BatchEngine.from_live(sessions)
        self.sessions = {s.id: s for s in sessions}
        self.problems = list(problems)
        self.message = W.HTML(H.message("warning", f"{len(self.problems)} session(s) left out: "
                                        + "; ".join(p.text() for p in self.problems)) if self.problems else "")
        self.metrics_html, self.curve_html, self.table_html, self.timing = W.HTML(), W.HTML(), W.HTML(), W.HTML()
        self.last_update_ms: float | None = None
        self.result: BatchResult | None = None
        first = sessions[0].params.ranking
        self.sliders = RankingSliders(first, [e.cache.levels for e in self.engine.engines])
        self.sliders.on_change(self.update)
        self.view_select = W.Dropdown(options=list(self.sessions), description="viewer", style={"description_width": "60px"})
        self.viewer_box = W.VBox()
        self._viewer_enabled = viewer
        self.viewer = None
        self.view_select.observe(lambda ch: self._open_viewer(ch["new"]), names="value")
        self.report_button = W.Button(description="Report failures", tooltip="HTML report of the failed sessions")
        self.report_button.on_click(lambda _b: self.write_report())
        controls = W.VBox([self.sliders.widget, self.report_button, self.message, self.metrics_html, self.timing])
        self.widget = W.VBox([W.HBox([controls, self.curve_html]),
                              W.HTML("<b>Per session</b>"), self.table_html, self.view_select, self.viewer_box])
        self.update(self.sliders.params)
        if viewer:
            self._open_viewer(self.view_select.value)

    @classmethod
    def open(cls, session_ids, store_root=None, **kwargs):
        sessions, problems = open_many(session_ids, store_root)
        try:
            return cls(sessions, problems, **kwargs)
        except OvgraspError as exc:
            return _error_panel(exc)

    def update(self, params: RankingParams) -> None:
        started = time.perf_counter()
        result = self.engine.evaluate(params)
        self.result = result
        self.metrics_html.value = metrics_html(result)
        self.curve_html.value = curve_html(result)
        self.table_html.value = H.table(["session", "category", "g*", "outcome", "type"], batch_rows(result),
                                        raw_columns=(4,))
        if self.viewer is not None:
            self._show_choice()
        self.last_update_ms = (time.perf_counter() - started) * 1e3
        self.timing.value = f"<span style='color:#57606a;font-size:11px'>updated in {self.last_update_ms:.1f} ms</span>"

    def _show_choice(self) -> None:
        v = next(v for v in self.result.verdicts if v["session"] == self.viewer.session_id)
        live = self.sessions[self.viewer.session_id]
        pose = None if v["best"] is None else live.files.poses()[v["best"]]
        self.viewer.show_choice(pose, f"studio g* = candidate {v['best']}")

    def _open_viewer(self, session_id: str) -> None:
        if not self._viewer_enabled:
            return
        if self.viewer is not None:
            self.viewer.close()
        self.viewer, note = make_viewer(self.sessions[session_id].session, True)
        if note:
            self.message.value = note
        self.viewer_box.children = [self.viewer.widget] if self.viewer is not None else []
        if self.viewer is not None and self.result is not None:
            self._show_choice()

    def failures(self) -> list[str]:
        return [v["session"] for v in self.result.verdicts if v["failure_type"] != "success"]

    def write_report(self, path=None, failures_only: bool = True):
        from ovgrasp_studio.report import write_report

        ids = self.failures() if failures_only else list(self.sessions)
        if not ids:
            self.message.value = H.message("info", "no failures at these parameters: nothing to report")
            return None
        root = next(iter(self.sessions.values())).session.store.root
        try:
            out = write_report(ids, path, store_root=root, params=self.sliders.params)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self.message.value = H.message("info", f"report of {len(ids)} case(s) written: {out}")
        return out

    def _ipython_display_(self):
        from IPython.display import HTML, display

        display(HTML(H.reload_note()))
        display(self.widget)


def tuning_panel(sessions, store_root=None, **kwargs):
    """One session id → SessionPanel; a list of ids → BatchPanel."""
    if isinstance(sessions, str):
        return SessionPanel.open(sessions, store_root, **kwargs)
    return BatchPanel.open(list(sessions), store_root, **kwargs)
