"""Rerun recordings written from a session (never its source of truth) and the web viewer.

    write_recording(session) -> Path      <session>/recording.rrd, rebuilt from the stage files
    record_result(result) -> result       the same after a run / resume / re-rank, quietly
    serve_viewer(session_or_rrd, ...)     the web viewer on 127.0.0.1, stopped cleanly on Ctrl-C
"""

from ovgrasp_studio.recording.viewer import ViewerServer, serve_viewer, start_viewer
from ovgrasp_studio.recording.write import record_result, write_recording

__all__ = ["ViewerServer", "record_result", "serve_viewer", "start_viewer", "write_recording"]
