"""Who may talk to the server: the Host header and the origin of state-changing requests.

A token (``--token``) authenticates every API call. Without one the server trusts whoever
reaches loopback, which a browser page on another site also does: it can send a form POST
(cross-site request forgery) or, through a DNS name rebound to 127.0.0.1, read the API
(DNS rebinding). So, in every mode, the ``Host`` header must name an address the server is
reached at, and a request that changes state must come from the server's own pages
(``Sec-Fetch-Site`` and ``Origin``, which browsers set and pages cannot forge).
Non-browser clients (the CLI, curl, scripts) send neither and pass.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from urllib.parse import urlsplit

from app.config import LOOPBACK, Settings
from core.errors import ParameterError

__all__ = ["HostOriginGuard", "allowed_hosts", "host_allowed", "origin_allowed", "SAFE_METHODS"]

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
"""Methods that change nothing, so a cross-site one can do no harm (CORS keeps its answer
from the other site's script)."""

WILDCARD = ("0.0.0.0", "::", "")


def _split_host(value: str) -> tuple[str, int | None]:
    """``host[:port]`` (IPv6 in brackets) as (lower-case host, port or None)."""
    value = value.strip().lower()
    if value.startswith("["):
        host, _, rest = value[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else ""
    else:
        host, _, port = value.rpartition(":") if value.count(":") == 1 else (value, "", "")
    return host, int(port) if port.isascii() and port.isdigit() else None


def allowed_hosts(bound: str, ports: Iterable[int], public_urls: Iterable[str | None] = ()
                  ) -> frozenset[tuple[str, int | None]] | None:
    """The (host, port) pairs a ``Host`` header may name; None when any host may (bound to
    every interface, where a token is required and the machine's names are unknown)."""
    if bound in WILDCARD:
        return None
    names = {bound.lower(), *LOOPBACK}
    out = {(n, p) for n in names for p in (*ports, None)}
    for url in public_urls:
        if url:
            parts = urlsplit(url)
            try:
                port = parts.port
            except ValueError:
                raise ParameterError(f"--public-url {url!r} has a port that is not a "
                                     "number; give it as http://HOST[:PORT].") from None
            if parts.hostname:
                out.add((parts.hostname.lower(), port))
                out.add((parts.hostname.lower(), None))
    return frozenset(out)


def host_allowed(header: str | None, allowed: frozenset[tuple[str, int | None]] | None) -> bool:
    if allowed is None:
        return True
    if not header:
        return False
    return _split_host(header) in allowed


def origin_allowed(origin: str, allowed: frozenset[tuple[str, int | None]] | None,
                   host_header: str | None) -> bool:
    """An ``Origin`` (``scheme://host[:port]``) is the server's own: one of the allowed hosts,
    or, bound to every interface, the host the request was sent to."""
    try:
        parts = urlsplit(origin)
        given = parts.port
    except ValueError:  # a port that is not a number
        return False
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return False  # "null" (sandboxed frames, file: pages) and the like
    port = given or (443 if parts.scheme == "https" else 80)
    if allowed is None:
        want = _split_host(host_header or "")
        return (parts.hostname.lower(), port) == (want[0], want[1] or 80) or \
            (parts.hostname.lower(), given) == want
    return (parts.hostname.lower(), port) in allowed or \
        (parts.hostname.lower(), given) in allowed


def refusal(headers: dict[str, str], method: str,
            allowed: frozenset[tuple[str, int | None]] | None) -> tuple[int, str] | None:
    """Why a request must be refused (status, message), or None. ``headers`` lower-case."""
    host = headers.get("host")
    if not host_allowed(host, allowed):
        return 421, (f"this server does not answer to the host name {host!r}; open it at "
                     "the address p2v serve printed (or give --public-url).")
    if method in SAFE_METHODS:
        return None
    site = headers.get("sec-fetch-site")
    if site is not None and site not in ("same-origin", "none"):
        return 403, ("a request that changes data must come from p2v's own pages, not from "
                     f"another site (Sec-Fetch-Site: {site}).")
    origin = headers.get("origin")
    if origin is not None and not origin_allowed(origin, allowed, host):
        return 403, ("a request that changes data must come from p2v's own pages; the page "
                     f"at {origin} is not one of them.")
    return None


class HostOriginGuard:
    """Pure ASGI middleware applying :func:`refusal` to every HTTP request."""

    def __init__(self, app, settings: Settings) -> None:
        self.app = app
        self.allowed = allowed_hosts(settings.host, (settings.port,), (settings.public_url,))

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", ())}
        why = refusal(headers, scope.get("method", "GET"), self.allowed)
        if why is None:
            await self.app(scope, receive, send)
            return
        status, message = why
        body = json.dumps({"detail": message}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
