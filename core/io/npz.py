"""p2v's own motion file: NumPy ``.npz`` with values, channels, fps and the skeleton."""

from __future__ import annotations

import io
import json
import os
import zipfile

import numpy as np

from core.errors import FormatError
from core.io._text import atomic_write_bytes
from core.motion import Motion
from core.skeleton import Skeleton

__all__ = ["read_npz", "write_npz", "skeleton_arrays", "skeleton_from_arrays"]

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
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def read_npz(path: str | os.PathLike[str]) -> Motion:
    """Read a motion written by :func:`write_npz`."""
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise FormatError("file not found", path=path) from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise FormatError(f"not a readable .npz file ({e})", path=path) from None
    missing = [k for k in ("values", "channels", "fps") if k not in data]
    if missing:
        raise FormatError(f"missing arrays {missing}; a p2v motion .npz holds values, "
                          "channels and fps", path=path)
    try:
        skeleton = skeleton_from_arrays(data)
        return Motion(data["values"], tuple(data["channels"].tolist()), float(data["fps"]),
                      skeleton)
    except FormatError:
        raise
    except Exception as e:
        raise FormatError(f"inconsistent contents: {e}", path=path) from None
