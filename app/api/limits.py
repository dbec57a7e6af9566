"""Request bodies held to ``--max-upload`` while they stream in (a pure ASGI middleware)."""

from __future__ import annotations

from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["BodyLimit", "BodyTooLarge", "SLACK", "too_large"]

SLACK = 1 << 20
"""Bytes a request body may carry beyond the upload limit [bytes]: the multipart boundaries,
part headers and form fields around the files (the route counts the files' bytes alone)."""


def too_large(limit: int) -> str:
    """The message of a 413 for an upload over ``limit`` [bytes]."""
    return (f"the upload is larger than the limit of {limit} bytes ({limit / 2**20:.0f} MB); "
            "start the server with a larger --max-upload to accept it.")


class BodyTooLarge(HTTPException):
    """Raised to the application by ``receive`` when the body passes the limit; an
    ``HTTPException`` so that frameworks pass it on instead of calling it a bad body."""

    def __init__(self, limit: int) -> None:
        super().__init__(status_code=413, detail=too_large(limit))


class BodyLimit:
    """Answer 413 as soon as a request body passes ``limit`` (+ :data:`SLACK`) bytes.

    A declared ``Content-Length`` over the limit is refused before a byte is read. Without
    one (chunked transfer) or beyond it, the body is counted message by message as the
    application receives it: the message that passes the limit is not handed on, the
    application's ``receive`` raises :class:`BodyTooLarge`, and the client gets a 413 with
    ``Connection: close``, whatever the application answered after the cut. So no more than
    the limit is ever spooled, in memory or on disk.

    Args:
        app: the ASGI application.
        limit: largest upload [bytes], as ``--max-upload`` gives it (named by the 413).
        slack: bytes allowed beyond ``limit`` for the framing of a multipart body.
    """

    def __init__(self, app: ASGIApp, *, limit: int, slack: int = SLACK) -> None:
        self.app = app
        self.limit = limit
        self.slack = slack

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        allowed = self.limit + self.slack
        length = Headers(scope=scope).get("content-length", "")
        if length.strip().isdigit() and int(length) > allowed:
            await self._refuse(scope, receive, send)
            return
        received = 0
        over = False  # the body passed the limit
        started = False  # the application's answer reached the client
        refused = False  # our 413 went out instead

        async def counted() -> Message:
            nonlocal received, over
            if over:
                raise BodyTooLarge(self.limit)
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > allowed:
                    over = True
                    raise BodyTooLarge(self.limit)
            return message

        async def guarded(message: Message) -> None:
            nonlocal started, refused
            if over and not started:
                # The application answers the cut its own way (a 413 from BodyTooLarge, or
                # a 400 or 500 from one that wraps errors): the client gets ours, once.
                if not refused:
                    refused = True
                    await self._refuse(scope, receive, send)
                return
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted, guarded)
        except Exception:
            if not over or started:
                raise
        if over and not started and not refused:
            await self._refuse(scope, receive, send)

    async def _refuse(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = JSONResponse({"detail": too_large(self.limit)}, status_code=413,
                                headers={"Connection": "close"})
        await response(scope, receive, send)
