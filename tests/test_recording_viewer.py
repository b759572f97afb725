"""`view`: the web viewer subprocess on 127.0.0.1, its ports, its stream, and Ctrl-C."""

from __future__ import annotations

from contextlib import contextmanager

import os
import signal
import subprocess
import sys
import time
import urllib.request

import pytest
from support.synthetic import build_session

from ovgrasp_studio.errors import InvalidInputError, NotFoundError, OvgraspError
from ovgrasp_studio.recording import start_viewer, write_recording
from ovgrasp_studio.recording.viewer import _port_open, free_port, resolve_recording
from ovgrasp_studio.session import SessionStore


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("sessions")


@pytest.fixture(scope="module")
def sid(root):
    return build_session(root, stop_after="views")     # enough to draw; fast to build


@pytest.fixture(scope="module")
def rrd(root, sid):
    return write_recording(sid, store_root=root)


def listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp{,6}) listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                if state == "0A" and int(local.split(":")[1], 16) == port:
                    out.append(local.split(":")[0])
    return out


def test_serves_on_loopback_only_and_stops(rrd):
    with start_viewer(rrd) as server:
        assert server.url.startswith(f"http://127.0.0.1:{server.web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A")
        for port in (server.web_port, server.grpc_port):
            assert listening(port) == ["0100007F"], f"port {port} must listen on 127.0.0.1 alone"
        html = urllib.request.urlopen(f"http://127.0.0.1:{server.web_port}/", timeout=10).read().decode()
        assert "<html" in html.lower() and "rerun" in html.lower()
    assert not server.running()
    assert not _port_open(server.web_port) and not _port_open(server.grpc_port)


def test_a_session_id_gets_its_recording_built_and_rebuilt_when_stale(root, sid):
    path = SessionStore(root).path_of(sid) / "recording.rrd"
    path.unlink(missing_ok=True)
    assert resolve_recording(sid, root) == path and path.exists()
    first = path.stat().st_mtime_ns
    assert resolve_recording(sid, root) == path and path.stat().st_mtime_ns == first     # fresh: kept
    time.sleep(0.01)
    os.utime(path.parent / "session.json")                                               # the session moved on
    resolve_recording(sid, root)
    assert path.stat().st_mtime_ns > first


def test_bad_input_gets_a_clear_error(tmp_path, rrd, root):
    with pytest.raises(NotFoundError, match="no recording"):
        start_viewer(tmp_path / "missing.rrd")
    with pytest.raises(NotFoundError, match="no session"):
        start_viewer("no-such-session", store_root=root)
    port = free_port()
    with pytest.raises(InvalidInputError, match="must differ"):
        start_viewer(rrd, port=port, web_port=port)
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        with pytest.raises(OvgraspError, match="already in use"):
            start_viewer(rrd, web_port=busy.getsockname()[1])


@contextmanager
def served(rrd):
    """`view` of ``rrd`` in a child process: (the process, its web port, its gRPC port), killed after."""
    code = ("from ovgrasp_studio.recording import serve_viewer; import sys; "
            f"serve_viewer({str(rrd)!r}, out=lambda s: print(s, flush=True))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        lines = [proc.stdout.readline() for _ in range(2)]
        url = lines[1].strip()
        yield (proc, int(url.split("127.0.0.1:")[1].split("/")[0]),
               int(url.split("127.0.0.1%3A")[1].split("%2F")[0]))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_ctrl_c_stops_the_viewer(rrd):
    with served(rrd) as (proc, web_port, _grpc_port):
        assert _port_open(web_port)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        assert not _port_open(web_port)


@pytest.mark.slow
def test_the_served_stream_renders_in_a_headless_viewer(root, tmp_path_factory):
    """What a browser would get: connect a headless native viewer to the served gRPC stream."""
    from support.synthetic import assert_screenshot_shows_scene

    full = build_session(root, variant=False)
    with start_viewer(full, store_root=root) as server:
        out = tmp_path_factory.mktemp("screenshots") / "served.png"
        assert_screenshot_shows_scene(f"rerun+http://127.0.0.1:{server.grpc_port}/proxy", out)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_stop_the_viewer_too(rrd, sig):
    """A closed terminal or a `kill` of `view` leaves no rerun server listening (issue #19)."""
    with served(rrd) as (proc, web_port, grpc_port):
        assert _port_open(web_port) and _port_open(grpc_port)
        proc.send_signal(sig)
        assert proc.wait(timeout=20) == 0
        assert not _port_open(web_port) and not _port_open(grpc_port)
        assert listening(web_port) == [] and listening(grpc_port) == []
