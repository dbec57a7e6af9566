"""File downloads shared by the routes: a name the browser saves under, and a file sent whole."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import quote

from fastapi.responses import Response, StreamingResponse

from app.services.store import SessionNotFound

__all__ = ["download_name", "send_file", "send_text", "CHUNK"]

CHUNK = 1 << 20
"""Bytes read from a file at a time while it is sent."""

_UNSAFE = set('/\\:*?"<>|')


def download_name(session_name: str, suffix: str) -> str:
    """``<session name><suffix>`` with what file systems refuse (``/``, ``\\``, ``:``, ...)
    replaced by ``_``: the name is the user's, and a browser would cut it at a slash."""
    clean = "".join("_" if c in _UNSAFE or not c.isprintable() else c for c in session_name)
    return (clean.strip(". ") or "session") + suffix


def _disposition(filename: str) -> str:
    # RFC 6266: a plain ASCII name as is, anything else percent-encoded in filename*.
    quoted = quote(filename, safe="")
    if quoted == filename:
        return f'attachment; filename="{filename}"'
    return f"attachment; filename*=utf-8''{quoted}"


def send_file(path: Path, filename: str, media_type: str) -> StreamingResponse:
    """``path`` as an attachment named ``filename``.

    The file is opened before the answer starts and sent from that open file: the stores
    replace files by renaming a new one into place (a vocabulary edit saves at any time),
    and a download that went by name could mix the old file's length with the new one's
    bytes, or find nothing.

    Raises:
        SessionNotFound: 404 when the file is gone.
    """
    try:
        f = open(path, "rb")  # closed by chunks() once sent
    except FileNotFoundError:
        raise SessionNotFound(f"{path.name} is gone (the session was deleted or changed); "
                              "reload the page.") from None
    size = os.fstat(f.fileno()).st_size

    def chunks() -> Iterator[bytes]:
        with f:
            left = size
            while left > 0 and (chunk := f.read(min(CHUNK, left))):
                left -= len(chunk)
                yield chunk

    return StreamingResponse(chunks(), media_type=media_type,
                             headers={"Content-Length": str(size),
                                      "Content-Disposition": _disposition(filename)})


def send_text(text: str, filename: str, media_type: str) -> Response:
    """``text`` (UTF-8) as an attachment named ``filename``."""
    return Response(text.encode("utf-8"), media_type=media_type,
                    headers={"Content-Disposition": _disposition(filename)})
