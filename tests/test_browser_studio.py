"""JupyterLab in a real browser: notebook 03 runs, a slider drag re-ranks, the viewer draws.

    .venv/bin/python -m pytest tests/test_browser_studio.py -m browser -q

Needs Debian's chromium (`apt-get install chromium`); Playwright drives it (never
`playwright install`). JupyterLab is bound to 127.0.0.1 with a token and stopped in a
``finally``; the notebook runs from a temporary copy so nothing in the repository is saved
over. WebGL is SwiftShader's, so the Rerun viewer's first frame takes 25–40 s. The screenshot
goes to the test's temporary folder; with OVGRASP_UPDATE_SCREENSHOTS=1 it replaces the committed
benchmarks/results/studio_jupyterlab.png (benchmarks/results/studio.json names it), so a test run
never dirties the working tree by accident.
"""

from __future__ import annotations

import io
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from support.studio import copy_session

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
SCREENSHOT = REPO / "benchmarks" / "results" / "studio_jupyterlab.png"
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"]
NOTEBOOK = "03_tune_and_inspect_failures.ipynb"

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian chromium: apt-get install chromium")]


def wait_http(url: str, timeout: float = 90.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.5)
    raise TimeoutError(f"{url} did not answer in {timeout:.0f} s")


def start_lab(root: Path, env: dict) -> tuple[subprocess.Popen, str]:
    from ovgrasp_studio.recording.viewer import free_port

    port, token = free_port(), secrets.token_hex(16)
    settings = root / ".lab-settings" / "@jupyterlab" / "notebook-extension"
    settings.mkdir(parents=True)
    # facts.md: without windowingMode "none" the embedded viewer sometimes starts empty.
    (settings / "tracker.jupyterlab-settings").write_text(json.dumps({"windowingMode": "none"}))
    apputils = root / ".lab-settings" / "@jupyterlab" / "apputils-extension"
    apputils.mkdir(parents=True)
    (apputils / "notification.jupyterlab-settings").write_text(json.dumps({"fetchNews": "false"}))
    env = env | {"JUPYTERLAB_SETTINGS_DIR": str(root / ".lab-settings"),
                 "JUPYTERLAB_WORKSPACES_DIR": str(root / ".lab-workspaces"), "JUPYTER_RUNTIME_DIR": str(root / ".rt")}
    cmd = [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root / 'nb'}", "--ServerApp.port_retries=0",
           "--ServerApp.terminals_enabled=False", "--LabApp.extension_manager=readonly", "--LabApp.news_url=",
           "--LabApp.expose_app_in_browser=True",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
    if os.geteuid() == 0:
        cmd.append("--allow-root")
    log = open(root / "jupyterlab.log", "wb")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        wait_http(f"{base}/api/status?token={token}")
    except BaseException:
        stop(proc)
        raise RuntimeError((root / "jupyterlab.log").read_text()[-3000:]) from None
    return proc, f"{base}/lab/tree/{NOTEBOOK}?token={token}"


def stop(proc: subprocess.Popen) -> None:
    """Stop JupyterLab and its kernels (its own process group, started by us)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def scene_pixels(image: np.ndarray) -> dict[str, int]:
    """How many pixels of the recording's P_target, C(g*) and table colours the canvas shows:
    the 3D scene is drawn (not the viewer's welcome screen or an empty view)."""
    from ovgrasp_studio.recording import colors

    near = lambda rgb: int((np.abs(image - np.array(rgb)).max(axis=-1) < 30).sum())  # noqa: E731
    return {"P_target": near(colors.TARGET), "C(g*)": near(colors.CONTACTS), "table": near((200, 190, 175))}


def wait_for_scene(page, timeout_s: float = 120) -> tuple[dict, np.ndarray]:
    """Poll the panel's viewer canvas until the 3D scene shows (SwiftShader: 25-40 s)."""
    from PIL import Image

    canvas = page.locator(".ovgrasp-viewer canvas").first          # the panel's viewer
    canvas.wait_for(timeout=120_000)
    deadline, counts, pixels = time.time() + timeout_s, {}, np.zeros((1, 1, 3))
    while time.time() < deadline:
        page.wait_for_timeout(5000)
        canvas.scroll_into_view_if_needed()
        pixels = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB")).astype(int)
        counts = scene_pixels(pixels)
        if pixels.std() > 12 and min(counts.values()) > 100:
            break
    return counts, pixels


def ranking_text(page) -> str:
    return page.locator("table.ovgrasp-table").first.inner_text()


def drag_slider(page, label: str, fraction: float) -> None:
    """Drag the first slider labelled ``label`` to ``fraction`` of its track with the mouse."""
    slider = page.locator(".widget-slider", has=page.locator(".widget-label", has_text=label)).first
    track = slider.locator(".noUi-target, .slider-container").first.bounding_box()
    handle = slider.locator(".noUi-handle").first.bounding_box()
    page.mouse.move(handle["x"] + handle["width"] / 2, handle["y"] + handle["height"] / 2)
    page.mouse.down()
    page.mouse.move(track["x"] + fraction * track["width"], handle["y"] + handle["height"] / 2, steps=8)
    page.mouse.up()


def test_jupyterlab_runs_notebook_03_and_a_slider_drag_reranks(studio_store, tmp_path):
    from playwright.sync_api import sync_playwright

    shared, ids = studio_store
    store = tmp_path / "sessions"
    order = [ids["geometric"], ids["success"], ids["semantic"]]
    for sid in order:
        copy_session(shared, sid, sid, dest_root=store)
    (tmp_path / "nb").mkdir()
    shutil.copy(REPO / "notebooks" / NOTEBOOK, tmp_path / "nb" / NOTEBOOK)
    env = dict(os.environ) | {"OVGRASP_SESSIONS": str(store), "OVGRASP_STUDIO_SESSIONS": ",".join(order),
                              "RERUN_NOTEBOOK_ASSET": "inline", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc, url = start_lab(tmp_path, env)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
            try:
                page = browser.new_page(viewport={"width": 1500, "height": 1250})
                page.goto(url)
                page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=90_000)
                page.wait_for_function("window.jupyterapp && window.jupyterapp.commands.isEnabled("
                                       "'notebook:run-all-cells')", timeout=90_000)
                page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle'], "
                                       ".jp-mod-idle, .jp-KernelStatus", timeout=90_000)
                page.wait_for_timeout(3000)                     # the kernel connects
                page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")
                page.wait_for_selector("table.ovgrasp-table", timeout=240_000)        # the panel is up
                first = ranking_text(page)
                texts = {first}
                for fraction in (1.0, 0.0):                    # w_sem to its right end, then its left end
                    drag_slider(page, "w_sem", fraction)
                    page.wait_for_timeout(1500)
                    texts.add(ranking_text(page))
                assert len(texts) >= 2, "the ranking table did not change with w_sem"
                counts, pixels = wait_for_scene(page)
                if min(counts.values()) <= 100:
                    # rerun-notebook 0.41 sometimes starts a view at its minimum size on the
                    # welcome screen (notebook/viewer.py); re-running the panel's cell makes a new one.
                    page.evaluate("""() => { const nb = window.jupyterapp.shell.currentWidget.content;
                        nb.activeCellIndex = nb.widgets.findIndex(c => c.model.sharedModel.source
                            .includes('SessionPanel.open'));
                        return window.jupyterapp.commands.execute('notebook:run-cell'); }""")
                    counts, pixels = wait_for_scene(page)
                page.locator("table.ovgrasp-table").first.evaluate("e => e.scrollIntoView({block: 'start'})")
                page.wait_for_timeout(1000)
                shot = SCREENSHOT if os.environ.get("OVGRASP_UPDATE_SCREENSHOTS") == "1" else tmp_path / SCREENSHOT.name
                shot.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(shot), full_page=False)
                assert pixels.std() > 12 and min(counts.values()) > 100, f"the viewer shows no scene: {counts}"
            finally:
                browser.close()
    finally:
        stop(proc)
    log = (tmp_path / "jupyterlab.log").read_text(errors="replace")
    assert "Traceback" not in log, log[-3000:]


# --- the studio in a real browser: a slider move and a mask correction, seen in screenshots ----
IMG = REPO / "docs" / "img"
EDITOR_SCALE = 2                   # MaskEditor's default: canvas pixels per image pixel
STUDIO_NOTEBOOK = "studio_seen.ipynb"
STUDIO_CELLS = [
    "import os\nSTORE = os.environ['OVGRASP_SESSIONS']\n"
    "PANEL_SESSION, EDIT_SESSION = os.environ['OVGRASP_STUDIO_SESSIONS'].split(',')[:2]\n"
    "VIEW = int(os.environ['OVGRASP_TEST_VIEW'])",
    "from ovgrasp_studio.notebook import SessionPanel\n"
    "panel = SessionPanel.open(PANEL_SESSION, STORE, viewer=False)\npanel",
    "from ovgrasp_studio.notebook.mask_editor import MaskEditor\n"
    "editor = MaskEditor.open(EDIT_SESSION, VIEW, STORE)\neditor",
    "from ovgrasp_studio.notebook.browser import FailureBrowser\nbrowser = FailureBrowser.open(None, STORE)\n"
    "browser.type_filter.value = 'all'\nbrowser",
]


def element_png(locator) -> np.ndarray:
    from PIL import Image

    locator.scroll_into_view_if_needed()
    return np.asarray(Image.open(io.BytesIO(locator.screenshot())).convert("RGB")).astype(int)


def changed_fraction(before: np.ndarray, after: np.ndarray) -> float:
    """The share of pixels (over the area both images cover) that differ by more than 40 levels."""
    h, w = min(before.shape[0], after.shape[0]), min(before.shape[1], after.shape[1])
    return float((np.abs(before[:h, :w] - after[:h, :w]).max(axis=-1) > 40).mean())


def save_small(images: list[np.ndarray], path: Path, gap: int = 12) -> None:
    """Images side by side on white, as a 256-colour PNG (a small file to commit)."""
    from PIL import Image

    h = max(i.shape[0] for i in images)
    canvas = Image.new("RGB", (sum(i.shape[1] for i in images) + gap * (len(images) - 1), h), "white")
    x = 0
    for image in images:
        canvas.paste(Image.fromarray(image.astype(np.uint8)), (x, 0))
        x += image.shape[1] + gap
    path.parent.mkdir(parents=True, exist_ok=True)
    canvas.quantize(256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)


def click_target(store: Path, session_id: str) -> tuple[int, int, int]:
    """(view, x, y): the view that best shows the asked part, and a pixel of a SAM mask outside the
    mask in force there (on the asked part where the session knows it), far from its edges, whose
    click in 'select' mode changes the mask without tripping the background guard."""
    from scipy.ndimage import distance_transform_edt

    from ovgrasp_studio.notebook.mask_editor import MaskEditor
    from ovgrasp_studio.pipeline.sessions import open_live
    from ovgrasp_studio.report.build import best_view
    from ovgrasp_studio.report.cases import Case

    from ovgrasp_studio.report.best_view import asked_points

    case = Case.load(open_live(session_id, store))
    view = best_view(case)[0]
    editor = MaskEditor.open(session_id, view, store)
    outside = editor.edit.sam_masks & ~editor.edit.mask[None]
    depth = np.stack([distance_transform_edt(m) for m in outside]).max(axis=0)
    on_part, _what = asked_points(case.live.files, case.point_scores(), case.params.tau_s)
    index = case.views()[view].index
    seen = np.where(index >= 0, on_part[np.clip(index, 0, len(on_part) - 1)], False)
    if (seen & (depth >= 2)).any():
        depth = np.where(seen, depth, 0)          # a click on the asked part, where the session knows it
    for i in np.argsort(-depth, axis=None)[:2000:50]:       # deep inside first; one the guard lets through
        y, x = np.unravel_index(int(i), depth.shape)
        if depth[y, x] < 2:
            break
        editor.click(x + 0.5, y + 0.5)                    # what the browser's click will do, tried here
        usable = editor.edit.changed and not editor.edit.needs_confirmation
        editor.reset()
        if usable:
            return view, int(x), int(y)
    raise AssertionError("no pixel of a SAM mask outside the mask in force makes a usable edit")


def test_jupyterlab_studio_a_slider_and_a_mask_correction_show_in_screenshots(studio_store, tmp_path):
    """The studio seen, not only read: JupyterLab opens a session panel, the mask editor and the
    session browser; a w_sem drag changes the panel's pixels, one click in the editor changes the
    mask on its canvas, apply records it and the verdict panel changes; after a page reload the
    note says how to get the widgets back and re-running the cell brings the browser back as it
    was. The screenshots go to docs/img/ with OVGRASP_UPDATE_SCREENSHOTS=1
    (OVGRASP_SCREENSHOT_STORE: take the sessions from that store instead, e.g. a real run's)."""
    import nbformat
    from playwright.sync_api import sync_playwright

    shared, ids = studio_store
    store = tmp_path / "sessions"
    source = Path(os.environ.get("OVGRASP_SCREENSHOT_STORE", shared))
    if "OVGRASP_SCREENSHOT_STORE" in os.environ:
        from ovgrasp_studio.session import SessionStore

        picked = [s.id for s in SessionStore(source).list() if s.status == "complete"]
        order = [picked[0], picked[0] + "-edit"]            # the panel on the first, the editor on a copy
        for sid in picked:
            copy_session(source, sid, sid, dest_root=store)
        copy_session(source, picked[0], order[1], dest_root=store)
    else:                        # the panel and the editor each on a copy of the semantic miss
        order = [ids["semantic"], ids["semantic"] + "-edit"]
        copy_session(shared, ids["semantic"], order[0], dest_root=store)
        copy_session(shared, ids["semantic"], order[1], dest_root=store)
        for kind in ("success", "geometric"):
            copy_session(shared, ids[kind], ids[kind], dest_root=store)
    from ovgrasp_studio.pipeline.index_summary import refresh
    from ovgrasp_studio.session import SessionStore

    SessionStore(store).rebuild_index()
    refresh(order, store)
    view, x, y = click_target(store, order[1])
    (tmp_path / "nb").mkdir()
    book = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in STUDIO_CELLS])
    book.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(book, tmp_path / "nb" / STUDIO_NOTEBOOK)
    env = dict(os.environ) | {"OVGRASP_SESSIONS": str(store), "OVGRASP_STUDIO_SESSIONS": ",".join(order),
                              "OVGRASP_TEST_VIEW": str(view), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
                              "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
    proc, url = start_lab(tmp_path, env)
    url = url.replace(NOTEBOOK, STUDIO_NOTEBOOK)
    shots = {}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
            try:
                page = browser.new_page(viewport={"width": 1700, "height": 1100})
                page.goto(url)
                page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=90_000)
                page.wait_for_function("window.jupyterapp && window.jupyterapp.commands.isEnabled("
                                       "'notebook:run-all-cells')", timeout=90_000)
                page.wait_for_timeout(3000)                     # the kernel connects
                page.evaluate("() => { const shell = window.jupyterapp.shell; shell.collapseLeft(); "
                              "shell.collapseRight(); }")                # the whole width for the studio
                page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")
                page.wait_for_selector(".ovgrasp-browser .ovgrasp-grid table", timeout=240_000)

                # 1. a slider: w_sem dragged to its left end re-ranks by Q_geo alone
                panel = page.locator(".ovgrasp-session-panel").first
                first = ranking_text(page)
                shots["panel_before"] = element_png(panel)
                drag_slider(page, "w_sem", 0.0)
                page.wait_for_function("(t) => document.querySelector('table.ovgrasp-table').innerText !== t",
                                       arg=first, timeout=30_000)
                page.wait_for_timeout(800)
                shots["panel_after"] = element_png(panel)
                moved = changed_fraction(shots["panel_before"], shots["panel_after"])
                assert moved > 0.005, f"the panel looks the same after the w_sem drag ({moved:.2%} changed)"

                # 2. one mask correction: a click toggles a SAM mask, apply records it
                editor = page.locator(".ovgrasp-mask-editor").first
                canvas = editor.locator("canvas.ovgrasp-canvas").first
                canvas.scroll_into_view_if_needed()
                page.wait_for_timeout(500)
                shots["canvas_before"], shots["editor_before"] = element_png(canvas), element_png(editor)
                box = canvas.bounding_box()
                image_w, image_h = canvas.evaluate("c => [c.width, c.height]")
                scale = image_w / box["width"]
                page.mouse.click(box["x"] + (x + 0.5) * EDITOR_SCALE / scale,
                                 box["y"] + (y + 0.5) * EDITOR_SCALE / scale)
                page.wait_for_function("() => document.querySelector('.ovgrasp-mask-editor').innerText"
                                       ".includes('with this mask')", timeout=30_000)
                page.wait_for_timeout(800)
                shots["canvas_after"] = element_png(canvas)
                edited = changed_fraction(shots["canvas_before"], shots["canvas_after"])
                assert edited > 0.003, f"the canvas looks the same after the click ({edited:.2%} changed)"
                editor.locator("input[placeholder^='why this correction']").fill("seen in the browser test")
                editor.locator("button", has_text="apply").first.click()
                page.wait_for_function("() => document.querySelector('.ovgrasp-mask-editor').innerText"
                                       ".includes('recorded 0001-mask_correction.json')", timeout=120_000)
                page.wait_for_timeout(800)
                shots["editor_after"] = element_png(editor)
                applied = changed_fraction(shots["editor_before"], shots["editor_after"])
                assert applied > 0.003, f"the editor looks the same after apply ({applied:.2%} changed)"
                notes = list((store / order[1] / "annotations").glob("*mask_correction.json"))
                assert len(notes) == 1 and "seen in the browser test" in notes[0].read_text()

                # 3. the browser's grid: a header click sorts; it outlives a reload
                grid = page.locator(".ovgrasp-browser").first
                grid.locator("th", has_text="Score_final").first.click()
                page.wait_for_function("() => [...document.querySelectorAll('.ovgrasp-grid th')]"
                                       ".some(th => th.innerText.includes('Score_final ▼'))", timeout=30_000)
                page.wait_for_timeout(500)
                shots["browser"] = element_png(grid.locator(".ovgrasp-grid").first)
                assert shots["browser"].std() > 20
                page.evaluate("window.jupyterapp.commands.execute('docmanager:save')")
                page.wait_for_timeout(2000)
                page.reload()
                page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=90_000)
                page.wait_for_selector(".ovgrasp-reload-note", timeout=60_000)
                try:
                    page.wait_for_selector(".ovgrasp-grid table", timeout=20_000)
                    restored = "by JupyterLab from the kernel"
                except Exception:               # playwright's TimeoutError: run the cell again, as the note says
                    page.wait_for_function("window.jupyterapp && window.jupyterapp.commands.isEnabled("
                                           "'notebook:run-all-cells')", timeout=90_000)
                    page.evaluate("""() => { const nb = window.jupyterapp.shell.currentWidget.content;
                        nb.activeCellIndex = nb.widgets.findIndex(c => c.model.sharedModel.source
                            .includes('FailureBrowser.open'));
                        return window.jupyterapp.commands.execute('notebook:run-cell'); }""")
                    page.wait_for_selector(".ovgrasp-grid table", timeout=120_000)
                    restored = "by running the cell again"
                page.wait_for_function("() => [...document.querySelectorAll('.ovgrasp-grid th')]"
                                       ".some(th => th.innerText.includes('Score_final ▼'))", timeout=30_000)
                print(f"after a reload the browser came back {restored}, sorted as before")
            finally:
                browser.close()
    finally:
        stop(proc)
    out = IMG if os.environ.get("OVGRASP_UPDATE_SCREENSHOTS") == "1" else tmp_path / "img"
    save_small([shots["panel_before"], shots["panel_after"]], out / "studio_slider.png")
    save_small([shots["canvas_before"], shots["canvas_after"]], out / "studio_mask_click.png")
    save_small([shots["editor_after"]], out / "studio_mask_applied.png")
    save_small([shots["browser"]], out / "studio_browser.png")
    log = (tmp_path / "jupyterlab.log").read_text(errors="replace")
    assert "Traceback" not in log, log[-3000:]
