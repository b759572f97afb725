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
