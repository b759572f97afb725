"""The failure browser: every session's g* (or every candidate) with its automatic failure
type, filtered by type, category and parameter set; the selected case shows its views and
SAM masks, P_target, top grasps rendered in 3D, rollouts and outcome (the report's page).

    browser = FailureBrowser.open(session_ids)
    browser.type_filter.value = "geometric_miss"      # what the dropdown does
    browser.select(0)                                  # show the first matching case

Parameter sets are "as run" (each session's own parameters) and every named variant the
sessions hold (``ovgrasp-studio rerank --variant``, or the tuning panel's "Save as variant").
"""

from __future__ import annotations

from dataclasses import dataclass

import ipywidgets as W

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.escape import for_terminal
from ovgrasp_studio.notebook import html as H
from ovgrasp_studio.pipeline.sessions import open_many
from ovgrasp_studio.pipeline.wording import verdict_words
from ovgrasp_studio.ranking import RankingParams

AS_RUN = "as run"
ALL = "all"
FAILURES = "all failures"
LEVELS = ("g* per session", "every candidate")


@dataclass(frozen=True)
class Entry:
    """One row of the browser: a session's g*, or one candidate, judged at a parameter set."""

    session: str
    category: str
    failure_type: str
    candidate: int | None      # g* (or the candidate); None when nothing was chosen
    rank: int | None           # 1-based rank at these parameters; None when discarded
    reason: str                # the outcome in the studio's words (pipeline/wording.py)

    def label(self) -> str:
        what = "no g*" if self.candidate is None else f"cand. {self.candidate}" + (
            f" (rank {self.rank})" if self.rank else " (discarded)")
        t = for_terminal                        # a list entry is plain text: no bidi control may reorder it
        return f"{t(self.failure_type):15s} {t(self.category):10s} {t(self.session)}  {what}: {t(self.reason)}"


def parameter_sets(sessions) -> list[str]:
    names = sorted({name for s in sessions for name in (s.session.manifest.get("variants") or {})})
    return [AS_RUN] + names


def params_for(live, parameter_set: str) -> RankingParams | None:
    """The RankingParams of a parameter set for one session (None: the session lacks it)."""
    if parameter_set == AS_RUN:
        return live.params.ranking
    variant = (live.session.manifest.get("variants") or {}).get(parameter_set)
    return None if variant is None else live.ranking_params(**variant["params"])


def _category(live) -> str:
    inputs = live.session.manifest["inputs"]
    return str(inputs.get("category") or inputs.get("source") or "?")


def entries_for(live, params: RankingParams, every_candidate: bool = False) -> list[Entry]:
    ranking = live.rank(params)
    verdict = live.verdict(ranking)
    category = _category(live)
    if not every_candidate:
        best = verdict.get("best")
        return [Entry(live.id, category, verdict["failure_type"], best, 1 if best is not None else None,
                      verdict_words(verdict, live.target_part))]
    grounding_ok = bool(live.grounding(params.tau_s)["ok"])
    rank_of = {int(k): r + 1 for r, k in enumerate(ranking.order)}
    return [Entry(live.id, category, live.failure_type(k, grounding_ok), k, rank_of.get(k), live.outcome_words(k))
            for k in range(len(ranking.score_sem))]


def filter_entries(entries: list[Entry], failure_type: str = FAILURES, category: str = ALL) -> list[Entry]:
    keep = []
    for e in entries:
        if failure_type == FAILURES and e.failure_type == "success":
            continue
        if failure_type not in (FAILURES, ALL) and e.failure_type != failure_type:
            continue
        if category != ALL and e.category != category:
            continue
        keep.append(e)
    return keep


class FailureBrowser:
    def __init__(self, sessions, problems=(), *, max_list: int = 500):
        if not sessions:
            raise OvgraspError("none of the sessions could be opened",
                               hint="; ".join(p.text() for p in problems) or "pass finished session ids")
        self.sessions = {s.id: s for s in sessions}
        self.problems = list(problems)
        self.max_list = max_list
        types = [FAILURES, ALL, "grounding_miss", "semantic_miss", "geometric_miss", "success", "unjudged"]
        self.type_filter = W.Dropdown(options=types, value=FAILURES, description="type")
        shown = lambda names: [(for_terminal(n), n) for n in names]  # noqa: E731 - session text, shown escaped
        self.category_filter = W.Dropdown(options=shown([ALL] + sorted({_category(s) for s in sessions})), value=ALL,
                                          description="category")
        self.param_filter = W.Dropdown(options=shown(parameter_sets(sessions)), value=AS_RUN, description="parameters")
        self.level = W.ToggleButtons(options=LEVELS, value=LEVELS[0])
        self.listing = W.Select(options=[], rows=10, layout=W.Layout(width="100%"))
        self.listing.add_class("ovgrasp-listing")
        self.count = W.HTML()
        self.message = W.HTML(H.message("warning", "left out: " + "; ".join(p.text() for p in self.problems))
                              if self.problems else "")
        self.detail = W.HTML()
        self.report_button = W.Button(description="Report these", tooltip="HTML report of the listed cases")
        self.report_button.on_click(lambda _b: self.write_report())
        self.entries: list[Entry] = []
        self.shown: list[Entry] = []
        for w in (self.type_filter, self.category_filter, self.param_filter, self.level):
            w.observe(lambda _c: self.refresh(), names="value")
        self.listing.observe(lambda c: self._show(c["new"]), names="value")
        self.widget = W.VBox([W.HBox([self.type_filter, self.category_filter, self.param_filter]),
                              W.HBox([self.level, self.report_button]), self.message, self.count, self.listing,
                              self.detail])
        self.refresh()

    @classmethod
    def open(cls, session_ids, store_root=None, **kwargs):
        sessions, problems = open_many(session_ids, store_root)
        try:
            return cls(sessions, problems, **kwargs)
        except OvgraspError as exc:
            return W.HTML(H.message("error", exc.message, exc.hint))

    def _entries(self) -> list[Entry]:
        out = []
        every = self.level.value == LEVELS[1]
        for live in self.sessions.values():
            params = params_for(live, self.param_filter.value)
            if params is not None:
                out += entries_for(live, params, every)
        return out

    def refresh(self) -> None:
        self.entries = self._entries()
        self.shown = filter_entries(self.entries, self.type_filter.value, self.category_filter.value)
        lacking = sum(1 for s in self.sessions.values() if params_for(s, self.param_filter.value) is None)
        self.count.value = (f"<b>{len(self.shown)}</b> of {len(self.entries)} "
                            f"{'candidates' if self.level.value == LEVELS[1] else 'sessions'} match"
                            + (f" · {lacking} session(s) lack parameter set {H.esc(self.param_filter.value)}"
                               if lacking else ""))
        self.listing.options = [(e.label(), i) for i, e in enumerate(self.shown[:self.max_list])]
        self.listing.value = None
        self.detail.value = "" if self.shown else H.message("info", "no case matches these filters")

    def select(self, i: int) -> None:
        """Show the i-th listed case (what clicking it in the list does)."""
        self.listing.value = i

    def case(self, entry: Entry):
        from ovgrasp_studio.report.cases import Case

        live = self.sessions[entry.session]
        case = Case.load(live, params_for(live, self.param_filter.value))
        if self.level.value == LEVELS[1] and entry.candidate is not None:
            case.top = [entry.candidate]
        return case

    def _show(self, i) -> None:
        if i is None:
            return
        from ovgrasp_studio.report import build, page
        from ovgrasp_studio.report.write import html_figures

        try:
            case = self.case(self.shown[i])
            self.detail.value = page.case_section(i, case, html_figures(build.case_figures(case), width=200))
        except OvgraspError as exc:
            self.detail.value = H.message("error", exc.message, exc.hint)

    def write_report(self, path=None):
        from ovgrasp_studio.report import write_report

        ids = list(dict.fromkeys(e.session for e in self.shown))
        if not ids:
            self.message.value = H.message("info", "nothing listed: nothing to report")
            return None
        live = self.sessions[ids[0]]
        params = None if self.param_filter.value == AS_RUN else params_for(live, self.param_filter.value)
        try:
            out = write_report(ids, path, store_root=live.session.store.root, params=params)
        except OvgraspError as exc:
            self.message.value = H.message("error", exc.message, exc.hint)
            return None
        self.message.value = H.message("info", f"report of {len(ids)} session(s) written: {out}")
        return out

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)
