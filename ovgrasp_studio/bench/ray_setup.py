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
  ``CONNECT_TIMEOUT_S`` first, so an unreachable address is a clear error, not a hang, and
  Ray's own GCS requests time out after as long (read when ray is imported, so only when
  this process imports it first). ``auto`` is left to Ray (it fails at once when no cluster
  runs here).
"""

from __future__ import annotations

import os
import secrets
import socket
import subprocess
import sys
from dataclasses import dataclass, field

from ovgrasp_studio.errors import InvalidInputError, OvgraspError

CONNECT_TIMEOUT_S = 10.0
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


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    host, port = parse_address(address)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        why = "timed out" if isinstance(exc, (TimeoutError, socket.timeout)) else (exc.strerror or str(exc))
        raise OvgraspError(f"cannot reach the Ray cluster at {address} ({why} after at most {timeout:g} s)",
                           hint="check the address and that the head node is running (`ray status` there), "
                                "or use --executor local") from None


def plan(address: str | None, allow_local: bool = False, timeout: float = CONNECT_TIMEOUT_S) -> RayPlan:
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
    # something that accepts TCP but is not Ray answers no GCS request: bound Ray's own retries
    # (60 s a request by default, retried many times) so the connect fails instead of hanging
    return RayPlan(base | {"address": address}, {"RAY_gcs_server_request_timeout_seconds": str(int(timeout))})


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
