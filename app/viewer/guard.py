"""The viewer behind the same token and origin rules as the API.

Viser has no authentication of its own: whoever reaches its port can read the vocabulary
and press Undo, and a WebSocket, unlike a fetch, is not held back by the browser's
same-origin policy, so any page open in the user's browser could drive a loopback viewer.
Every HTTP request and WebSocket handshake to the viewer therefore passes :class:`ViewerGuard`
first: the ``Host`` must be one the viewer is reached at, a WebSocket's ``Origin`` must be
the viewer's own page, and with a token set the browser must present it, once as
``?token=`` (answered with a cookie and a redirect to the clean URL), then by that cookie.

Viser builds its websockets server inside its own thread, so the guard is put in front of
the ``process_request`` hook viser gives ``websockets.asyncio.server.serve``: viser's module
sees a stand-in for the ``websockets`` package whose ``serve`` wraps that hook. Only
viser's module is affected. A viewer port with no guard registered refuses everything
(fail closed) until :func:`register` names one.
"""

from __future__ import annotations

import hashlib
import hmac
import http
import threading
from typing import Any
from urllib.parse import parse_qs, urlsplit

from app.api.security import allowed_hosts, host_allowed, origin_allowed

__all__ = ["ViewerGuard", "install", "register", "unregister", "verify", "COOKIE"]

COOKIE = "p2v_viewer"
"""Cookie that carries the token's digest after the first ``?token=`` visit."""

_GUARDS: dict[int, ViewerGuard] = {}
_GUARDS_LOCK = threading.Lock()
_INSTALLED = False


def _digest(token: str) -> str:
    return hashlib.sha256(b"p2v-viewer:" + token.encode("utf-8")).hexdigest()


class ViewerGuard:
    """Decides for one viewer port: ``check(path, headers)`` gives None (let it through) or
    (status, text, extra headers).

    Args:
        host: address the viewer is bound to.
        port: its port.
        token: the API's token, or None (then only host and origin are checked).
        public_urls: other base URLs the browser reaches the viewer at.
    """

    def __init__(self, host: str, port: int, token: str | None = None,
                 public_urls: tuple[str | None, ...] = ()) -> None:
        self.allowed = allowed_hosts(host, (port,), public_urls)
        self.cookie = _digest(token) if token else None
        self.seen = 0
        """Requests checked (the viewer's self-test reads it)."""

    def check(self, path: str, headers: Any) -> tuple[int, str, dict[str, str]] | None:
        self.seen += 1
        host = headers.get("Host")
        if not host_allowed(host, self.allowed):
            return 421, f"the viewer does not answer to the host name {host!r}.\n", {}
        websocket = (headers.get("Upgrade") or "").lower() == "websocket"
        origin = headers.get("Origin")
        if websocket and origin is not None and not origin_allowed(origin, self.allowed, host):
            return 403, f"the viewer refuses connections from pages at {origin}.\n", {}
        if self.cookie is None:
            return None
        if self._cookie_ok(headers.get("Cookie") or ""):
            return None
        parts = urlsplit(path)
        given = parse_qs(parts.query).get("token", [""])[0]
        if given and hmac.compare_digest(_digest(given), self.cookie) and not websocket:
            # Trade the token in the URL for a cookie, and drop it from the address bar.
            return 303, "", {"Location": parts.path or "/",
                             "Set-Cookie": f"{COOKIE}={self.cookie}; HttpOnly; "
                                           "SameSite=Strict; Path=/"}
        return 401, ("the viewer needs the token p2v serve was given: open it from the "
                     "sessions page, or add ?token=<token> to its address.\n"), {}

    def _cookie_ok(self, header: str) -> bool:
        for part in header.split(";"):
            name, _, value = part.strip().partition("=")
            if name == COOKIE and hmac.compare_digest(value.encode("latin-1", "replace"),
                                                      self.cookie.encode()):
                return True
        return False


def register(port: int, guard: ViewerGuard) -> None:
    with _GUARDS_LOCK:
        _GUARDS[port] = guard


def unregister(port: int) -> None:
    with _GUARDS_LOCK:
        _GUARDS.pop(port, None)


def _guarded(process_request):
    def process(connection, request):
        try:
            port = connection.local_address[1]
        except (AttributeError, IndexError, TypeError):
            port = None
        with _GUARDS_LOCK:
            guard = _GUARDS.get(port)
        verdict = (503, "the viewer is starting; reload in a moment.\n", {}) \
            if guard is None else guard.check(request.path, request.headers)
        if verdict is not None:
            status, text, extra = verdict
            response = connection.respond(http.HTTPStatus(status), text)
            for k, v in extra.items():
                response.headers[k] = v
            return response
        return process_request(connection, request) if process_request else None
    return process


class _Stand:
    """A module stand-in: the given attributes replaced, everything else the real module's."""

    def __init__(self, real: Any, **overrides: Any) -> None:
        self.__dict__["_real"] = real
        self.__dict__.update(overrides)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["_real"], name)


def install() -> None:
    """Put the guard in front of every viser server started from now on (idempotent)."""
    global _INSTALLED  # noqa: PLW0603 - one flag per process, written under the lock
    with _GUARDS_LOCK:
        if _INSTALLED:
            return
        import websockets
        import websockets.asyncio.server as ws_server
        from viser.infra import _infra

        real_serve = ws_server.serve

        def serve(*args: Any, process_request=None, **kwargs: Any):
            return real_serve(*args, process_request=_guarded(process_request), **kwargs)

        server = _Stand(ws_server, serve=serve)
        _infra.websockets = _Stand(websockets, asyncio=_Stand(websockets.asyncio,
                                                                server=server))
        _INSTALLED = True


def verify(host: str, port: int, guard: ViewerGuard) -> bool:
    """Whether requests to the viewer at ``host:port`` really pass ``guard`` (a viser whose
    internals moved would serve them unchecked): one request, then the guard's count."""
    import http.client

    before = guard.seen
    conn = http.client.HTTPConnection("127.0.0.1" if host in ("0.0.0.0", "::", "") else host,
                                      port, timeout=5)
    try:
        conn.request("GET", "/")  # websockets answers GET only
        conn.getresponse().read()
    except OSError:
        return False
    finally:
        conn.close()
    return guard.seen > before
