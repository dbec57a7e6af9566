"""Reading a capture session's files safely: every name the session's description gives is
kept inside the session folder, and text, image and video headers are checked before
anything large is read or decoded.

A session may come from an upload, so its files are untrusted: a camera named
``/home/x/photos`` or a Middlebury entry ``../../etc/x.png`` must not read the server's
files, and whether such a path exists must not change the answer (an existence oracle). So
names are refused by their spelling alone, before the file system is asked, and links are
followed and refused when they lead out of the folder whether or not their target exists.
Messages name files relative to the session folder, never by the server's absolute path.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt
from PIL import Image, UnidentifiedImageError

from core.errors import CoreError, FormatError

__all__ = ["MAX_PIXELS", "MAX_TEXT_BYTES", "SessionFolder", "plain_name", "fail", "read_text",
           "image_size", "read_image", "check_video", "check_video_size"]

MAX_PIXELS = 50_000_000
"""Largest image a session may hold [pixels, width x height]: 50 megapixels, above any
camera a capture uses (an 8K frame is 33 MP) and far below what exhausts memory (a 0.9 MB
PNG can claim 2 GB of pixels). Checked on the file's header, before decoding."""

MAX_TEXT_BYTES = 16 * 2**20
"""Largest text file of a session (``calibration.toml``, ``session.toml``, ``*_par.txt``)
[bytes]; a par file of a thousand cameras is 0.3 MB."""

_FORMATS = ("PNG", "JPEG", "BMP", "TIFF")
"""The image formats a session's images may have (Pillow's names)."""

_VIDEO_MAGIC = {
    ".mp4": "an MP4", ".mov": "a QuickTime", ".avi": "an AVI", ".mkv": "a Matroska"}


def _is_video(head: bytes, suffix: str) -> bool:
    """Whether ``head`` (the first bytes of a file) starts a video of that container."""
    if suffix in (".mp4", ".mov"):
        # ISO base media: a box size then its type; "ftyp" first, or "moov"/"mdat"/"wide"
        # in old QuickTime files.
        return head[4:8] in (b"ftyp", b"moov", b"mdat", b"wide", b"free", b"skip")
    if suffix == ".avi":
        return head[:4] == b"RIFF" and head[8:12] == b"AVI "
    if suffix == ".mkv":
        return head[:4] == b"\x1a\x45\xdf\xa3"
    return False


def plain_name(name: str) -> bool:
    """Whether ``name`` is one file-name component: not empty, not ``.`` or ``..``, without
    a separator (``/`` or ``\\``), a drive (``C:``), a NUL or another control character."""
    return bool(name) and name not in (".", "..") and \
        not any(ch in name for ch in "/\\:") and all(ord(ch) >= 32 for ch in name)


def _relative_entry(entry: str) -> bool:
    """Whether ``entry`` is a relative path that stays below its folder by its spelling."""
    if not entry or any(ord(ch) < 32 for ch in entry):
        return False
    for flavour in (PurePosixPath, PureWindowsPath):
        p = flavour(entry)
        if p.is_absolute() or p.anchor or ".." in p.parts:
            return False
    return True


def fail(error: type[CoreError], shown: str, message: str, line: int | None = None
         ) -> CoreError:
    """An ``error`` about the file ``shown``: a :class:`~core.errors.FormatError` subclass
    gets it as its ``path``, another :class:`~core.errors.CoreError` at the start of the
    message."""
    if issubclass(error, FormatError):
        return error(message, path=shown, line=line)
    where = shown + (f":{line}" if line is not None else "")
    return error(f"{where}: {message}")


def read_text(path: Path, shown: str, error: type[CoreError]) -> str:
    """The UTF-8 text of ``path``, at most :data:`MAX_TEXT_BYTES`.

    Args:
        path: the file.
        shown: how messages name it (relative to its session folder).
        error: the class to raise when it cannot be read, is too large or is not UTF-8.
    """
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_TEXT_BYTES + 1)
    except OSError as e:
        raise fail(error, shown, f"cannot be read ({e.strerror or type(e).__name__}).") \
            from None
    if len(data) > MAX_TEXT_BYTES:
        raise fail(error, shown, f"larger than {MAX_TEXT_BYTES // 2**20} MB; a session's "
                   "text files are far smaller (is it the right file?).")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise fail(error, shown, f"not UTF-8 text (byte 0x{data[e.start]:02x}); save it as "
                   "UTF-8.", line) from None


def _too_large(w: int | None = None, h: int | None = None) -> str:
    if w is not None:
        size = f"{w}x{h} pixels"
    else:  # Pillow refused first, at twice its own limit
        size = f"more than {2 * (Image.MAX_IMAGE_PIXELS or 0) // 1_000_000} megapixels"
    return (f"the image header says {size}; at most {MAX_PIXELS // 1_000_000} megapixels are "
            "read (core.capture._files.MAX_PIXELS), so scale the images down.")


_UNREADABLE = "not a readable image (corrupt, or not PNG, JPEG, BMP or TIFF)."


def image_size(path: Path, shown: str, error: type[CoreError]) -> tuple[int, int]:
    """(width, height) [px] of an image from its header alone, at most :data:`MAX_PIXELS`.

    Raises:
        error: the file is not a PNG, JPEG, BMP or TIFF image, or is too large.
    """
    try:
        with Image.open(path, formats=_FORMATS) as im:  # reads the header only
            w, h = im.size
    except Image.DecompressionBombError:
        raise fail(error, shown, _too_large()) from None
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError, EOFError):
        raise fail(error, shown, _UNREADABLE) from None
    if w <= 0 or h <= 0:
        raise fail(error, shown, f"the image header says {w}x{h} pixels.")
    if w * h > MAX_PIXELS:
        raise fail(error, shown, _too_large(w, h))
    return int(w), int(h)


def read_image(path: Path, flags: int, shown: str, error: type[CoreError]
               ) -> npt.NDArray[np.uint8]:
    """An image decoded by OpenCV once its header passed :func:`image_size`.

    Args:
        path: the file.
        flags: ``cv2.IMREAD_COLOR`` for (H, W, 3) uint8 BGR, ``cv2.IMREAD_GRAYSCALE`` for
            (H, W) uint8.
        shown: how messages name it (relative to its session folder).
        error: the class to raise.
    """
    image_size(path, shown, error)
    img = cv2.imread(str(path), flags)
    if img is None:
        raise fail(error, shown, _UNREADABLE)
    return cast(npt.NDArray[np.uint8], img)  # imread's flags give uint8


def check_video(path: Path, shown: str, error: type[CoreError]) -> None:
    """Refuse a video whose first bytes are not its container's: under a video's name
    FFmpeg also reads playlists and other formats, and those can name other files."""
    suffix = path.suffix.lower()
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError as e:
        raise fail(error, shown, f"cannot be read ({e.strerror or type(e).__name__}).") \
            from None
    if not _is_video(head, suffix):
        raise fail(error, shown, f"not {_VIDEO_MAGIC.get(suffix, 'a video')} file (its first "
                   "bytes say otherwise); convert it, or give the frames as images.")


def check_video_size(cap: cv2.VideoCapture, shown: str, error: type[CoreError]) -> None:
    """Refuse an opened video whose frames exceed :data:`MAX_PIXELS`."""
    w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
    h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    if w * h > MAX_PIXELS:
        raise fail(error, shown, _too_large(w, h))


@dataclass(frozen=True)
class SessionFolder:
    """A session folder: the files its description names, kept inside it."""

    root: Path
    """The folder as given."""
    real: Path
    """The folder with links resolved: everything read must lie below it."""

    @classmethod
    def of(cls, root: str | os.PathLike[str]) -> SessionFolder:
        root = Path(root)
        return cls(root, Path(os.path.realpath(root)))

    def shown(self, path: Path) -> str:
        """``path`` as messages name it: relative to the folder (its name if outside)."""
        for base in (self.real, self.root):
            try:
                return Path(path).relative_to(base).as_posix()
            except ValueError:
                pass
        return Path(path).name

    def path(self, entry: str, error: type[CoreError], *, what: str = "file",
             under: Path | None = None, named_in: str = "session", line: int | None = None
             ) -> Path:
        """The file ``entry`` (a path relative to the folder) names, links resolved.

        Args:
            entry: a name from the session's description (a camera's folder, an image of
                a par file); absolute paths and ``..`` are refused by spelling alone.
            error: the class to raise.
            what: what the entry is, for the message ("image", "camera folder").
            under: the folder, relative to the session's, the entry is relative to.
            named_in: the file (relative to the folder) the entry comes from, named by a
                refusal instead of the entry (which may be an absolute path).
            line: 1-based line of ``named_in`` holding the entry.

        Returns:
            The resolved path, inside the folder; it may not exist.

        Raises:
            error: the entry is absolute or has ``..``, or is a link leading out of the
                folder (whether its target exists or not).
        """
        if not _relative_entry(entry):
            raise fail(error, named_in, f"the {what} name is an absolute path or has '..'; "
                       "give a path inside the session folder, relative to it.", line)
        if under is not None:
            entry = (under / entry).as_posix()
        try:
            real = Path(os.path.realpath(self.real / entry))
        except (OSError, RuntimeError, ValueError):  # a link loop, a NUL
            raise fail(error, entry, f"this {what} cannot be followed (a link loop?); put "
                       "the file itself in the session folder.") from None
        if not real.is_relative_to(self.real):
            raise fail(error, entry, f"this {what} is a link leading out of the session "
                       "folder; put the file itself in the folder.")
        return real
