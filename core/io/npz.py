"""p2v's own motion file: NumPy ``.npz`` with values, channels, fps and the skeleton."""

from __future__ import annotations

import io
import json
import math
import os
import struct
import zipfile
import zlib
from typing import Any

import numpy as np

from core.errors import CoreError, FormatError
from core.io._text import atomic_write_bytes, one_line
from core.motion import Motion
from core.skeleton import Skeleton

__all__ = ["read_npz", "write_npz", "read_arrays", "skeleton_arrays", "skeleton_from_arrays"]

FORMAT_VERSION = 1


def skeleton_arrays(sk: Skeleton) -> dict[str, np.ndarray]:
    """A skeleton as named arrays (``skeleton_*``), for ``.npz`` files."""
    return {
        "skeleton_names": np.array(sk.names, dtype=str),
        "skeleton_parents": np.array(sk.parents, dtype=np.int64),
        "skeleton_offsets": sk.offsets,
        "skeleton_axes": sk.axes,
        "skeleton_channels": np.array(json.dumps([list(c) for c in sk.channels])),
        "skeleton_rotation_orders": np.array(json.dumps(list(sk.rotation_orders))),
    }


def skeleton_from_arrays(data: dict[str, np.ndarray]) -> Skeleton | None:
    """The skeleton stored by :func:`skeleton_arrays`, or None."""
    if "skeleton_names" not in data:
        return None
    return Skeleton(tuple(data["skeleton_names"].tolist()),
                    tuple(int(p) for p in data["skeleton_parents"]), data["skeleton_offsets"],
                    tuple(tuple(c) for c in json.loads(str(data["skeleton_channels"]))),
                    tuple(json.loads(str(data["skeleton_rotation_orders"]))),
                    data["skeleton_axes"])


def write_npz(motion: Motion, path: str | os.PathLike[str]) -> None:
    """Write ``values`` (T, D) radians/metres, ``channels``, ``fps`` and the skeleton."""
    arrays: dict[str, np.ndarray] = {
        "p2v_version": np.array(FORMAT_VERSION),
        "values": motion.values,
        "channels": np.array(motion.channels, dtype=str),
        "fps": np.array(motion.fps),
    }
    if motion.skeleton is not None:
        arrays.update(skeleton_arrays(motion.skeleton))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub: allow_pickle
    atomic_write_bytes(path, buf.getvalue())


_MAX_ARRAY_BYTES = 1 << 31
"""Largest array read from an ``.npz`` [bytes]: 2 GiB, hours of a full-body capture."""
_DEFLATE_MAX_RATIO = 1100
"""Deflate expands a stored byte to at most ~1032: a larger declared size is a lie."""
_CHUNK = 1 << 20
"""Bytes read from a zip member at a time."""
_KEYS = ("p2v_version", "values", "channels", "fps", "skeleton_names", "skeleton_parents",
         "skeleton_offsets", "skeleton_axes", "skeleton_channels", "skeleton_rotation_orders")
"""The arrays read; any others in the file are left unread."""
_ZIP_ERRORS = (OSError, EOFError, ValueError, zipfile.BadZipFile, zipfile.LargeZipFile,
               zlib.error, struct.error, NotImplementedError, RuntimeError)
"""What zipfile raises on a damaged archive (RuntimeError: encrypted, NotImplementedError:
an unknown compression method, struct.error: a truncated record)."""


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, key: str,
                 path: str | os.PathLike[str], archive_size: int) -> np.ndarray:
    """One ``.npy`` member, its sizes checked against what the archive holds before reading.

    The zip entry's declared size must fit its compressed bytes, and the ``.npy`` header's
    shape times item size must fit the bytes after the header, so no count from the file
    allocates more memory than the file could fill.
    """
    def bad(why: str) -> FormatError:
        return FormatError(f"array {key!r}: {why}", path=path)

    if info.flag_bits & 0x1:
        raise bad("encrypted; p2v reads plain .npz files")
    if info.compress_type == zipfile.ZIP_STORED:
        most = info.compress_size
    elif info.compress_type == zipfile.ZIP_DEFLATED:
        most = info.compress_size * _DEFLATE_MAX_RATIO + 1024
    else:
        raise bad(f"compression method {info.compress_type} is not one numpy writes "
                  "(stored or deflated)")
    if info.header_offset + info.compress_size > archive_size:
        raise bad(f"declares {info.compress_size} stored bytes at offset "
                  f"{info.header_offset}, past the end of the {archive_size}-byte file")
    if info.file_size > most:
        raise bad(f"declares {info.file_size} bytes, more than its {info.compress_size} "
                  "stored bytes can hold")
    if info.file_size > _MAX_ARRAY_BYTES:
        raise bad(f"declares {info.file_size} bytes, more than the {_MAX_ARRAY_BYTES >> 30} "
                  "GiB p2v reads from one array")
    chunks = []
    try:
        # In chunks: ZipExtFile.read() asks the file for all declared bytes at once, and a
        # buffered read allocates what it is asked for before it reads.
        with zf.open(info) as f:
            while chunk := f.read(_CHUNK):
                chunks.append(chunk)
    except _ZIP_ERRORS as e:  # corrupt deflate data, a bad CRC, a truncated entry
        raise bad(f"damaged ({type(e).__name__}: {one_line(e)})") from None
    raw = b"".join(chunks)
    fp = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, _fortran, dtype = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, _fortran, dtype = np.lib.format.read_array_header_2_0(fp)
        else:
            raise ValueError(f".npy format version {version[0]}.{version[1]} is not read")
    except (ValueError, SyntaxError, RecursionError, TypeError, EOFError) as e:
        raise bad(f"not a .npy array ({one_line(e)})") from None
    if dtype.hasobject:
        raise bad("holds Python objects, which p2v does not unpickle")
    if any(d < 0 for d in shape):
        raise bad(f"has a negative dimension in shape {shape}")
    avail = len(raw) - fp.tell()
    count = math.prod(shape)
    # max(itemsize, 1): zero-byte items ("U0") still make a list entry each later on.
    need = count * max(dtype.itemsize, 1)
    if need > avail:
        raise bad(f"header declares shape {shape} of {dtype} ({need} bytes) but only "
                  f"{avail} bytes follow")
    fp.seek(0)
    try:
        return np.lib.format.read_array(fp, allow_pickle=False)
    except (ValueError, TypeError, EOFError) as e:  # pragma: no cover - checked above
        raise bad(f"not a .npy array ({one_line(e)})") from None


def read_arrays(path: str | os.PathLike[str],
                keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file by name (without ``.npy``): ``keys`` (those present),
    or every member. Sizes are checked before reading, as :func:`read_npz` does; a damaged
    file is a one-line :class:`FormatError`."""
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise FormatError("file not found", path=path) from None
    except _ZIP_ERRORS as e:
        raise FormatError(f"not a readable .npz file ({one_line(e)})", path=path) from None
    with zf:
        try:
            infos = {i.filename: i for i in zf.infolist()}
        except _ZIP_ERRORS as e:  # pragma: no cover - infolist only lists what was read
            raise FormatError(f"not a readable .npz file ({one_line(e)})", path=path) from None
        # As np.load: "values.npy" is the array "values"; a member named plainly is too.
        size = os.path.getsize(path)
        if keys is None:
            keys = tuple(dict.fromkeys(n.removesuffix(".npy") for n in infos))
        return {key: _read_member(zf, infos.get(f"{key}.npy") or infos[key], key, path, size)
                for key in keys if f"{key}.npy" in infos or key in infos}


def _array(data: dict[str, np.ndarray], key: str, kinds: str, ndim: int | None,
           path: str | os.PathLike[str]) -> np.ndarray:
    """``data[key]``, a FormatError unless its dtype kind is one of ``kinds`` and its
    number of dimensions is ``ndim``."""
    a = data[key]
    if a.dtype.kind not in kinds or (ndim is not None and a.ndim != ndim):
        want = {"iu": "integers", "iuf": "numbers", "U": "text"}.get(kinds, kinds)
        dims = "" if ndim is None else f" with {ndim} dimension{'s' * (ndim != 1)}"
        raise FormatError(f"array {key!r} must hold {want}{dims}; found {a.dtype} of shape "
                          f"{a.shape}", path=path)
    return a


def _json_strings(data: dict[str, np.ndarray], key: str, depth: int,
                  path: str | os.PathLike[str]) -> list[Any]:
    """A JSON list of strings (``depth`` 1) or of lists of strings (``depth`` 2)."""
    text = _array(data, key, "U", 0, path)
    try:
        value = json.loads(str(text))
    except (ValueError, RecursionError) as e:
        raise FormatError(f"array {key!r} is not JSON ({one_line(e, 80)})", path=path) from None
    ok = isinstance(value, list) and all(
        isinstance(v, str) if depth == 1 else
        isinstance(v, list) and all(isinstance(s, str) for s in v) for v in value)
    if not ok:
        what = "strings" if depth == 1 else "lists of strings"
        raise FormatError(f"array {key!r} must be a JSON list of {what}", path=path)
    ret: list[Any] = value
    return ret


def _skeleton(data: dict[str, np.ndarray], path: str | os.PathLike[str]) -> Skeleton | None:
    """:func:`skeleton_from_arrays`, every array's type and shape checked first."""
    if "skeleton_names" not in data:
        return None
    missing = [k for k in _KEYS[4:] if k not in data]
    if missing:
        raise FormatError(f"skeleton arrays {missing} missing; a p2v skeleton has "
                          f"{list(_KEYS[4:])}", path=path)
    names = _array(data, "skeleton_names", "U", 1, path)
    _array(data, "skeleton_parents", "iu", 1, path)
    offsets = _array(data, "skeleton_offsets", "iuf", 2, path)
    axes = _array(data, "skeleton_axes", "iuf", 3, path)
    if not (np.all(np.isfinite(offsets)) and np.all(np.isfinite(axes))):
        raise FormatError("skeleton offsets or axes hold NaN or infinity", path=path)
    channels = _json_strings(data, "skeleton_channels", 2, path)
    orders = _json_strings(data, "skeleton_rotation_orders", 1, path)
    if not len(channels) == len(orders) == len(names):
        raise FormatError(f"skeleton has {len(names)} joints but {len(channels)} channel lists "
                          f"and {len(orders)} rotation orders", path=path)
    return skeleton_from_arrays(data)


def read_npz(path: str | os.PathLike[str]) -> Motion:
    """Read a motion written by :func:`write_npz`.

    Only the arrays p2v writes are read (with ``allow_pickle=False``), each one's declared
    size checked against the bytes the file holds first.
    """
    data = read_arrays(path, _KEYS)
    missing = [k for k in ("values", "channels", "fps") if k not in data]
    if missing:
        raise FormatError(f"missing arrays {missing}; a p2v motion .npz holds values, "
                          "channels and fps", path=path)
    values = _array(data, "values", "iuf", 2, path)
    channels = _array(data, "channels", "U", 1, path)
    fps_arr = _array(data, "fps", "iuf", None, path)
    if fps_arr.size != 1:
        raise FormatError(f"array 'fps' must hold one number; found shape {fps_arr.shape}",
                          path=path)
    fps = float(fps_arr.reshape(()))
    if not (math.isfinite(fps) and fps > 0):
        raise FormatError(f"fps must be a positive number of frames per second, found {fps}",
                          path=path)
    if len(values) == 0:
        raise FormatError("the file holds no frames ('values' has shape "
                          f"{values.shape}); a motion needs at least one", path=path)
    try:
        skeleton = _skeleton(data, path)
        return Motion(values, tuple(channels.tolist()), fps, skeleton)
    except CoreError as e:  # Skeleton and Motion's own checks, said about the file
        if isinstance(e, FormatError):
            raise
        raise FormatError(f"inconsistent contents: {one_line(e, 300)}", path=path) from None
