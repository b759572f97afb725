"""The session's Rerun recording embedded in the notebook, following the panel's choices.

The viewer gets its own recording stream (``<session>-studio``), logged from the session with
the recording package's own functions and blueprint, so it shows what ``ovgrasp-studio view``
shows. On top, the panel draws its current g* at ``/world/studio/chosen`` (inside the scene
view) and moves the ``denoise_step`` timeline; nothing is written to the session.

rerun-notebook must not fetch its JavaScript from the internet: ``RERUN_NOTEBOOK_ASSET`` is
set to ``inline`` before it is imported (facts.md) unless the user chose ``serve-local``;
``load_assets`` imports it ahead of the first viewer.

Known issue (rerun-notebook 0.41, JupyterLab, software WebGL): a viewer sometimes starts at
its minimum size on Rerun's welcome screen and never picks up its data; re-running the cell
that made it gives a working one (tests/test_browser_studio.py retries once for that).
"""

from __future__ import annotations

import os

import numpy as np

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.pipeline.files import StageFiles

CHOSEN = "/world/studio/chosen"
CHOSEN_COLOR = (40, 220, 90)
CHOSEN_RADIUS = 0.0025
DENOISE_TIMELINE = "denoise_step"


LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def is_local_asset(asset: str) -> bool:
    """``inline``, ``serve-local``, or an http(s) URL whose host (parsed, not a prefix:
    ``http://127.0.0.1.evil.example/`` and ``http://127.0.0.1@evil.example/`` are not local)
    is this machine's loopback."""
    if asset in ("inline", "serve-local"):
        return True
    from urllib.parse import urlsplit

    try:
        url = urlsplit(asset)
        host = url.hostname
        url.port                                         # a malformed port raises ValueError
    except ValueError:
        return False
    return url.scheme in ("http", "https") and host in LOCAL_HOSTS


def _import_notebook_viewer():
    asset = os.environ.setdefault("RERUN_NOTEBOOK_ASSET", "inline")
    if not is_local_asset(asset):
        raise OvgraspError(f"RERUN_NOTEBOOK_ASSET={asset!r} would load the viewer from the internet",
                           hint="unset it (the studio then uses 'inline') or set it to 'serve-local'")
    try:
        import rerun.notebook as rrn
    except Exception as exc:  # rerun-notebook missing or its assets unreadable
        raise OvgraspError(f"the embedded Rerun viewer is unavailable ({type(exc).__name__}: {exc})",
                           hint='install it with `pip install "rerun-sdk[notebook]==0.41.0"`') from None
    return rrn


def load_assets() -> str:
    """Import rerun-notebook now (it reads RERUN_NOTEBOOK_ASSET and, for ``inline``, packs its
    67 MB of JavaScript + wasm: ~13 s on 2 cores), so the first panel's cell does not wait
    for it; returns the asset mode. The notebooks call it in their first cell."""
    _import_notebook_viewer()
    return os.environ["RERUN_NOTEBOOK_ASSET"]


def ranked_order(session) -> list[int] | None:
    """The session's ranked candidates, best first (what the recording's rollout tabs follow)."""
    return StageFiles(session).ranked_order()


class StudioViewer:
    """An embedded viewer of one session; ``widget`` is what the panels place in their layout."""

    def __init__(self, session, *, width: int | str = 1000, height: int = 620):
        import rerun as rr

        from ovgrasp_studio.recording.blueprint import build_blueprint, plan_layout
        from ovgrasp_studio.recording.data import SessionData
        from ovgrasp_studio.recording.write import APPLICATION_ID, log_session

        rrn = _import_notebook_viewer()
        self.session_id = session.id
        data = SessionData(session)
        order = ranked_order(session)
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"{session.id}-studio")
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        self.viewer = rrn.Viewer(recording=self.rec, blueprint=build_blueprint(plan_layout(data, order)),
                                 width=width, height=height)
        log_session(self.rec, data, order)
        self.notes = [n.text for n in data.notes]
        self._shown: tuple | None = None
        import ipywidgets as W

        self.widget = W.VBox([self.viewer._viewer])      # what the panels place in their layout
        self.widget.add_class("ovgrasp-viewer")

    def show_choice(self, pose: np.ndarray | None, label: str = "") -> bool:
        """Draw the panel's g* (a 4×4 hand pose), or clear it when there is none.

        Returns True when something was sent (only when the choice changed)."""
        import rerun as rr

        from ovgrasp_studio.recording.wireframe import grasp_strips

        key = None if pose is None else (np.asarray(pose, np.float32).round(6).tobytes(), label)
        if key == self._shown:
            return False
        if pose is None:
            self.rec.log(CHOSEN, rr.Clear(recursive=True), static=True)
        else:
            self.rec.log(CHOSEN, rr.LineStrips3D(grasp_strips(np.asarray(pose)[None]), radii=CHOSEN_RADIUS,
                                                 colors=CHOSEN_COLOR, labels=[label, ""], show_labels=True),
                         static=True)
        self.rec.flush()
        self._shown = key
        return True

    def set_step(self, step: int) -> None:
        """Move the viewer's timeline to ``denoise_step`` = step."""
        self.viewer.set_time_ctrl(timeline=DENOISE_TIMELINE, sequence=int(step))

    def close(self) -> None:
        self.rec.disconnect()
