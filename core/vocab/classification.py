"""Classification of observed motion by the primitives' forward models.

Two ways to say which primitive models each frame best: a sliding window of prediction
errors (each primitive's flow looked ahead ``window`` frames from every frame), or a
Kalman filter per primitive whose process model is the primitive's flow step, the
innovation likelihood deciding. Behaviours follow from primitives, short runs absorbed
by a majority filter.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.ndimage import uniform_filter1d

from core.errors import DataError, ParameterError
from core.vocab.flow import FlowSet, Projection
from core.vocab.synthesis import PrimitiveModel

__all__ = ["window_errors", "kalman_loglik", "classify_frames", "behaviors_of",
           "majority_filter", "check_method", "METHODS"]

METHODS = ("window", "kalman")
"""The classification methods."""

IntArray = npt.NDArray[np.int64]


def majority_filter(labels: npt.ArrayLike, width: int) -> IntArray:
    """Sliding-window mode filter (window truncated at the ends).

    Ties go to the frame's own label when it is among the modes, else to the
    smallest tied label.

    Args:
        labels: (T,) int label per frame.
        width: Odd window length in frames.

    Returns:
        (T,) int64 filtered labels.

    Examples:
        >>> majority_filter([0, 0, 1, 0, 0], 3).tolist()
        [0, 0, 0, 0, 0]
    """
    if width < 1 or width % 2 == 0:
        raise ParameterError(f"width must be a positive odd integer, got {width}")
    lab = np.asarray(labels, dtype=np.int64).ravel()
    if lab.size == 0 or width == 1:
        return lab.copy()
    t = np.arange(lab.size)
    lo, hi = np.maximum(t - width // 2, 0), np.minimum(t + width // 2 + 1, lab.size)
    best_count = np.full(lab.size, -1.0)
    best = lab.copy()
    for value in np.unique(lab):  # O(T) memory per label, ascending so ties favour small ids
        cum = np.concatenate([[0], np.cumsum(lab == value)])
        count = (cum[hi] - cum[lo]) + 0.5 * (lab == value)  # +0.5: ties keep own label
        better = count > best_count
        best[better], best_count[better] = value, count[better]
    return best


def window_errors(models: Sequence[PrimitiveModel], projection: Projection,
                  values: npt.ArrayLike, window: int, stride: int = 2
                  ) -> npt.NDArray[np.float64]:
    """(T, P) how badly each primitive predicts the next ``window`` frames of each frame
    of ``values`` (T, d) (mean squared error on the principal axes, radians^2, the
    frame's own posture included). Evaluated every ``stride`` frames and held in between:
    neighbouring frames of a 60 Hz or faster motion tell the same story."""
    v = np.asarray(values, dtype=np.float64)
    n = len(v)
    w = window
    if n < 2:
        raise DataError("classification needs at least 2 frames.")
    at = np.arange(0, n, max(1, int(stride)))
    idx = np.minimum(at[:, None] + np.arange(0, w + 1), n - 1)  # (T', W+1)
    # Compared on the principal axes: most of the variance, a sixth of the work.
    target = projection(v)[idx]  # (T', W+1, q)
    errors = np.empty((len(at), len(models)))
    for m in models:
        pred = m.flow.lookahead(v[at], w, projected=True)  # (T', W+1, q)
        errors[:, m.primitive] = np.mean(np.sum((target - pred) ** 2, axis=2), axis=1)
    out: npt.NDArray[np.float64] = np.repeat(errors, np.diff(np.r_[at, n]), axis=0)
    return out


def kalman_loglik(models: Sequence[PrimitiveModel], flows: FlowSet, values: npt.ArrayLike,
                  *, pull: float, measurement_std: float = 0.02) -> npt.NDArray[np.float64]:
    """(T, P) innovation log-likelihood of each frame of ``values`` (T, d) under each
    primitive's Kalman filter (process model: the primitive's flow step, its pull
    uncapped; diagonal covariances, process noise capped at the primitives' mean). The
    filters run side by side (``flows``: the models' flows as one set), one lookup per
    frame for all.

    Args:
        measurement_std: measurement noise in [rad].
    """
    v = np.asarray(values, dtype=np.float64)
    n, d = v.shape
    r = measurement_std**2
    # Process noise per primitive (P, d), at most the primitives' mean: a primitive may
    # be surer than the others but not vaguer, or a one-off primitive with wide steps
    # wins every frame it models badly (the walk of a captured 86_01: agreement 0.56
    # uncapped, 0.84 capped).
    spread = np.stack([np.var(m.flow.steps, axis=0) for m in models])
    q = np.minimum(spread, spread.mean(axis=0)) + 1e-8
    x = np.repeat(v[:1], len(models), axis=0)  # (P, d) filtered postures
    var = np.full_like(x, r)
    phase = np.array([float(m.flow.phase_of(v[:1])[0]) for m in models])
    out = np.zeros((n, len(models)))
    for t in range(1, n):
        # Approximate neighbours (within 6x the nearest distance): a wrong primitive's
        # filter sits far from its samples, where exact lookups are slowest and the
        # answer matters least. On 86_01 and 86_09: agreement within 0.011 of exact
        # lookups', three to four times faster. The pull is not capped here: it is
        # evidence, and a posture far from a primitive's samples should cost it in full.
        x_pred, dp = flows.step(x, phase, pull, eps=5.0, cap=None)
        var_pred = var + q
        s = var_pred + r
        nu = v[t] - x_pred
        out[t] = -0.5 * np.sum(nu * nu / s + np.log(2 * np.pi * s), axis=1) / d
        k = var_pred / s
        x = x_pred + k * nu
        var = (1 - k) * var_pred
        phase = phase + dp
        phase[phase >= 1.0] = 0.0  # a new instance starts
    return out


def classify_frames(cost: npt.ArrayLike, width: int) -> IntArray:
    """(T,) the primitive of least ``cost`` (T, P), the cost summed over a sliding window
    of ``width`` frames first."""
    summed = uniform_filter1d(np.asarray(cost, dtype=np.float64), width, axis=0,
                              mode="nearest")
    ret: IntArray = np.argmin(summed, axis=1).astype(np.int64)
    return ret


def check_method(method: str) -> None:
    """Raise :class:`ParameterError` unless ``method`` is one of :data:`METHODS`."""
    if method not in METHODS:
        raise ParameterError(f"method must be 'window' or 'kalman'; got {method!r}.")


def behaviors_of(behavior_of: npt.ArrayLike, primitives: npt.ArrayLike, fps: float,
                 min_run_s: float = 1.0) -> IntArray:
    """(T,) behaviour of each frame from its primitive (``primitives`` (T,)), by
    ``behavior_of`` (P,) (each primitive's behaviour), runs shorter than ``min_run_s``
    [s] absorbed."""
    beh = np.asarray(behavior_of, dtype=np.int64)[np.asarray(primitives, dtype=np.int64)]
    width = max(1, int(round(min_run_s * fps)) | 1)
    return majority_filter(beh, width) if len(beh) > width else beh
