"""Time normalisation: every segment resampled to the same number of frames."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from core.errors import DataError

__all__ = ["time_normalise"]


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
    out = np.empty((len(b), n_samples, v.shape[1]))
    for s, (a, e) in enumerate(b):
        seg = v[a:e]
        if len(seg) < 2:
            raise DataError(f"segment {s} ({a}:{e}) has fewer than 2 frames.")
        t = np.linspace(0.0, 1.0, len(seg))
        u = np.linspace(0.0, 1.0, n_samples)
        out[s] = CubicSpline(t, seg, axis=0)(u) if len(seg) >= 4 else \
            np.stack([np.interp(u, t, seg[:, c]) for c in range(seg.shape[1])], axis=1)
    return out
