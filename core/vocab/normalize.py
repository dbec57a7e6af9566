"""Time normalisation: every segment resampled to the same number of frames."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from core.errors import DataError

__all__ = ["time_normalise", "resampling_matrix"]


@lru_cache(maxsize=1024)
def _resampling_matrix(length: int, n_samples: int) -> npt.NDArray[np.float64]:
    t = np.linspace(0.0, 1.0, length)
    u = np.linspace(0.0, 1.0, n_samples)
    eye = np.eye(length)
    if length >= 4:
        w: npt.NDArray[np.float64] = CubicSpline(t, eye, axis=0)(u)
    else:
        w = np.stack([np.interp(u, t, eye[:, c]) for c in range(length)], axis=1)
    w.setflags(write=False)  # shared by every caller through the cache
    return w


def resampling_matrix(length: int, n_samples: int) -> npt.NDArray[np.float64]:
    """(n_samples, length) read-only matrix taking a segment of ``length`` frames to its
    time-normalised exemplar: the not-a-knot cubic spline through evenly spaced samples is
    linear in the samples (linear interpolation below 4 frames)."""
    if length < 2 or n_samples < 2:
        raise DataError(f"resampling needs at least 2 frames in and out; got {length} and "
                        f"{n_samples}.")
    return _resampling_matrix(int(length), int(n_samples))


def time_normalise(values: npt.ArrayLike, bounds: npt.ArrayLike, n_samples: int
                   ) -> npt.NDArray[np.float64]:
    """Resample each segment to ``n_samples`` frames with a cubic spline.

    Args:
        values: (T, d) channel values (radians).
        bounds: (S, 2) [start, stop) frames of the segments.
        n_samples: n, frames per normalised segment.

    Returns:
        (S, n, d) float64 exemplars: each segment as a point of the d x n segment space.
    """
    v = np.asarray(values, dtype=np.float64)
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    if n_samples < 2:
        raise DataError(f"n_samples must be at least 2; got {n_samples}.")
    lengths = b[:, 1] - b[:, 0]
    short = np.flatnonzero(lengths < 2)
    if len(short):
        s = int(short[0])
        raise DataError(f"segment {s} ({b[s, 0]}:{b[s, 1]}) has fewer than 2 frames.")
    out = np.empty((len(b), n_samples, v.shape[1]))
    # Segments of one length share one linear map: one matrix product per length instead
    # of one spline fit per segment (segment lengths take a few hundred values at most).
    for length in np.unique(lengths):
        idx = np.flatnonzero(lengths == length)
        w = resampling_matrix(int(length), n_samples)
        frames = b[idx, 0][:, None] + np.arange(length)[None, :]  # (m, L)
        out[idx] = np.matmul(w, v[frames])  # (n, L) @ (m, L, d)
    return out
