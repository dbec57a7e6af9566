"""Interval segmentation of a motion: z-function and Kinematic Centroid Segmentation.

References:
    A. Fod, M. J. Mataric, O. C. Jenkins, "Automated derivation of primitives for movement
    classification", Autonomous Robots 12, 2002 (the z-function).
    O. C. Jenkins, M. J. Mataric, "Performance-derived behavior vocabularies: data-driven
    acquisition of skills from motion", Int. J. Humanoid Robotics 1(2), 2004 (KCS).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d

from core._validation import Interval, Options, check_params
from core.errors import DataError, EditError
from core.motion import Motion
from core.vocab.features import find_limbs, limb_centroids, vocabulary_features

__all__ = ["Segmentation", "Segmenter", "zfunction", "kcs_boundaries", "zfunction_boundaries",
           "angle_groups", "min_segment_frames", "check_bounds", "move_boundary",
           "split_segment", "join_segments"]


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Contiguous intervals covering a motion."""

    bounds: npt.NDArray[np.int64]
    """(S, 2) int64 [start, stop) frame of each segment, in order, covering every frame."""
    method: str
    """``"kcs"``, ``"angles"``, ``"zfunction"``, or ``"given"`` (bounds given to
    :meth:`~core.vocab.derive.VocabularyLearner.fit`, e.g. edited by hand)."""

    def __post_init__(self) -> None:
        b = np.asarray(self.bounds, dtype=np.int64).reshape(-1, 2)
        b.setflags(write=False)
        object.__setattr__(self, "bounds", b)

    @property
    def n_segments(self) -> int:
        return len(self.bounds)

    def frame_segments(self, n_frames: int) -> npt.NDArray[np.int64]:
        """(T,) int64 segment index of each frame, -1 outside every segment."""
        out = np.full(n_frames, -1, dtype=np.int64)
        for s, (a, b) in enumerate(self.bounds):
            out[a:b] = s
        return out


def _cuts_to_bounds(cuts: list[int], n_frames: int) -> npt.NDArray[np.int64]:
    edges = np.unique(np.clip(np.asarray([0, *cuts, n_frames], dtype=np.int64), 0, n_frames))
    return np.stack([edges[:-1], edges[1:]], axis=1)


def zfunction(values: npt.ArrayLike, fps: float, smooth_s: float = 1 / 30
              ) -> npt.NDArray[np.float64]:
    """z(t) = sum over channels of squared angular velocity, lightly smoothed; (T,) [rad^2/s^2]."""
    v = np.asarray(values, dtype=np.float64)
    vel = np.gradient(v, axis=0) * fps
    z = np.sum(vel * vel, axis=1)
    ret: npt.NDArray[np.float64] = gaussian_filter1d(z, max(smooth_s * fps, 0.5))
    return ret


def zfunction_boundaries(z: npt.NDArray[np.float64], fps: float, threshold: float,
                         min_len_s: float) -> list[int]:
    """Cut at the quietest frame of every run where z is below ``threshold``."""
    low = z < threshold
    cuts: list[int] = []
    t = 0
    n = len(z)
    while t < n:
        if low[t]:
            u = t
            while u < n and low[u]:
                u += 1
            cuts.append(int(t + np.argmin(z[t:u])))
            t = u
        else:
            t += 1
    min_len = int(round(min_len_s * fps))
    kept: list[int] = []
    for c in cuts:
        if c >= min_len and c <= n - min_len and (not kept or c - kept[-1] >= min_len):
            kept.append(c)
    return kept


def kcs_boundaries(centroids: npt.NDArray[np.float64], fps: float, *, min_len_s: float,
                   max_len_s: float, min_swing: float, drop: float = 0.1,
                   smooth_s: float = 1 / 15) -> list[int]:
    """Kinematic Centroid Segmentation on limb centroid trajectories.

    Each limb is a pendulum: from the segment's start, the distance of its centroid from
    where it started grows during a swing and falls after. A limb's swing ends at the first
    local maximum of that distance which exceeds ``min_swing`` and after which the distance
    falls by ``drop`` of it. The segment ends where the limb with the largest such swing ends
    it; with no swing within ``max_len_s`` the motion is at rest and the segment ends there.

    Args:
        centroids: (T, L, 3) limb centroids, metres, body frame.
        fps: frame rate in [Hz].
        min_len_s: shortest segment in [s].
        max_len_s: longest segment in [s].
        min_swing: smallest displacement that counts as a swing, in [m].
        drop: relative fall after the maximum that confirms it.
        smooth_s: the centroids are smoothed by a Gaussian of this width in [s] first:
            jitter (a capture's, or a recording's noise) makes false local maxima, and a
            swing of a limb lasts far longer than that.
    """
    n = len(centroids)
    c = gaussian_filter1d(centroids, max(smooth_s * fps, 0.5), axis=0)
    min_len = max(1, int(round(min_len_s * fps)))
    max_len = max(min_len + 1, int(round(max_len_s * fps)))
    cuts: list[int] = []
    t0 = 0
    while n - t0 > 2 * min_len:
        stop = min(n, t0 + max_len)
        d = np.linalg.norm(c[t0:stop] - c[t0], axis=2)  # (W, L)
        best_t, best_d = None, 0.0
        for limb in range(d.shape[1]):
            x = d[:, limb]
            run_max = np.maximum.accumulate(x)
            # First frame where the limb has swung far enough and come back by ``drop``.
            ok = (run_max > min_swing) & (x < (1 - drop) * run_max)
            ok[:min_len] = False
            hits = np.flatnonzero(ok)
            if not len(hits):
                continue
            back = hits[0]
            peak = int(np.argmax(x[: back + 1]))
            if peak < min_len:
                continue
            if run_max[back] > best_d:
                best_d, best_t = float(run_max[back]), peak
        cut = t0 + (best_t if best_t is not None else (stop - t0))
        if n - cut < min_len:
            break
        cuts.append(int(cut))
        t0 = int(cut)
    return cuts


def angle_groups(values: npt.ArrayLike, fps: float, n_groups: int
                 ) -> list[npt.NDArray[np.int64]]:
    """Channels that move together, as stand-ins for limbs when there is no skeleton.

    Channels are grouped by average-linkage clustering of ``1 - |correlation|`` of their
    angular velocities (the joints of one limb swing together); channels that never move
    are left out.

    Args:
        values: (T, D) angles [rad].
        fps: frame rate in [Hz].
        n_groups: most groups.

    Returns:
        Per group, the indices of its channels.
    """
    from scipy.cluster.hierarchy import fcluster, linkage
    from scipy.spatial.distance import squareform

    v = np.gradient(np.asarray(values, dtype=np.float64), axis=0) * fps
    moving = np.flatnonzero(v.std(axis=0) > 1e-6)
    if len(moving) < 2:
        return [moving] if len(moving) else []
    d = 1.0 - np.abs(np.nan_to_num(np.corrcoef(v[:, moving].T)))
    np.fill_diagonal(d, 0.0)
    tree = linkage(squareform(np.clip(d, 0.0, None), checks=False), "average")
    lab = fcluster(tree, n_groups, "maxclust")
    return [moving[lab == g] for g in np.unique(lab)]


class Segmenter:
    """Cut a motion into intervals, by KCS (needs a skeleton) or by the z-function.

    Args:
        method: ``"kcs"``, ``"angles"``, ``"zfunction"``, or ``"auto"`` (KCS when the
            motion has a skeleton with limbs, else ``"angles"``: KCS's swings found on
            groups of channels that move together, :func:`angle_groups`, in place of limbs;
            on the suite's AMC trials its boundaries agree with KCS's at F1 0.67 within
            0.1 s, the z-function's at 0.18).
        min_len_s: shortest segment in [s].
        max_len_s: longest segment in [s] (KCS: the rest interval).
        min_swing: KCS, smallest limb centroid displacement that counts, in [m].
        smooth_s: KCS, width in [s] of the Gaussian that smooths the limb centroids.
        z_threshold: z-function, threshold as a fraction of the mean of z.
        n_groups: angles, most channel groups (a human has five limbs).
        min_swing_rad: angles, smallest displacement of a group's angles that counts as a
            swing, in [rad].

    Attributes:
        segmentation_: the :class:`Segmentation`.
        method_: the method used.
        signal_: (T,) z(t) for the z-function, or (T, L, 3) limb centroids for KCS.
    """

    _constraints = {
        "method": [Options(("auto", "kcs", "angles", "zfunction"))],
        "min_len_s": [Interval("real", 0, None, open_low=True)],
        "max_len_s": [Interval("real", 0, None, open_low=True)],
        "min_swing": [Interval("real", 0, None)],
        "smooth_s": [Interval("real", 0, None)],
        "z_threshold": [Interval("real", 0, None, open_low=True)],
        "n_groups": [Interval("int", 1, None)],
        "min_swing_rad": [Interval("real", 0, None)],
    }

    def __init__(self, *, method: str = "auto", min_len_s: float = 0.2, max_len_s: float = 1.5,
                 min_swing: float = 0.03, smooth_s: float = 1 / 15,
                 z_threshold: float = 0.1, n_groups: int = 5,
                 min_swing_rad: float = 0.2) -> None:
        self.method = method
        self.min_len_s = min_len_s
        self.max_len_s = max_len_s
        self.min_swing = min_swing
        self.smooth_s = smooth_s
        self.z_threshold = z_threshold
        self.n_groups = n_groups
        self.min_swing_rad = min_swing_rad

    def fit(self, motion: Motion, y: object = None, *,
            centroids: npt.NDArray[np.float64] | None = None) -> Segmenter:
        """Segment ``motion``; KCS takes its (T, L, 3) limb ``centroids`` when they were
        found already (:func:`~core.vocab.features.limb_centroids`, in blocks of frames
        on an executor), else finds them."""
        check_params(self)
        if self.max_len_s <= self.min_len_s:
            raise DataError(f"max_len_s ({self.max_len_s}) must exceed min_len_s "
                            f"({self.min_len_s}).")
        n = motion.n_frames
        if n < 4 * self.min_len_s * motion.fps:
            raise DataError(f"the motion has {n} frames ({motion.duration:.2f} s); "
                            f"segmentation needs at least {4 * self.min_len_s:.1f} s.")
        method = self.method
        if method == "auto":
            method = "kcs" if motion.skeleton is not None and find_limbs(motion) else \
                "angles"
        if method == "kcs":
            if motion.skeleton is None:
                raise DataError("KCS needs joint positions and this motion has no skeleton; "
                                "use method='zfunction' (or load ASF/AMC or BVH).")
            cen = limb_centroids(motion) if centroids is None else centroids
            self.signal_ = cen
            cuts = kcs_boundaries(cen, motion.fps, min_len_s=self.min_len_s,
                                  max_len_s=self.max_len_s, min_swing=self.min_swing,
                                  smooth_s=self.smooth_s)
        elif method == "angles":
            feats = vocabulary_features(motion)
            vals = feats.values[:, feats.rotation_mask()]
            groups = angle_groups(vals, motion.fps, self.n_groups)
            if not groups:
                raise DataError("the motion does not move (every channel is constant), so "
                                "there is nothing to segment.")
            width = max(len(g) for g in groups)
            # Zero-padded to one width: the swing of a group is the norm of its angles'
            # displacement, which the padding does not change.
            signal = np.zeros((n, len(groups), width))  # (T, G, width) radians
            for i, g in enumerate(groups):
                signal[:, i, :len(g)] = vals[:, g]
            self.signal_ = signal
            cuts = kcs_boundaries(signal, motion.fps, min_len_s=self.min_len_s,
                                  max_len_s=self.max_len_s, min_swing=self.min_swing_rad,
                                  smooth_s=self.smooth_s)
        else:
            feats = vocabulary_features(motion) if motion.skeleton is not None else motion
            vals = feats.values[:, feats.rotation_mask()] if feats.rotation_mask().any() \
                else feats.values
            z = zfunction(vals, motion.fps)
            self.signal_ = z
            mean = float(np.mean(z))
            if mean <= 0:
                raise DataError("the motion does not move (every channel is constant), so "
                                "there is nothing to segment.")
            cuts = zfunction_boundaries(z, motion.fps, self.z_threshold * mean,
                                        self.min_len_s)
            cuts = _split_long(cuts, n, int(round(self.max_len_s * motion.fps)))
        self.method_ = method
        self.segmentation_ = Segmentation(_cuts_to_bounds(cuts, n), method)
        return self


def _split_long(cuts: list[int], n: int, max_len: int) -> list[int]:
    """Split intervals longer than ``max_len`` evenly (continuous motion never stops)."""
    out: list[int] = []
    edges = [0, *cuts, n]
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if a > 0:
            out.append(a)
        parts = int(np.ceil((b - a) / max_len))
        out.extend(a + (b - a) * k // parts for k in range(1, parts))
    return out


# -- segment bounds given or edited by hand -------------------------------------------------
def min_segment_frames(min_len_s: float, fps: float) -> int:
    """The fewest frames a segment may have: ``min_len_s`` [s] at ``fps`` [Hz], at least 1."""
    return max(1, int(round(min_len_s * fps)))


def _span(b: npt.NDArray[np.int64], s: int) -> str:
    return f"segment {s} [{int(b[s, 0])}, {int(b[s, 1])})"


def check_bounds(bounds: npt.ArrayLike, n_frames: int, *, min_len: int
                 ) -> npt.NDArray[np.int64]:
    """(S, 2) int64 copy of segment bounds after checking they can be a segmentation.

    Rows are [start, end) frames, sorted by start, not overlapping (gaps are allowed: their
    frames belong to no segment), within [0, ``n_frames``], each at least ``min_len``
    frames long.

    Raises:
        DataError: naming the first segment that breaks a rule and how to fix it.
    """
    b = np.asarray(bounds)
    if b.ndim != 2 or b.shape[1] != 2 or len(b) == 0:
        raise DataError("segment bounds must be an (S, 2) array of [start, end) frames, "
                        f"one row per segment; got shape {b.shape}.")
    if b.dtype.kind not in "iu":
        raise DataError("segment bounds must be whole frame numbers (an integer array); got "
                        f"dtype {b.dtype}.")
    b = b.astype(np.int64)
    for s in np.flatnonzero(b[:, 1] <= b[:, 0])[:1]:
        raise DataError(f"{_span(b, s)} ends before it starts; each row is [start, end) with "
                        "end after start.")
    for s in np.flatnonzero((b[:, 0] < 0) | (b[:, 1] > n_frames))[:1]:
        raise DataError(f"{_span(b, s)} lies outside the motion, whose frames are 0 to "
                        f"{n_frames - 1} (an end may be at most {n_frames}).")
    for s in np.flatnonzero(b[1:, 0] < b[:-1, 0])[:1]:
        raise DataError(f"segment bounds are not sorted: {_span(b, s + 1)} starts before "
                        f"{_span(b, s)}; sort the rows by start frame.")
    for s in np.flatnonzero(b[1:, 0] < b[:-1, 1])[:1]:
        raise DataError(f"{_span(b, s)} and {_span(b, s + 1)} overlap; segment {s + 1} must "
                        f"start at frame {int(b[s, 1])} or later.")
    for s in np.flatnonzero(b[:, 1] - b[:, 0] < min_len)[:1]:
        raise DataError(f"{_span(b, s)} has {int(b[s, 1] - b[s, 0])} frames; each segment "
                        f"needs at least {min_len} (the learner's min_len_s): join it to a "
                        "neighbour or lengthen it.")
    return b


def _whole(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise EditError(f"{what} must be a whole number; got {value!r}.")
    return int(value)


def _pair(bounds: npt.ArrayLike, segment: object) -> tuple[npt.NDArray[np.int64], int]:
    """Bounds (copied) and ``segment``, checked to have a next segment."""
    b = np.array(bounds, dtype=np.int64).reshape(-1, 2)
    i = _whole(segment, "the segment")
    if not 0 <= i < len(b) - 1:
        raise EditError(f"no segment {i} followed by another; segments 0 to {len(b) - 2} "
                        f"have a next one (there are {len(b)} segments).")
    return b, i


def _frame_between(frame: object, lo: int, hi: int, what: str) -> int:
    f = _whole(frame, "the frame")
    if not lo <= f <= hi:
        raise EditError(f"frame {f} would leave {what} too short; choose a frame from {lo} "
                        f"to {hi}.")
    return f


def move_boundary(bounds: npt.ArrayLike, segment: int, frame: int, *, min_len: int
                  ) -> npt.NDArray[np.int64]:
    """(S, 2) bounds with the boundary between ``segment`` and ``segment + 1`` moved to
    ``frame``: the first now ends and the second starts there, both kept at least
    ``min_len`` frames long."""
    b, i = _pair(bounds, segment)
    if b[i, 1] != b[i + 1, 0]:
        raise EditError(f"{_span(b, i)} and {_span(b, i + 1)} do not meet (frames "
                        f"{int(b[i, 1])} to {int(b[i + 1, 0]) - 1} lie between them), so "
                        "they share no boundary to move; give the edited bounds whole "
                        "instead.")
    lo, hi = int(b[i, 0]) + min_len, int(b[i + 1, 1]) - min_len
    if lo > hi:
        raise EditError(f"segments {i} and {i + 1} have {int(b[i + 1, 1] - b[i, 0])} frames "
                        f"together, too few for two of at least {min_len}; join them "
                        "instead.")
    f = _frame_between(frame, lo, hi, f"segment {i} or {i + 1} (at least {min_len} frames "
                       "each)")
    if f == b[i, 1]:
        raise EditError(f"the boundary between segments {i} and {i + 1} is already at frame "
                        f"{f}.")
    b[i, 1] = b[i + 1, 0] = f
    return b


def split_segment(bounds: npt.ArrayLike, segment: int, frame: int, *, min_len: int
                  ) -> npt.NDArray[np.int64]:
    """(S + 1, 2) bounds with ``segment`` cut in two at ``frame`` (the second part starts
    there); both parts at least ``min_len`` frames long."""
    b = np.array(bounds, dtype=np.int64).reshape(-1, 2)
    i = _whole(segment, "the segment")
    if not 0 <= i < len(b):
        raise EditError(f"no segment {i}; segments are 0 to {len(b) - 1}.")
    a, e = int(b[i, 0]), int(b[i, 1])
    if e - a < 2 * min_len:
        raise EditError(f"{_span(b, i)} has {e - a} frames, too few to split into two of at "
                        f"least {min_len}.")
    f = _frame_between(frame, a + min_len, e - min_len, f"a part of segment {i} (at least "
                       f"{min_len} frames each)")
    return np.concatenate([b[:i], [[a, f], [f, e]], b[i + 1:]]).astype(np.int64)


def join_segments(bounds: npt.ArrayLike, segment: int) -> npt.NDArray[np.int64]:
    """(S - 1, 2) bounds with ``segment`` and ``segment + 1`` made one (frames between
    them, if any, join it too)."""
    b, i = _pair(bounds, segment)
    return np.concatenate([b[:i], [[b[i, 0], b[i + 1, 1]]], b[i + 2:]]).astype(np.int64)
