"""Small helpers shared by the text-format readers: reading files and parsing numbers."""

from __future__ import annotations

import math
import os
from pathlib import Path

from core.errors import FormatError


def is_file(path: str | os.PathLike[str]) -> bool:
    """``Path(path).is_file()``, but a FormatError when the name itself cannot be looked up.

    ``Path.is_file`` raises (rather than answers False) for a name the system refuses, such as
    a file name over 255 bytes (ENAMETOOLONG).
    """
    try:
        return Path(path).is_file()
    except (OSError, ValueError) as e:  # ValueError: an embedded NUL in the name
        reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        raise FormatError(f"cannot read: {reason}", path=path) from None


def read_lines(path: str | os.PathLike[str]) -> list[str]:
    """All lines of a text file; a FormatError when it is missing, binary or empty.

    Text that is not UTF-8 is read as Latin-1, which maps every byte to a character.
    """
    p = Path(path)
    if not is_file(p):
        raise FormatError("file not found", path=p)
    try:
        data = p.read_bytes()
    except OSError as e:  # pragma: no cover - disk errors, permissions
        raise FormatError(f"cannot read: {e.strerror or e}", path=p) from None
    try:
        text = data.decode("utf-8", errors="strict")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    if "\x00" in text:
        raise FormatError("binary data where text was expected", path=p)
    if not text.strip():
        raise FormatError("the file is empty", path=p)
    return text.splitlines()


def parse_floats(tokens: list[str], path: str | os.PathLike[str], line: int,
                 what: str, *, finite: bool = False) -> list[float]:
    """Tokens as floats; a FormatError naming the first token that is not a number.

    Args:
        finite: also refuse ``nan``, ``inf`` and numbers too large for a float (``1e999``),
            for numbers that describe the file's structure (lengths, frame times) rather
            than channel values.
    """
    out = []
    for tok in tokens:
        try:
            v = float(tok)
        except ValueError:
            raise FormatError(f"expected a number in {what}, found {tok!r}", path=path,
                              line=line) from None
        if finite and not math.isfinite(v):
            raise FormatError(f"expected a finite number in {what}, found {tok!r}", path=path,
                              line=line)
        out.append(v)
    return out


def parse_count(tok: str, path: str | os.PathLike[str], line: int, what: str,
                most: int, why: str) -> int:
    """A count written as ASCII digits, at most ``most``; a FormatError otherwise.

    ``str.isdigit`` accepts superscripts and other scripts' digits that ``int`` refuses or
    reads differently, so only 0-9 count. ``most`` is what the file can hold, checked before
    anything is allocated from the count; ``why`` says what bounds it ("a file of 20 lines
    can hold").
    """
    if not (tok.isascii() and tok.isdigit()):
        raise FormatError(f"expected {what}, found {tok!r}", path=path, line=line)
    digits = tok.lstrip("0") or "0"
    # Compare lengths first: int() of a very long digit string is slow, then refused.
    if len(digits) > len(str(most)) or int(digits) > most:
        shown = tok if len(tok) <= 20 else tok[:20] + "..."
        raise FormatError(f"{what} {shown} is more than {why}", path=path, line=line)
    return int(digits)


def one_line(text: object, most: int = 200) -> str:
    """``text`` with its whitespace runs (newlines too) made single spaces, cut to ``most``.

    For another library's exception text inside a FormatError, which is one line.
    """
    s = " ".join(str(text).split())
    return s if len(s) <= most else s[:most - 3] + "..."


def short_list(items: list[str], most: int = 10) -> str:
    """A list for an error message, cut to its first ``most`` items so the line stays short."""
    if len(items) <= most:
        return repr(items)
    return repr(items[:most])[:-1] + f", ... ({len(items)} in all)]"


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
