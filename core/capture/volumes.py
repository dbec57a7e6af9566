"""``VOLUMES.npz``: the carved volumes of a range of frames (layout in docs/sessions.md)."""

from __future__ import annotations

import io
import os
from typing import cast

import numpy as np

from core.capture.carve import Volume, VoxelGrid
from core.errors import FormatError
from core.io._text import atomic_write_bytes

__all__ = ["save_volumes", "load_volumes"]


def save_volumes(volumes: list[Volume | None], frames: list[int],
                 path: str | os.PathLike[str]) -> None:
    """Write volumes; a frame that carved to nothing is stored empty."""
    grid = next((v.grid for v in volumes if v is not None), None)
    if grid is None:
        raise FormatError("no frame has a volume to save", path=path)
    idx = [np.zeros(0, np.int64) if v is None else v.indices for v in volumes]
    offsets = np.cumsum([0] + [len(i) for i in idx])
    pts = np.concatenate([np.zeros((0, 3)) if v is None else v.points for v in volumes])
    buf = io.BytesIO()
    np.savez_compressed(buf, p2v_volumes=np.array(1), frames=np.asarray(frames, np.int64),
                        offsets=offsets.astype(np.int64), points=pts.astype(np.float32),
                        indices=np.concatenate(idx).astype(np.int64),
                        voxel_size=np.array(grid.voxel_size), origin=grid.origin,
                        shape=np.array(grid.shape, np.int64))
    atomic_write_bytes(path, buf.getvalue())


def load_volumes(path: str | os.PathLike[str]) -> tuple[list[int], list[Volume]]:
    try:
        with np.load(path, allow_pickle=False) as f:
            d = {k: f[k] for k in f.files}
    except (OSError, ValueError) as e:
        raise FormatError(f"not a volumes file ({e})", path=path) from None
    if "p2v_volumes" not in d:
        raise FormatError("not a p2v volumes file (no 'p2v_volumes' array)", path=path)
    grid = VoxelGrid(d["origin"], float(d["voxel_size"]),
                     cast(tuple[int, int, int], tuple(int(x) for x in d["shape"])))
    out = []
    for a, b in zip(d["offsets"][:-1], d["offsets"][1:], strict=True):
        out.append(Volume(d["points"][a:b].astype(np.float64), grid.voxel_size, grid,
                          d["indices"][a:b]))
    return d["frames"].tolist(), out
