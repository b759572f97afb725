"""Rerun recordings written from a session (never its source of truth) and the web viewer.

    write_recording(session) -> Path      <session>/recording.rrd, rebuilt from the stage files
    serve_viewer(session_or_rrd, ...)     the web viewer on 127.0.0.1, stopped cleanly on Ctrl-C
"""

from ovgrasp_studio.recording.viewer import ViewerServer, serve_viewer, start_viewer
from ovgrasp_studio.recording.write import write_recording

__all__ = ["ViewerServer", "serve_viewer", "start_viewer", "write_recording"]
