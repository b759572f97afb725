"""Studio speed: a tuning-panel update over one session and over 100, a 20-case report, and a
mask correction applied in the mask editor.

    .venv/bin/python benchmarks/bench_studio.py [--store DIR --sessions ID,ID,...] [--moves 200]
    .venv/bin/python benchmarks/bench_studio.py --mask-only     # only mask_apply_ms, merged into studio.json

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
    path = RESULTS / "studio.json"
    result = json.loads(path.read_text()) if path.exists() else {}
    result |= {"mask_apply_ms": mask["median_apply_ms"], "mask_preview_ms": mask["median_preview_ms"],
               "mask_apply": mask | {"machine": machine_info(), "command": command_line()}}
    write_json(path, result)
    if "panel_update_ms_single" in result:
        write_text(RESULTS / "studio.md", markdown(result))
    print(json.dumps(mask, indent=1))
    return result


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
    args = ap.parse_args(argv)
    if args.mask_only:
        return main_mask_only(args)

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
        + _mask_rows(r) + ["",
        "Batch update by slider (median / p90 ms): " + ", ".join(
            f"{k} {v:.1f} / {r['batch']['by_slider_p90_ms'][k]:.1f}" for k, v in r["batch"]["by_slider_median_ms"].items())
        + ". An r_grip move rebuilds every session's contact indicator (Eq. 5); tau_s, delta and r_grip moves "
          "recompute the GSR–SAR curve; a w_sem move only re-picks g* and moves the curve's marker.", "",
        f"The report is {r['report_mb']} MB of HTML (every image embedded) and {r['report_pdf_mb']} MB of PDF.", "",
        f"Browser test screenshot (JupyterLab, notebook 03, after a slider move): `{r['browser_screenshot']}`"
        + ("" if r["browser_screenshot_exists"] else " (not made yet: run the browser test)") + ".", ""])


if __name__ == "__main__":
    main()
