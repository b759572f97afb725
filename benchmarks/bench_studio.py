"""Studio speed: a tuning-panel update over one session and over 100, a 20-case report, a
mask correction applied in the mask editor, and the session browser's first page over 1000.

    .venv/bin/python benchmarks/bench_studio.py [--store DIR --sessions ID,ID,...] [--moves 200]
    .venv/bin/python benchmarks/bench_studio.py --mask-only     # only mask_apply_ms, merged into studio.json
    .venv/bin/python benchmarks/bench_studio.py --browser-only  # only browser_page_ms_1000_sessions, merged

Without --sessions, demo-size sessions (K = 100 candidates, T = 25 steps, 6 views of 256²,
4096 points, as ``ovgrasp-studio demo`` makes) are built through the pipeline's stage graph
with the model stand-ins of tests/test_recording_session.py (the trained weights are not in
the repository yet), 4 of them with different seeds, and copied to 100. A copy costs the
panel exactly what its original does, so the timing is that of 100 demo sessions.

Measured in this one process, widgets without a browser attached (setting slider.value fires
the same observers a drag does; what the browser then draws is not timed):
  panel_update_ms_single   SessionPanel: one slider move → ranking table, g*, verdict (ms)
  panel_update_ms_batch100 BatchPanel over 100 sessions: one move → GSR/SAR/H-Mean, the
                           GSR–SAR curve over w_sem, the per-session table (ms)
  report_seconds           write_report of 20 sessions (HTML + PDF, MuJoCo renders)
  mask_apply_ms            MaskEditor.apply on a copy of the first session: record the correction,
                           re-run fuse → rank → judge (run.resume), reload the editor (median of 3)
  mask_preview_ms          one edit's preview in the editor (Eq. 3–9 with the edited mask, nothing written)
  browser_page_ms_1000_sessions  FailureBrowser.open over a store of 1000 sessions, every failure type
                           listed: the index brought up to the folders, the first page's SQL query (newest
                           first), its 12 rows' thumbnails read from
                           their cache, the grid drawn (median of 3 opens; the thumbnails were made by a
                           first, cold open, timed apart as browser_page_cold_ms). The 1000 sessions are
                           hard-linked copies of the first 4 (support/studio.link_session: real folders,
                           real index rows, no pipeline run), so any page opens real sessions.
Moves cycle through the four sliders with random values; medians and p90 are reported, and
r_grip moves (which rebuild the contact indicator of every session) apart.
Writes benchmarks/results/studio.json and studio.md.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests"))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402

SCREENSHOT = RESULTS / "studio_jupyterlab.png"      # written by tests/test_browser_studio.py
TARGET_MS = 100.0
BROWSER_TARGET_MS = 1000.0


def build_store(root: Path, distinct: int, total: int) -> list[str]:
    from support.synthetic import DEMO_PARAMS, build_session

    from ovgrasp_studio.pipeline.params import PipelineParams
    from ovgrasp_studio.session import SessionStore

    bases = []
    for seed in range(distinct):
        params = PipelineParams(**(DEMO_PARAMS.to_dict() | {"seed": seed}))
        bases.append(build_session(root, params=params, variant=False))
        print(f"built {bases[-1]}", file=sys.stderr, flush=True)
    ids = list(bases)
    while len(ids) < total:
        base = bases[len(ids) % distinct]
        new = f"{base}-copy{len(ids):03d}"
        shutil.copytree(root / base, root / new, ignore=shutil.ignore_patterns(".lock", "recording.rrd"))
        manifest = json.loads((root / new / "session.json").read_text())
        manifest["id"] = new
        (root / new / "session.json").write_text(json.dumps(manifest))
        ids.append(new)
    SessionStore(root).rebuild_index()
    return ids


def moves(sliders, n: int, seed: int = 0):
    """(name, value) slider moves cycling tau_s, delta, r_grip, w_sem with random in-range values."""
    rng = np.random.default_rng(seed)
    names = ["tau_s", "delta", "r_grip", "w_sem"]
    out = []
    for i in range(n):
        s = sliders[names[i % 4]]
        steps = int(round((s.max - s.min) / s.step))
        out.append((names[i % 4], s.min + s.step * int(rng.integers(0, steps + 1))))
    return out


def time_moves(panel, n: int) -> dict:
    sliders = panel.sliders.sliders
    wall, inner, by = [], [], {k: [] for k in sliders}
    for name, value in moves(sliders, n):
        if abs(sliders[name].value - value) < 1e-12:
            continue
        started = time.perf_counter()
        sliders[name].value = value
        ms = (time.perf_counter() - started) * 1e3
        wall.append(ms)
        inner.append(panel.last_update_ms)
        by[name].append(ms)
    p90 = lambda xs: float(np.percentile(xs, 90))  # noqa: E731
    return {"median_ms": round(statistics.median(wall), 3), "p90_ms": round(p90(wall), 3),
            "max_ms": round(max(wall), 3), "update_only_median_ms": round(statistics.median(inner), 3),
            "moves": len(wall), "by_slider_median_ms": {k: round(statistics.median(v), 3) for k, v in by.items() if v},
            "by_slider_p90_ms": {k: round(p90(v), 3) for k, v in by.items() if v}}


def time_mask_apply(root: Path, sid: str, repeats: int = 3) -> dict:
    """Select view 0's largest SAM mask in the editor (timing the preview), then apply it, each
    time on a fresh copy of ``sid`` (a correction changes the session)."""
    from support.studio import copy_session

    from ovgrasp_studio.notebook.mask_editor import MaskEditor

    apply_ms, preview_ms = [], []
    for i in range(repeats):
        copy = copy_session(root, sid, f"{sid}-mask{i}")
        editor = MaskEditor.open(copy, 0, root)
        sizes = editor.edit.sam_masks.sum(axis=(1, 2))
        started = time.perf_counter()
        editor.toggle_mask(int(np.argmax(sizes)))
        preview_ms.append((time.perf_counter() - started) * 1e3)
        if editor.edit.needs_confirmation:
            editor.keep_mask()
        record = editor.apply("bench: the largest SAM mask")
        if record is None:
            raise RuntimeError(f"the bench's correction was refused: {editor.message.value}")
        apply_ms.append(record["apply_ms"])
    return {"apply_ms": [round(x, 1) for x in apply_ms], "preview_ms": [round(x, 1) for x in preview_ms],
            "median_apply_ms": round(statistics.median(apply_ms), 1),
            "median_preview_ms": round(statistics.median(preview_ms), 1)}


def time_browser(source: Path, bases: list[str], total: int = 1000, repeats: int = 3) -> dict:
    """The browser's first page over a store of ``total`` sessions (hard-linked copies of
    ``bases``, in a store of its own): cold (thumbnails made for the rows shown), then warm (read
    from each session's cache); then a page turn, cold and warm."""

    from ovgrasp_studio.pipeline.index_summary import refresh

    import ovgrasp_studio.report.render3d  # noqa: F401  (MuJoCo and the report: a notebook imported them already)
    import ovgrasp_studio.report.thumbnails  # noqa: F401

    refresh(bases, source)                       # the synthetic builds skip run's finish: give them a summary
    root = Path(tempfile.mkdtemp(prefix="bench-studio-browser-"))
    try:
        return _time_browser(root, source, bases, total, repeats)
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _time_browser(root: Path, source: Path, bases: list[str], total: int, repeats: int) -> dict:
    from support.studio import link_session

    from ovgrasp_studio.notebook.browser import FailureBrowser
    from ovgrasp_studio.session import SessionStore

    started = time.perf_counter()
    for i in range(total):
        base = bases[i % len(bases)]
        link_session(source, base, base if i < len(bases) else f"{base}-link{i:04d}", dest_root=root,
                     ignore=("recording.rrd", "thumbnails"))
    store = SessionStore(root)
    store.rebuild_index()
    built_s = time.perf_counter() - started
    n = store.index.browse(limit=0)[1]

    state = root / "studio" / "browser.json"

    def page() -> tuple[float, FailureBrowser]:
        """The browser reopened as it was left: every failure type, newest first (a full page)."""
        write_json(state, {"type": "all", "sort": "created", "descending": True, "page": 0, "page_size": 12})
        t0 = time.perf_counter()
        browser = FailureBrowser.open(None, root)
        return (time.perf_counter() - t0) * 1e3, browser

    cold_ms, browser = page()
    warm = [page()[0] for _ in range(repeats)]
    t0 = time.perf_counter()
    browser.next_page()
    turn_cold = (time.perf_counter() - t0) * 1e3
    browser.previous_page()
    t0 = time.perf_counter()
    browser.next_page()
    turn_warm = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    store.index.browse(sort="score_final", limit=12, exclude={"failure_type": "success"})
    query_ms = (time.perf_counter() - t0) * 1e3
    return {"sessions": n, "rows_per_page": len(browser.shown), "matching": browser.total,
            "first_page_warm_ms": [round(x, 1) for x in warm],
            "median_first_page_warm_ms": round(statistics.median(warm), 1),
            "first_page_cold_ms": round(cold_ms, 1), "page_turn_cold_ms": round(turn_cold, 1),
            "page_turn_warm_ms": round(turn_warm, 1), "index_query_ms": round(query_ms, 2),
            "store_built_seconds": round(built_s, 1)}


def main_browser_only(args) -> dict:
    """Only the browser's timing, merged into the studio.json already there."""
    tmp = Path(tempfile.mkdtemp(prefix="bench-studio-browser-"))
    try:
        bases = build_store(tmp, args.distinct, args.distinct)
        browse = time_browser(tmp, bases)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return merge({"browser": browse | {"machine": machine_info(), "command": command_line()}})


def merge(part: dict) -> dict:
    """``part`` (a "browser" or "mask_apply" record) and its headline keys into studio.json."""
    path = RESULTS / "studio.json"
    result = json.loads(path.read_text()) if path.exists() else {}
    result |= part | headline(part)
    write_json(path, result)
    if "panel_update_ms_single" in result:
        write_text(RESULTS / "studio.md", markdown(result))
    print(json.dumps(part, indent=1))
    return result


def headline(part: dict) -> dict:
    out = {}
    if "browser" in part:
        b = part["browser"]
        out |= {"browser_page_ms_1000_sessions": b["median_first_page_warm_ms"],
                "browser_page_cold_ms": b["first_page_cold_ms"], "browser_target_ms": BROWSER_TARGET_MS}
    if "mask_apply" in part:
        m = part["mask_apply"]
        out |= {"mask_apply_ms": m["median_apply_ms"], "mask_preview_ms": m["median_preview_ms"]}
    return out


def main_mask_only(args) -> dict:
    """Only the mask editor's timing, merged into the studio.json already there."""
    tmp = Path(tempfile.mkdtemp(prefix="bench-studio-mask-"))
    try:
        ids = [s for s in (args.sessions or "").split(",") if s]
        root = args.store if ids else tmp
        ids = ids or build_store(tmp, 1, 1)
        mask = time_mask_apply(root, ids[0])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return merge({"mask_apply": mask | {"machine": machine_info(), "command": command_line()}})


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", type=Path, help="session store of --sessions")
    ap.add_argument("--sessions", help="comma-separated finished session ids (else synthetic demo-size ones)")
    ap.add_argument("--distinct", type=int, default=4, help="synthetic sessions built before copying")
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--moves", type=int, default=200)
    ap.add_argument("--report-cases", type=int, default=20)
    ap.add_argument("--keep", action="store_true", help="keep the synthetic store")
    ap.add_argument("--mask-only", action="store_true", help="time only the mask editor's apply (merged into "
                                                             "the studio.json already there)")
    ap.add_argument("--browser-only", action="store_true", help="time only the browser's first page over 1000 "
                                                                "sessions (merged into the studio.json already there)")
    args = ap.parse_args(argv)
    if args.mask_only:
        return main_mask_only(args)
    if args.browser_only:
        return main_browser_only(args)

    from ovgrasp_studio.notebook import BatchPanel, SessionPanel
    from ovgrasp_studio.report import write_report

    tmp = None
    if args.sessions:
        root, ids = args.store, [s for s in args.sessions.split(",") if s]
        source = "given sessions"
    else:
        tmp = Path(tempfile.mkdtemp(prefix="bench-studio-"))
        root = tmp
        started = time.perf_counter()
        ids = build_store(root, args.distinct, max(args.batch, args.report_cases))
        source = (f"{args.distinct} synthetic demo-size sessions (K=100, T=25, 6 views, 4096 points; stand-ins for "
                  f"the model stages) copied to {len(ids)}; built in {time.perf_counter() - started:.0f} s")
    try:
        single = SessionPanel.open(ids[0], root, viewer=False)
        single_stats = time_moves(single, args.moves)
        k = len(single.live.rank().score_sem)
        started = time.perf_counter()
        batch = BatchPanel.open(ids[:args.batch], root, viewer=False)
        open_s = time.perf_counter() - started
        batch_stats = time_moves(batch, args.moves)
        started = time.perf_counter()
        out = write_report(ids[:args.report_cases], root / "bench-report.html", store_root=root, pdf=True)
        report_s = time.perf_counter() - started
        started = time.perf_counter()
        write_report(ids[:args.report_cases], root / "bench-report-html-only.html", store_root=root)
        report_html_s = time.perf_counter() - started
        mask = time_mask_apply(root, ids[0])
        browse = time_browser(root, ids[:args.distinct]) if tmp is not None else None
        result = {
            "panel_update_ms_single": single_stats["median_ms"],
            "panel_update_ms_single_p90": single_stats["p90_ms"],
            "panel_update_ms_batch100": batch_stats["median_ms"],
            "panel_update_ms_batch100_p90": batch_stats["p90_ms"],
            "panel_update_ms_batch100_max": batch_stats["max_ms"],
            "target_ms": TARGET_MS,
            "single": single_stats, "batch": batch_stats | {"sessions": len(batch.engine), "open_seconds": round(open_s, 2)},
            "candidates_per_session": k,
            "report_seconds": round(report_s, 2), "report_seconds_html_only": round(report_html_s, 2),
            "report_cases": args.report_cases, "report_mb": round(out.stat().st_size / 1e6, 2),
            "report_pdf_mb": round(out.with_suffix(".pdf").stat().st_size / 1e6, 2),
            "mask_apply_ms": mask["median_apply_ms"], "mask_preview_ms": mask["median_preview_ms"],
            "mask_apply": mask,
            **({"browser": browse} | headline({"browser": browse}) if browse else {}),
            "browser_screenshot": str(SCREENSHOT.relative_to(ROOT)), "browser_screenshot_exists": SCREENSHOT.exists(),
            "sessions": source, "command": command_line(), "machine": machine_info(),
        }
    finally:
        if tmp is not None and not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    write_json(RESULTS / "studio.json", result)
    write_text(RESULTS / "studio.md", markdown(result))
    print(json.dumps({k: v for k, v in result.items() if not isinstance(v, dict)}, indent=1))
    return result


def _browser_rows(r: dict) -> list[str]:
    if "browser_page_ms_1000_sessions" not in r:
        return []
    b = r["browser"]
    load = (b.get("machine") or r["machine"]).get("load_average_1m")
    return [f"| session browser: first page over {b['sessions']} sessions, thumbnails cached (load {load}) "
            f"| {r['browser_page_ms_1000_sessions']:.0f} ms | | ≤ {r['browser_target_ms']:.0f} ms |",
            f"| session browser: the same, its {b['rows_per_page']} rows' thumbnails made (first look) "
            f"| {b['first_page_cold_ms']:.0f} ms | | |",
            f"| session browser: next page, thumbnails made / cached | {b['page_turn_cold_ms']:.0f} / "
            f"{b['page_turn_warm_ms']:.0f} ms | | |"]


def _mask_rows(r: dict) -> list[str]:
    if "mask_apply_ms" not in r:
        return []
    load = (r.get("mask_apply", {}).get("machine") or r["machine"]).get("load_average_1m")
    return [f"| mask editor: one edit's preview (Eq. 3–9; load {load}) | {r['mask_preview_ms']:.0f} ms | | |",
            f"| mask editor: apply (record, re-run fuse → rank → judge, reload; load {load}) "
            f"| {r['mask_apply_ms']:.0f} ms | | |"]


def markdown(r: dict) -> str:
    m = r["machine"]
    return "\n".join([
        "# Studio speed", "",
        f"`{r['command']}` on {m['cpu']} ({m['cpu_count']} cores, load {m['load_average_1m']} at the start), "
        f"{m['date']}.", "",
        f"Sessions: {r['sessions']}.", "",
        "| what | median | p90 | target |", "|---|---|---|---|",
        f"| tuning panel update, 1 session (K = {r['candidates_per_session']}) | {r['panel_update_ms_single']:.1f} ms "
        f"| {r['panel_update_ms_single_p90']:.1f} ms | ≤ {r['target_ms']:.0f} ms |",
        f"| tuning panel update, {r['batch']['sessions']} sessions (GSR/SAR/H-Mean + GSR–SAR curve) "
        f"| {r['panel_update_ms_batch100']:.1f} ms | {r['panel_update_ms_batch100_p90']:.1f} ms | ≤ {r['target_ms']:.0f} ms |",
        f"| report, {r['report_cases']} cases, HTML + PDF | {r['report_seconds']:.1f} s | | |",
        f"| report, {r['report_cases']} cases, HTML only | {r['report_seconds_html_only']:.1f} s | | |"]
        + _mask_rows(r) + _browser_rows(r) + ["",
        "Batch update by slider (median / p90 ms): " + ", ".join(
            f"{k} {v:.1f} / {r['batch']['by_slider_p90_ms'][k]:.1f}" for k, v in r["batch"]["by_slider_median_ms"].items())
        + ". An r_grip move rebuilds every session's contact indicator (Eq. 5); tau_s, delta and r_grip moves "
          "recompute the GSR–SAR curve; a w_sem move only re-picks g* and moves the curve's marker.", "",
        f"The report is {r['report_mb']} MB of HTML (every image embedded) and {r['report_pdf_mb']} MB of PDF.", "",
        f"Browser test screenshot (JupyterLab, notebook 03, after a slider move): `{r['browser_screenshot']}`"
        + ("" if r["browser_screenshot_exists"] else " (not made yet: run the browser test)") + ".", ""])


if __name__ == "__main__":
    main()
