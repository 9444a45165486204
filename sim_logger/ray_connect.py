"""Joining a Ray cluster from the driver, in one line or one clear error, never a hang.

Light at import (Ray itself is imported on use), so the CLI can check its
options before any simulation code loads.
"""

from __future__ import annotations

import socket
import threading

from affordlake.errors import AffordlakeError

CONNECT_TIMEOUT_S = 60.0
PROBE_TIMEOUT_S = 5.0
INSTALL_HINT = "pip install 'affordlake[ray]'"


def import_ray():
    """The ``ray`` module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise AffordlakeError(
            f"--executor ray needs Ray, which is not installed ({INSTALL_HINT})"
        ) from None
    return ray


def probe_address(address: str, timeout: float = PROBE_TIMEOUT_S) -> None:
    """Fail in one line, in seconds, when nothing listens at HOST:PORT (ray.init would wait minutes)."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise AffordlakeError(f"--ray-address {address!r}: expected auto or HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise AffordlakeError(
            f"--ray-address {address}: no Ray cluster reachable there ({reason}); start one with"
            " `ray start --head` and pass the address it prints"
        ) from None


def connect(address: str | None, timeout: float = CONNECT_TIMEOUT_S) -> bool:
    """Join the cluster at ``address`` (None: start a local one); True if this call joined.

    A Ray session this process already has (a caller's ``ray.init``) is used
    as it is and left open.
    """
    ray = import_ray()
    if ray.is_initialized():
        return False
    options = dict(
        include_dashboard=False, log_to_driver=False, logging_level="ERROR", configure_logging=True
    )
    where = f"--ray-address {address}" if address else "a local Ray"
    if address is None:
        # In this thread: the local Ray's processes die with the thread that started them.
        try:
            ray.init(**options)
        except Exception as exc:
            raise AffordlakeError(f"{where}: {_one_line(exc)}") from None
        return True
    if address != "auto":
        probe_address(address.removeprefix("ray://"))
    box: dict[str, BaseException | bool] = {}

    def init() -> None:
        try:
            ray.init(address=address, **options)
            box["ok"] = True
        except BaseException as exc:  # handed to the caller's thread
            box["error"] = exc

    # In a thread: a cluster that accepts the connection but never answers
    # would keep ray.init waiting with no timeout of its own.
    thread = threading.Thread(target=init, name="ray-connect", daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        raise AffordlakeError(f"{where}: Ray did not connect within {timeout:.0f} s")
    error = box.get("error")
    if error is not None:
        raise AffordlakeError(f"{where}: {_one_line(error)}")
    return True


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300] or type(exc).__name__
