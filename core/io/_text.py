"""Small helpers shared by the text-format readers: reading files and parsing numbers."""

from __future__ import annotations

import os
from pathlib import Path

from core.errors import FormatError


def read_lines(path: str | os.PathLike[str]) -> list[str]:
    """All lines of a text file; a FormatError when it is missing, binary or empty."""
    p = Path(path)
    if not p.is_file():
        raise FormatError("file not found", path=p)
    try:
        text = p.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        try:
            text = p.read_text(encoding="latin-1")
        except OSError as e:  # pragma: no cover - disk errors
            raise FormatError(f"cannot read: {e}", path=p) from None
    if "\x00" in text:
        raise FormatError("binary data where text was expected", path=p)
    if not text.strip():
        raise FormatError("the file is empty", path=p)
    return text.splitlines()


def parse_floats(tokens: list[str], path: str | os.PathLike[str], line: int,
                 what: str) -> list[float]:
    """Tokens as floats; a FormatError naming the first token that is not a number."""
    out = []
    for tok in tokens:
        try:
            out.append(float(tok))
        except ValueError:
            raise FormatError(f"expected a number in {what}, found {tok!r}", path=path,
                              line=line) from None
    return out


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then rename it into place."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    finally:
        if tmp.exists():
            tmp.unlink()
