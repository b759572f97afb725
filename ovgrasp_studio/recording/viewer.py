"""`ovgrasp-studio view`: serve a session's recording in Rerun's web viewer on 127.0.0.1.

The viewer runs as a `rerun --web-viewer` subprocess bound to 127.0.0.1 (never 0.0.0.0) on
two free ports: one serves the viewer's HTML/wasm, the other the gRPC stream of the .rrd.
It is started in its own process group, so Ctrl-C reaches us first and we stop it by pid;
SIGTERM and SIGHUP (a closed terminal, `kill`) are turned into the same orderly stop, so no
viewer is ever left listening after `view` ends.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from ovgrasp_studio.errors import InvalidInputError, NotFoundError, OvgraspError
from ovgrasp_studio.session import SessionStore

HOST = "127.0.0.1"
STARTUP_TIMEOUT_S = 30.0


def free_port(host: str = HOST) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _port_open(port: int, host: str = HOST) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def rerun_command() -> list[str]:
    """The rerun binary itself. The `rerun` on PATH is a Python wrapper that runs the binary
    as its child, so stopping the wrapper would orphan the viewer; rerun-sdk ships the
    binary in the rerun_cli package (RERUN_CLI_PATH overrides, as the wrapper allows)."""
    if os.environ.get("RERUN_CLI_PATH"):
        return [os.environ["RERUN_CLI_PATH"]]
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.exists():
            return [str(binary)]
    except ImportError:
        pass
    found = shutil.which("rerun")
    if not found:
        raise NotFoundError("the rerun command is not installed", hint="pip install rerun-sdk (see requirements.txt)")
    return [found]


def viewer_url(web_port: int, grpc_port: int, host: str = HOST) -> str:
    return f"http://{host}:{web_port}/?url=" + quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")


def resolve_recording(session_or_rrd, store_root=None, rebuild: bool | None = None) -> Path:
    """A .rrd path as given, or a session's recording (written first when missing or stale)."""
    candidate = Path(str(session_or_rrd))
    if candidate.suffix == ".rrd":
        if not candidate.is_file():
            raise NotFoundError(f"no recording at {candidate}", hint="pass a session id to build its recording")
        return candidate.resolve()
    from ovgrasp_studio.recording.write import RECORDING_NAME, write_recording

    with SessionStore(store_root).open(str(session_or_rrd)) as session:
        rrd = session.path / RECORDING_NAME
        stale = not rrd.exists() or rrd.stat().st_mtime < (session.path / "session.json").stat().st_mtime
        if rebuild or (rebuild is None and stale):
            write_recording(session)
        return rrd


@dataclass
class ViewerServer:
    """A running web viewer; stop() ends it (also on `with` exit)."""

    process: subprocess.Popen
    url: str
    web_port: int
    grpc_port: int
    recording: Path

    def running(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout: float = 5.0) -> None:
        """End the viewer and anything it started: its process group (it leads the group we
        started it in), SIGTERM first, SIGKILL if it lingers. Once it has exited, nothing is sent."""
        if self.process.poll() is None:
            self._signal(signal.SIGTERM)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGKILL)
                self.process.wait(timeout)

    def _signal(self, sig: int) -> None:
        try:
            os.killpg(self.process.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def __enter__(self) -> "ViewerServer":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def start_viewer(session_or_rrd, *, port: int | None = None, web_port: int | None = None, store_root=None,
                 log_path: str | os.PathLike | None = None, timeout: float = STARTUP_TIMEOUT_S) -> ViewerServer:
    """Start the web viewer on 127.0.0.1 and wait until it answers. ``port``: gRPC, ``web_port``: HTTP."""
    for flag, value in (("--port", port), ("--web-port", web_port)):     # checked before anything is written
        if value is not None and not 0 <= value <= 65535:
            raise InvalidInputError(f"{flag} {value} is not a TCP port (1-65535)", hint="omit it for a free one")
    rrd = resolve_recording(session_or_rrd, store_root)
    grpc_port = port or free_port()
    web_port = web_port or free_port()
    if grpc_port == web_port:
        raise InvalidInputError(f"the gRPC and web ports must differ (both {grpc_port})")
    for p in (grpc_port, web_port):
        if _port_open(p):
            raise OvgraspError(f"port {p} on {HOST} is already in use", hint="pick another with --port / --web-port")
    cmd = rerun_command() + ["--web-viewer", "--bind", HOST, "--web-viewer-port", str(web_port),
                             "--port", str(grpc_port), str(rrd)]
    log = open(log_path, "ab") if log_path else subprocess.DEVNULL
    env = dict(os.environ, BROWSER="true")     # no browser to pop up on a server; we print the URL
    try:
        process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                                   start_new_session=True)
    finally:
        if log_path:
            log.close()
    server = ViewerServer(process, viewer_url(web_port, grpc_port), web_port, grpc_port, rrd)
    deadline = time.monotonic() + timeout
    try:
        while not (_port_open(web_port) and _port_open(grpc_port)):
            if process.poll() is not None:
                raise OvgraspError(f"the Rerun web viewer exited at start (status {process.returncode})",
                                   hint=f"run it by hand to see why: {' '.join(cmd)}")
            if time.monotonic() > deadline:
                raise OvgraspError(f"the Rerun web viewer did not answer on {HOST}:{web_port} within {timeout:.0f} s")
            time.sleep(0.1)
    except BaseException:          # an error, Ctrl-C or a stop signal while it starts: it must not outlive us
        server.stop()
        raise
    return server


class StopSignal(BaseException):
    """SIGTERM or SIGHUP arrived: stop as on Ctrl-C."""


def _raise_stop(signum, frame):
    raise StopSignal(signum)


@contextmanager
def stop_on_signals(signals=(signal.SIGTERM, signal.SIGHUP)):
    """Within the block, the given signals raise StopSignal (so `finally` clauses run) instead of
    killing the process outright; the previous handlers are restored after. Signals can only be
    caught on the main thread; elsewhere the block runs unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_stop) for s in signals}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def serve_viewer(session_or_rrd, *, port: int | None = None, web_port: int | None = None, store_root=None,
                 out=print) -> str:
    """Serve until Ctrl-C, SIGTERM or SIGHUP (or the viewer exits); prints and returns the URL."""
    with stop_on_signals():
        try:
            server = start_viewer(session_or_rrd, port=port, web_port=web_port, store_root=store_root)
        except (KeyboardInterrupt, StopSignal):
            raise KeyboardInterrupt from None       # stopped while starting: start_viewer ended it
        try:
            from ovgrasp_studio.escape import for_terminal      # the path may hold any character

            out(f"Rerun web viewer for {for_terminal(server.recording)}\n  {server.url}\n(Ctrl-C stops it)")
            while server.running():
                time.sleep(0.5)
        except (KeyboardInterrupt, StopSignal):
            pass
        finally:
            server.stop()
    return server.url
