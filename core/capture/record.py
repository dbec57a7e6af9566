"""What a capture keeps for looking at later: voxels, skeleton curves, the fitted model.

One ``.npz`` per capture. Frames hold different numbers of voxels and curve nodes, so each
ragged kind is stored concatenated with offsets (frame ``t`` owns rows
``offsets[t]:offsets[t + 1]``). Voxels are thinned to at most ``max_points`` per frame: the
record is for the eye, not for measuring.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from core.capture.errors import CaptureError

__all__ = ["CaptureRecord", "record_capture", "save_record", "load_record"]

MAX_POINTS = 6000
"""Voxels kept per frame (evenly thinned)."""


@dataclass(frozen=True, eq=False)
class CaptureRecord:
    """A capture's per-frame intermediates and its fitted common model."""

    frames: npt.NDArray[np.int64]
    """(T,) session frame of each row."""
    status: tuple[str, ...]
    """(T,) "ok" or what was wrong with the frame."""
    points: npt.NDArray[np.float32]
    """(N, 3) voxel centres of all frames, world frame (z up), metres."""
    point_offsets: npt.NDArray[np.int64]
    """(T + 1,) frame t's voxels are ``points[point_offsets[t]:point_offsets[t + 1]]``."""
    davinci: npt.NDArray[np.float32]
    """(N, 3) the same voxels in their frame's Da Vinci posture (embedding units), NaN
    where the frame has no curve."""
    nodes: npt.NDArray[np.float32]
    """(M, 3) skeleton-curve nodes of all frames, world frame, metres."""
    node_offsets: npt.NDArray[np.int64]
    """(T + 1,) per-frame slices of ``nodes``."""
    edges: npt.NDArray[np.int64]
    """(E, 2) node pairs of all frames, indices into the frame's own nodes."""
    edge_offsets: npt.NDArray[np.int64]
    """(T + 1,) per-frame slices of ``edges``."""
    joints: npt.NDArray[np.float64]
    """(T, J, 3) the common model fitted to each frame, world frame, metres."""
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    """(J,) parent of each joint, -1 for the root."""
    fps: float

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def frame(self, t: int) -> dict[str, npt.NDArray[Any]]:
        """Row ``t``'s voxels, Da Vinci voxels, curve nodes and edges, and model joints."""
        if not 0 <= t < self.n_frames:
            raise CaptureError(f"row {t} is outside the record (0 to {self.n_frames - 1}).")
        p = slice(self.point_offsets[t], self.point_offsets[t + 1])
        n = slice(self.node_offsets[t], self.node_offsets[t + 1])
        e = slice(self.edge_offsets[t], self.edge_offsets[t + 1])
        return {"points": self.points[p], "davinci": self.davinci[p], "nodes": self.nodes[n],
                "edges": self.edges[e], "joints": self.joints[t]}


def _offsets(sizes: list[int]) -> npt.NDArray[np.int64]:
    return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


def record_capture(result: Any, max_points: int = MAX_POINTS) -> CaptureRecord:
    """The record of a :class:`~core.capture.pipeline.CaptureResult` kept with
    ``keep_intermediate=True`` (rows without a volume or curve stay empty)."""
    t_rows = len(result.frames)
    volumes = result.volumes or [None] * t_rows
    curves = result.curves or [None] * t_rows
    pts, dav, nodes, edges = [], [], [], []
    for vol, curve in zip(volumes, curves, strict=True):
        if vol is None:
            p = np.zeros((0, 3))
            d = np.zeros((0, 3))
        else:
            keep = np.linspace(0, len(vol.points) - 1, min(len(vol.points), max_points)
                               ).astype(np.int64) if len(vol.points) else np.zeros(0, np.int64)
            p = vol.points[keep]
            d = np.full((len(keep), 3), np.nan)
            if curve is not None and len(curve.embedding) == len(vol.points):
                d = curve.embedding[keep]
        pts.append(p)
        dav.append(d)
        nodes.append(np.zeros((0, 3)) if curve is None else curve.nodes)
        edges.append(np.zeros((0, 2), np.int64) if curve is None else curve.edges)
    model = result.model
    return CaptureRecord(
        frames=np.asarray(result.frames, dtype=np.int64), status=tuple(result.status),
        points=np.concatenate(pts).astype(np.float32),
        point_offsets=_offsets([len(p) for p in pts]),
        davinci=np.concatenate(dav).astype(np.float32),
        nodes=np.concatenate(nodes).astype(np.float32),
        node_offsets=_offsets([len(n) for n in nodes]),
        edges=np.concatenate(edges).astype(np.int64).reshape(-1, 2),
        edge_offsets=_offsets([len(e) for e in edges]),
        joints=np.asarray(result.positions, dtype=np.float64),
        joint_names=tuple(model.names), parents=tuple(int(p) for p in model.parents),
        fps=float(result.motion.fps))


def save_record(record: CaptureRecord, path: str | os.PathLike[str]) -> Path:
    """Write ``record`` to ``path`` (.npz) through a temporary file renamed into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".npz", dir=path.parent)
    os.close(fd)
    try:
        np.savez_compressed(
            tmp, frames=record.frames, status=np.array(record.status, dtype=str),
            points=record.points, point_offsets=record.point_offsets, davinci=record.davinci,
            nodes=record.nodes, node_offsets=record.node_offsets, edges=record.edges,
            edge_offsets=record.edge_offsets, joints=record.joints,
            joint_names=np.array(record.joint_names, dtype=str),
            parents=np.array(record.parents, dtype=np.int64), fps=np.array(record.fps))
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide the record from a shared server
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_record(path: str | os.PathLike[str]) -> CaptureRecord:
    """Read a record written by :func:`save_record`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            return CaptureRecord(
                frames=z["frames"], status=tuple(str(s) for s in z["status"]),
                points=z["points"], point_offsets=z["point_offsets"], davinci=z["davinci"],
                nodes=z["nodes"], node_offsets=z["node_offsets"], edges=z["edges"],
                edge_offsets=z["edge_offsets"], joints=z["joints"],
                joint_names=tuple(str(s) for s in z["joint_names"]),
                parents=tuple(int(p) for p in z["parents"]), fps=float(z["fps"]))
    except (OSError, KeyError, ValueError) as e:
        raise CaptureError(f"{path}: not a capture record ({e}); run the capture again with "
                           "--keep-intermediate.") from None
