"""Voxel carving (the visual hull) with per-camera lookup tables, coarse to fine.

Cameras do not move, so every voxel centre is projected into every camera once; a frame is
then a gather from the masks and a vote over cameras. The coarse grid is carved against
masks dilated by a coarse voxel's footprint (so nothing it holds is lost), and only the
children of occupied coarse voxels are tested at the fine resolution: empty space, most of
the volume, costs one coarse test per 64 fine voxels.

Reference: A. Laurentini, "The visual hull concept for silhouette-based image
understanding", IEEE TPAMI 16(2), 1994.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from core.capture.cameras import Camera
from core.capture.errors import CaptureError, EmptyVolumeError

__all__ = ["VoxelGrid", "Volume", "Carver", "carve_naive", "hull_bounds"]


@dataclass(frozen=True, eq=False)
class VoxelGrid:
    """A regular grid of cubic voxels."""

    origin: npt.NDArray[np.float64]
    """(3,) centre of voxel (0, 0, 0), world frame, metres."""
    voxel_size: float
    """Edge of a voxel in [m]."""
    shape: tuple[int, int, int]

    @classmethod
    def covering(cls, bounds: npt.ArrayLike, resolution: int) -> VoxelGrid:
        """The grid of ``resolution`` voxels along the longest side of ``bounds`` (2, 3)."""
        b = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
        extent = b[1] - b[0]
        if np.any(extent <= 0):
            raise CaptureError(f"bounds must have min < max on every axis; got {b.tolist()}")
        size = float(extent.max()) / resolution
        shape = tuple(int(max(1, np.ceil(e / size - 1e-9))) for e in extent)
        return cls(b[0] + size / 2, size, shape)  # type: ignore[arg-type]

    def centres(self, flat: npt.NDArray[np.int64] | None = None) -> npt.NDArray[np.float64]:
        """(N, 3) centres of all voxels, or of the given flat indices."""
        if flat is None:
            flat = np.arange(int(np.prod(self.shape)))
        ijk = np.stack(np.unravel_index(flat, self.shape), axis=1)
        return self.origin + ijk * self.voxel_size

    def refined(self, factor: int) -> VoxelGrid:
        size = self.voxel_size / factor
        origin = self.origin - self.voxel_size / 2 + size / 2
        return VoxelGrid(origin, size, tuple(s * factor for s in self.shape))  # type: ignore


@dataclass(frozen=True, eq=False)
class Volume:
    """The carved volume of one frame."""

    points: npt.NDArray[np.float64]
    """(N, 3) occupied voxel centres, world frame, metres."""
    voxel_size: float
    """Edge of a voxel in [m]."""
    grid: VoxelGrid
    indices: npt.NDArray[np.int64]
    """(N,) flat indices of the occupied voxels in ``grid``."""

    def occupancy(self) -> npt.NDArray[np.bool_]:
        """(X, Y, Z) bool occupancy grid."""
        occ = np.zeros(int(np.prod(self.grid.shape)), dtype=bool)
        occ[self.indices] = True
        return occ.reshape(self.grid.shape)


def _grow(mask: npt.NDArray[np.bool_], radius: int) -> npt.NDArray[np.bool_]:
    """The mask dilated by a square of half-side ``radius`` px (it holds the round
    footprint; OpenCV dilates squares separably, so this is cheap)."""
    if radius <= 0:
        return mask
    k = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
    return cv2.dilate(np.ascontiguousarray(mask).view(np.uint8), k).view(bool)


def _lut(cameras: list[Camera], centres: npt.NDArray[np.float64]) -> npt.NDArray[np.int32]:
    """(C, N) int32 flat pixel index of each voxel centre in each camera, -1 unseen."""
    out = np.empty((len(cameras), len(centres)), dtype=np.int32)
    for i, c in enumerate(cameras):
        out[i] = c.pixel_index(centres)
    return out


def _votes(lut: npt.NDArray[np.int32], masks: list[npt.NDArray[np.bool_]], unseen: bool
           ) -> npt.NDArray[np.int16]:
    """(N,) number of cameras that reject each voxel; a camera that does not see a voxel
    rejects it only when ``unseen`` is True."""
    rejected = np.zeros(lut.shape[1], dtype=np.int16)
    for i, mask in enumerate(masks):
        # Index -1: outside the image; -2: outside the bounds (always rejected).
        flat = np.concatenate([mask.reshape(-1), [False, not unseen]])
        rejected += ~flat[lut[i]]
    return rejected


class Carver:
    """Carves frames of calibrated masks into volumes.

    Args:
        cameras: the session's cameras.
        bounds: (2, 3) capture volume in [m].
        resolution: voxels along the longest side of the fine grid.
        tolerance: a voxel survives when at most this many cameras reject it.
        levels: 2 for coarse to fine (coarse grid 4x coarser), 1 to carve the fine grid
            directly.
        reject_unseen: a camera rejects voxels outside its image (False: only cameras that
            see a voxel vote on it, for subjects partly out of some views).
        margin: how far around a voxel's centre the masks are searched, in voxel edges
            (masks dilated by that much of the voxel's projected size): 0 tests centres only
            (tightest, can cut the subject's surface), 0.87 the voxel's whole footprint.
    """

    def __init__(self, cameras: list[Camera], bounds: npt.ArrayLike, *, resolution: int = 128,
                 tolerance: int = 0, levels: int = 2, reject_unseen: bool = False,
                 margin: float = 0.5) -> None:
        if not cameras:
            raise CaptureError("carving needs at least one camera.")
        if resolution < 8 or resolution % 4:
            raise CaptureError(f"resolution must be a multiple of 4, at least 8; got "
                               f"{resolution}.")
        if not 0 <= tolerance < len(cameras):
            raise CaptureError(f"tolerance must be 0 to {len(cameras) - 1}; got {tolerance}.")
        self.cameras = list(cameras)
        self.tolerance = int(tolerance)
        self.reject_unseen = bool(reject_unseen)
        self.margin = float(margin)
        self.levels = int(levels)
        self.factor = 4
        self.fine = VoxelGrid.covering(bounds, resolution)
        self.coarse = VoxelGrid(self.fine.origin - self.fine.voxel_size / 2
                                + self.fine.voxel_size * self.factor / 2,
                                self.fine.voxel_size * self.factor,
                                cast(tuple[int, int, int],
                                     tuple(int(np.ceil(s / self.factor))
                                           for s in self.fine.shape)))
        self.fine = self.coarse.refined(self.factor)
        self.bounds = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
        centres = self.fine.centres()
        # The grid is rounded up to whole coarse voxels; voxels outside the bounds never count.
        outside = np.any((centres < self.bounds[0]) | (centres > self.bounds[1]), axis=1)
        self.fine_lut = _lut(self.cameras, centres)  # (C, N_fine)
        self.fine_lut[:, outside] = -2
        if self.levels > 1:
            self.coarse_lut = _lut(self.cameras, self.coarse.centres())
            # Children of each coarse voxel, as flat fine indices (n_coarse, factor^3).
            f = self.factor
            cijk = np.stack(np.unravel_index(np.arange(int(np.prod(self.coarse.shape))),
                                             self.coarse.shape), axis=1)
            off = np.stack(np.meshgrid(*[np.arange(f)] * 3, indexing="ij"), -1).reshape(-1, 3)
            child = cijk[:, None, :] * f + off[None]
            self.children = np.ravel_multi_index(tuple(child.reshape(-1, 3).T),
                                                 self.fine.shape).reshape(len(cijk), -1)
        # Footprints of a coarse and a fine voxel in each camera, in pixels.
        self.radius_px = self._footprints(self.coarse, 0.87)
        self.fine_radius_px = self._footprints(self.fine, self.margin)

    def _footprints(self, grid: VoxelGrid, share: float) -> list[int]:
        centre = grid.centres().mean(axis=0)
        out = []
        for c in self.cameras:
            depth = max(float(c.depth(centre[None])[0]), 1e-6)
            focal = float(np.mean(np.diag(c.matrix)[:2]))
            out.append(int(np.ceil(focal * grid.voxel_size * share / depth - 0.25)))
        return out

    def _check(self, masks: list[npt.ArrayLike]) -> list[npt.NDArray[np.bool_]]:
        if len(masks) != len(self.cameras):
            raise CaptureError(f"{len(masks)} masks for {len(self.cameras)} cameras.")
        out = []
        for c, m in zip(self.cameras, masks, strict=True):
            m = np.asarray(m)
            if m.shape != (c.size[1], c.size[0]):
                raise CaptureError(f"camera {c.name!r}: mask is {m.shape[1]}x{m.shape[0]}, the "
                                   f"calibration says {c.size[0]}x{c.size[1]}.")
            out.append(m.astype(bool, copy=False))
        return out

    def carve(self, masks: Sequence[npt.ArrayLike]) -> Volume:
        """The visual hull of one frame's masks (one (H, W) bool mask per camera)."""
        ms = self._check(list(masks))
        if self.margin > 0:
            ms = [_grow(m, r) for m, r in zip(ms, self.fine_radius_px, strict=True)]
        if self.levels == 1:
            keep = np.flatnonzero(_votes(self.fine_lut, ms, self.reject_unseen) <= self.tolerance)
        else:
            grown = [_grow(m, r + 1) for m, r in zip(ms, self.radius_px, strict=True)]
            votes = _votes(self.coarse_lut, grown, self.reject_unseen)
            coarse = np.flatnonzero(votes <= self.tolerance)
            cand = self.children[coarse].reshape(-1)  # only where the coarse grid is occupied
            fine = _votes(self.fine_lut[:, cand], ms, self.reject_unseen)
            keep = np.sort(cand[fine <= self.tolerance])
        if not len(keep):
            raise EmptyVolumeError("no voxel survived carving: the subject is outside the "
                                   "capture volume, or the masks are empty.")
        return Volume(self.fine.centres(keep), self.fine.voxel_size, self.fine, keep)


def hull_bounds(cameras: list[Camera], frames: Iterable[Sequence[npt.ArrayLike]],
                bounds: npt.ArrayLike, *, resolution: int = 64, pad: float = 2.0
                ) -> npt.NDArray[np.float64]:
    """(2, 3) box around the hull of some frames' masks, metres, inside ``bounds``.

    A session without capture bounds is carved in the box every camera sees, mostly
    empty: at 128^3 its voxels are several times coarser than the subject needs (the
    Middlebury dino, 16 views: reprojection IoU 0.71 in that box, 0.98 in its published
    tight box). Carving once coarsely (footprint margin, so nothing is lost) and keeping
    the occupied voxels' box plus ``pad`` coarse voxels gives the fine grid to the subject.

    Args:
        frames: masks of the frames to cover, one list per frame (one mask per camera).
        bounds: (2, 3) box to search in, metres.
    """
    box = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
    coarse = Carver(cameras, box, resolution=resolution, levels=1, margin=0.87)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for masks in frames:
        try:
            pts = coarse.carve(masks).points
        except EmptyVolumeError:
            continue
        lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    if not np.all(np.isfinite(lo)):
        raise EmptyVolumeError("no voxel survived carving in any frame: the subject is "
                               "outside the cameras' common view, or the masks are empty.")
    reach = (pad + 0.5) * coarse.fine.voxel_size
    return np.stack([np.maximum(lo - reach, box[0]), np.minimum(hi + reach, box[1])])


def carve_naive(cameras: list[Camera], grid: VoxelGrid, masks: list[npt.ArrayLike],
                tolerance: int = 0, reject_unseen: bool = False) -> npt.NDArray[np.int64]:
    """Flat indices of surviving voxels, projecting every voxel every frame (the baseline)."""
    centres = grid.centres()
    rejected = np.zeros(len(centres), dtype=np.int16)
    for c, m in zip(cameras, masks, strict=True):
        flat = np.concatenate([np.asarray(m, dtype=bool).reshape(-1), [not reject_unseen]])
        rejected += ~flat[c.pixel_index(centres)]
    return np.flatnonzero(rejected <= tolerance)
