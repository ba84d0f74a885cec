"""``check_ray_address``: a Ray cluster address refused in seconds when nothing answers there.

``ray.init(address=...)`` takes no timeout: on an address whose GCS does not answer it retries
the connection 20 times (``RAY_NUM_REDIS_GET_RETRIES``), each attempt waiting 5 s for the
channel and 30 s for the cluster's id — ``backstroke population --ray bogus:1234`` sat there
for minutes. Before Ray is asked, the address is resolved and its port is asked to speak
HTTP/2 (the GCS and the Ray Client server are gRPC servers: their first frame is a SETTINGS
frame), each within :data:`RAY_CONNECT_TIMEOUT_S`. A TCP connect alone is not enough: a
firewall or proxy that accepts every connection and never answers passes it.
"""

from __future__ import annotations

import socket
import threading
from typing import Any

from ..errors import InputError

__all__ = ["RAY_CONNECT_TIMEOUT_S", "check_ray_address", "ray_endpoint"]

#: How long the check waits for the host to resolve, then for the port to answer (s).
RAY_CONNECT_TIMEOUT_S = 3.0

#: The Ray Client server's port when a ``ray://`` address names none.
RAY_CLIENT_PORT = 10001

#: HTTP/2's client connection preface and an empty SETTINGS frame (RFC 9113 §3.4).
_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
_SETTINGS = 4


def ray_endpoint(address: str) -> tuple[str, int] | None:
    """(host, port) of a cluster address (``host:port``, ``[v6]:port``, ``ray://host[:port]``),
    or None when it is not one of those (``ray.init`` says what is wrong with it). Raises
    :class:`InputError` for a port that is not a number in 1..65535."""
    text = address.strip()
    client = text.startswith("ray://")
    if client:
        text = text[len("ray://") :]
    text = text.split("/", 1)[0]
    if text.startswith("["):
        host, _, rest = text[1:].partition("]")
        port_text = rest[1:] if rest.startswith(":") else ""
    else:
        host, _, port_text = text.rpartition(":") if ":" in text else (text, "", "")
    if not host:
        return None
    if not port_text:
        return (host, RAY_CLIENT_PORT) if client else None
    try:
        port = int(port_text)
    except ValueError:
        raise InputError(f"Ray address {address!r}: port {port_text!r} is not a number") from None
    if not 1 <= port <= 65535:
        raise InputError(f"Ray address {address!r}: port {port} is outside 1..65535")
    return host, port


def _resolve(host: str, port: int, timeout_s: float) -> list[Any]:
    """``getaddrinfo`` for a TCP connection, given up after ``timeout_s`` (it has no timeout of
    its own; a lookup that hangs is left to finish in a daemon thread)."""
    result: list[Any] = []
    failure: list[BaseException] = []

    def lookup() -> None:
        try:
            result.extend(socket.getaddrinfo(host, port, type=socket.SOCK_STREAM))
        except OSError as e:
            failure.append(e)

    t = threading.Thread(target=lookup, name="ray-address-lookup", daemon=True)
    t.start()
    t.join(timeout_s)
    if t.is_alive():
        raise InputError(f"the host {host!r} did not resolve within {timeout_s:g} s")
    if failure:
        e = failure[0]
        reason = e.strerror if isinstance(e, socket.gaierror) and e.strerror else str(e)
        raise InputError(f"the host {host!r} does not resolve ({reason})")
    return result


def _answers_http2(family: int, addr: Any, timeout_s: float) -> str | None:
    """None when ``addr`` accepts a connection and answers HTTP/2's preface with a SETTINGS
    frame within ``timeout_s``; else why not."""
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.settimeout(timeout_s)
            s.connect(addr)
            s.sendall(_PREFACE)
            head = b""
            while len(head) < 9:
                chunk = s.recv(9 - len(head))
                if not chunk:
                    return "it closed the connection without answering as a gRPC server"
                head += chunk
    except ConnectionRefusedError:
        return "the connection was refused (nothing listens on that port)"
    except TimeoutError:
        return f"no answer within {timeout_s:g} s"
    except OSError as e:
        return e.strerror or str(e)
    if head[3] != _SETTINGS:
        return "what answers there is not a gRPC server"
    return None


def check_ray_address(
    address: str, timeout_s: float = RAY_CONNECT_TIMEOUT_S, *, given: str | None = None
) -> None:
    """Raises :class:`InputError` (one line naming ``address``, and ``given`` — what the user
    typed, e.g. ``auto`` — when that differs) unless ``address``'s host resolves and one of
    its addresses answers as a gRPC server, each within ``timeout_s``. Addresses that are not
    ``host:port`` / ``ray://…`` are left to ``ray.init``."""
    endpoint = ray_endpoint(address)
    if endpoint is None:
        return
    host, port = endpoint
    where = f"{address!r}" + (f" (found for --ray {given})" if given else "")
    try:
        infos = _resolve(host, port, timeout_s)
    except InputError as e:
        raise InputError(f"cannot connect to Ray at {where}: {e}") from None
    reasons: list[str] = []
    for family, _, _, _, addr in infos:
        why = _answers_http2(family, addr, timeout_s)
        if why is None:
            return
        if why not in reasons:
            reasons.append(why)
    raise InputError(
        f"cannot connect to Ray at {where}: {'; '.join(reasons) or 'no address'} — is the "
        "cluster's head up (ray start --head) and this its GCS address (host:6379 by default) "
        f"or its Ray Client address (ray://host:{RAY_CLIENT_PORT})?"
    )
