"""How `--executor ray` reaches Ray, decided before anything starts.

A local Ray's GCS, raylets and workers listen on every network interface: Ray 2.61's
``ray.init`` maps a loopback ``_node_ip_address`` to the machine's reachable address, so it
cannot be kept on 127.0.0.1. Anyone who reaches those ports runs code as the user unless the
cluster checks a token. So:

- no ``--ray-address``: refused unless the user opts in (``--ray-local``); then Ray starts with
  token authentication (``RAY_AUTH_MODE=token``) and a fresh random token of this run only,
  set in the environment its processes inherit, and it is shut down when the bench ends;
- ``--ray-address HOST:PORT`` (or ``ray://HOST:PORT``): a TCP connection must open within
  ``CONNECT_TIMEOUT_S`` first, so an unreachable address is a clear error, not a hang, and
  Ray's own GCS requests time out after as long (read when ray is imported, so only when
  this process imports it first). ``auto`` is left to Ray (it fails at once when no cluster
  runs here).
"""

from __future__ import annotations

import secrets
import socket
from dataclasses import dataclass, field

from ovgrasp_studio.errors import InvalidInputError, OvgraspError

CONNECT_TIMEOUT_S = 10.0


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
                       {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}, owns_cluster=True)
    if address.strip() != "auto":
        check_reachable(address, timeout)
    # something that accepts TCP but is not Ray answers no GCS request: bound Ray's own retries
    # (60 s a request by default, retried many times) so the connect fails instead of hanging
    return RayPlan(base | {"address": address}, {"RAY_gcs_server_request_timeout_seconds": str(int(timeout))})
