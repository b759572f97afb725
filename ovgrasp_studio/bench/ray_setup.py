"""How `--executor ray` reaches Ray, decided before anything starts.

A local Ray's GCS, raylets and workers listen on every network interface: Ray 2.61's
``ray.init`` maps a loopback ``_node_ip_address`` to the machine's reachable address, so it
cannot be kept on 127.0.0.1. Anyone who reaches those ports runs code as the user unless the
cluster checks a token. So:

- no ``--ray-address``: refused unless the user opts in (``--ray-local``); then Ray starts with
  token authentication (``RAY_AUTH_MODE=token``) and a fresh random token of this run only,
  set in the environment its processes inherit, and it is shut down when the bench ends;
- a local Ray ends with the bench however the bench ends: ``ray.shutdown()`` when it ends in
  Python, and a reaper process (``start_reaper``) for a ``kill -9``: it waits on a pipe from
  the bench and, when the pipe closes, kills every process whose environment holds this run's
  mark (``RAY_OVGRASP_RUN``; the agents Ray starts outlive a killed driver and ignore SIGTERM);
- ``--ray-address HOST:PORT`` (or ``ray://HOST:PORT``): a TCP connection must open within
  ``CONNECT_TIMEOUT_S`` first, so an unreachable address is a clear error, not a hang; and
  what answers must speak HTTP/2, as Ray's gRPC services do (``check_speaks_grpc``): a port
  that accepts and says nothing, or sends anything but an HTTP/2 SETTINGS frame, is refused
  within the same time. Past those checks ``connect`` bounds ``ray.init`` itself by
  ``INIT_TIMEOUT_S`` (Ray retries a GCS that never answers 20 times, 40 s each). ``auto`` is
  left to Ray (it fails at once when no cluster runs here); with ``RAY_USE_TLS`` set the
  services speak TLS first, so only the TCP check and the bound apply.
"""

from __future__ import annotations

import atexit
import logging
import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from ovgrasp_studio.errors import InvalidInputError, OvgraspError

CONNECT_TIMEOUT_S = 10.0
INIT_TIMEOUT_S = 60.0            # a healthy cluster connects in seconds; read at call time (tests shorten it)
# an HTTP/2 client's preface and an empty SETTINGS frame; a server's first frame must be SETTINGS (RFC 9113, 3.4)
H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes(3) + b"\x04" + bytes(5)
RUN_MARK = "RAY_OVGRASP_RUN"     # RAY_*: the one kind of variable Ray passes on to its agents (not RAY_AUTH_TOKEN)


@dataclass(frozen=True)
class RayPlan:
    init: dict                              # ray.init keyword arguments
    env: dict = field(default_factory=dict)  # set before Ray is imported, restored after shutdown
    owns_cluster: bool = False               # we start it, so we stop it


def parse_address(address: str) -> tuple[str, int]:
    """(host, port) of ``HOST:PORT``, ``[v6]:PORT`` or ``ray://HOST:PORT``."""
    text = address.strip()
    if text.startswith("ray://"):
        text = text[len("ray://"):]
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InvalidInputError(f"--ray-address {address!r} is not HOST:PORT",
                                hint="e.g. --ray-address 10.0.0.5:6379 (the head's GCS port) or ray://10.0.0.5:10001")
    return host, int(port)


def _unreachable(address: str, why: str, hint: str | None = None) -> OvgraspError:
    return OvgraspError(f"cannot reach the Ray cluster at {address} ({why})",
                        hint=hint or "check the address and that the head node is running (`ray status` there), "
                                     "or use --executor local")


def _recv_exactly(sock: socket.socket, n: int, deadline: float) -> bytes:
    data = b""
    while len(data) < n:
        sock.settimeout(max(deadline - time.monotonic(), 0.001))
        chunk = sock.recv(n - len(data))
        if not chunk:
            break
        data += chunk
    return data


def check_speaks_grpc(sock: socket.socket, address: str, timeout: float, started: float) -> None:
    """Refuse a port whose first answer to an HTTP/2 preface is not a SETTINGS frame (Ray's GCS
    and client server are gRPC, so HTTP/2): a silent listener, a web server, an SSH daemon."""
    hint = ("that port is open but is not a Ray GCS (HOST:PORT, default port 6379) or Ray client server "
            "(ray://HOST:PORT, default 10001): check the port, or use --executor local")
    deadline = started + timeout
    try:
        sock.sendall(H2_PREFACE)
        head = _recv_exactly(sock, 9, deadline)
    except (TimeoutError, socket.timeout):
        raise _unreachable(address, f"it accepts TCP but sent nothing within {timeout:g} s", hint) from None
    except (ConnectionResetError, BrokenPipeError):           # it hung up before (or while) we spoke
        head = b""
    except OSError as exc:
        raise _unreachable(address, f"it accepts TCP, then {exc.strerror or exc}", hint) from None
    if len(head) < 9:
        raise _unreachable(address, "it accepts TCP, then closed the connection without an answer", hint)
    length, kind, stream = int.from_bytes(head[:3], "big"), head[3], int.from_bytes(head[5:9], "big") & 0x7FFFFFFF
    if kind != 0x4 or stream != 0 or length % 6:
        raise _unreachable(address, f"it answers, but not in HTTP/2 as Ray's gRPC does (first bytes {head!r})", hint)


def check_reachable(address: str, timeout: float | None = None) -> None:
    """A TCP connection to ``address`` within ``timeout`` (default CONNECT_TIMEOUT_S), and, unless
    the cluster speaks TLS (RAY_USE_TLS), an HTTP/2 answer within the same time."""
    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    host, port = parse_address(address)
    started = time.monotonic()
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        why = "timed out" if isinstance(exc, (TimeoutError, socket.timeout)) else (exc.strerror or str(exc))
        raise _unreachable(address, f"{why} after at most {timeout:g} s") from None
    with sock:
        if os.environ.get("RAY_USE_TLS", "0").lower() not in ("1", "true"):
            check_speaks_grpc(sock, address, timeout, started)


def plan(address: str | None, allow_local: bool = False, timeout: float | None = None) -> RayPlan:
    base = {"include_dashboard": False, "log_to_driver": False}
    if address is None:
        if not allow_local:
            raise InvalidInputError(
                "--executor ray without --ray-address would start a local Ray whose services listen on "
                "every network interface",
                hint="pass --ray-address of a cluster you run, add --ray-local to start one here with token "
                     "authentication, or use --executor local (the same trials, no network ports)")
        return RayPlan(base | {"address": "local"},
                       {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32),
                        RUN_MARK: secrets.token_hex(8)}, owns_cluster=True)
    if address.strip() != "auto":
        check_reachable(address, timeout)
    # bound Ray's own GCS requests too (60 s each by default); connect() bounds the whole ray.init
    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    return RayPlan(base | {"address": address}, {"RAY_gcs_server_request_timeout_seconds": str(int(timeout))})


class _NoThreadWarning(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:      # connect() sets the handler Ray would have
        return "SIGTERM handler is not set" not in record.getMessage()


def _exit_on_sigterm(signum, frame):
    sys.exit(signum)


def connect(ray, plan: RayPlan, **kwargs) -> None:
    """``ray.init`` for ``plan``. A cluster we start is waited for (a loaded machine starts it
    slowly); a connection to an existing one must finish within INIT_TIMEOUT_S, so something
    that passed check_reachable but is not a working Ray is an error, not a hang. ray.init then
    runs on a helper thread (a daemon: a stuck one never holds the process open), and SIGTERM
    ends the bench through SystemExit as Ray's own handler does on the main thread."""
    kwargs = plan.init | kwargs
    if plan.owns_cluster or threading.current_thread() is not threading.main_thread():
        ray.init(**kwargs)
        return
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _exit_on_sigterm)
    outcome: dict = {}
    finished = threading.Event()

    def init() -> None:
        try:
            ray.init(**kwargs)
        except BaseException as exc:          # noqa: BLE001 - handed to the caller's thread
            outcome["error"] = exc
        finally:
            finished.set()

    quiet = _NoThreadWarning()
    worker_log = logging.getLogger("ray._private.worker")
    worker_log.addFilter(quiet)
    try:
        threading.Thread(target=init, name="ray-init", daemon=True).start()
        timeout = INIT_TIMEOUT_S
        if not finished.wait(timeout):
            # Ray's exit hook would tear down the half-made driver under the stuck thread (a C++ abort)
            atexit.unregister(ray.shutdown)
            raise OvgraspError(f"Ray did not connect to {kwargs.get('address')} within {timeout:g} s (ray.init was "
                               "still waiting for the cluster's GCS; this process stops waiting, nothing ran there)",
                               hint="the address answers, but not as a working Ray head: check it with `ray status "
                                    "--address ...` on a machine of the cluster, or use --executor local")
    finally:
        worker_log.removeFilter(quiet)
    if "error" in outcome:
        exc = outcome["error"]
        if isinstance(exc, (OvgraspError, KeyboardInterrupt, SystemExit)):
            raise exc
        # e.g. Ray's AuthenticationError: its client asks for a token before it ever waits
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise OvgraspError(f"Ray did not connect to {kwargs.get('address')}: {type(exc).__name__}: {reason}",
                           hint="check the address with `ray status --address ...` on a machine of the cluster "
                                "(and its token, if it uses token authentication), or use --executor local") from exc


_REAPER = r"""
import os, select, signal, sys, time
for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    signal.signal(s, signal.SIG_IGN)             # a Ctrl-C to the bench's group must not stop the sweep
mark = sys.argv[1].encode()                       # NAME=VALUE of this run's mark
known = {}                                        # pid -> start time (a reused pid is someone else)

def started(pid):
    with open(f"/proc/{pid}/stat", "rb") as f:
        return f.read().rsplit(b")", 1)[1].split()[19]

def scan():
    # Ray's raylet, GCS and workers inherit the mark; its agents get an environment of their
    # own, naming their raylet (RAY_RAYLET_PID), and outlive it: learnt while the bench lives
    for name in os.listdir("/proc"):
        if not name.isdigit() or int(name) in known or int(name) == os.getpid():
            continue
        try:
            with open(f"/proc/{name}/environ", "rb") as f:
                env = f.read().split(b"\0")
            if mark in env or any(e.startswith(b"RAY_RAYLET_PID=") and e[15:].isdigit() and int(e[15:]) in known
                                  for e in env):
                known[int(name)] = started(name)
        except (OSError, IndexError):
            pass

while True:
    ready, _, _ = select.select([sys.stdin], [], [], 1.0)
    scan()
    if ready and not os.read(sys.stdin.fileno(), 1 << 16):
        break                                     # the bench closed the pipe, or died
for _ in range(3):
    scan()
    for pid, when in list(known.items()):
        try:
            if started(pid) == when:
                os.kill(pid, signal.SIGKILL)
        except (OSError, IndexError):
            pass
    time.sleep(0.5)
"""


def start_reaper(mark: str) -> subprocess.Popen:
    """A process that, once the returned Popen's stdin closes (the bench finished, or died:
    the kernel closes the pipe), SIGKILLs every process whose environment has
    ``RAY_OVGRASP_RUN=mark``. Its own environment lacks the mark and the token; it runs in its
    own session (no terminal signals reach it)."""
    env = {k: v for k, v in os.environ.items() if k not in (RUN_MARK, "RAY_AUTH_TOKEN")}
    return subprocess.Popen([sys.executable, "-c", _REAPER, f"{RUN_MARK}={mark}"], stdin=subprocess.PIPE, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                            close_fds=True)


def stop_reaper(reaper: subprocess.Popen, timeout: float = 40.0) -> None:
    """Let the reaper sweep now (the bench is ending) and wait for it."""
    try:
        reaper.stdin.close()
        reaper.wait(timeout)
    except (OSError, subprocess.TimeoutExpired):
        reaper.kill()
