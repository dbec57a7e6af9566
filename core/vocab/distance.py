"""Distances between segments that a few frames of boundary jitter do not change.

Two performances of one motion are cut where the segmentation finds the ends of swings, and
on noisy input (a capture) those ends move by a few frames: a boundary 2 frames late on a
15-frame segment stretches every sample of its time-normalised exemplar by 13%, and two
instances of a kick can look further apart than a kick and a step. The distance between
segments i and j is therefore the smallest distance between i's exemplar and j's exemplar
re-cut with each end moved by up to ``max_shift_s``:

.. math:: D_{ij} = \\min\\big(\\min_{u, v} \\lVert x_i - x_j^{(u, v)} \\rVert,\\;
          \\min_{u, v} \\lVert x_j - x_i^{(u, v)} \\rVert\\big)

with :math:`x^{(u, v)}` the segment cut at :math:`[a + u, b + v)` and time-normalised. The
manifold learners take points, so the distances are given to them as the coordinates of a
classical MDS of :math:`D` (every direction of positive variance kept), whose Euclidean
distances are :math:`D` wherever :math:`D` is Euclidean.

:func:`stored_distances` gives ST-Isomap :math:`D` itself instead (``metric="precomputed"``,
as the index of :mod:`core.vocab.neighbours` does above ``memory_mb``). Scored against the
MDS points (``bench/exact_distances.py``) it changes no behaviour of one motion (the
windows do not read the primitives); it leaves more segments unassigned (0.139 to 0.158 of
the suite's, long-bvh 0.33 to 0.44), and with those counted as one more primitive its
primitives are less homogeneous on six of the nine groups; across files it joins 2 more
behaviours wrongly (``bench/collection_suite.py``) and splits the walks of 86_01 and 86_09
into a left and a right step. So it is not the default.

On CMU 86_01 at 30 fps with 0.02 rad of frame-correlated noise (``bench/vocab_scores.py``)
behaviour accuracy goes from 0.914 to 0.988 mean over six seeds; on the captured 86_01 at
seven resolutions, 128-224^3 (``bench/capture_vocab.py``), from 0.77-0.99 to 0.95-0.99. The
clean 86_01 goes from 1.000 to 0.989 (one of its six behaviour boundaries falls outside
the labelled transition window), 86_09 stays at 0.930.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from core.errors import DataError
from core.manifold import classical_mds
from core.parallel import Executor, blocks, current, run_all, run_here, share
from core.vocab.normalize import time_normalise

__all__ = ["boundary_shifts", "shifted_cuts", "shifted_exemplars", "segment_distances",
           "distance_points", "stored_distances", "exact_distance_bytes", "nearest_recut_sq",
           "positive_directions", "STORED_ZERO"]

STORED_ZERO = 1e-12
"""Distance stored for identical segments: a sparse matrix reads an absent entry as 0."""


def boundary_shifts(max_shift_s: float, fps: float, n_shifts: int = 5) -> npt.NDArray[np.int64]:
    """(V,) distinct whole-frame moves of a boundary, evenly over +-``max_shift_s``, 0 in."""
    s = np.round(np.linspace(-max_shift_s, max_shift_s, max(1, n_shifts)) * fps)
    return np.unique(np.r_[s, 0.0]).astype(np.int64)


DISTANCE_BLOCKS = 16
"""Blocks of segments :func:`segment_distances` re-cuts and compares one at a time, each a
task on an executor."""


def shifted_cuts(bounds: npt.ArrayLike, n_frames: int, shifts: npt.ArrayLike,
                 limits: npt.ArrayLike | None = None) -> npt.NDArray[np.int64]:
    """(V^2, S, 2) int64 [start, stop) frames of every segment re-cut with its start moved
    by each shift and its end by each shift (start shift major): an end moves at most a
    quarter of its segment, never past the motion's ends (or the (S, 2) [first, stop)
    ``limits`` of each segment's file, in a collection), and a cut keeps 2 frames."""
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    sh = np.asarray(shifts, dtype=np.int64).ravel()
    lim = np.tile(np.array([0, n_frames], dtype=np.int64), (len(b), 1)) if limits is None \
        else np.asarray(limits, dtype=np.int64).reshape(-1, 2)
    quarter = np.maximum((b[:, 1] - b[:, 0]) // 4, 0)
    out = np.empty((len(sh) ** 2, len(b), 2), dtype=np.int64)
    for k, (du, dv) in enumerate((du, dv) for du in sh for dv in sh):
        u = np.clip(du, -quarter, quarter)
        w = np.clip(dv, -quarter, quarter)
        cut = np.stack([np.clip(b[:, 0] + u, lim[:, 0], lim[:, 1] - 2), b[:, 1] + w], axis=1)
        cut[:, 1] = np.clip(cut[:, 1], cut[:, 0] + 2, lim[:, 1])
        out[k] = cut
    return out


def _variants(values: npt.NDArray[np.float64], cuts: npt.NDArray[np.int64], n_samples: int
              ) -> npt.NDArray[np.float64]:
    """(S, V^2, F) exemplars of (V^2, S, 2) [start, stop) cuts of (T, d) ``values``."""
    n_seg = cuts.shape[1]
    out = np.empty((n_seg, len(cuts), n_samples * values.shape[1]))
    for k, c in enumerate(cuts):
        out[:, k] = time_normalise(values, c, n_samples).reshape(n_seg, -1)
    return out


def _block_distances(values: npt.NDArray[np.float64], cuts: npt.NDArray[np.int64],
                     n_samples: int, base: npt.NDArray[np.float64]
                     ) -> npt.NDArray[np.float64]:
    """(S_i, S_j) float64 smallest squared distance of each exemplar of ``base`` (S_i, F)
    to the re-cuts (V^2, S_j, 2) of a block of segments j of (T', d) ``values``."""
    # One BLAS thread: OpenBLAS's threaded product rounds differently from its
    # single-threaded one, and a block must be the same number on any worker and here.
    with threadpool_limits(1):
        var = _variants(values, cuts, n_samples)  # (S_j, V^2, F)
        return nearest_recut_sq(base, var.reshape(-1, var.shape[2]), len(var))


def nearest_recut_sq(x: npt.NDArray[np.float64], recuts: npt.NDArray[np.float64],
                     n_segments: int) -> npt.NDArray[np.float64]:
    """(A, B) float64 smallest squared distance of each row of ``x`` (A, F) to the re-cuts
    of each of ``n_segments`` segments, ``recuts`` (B V^2, F) segment major:
    |x_i - y_jk|^2 by one matrix product (BLAS) instead of A * B * V^2 subtractions, the
    same arithmetic wherever a boundary-tolerant distance is made."""
    d2 = (np.einsum("if,if->i", x, x)[:, None] + np.einsum("kf,kf->k", recuts, recuts)[None]
          - 2.0 * x @ recuts.T).reshape(len(x), n_segments, -1)  # (A, B, V^2)
    ret: npt.NDArray[np.float64] = d2.min(axis=2)
    return ret


def shifted_exemplars(values: npt.NDArray[np.float64], bounds: npt.ArrayLike,
                      n_samples: int, shifts: npt.ArrayLike,
                      limits: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
    """(S, V^2, n * d) float64 time-normalised exemplars of every re-cut of
    :func:`shifted_cuts`, flattened; ``values`` (T, d) the channels per frame."""
    return _variants(values, shifted_cuts(bounds, len(values), shifts, limits), n_samples)


def exact_distance_bytes(n_segments: int, n_shifts: int, n_features: int) -> int:
    """Bytes of all pairs for ``n_segments`` segments, ``n_shifts`` moves of each end and
    exemplars of ``n_features`` (n * d) numbers: the (S, S, V^2) squared distances twice
    over (the product and the sum) and the re-cut exemplars, which decide when a
    derivation compares each segment with its nearest only. (:func:`segment_distances`
    holds one block of them at a time, :data:`DISTANCE_BLOCKS`.)"""
    v2 = n_shifts * n_shifts
    return 8 * (2 * n_segments * n_segments * v2 + n_segments * v2 * n_features)


def segment_distances(values: npt.ArrayLike, bounds: npt.ArrayLike, n_samples: int,
                      shifts: npt.ArrayLike, limits: npt.ArrayLike | None = None, *,
                      exemplars: npt.NDArray[np.float64] | None = None,
                      executor: Executor | None = None
                      ) -> npt.NDArray[np.float64]:
    """(S, S) boundary-tolerant distances between the segments of a motion.

    Args:
        values: (T, d) the vocabulary's channels per frame, radians.
        bounds: (S, 2) [start, stop) frames of the segments.
        n_samples: frames per time-normalised segment.
        shifts: (V,) whole-frame moves tried at each end (:func:`boundary_shifts`); an end
            moves at most a quarter of its segment, and never past the motion's ends.
        limits: (S, 2) [first, stop) frames each segment's ends may reach (the file it
            lies in, in a collection, :mod:`core.vocab.sources`); None: the motion's.
        exemplars: (S, n, d) the segments time-normalised already
            (:func:`~core.vocab.normalize.time_normalise`); None: normalised here.
        executor: re-cuts and compares the blocks of segments there (a cluster's; default
            :func:`core.parallel.current`); each block is computed as here, so the
            distances are the same bit for bit.

    Returns:
        Symmetric, zero on the diagonal, at most the plain distance between the exemplars.
    """
    v = np.asarray(values, dtype=np.float64)
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    sh = np.asarray(shifts, dtype=np.int64).ravel()
    n_seg = len(b)
    if n_seg < 1 or not len(sh):
        raise DataError("segment distances need at least one segment and one shift.")
    base = (time_normalise(v, b, n_samples) if exemplars is None else exemplars
            ).reshape(n_seg, -1)  # (S, F)
    cut_all = shifted_cuts(b, len(v), sh, limits)  # (V^2, S, 2) frames
    # Blocks of segments j, each re-cut from the frames its cuts read and compared with
    # every exemplar i in a task of its own, here or on the executor alike: one block's
    # (S, S_j V^2) squared distances at a time instead of all, and only their (S, S_j)
    # minima come back.
    pool = current() if executor is None else executor
    every = base if pool is None else share(pool, base)  # to a cluster's workers once
    tasks = []
    for a, e in blocks(n_seg, -(-n_seg // DISTANCE_BLOCKS)):
        lo, hi = int(cut_all[:, a:e, 0].min()), int(cut_all[:, a:e, 1].max())
        tasks.append((v[lo:hi], cut_all[:, a:e] - lo, n_samples, every))
    if pool is not None:
        parts = run_all(pool, _block_distances, tasks)
    else:
        parts = run_here(_block_distances, tasks)
    d2 = np.concatenate(parts, axis=1)  # (S_i, S_j)
    d = np.sqrt(np.maximum(d2, 0.0))
    d = np.minimum(d, d.T)
    np.fill_diagonal(d, 0.0)
    ret: npt.NDArray[np.float64] = d
    return ret


def stored_distances(distances: npt.ArrayLike) -> sp.csr_matrix:
    """All-pairs ``distances`` (S, S) as the sparse symmetric (S, S) matrix that
    :class:`~core.manifold.StIsomap` takes with ``metric="precomputed"``: every pair
    stored, identical segments as :data:`STORED_ZERO`, the diagonal empty."""
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1]:
        raise DataError(f"distances must be a square matrix; got shape {d.shape}.")
    n = len(d)
    off = ~np.eye(n, dtype=bool)  # (S, S)
    rows, cols = np.nonzero(off)
    return sp.csr_matrix((np.maximum(d[off], STORED_ZERO), (rows, cols)), shape=(n, n))


def distance_points(distances: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(S, q) coordinates whose Euclidean distances approximate ``distances`` (S, S):
    classical MDS keeping every direction of positive variance. Negative eigenvalues are
    dropped, which moves neighbours (on ten minutes of motion 79% of each segment's 5
    nearest stay)."""
    d = np.asarray(distances, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1]:
        raise DataError(f"distances must be a square matrix; got shape {d.shape}.")
    n = len(d)
    if n < 2:
        return np.zeros((n, 1))
    res = classical_mds(d, n - 1)
    keep = positive_directions(res.eigenvalues)
    return res.embedding[:, keep] if keep.any() else np.zeros((n, 1))


def positive_directions(eigenvalues: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """(q,) bool: the directions of an MDS (eigenvalues in decreasing order) that have
    positive variance, above round-off of the largest."""
    ret: npt.NDArray[np.bool_] = eigenvalues > 1e-9 * max(float(eigenvalues[0]), 1e-300)
    return ret
