"""Segments as points by landmark MDS of their boundary-tolerant distances.

Below ``memory_mb`` the segments are the points of a classical MDS of all their pairwise
distances (:func:`~core.vocab.distance.distance_points`). Above it the same points are
approximated by landmark MDS (de Silva and Tenenbaum 2004): L landmark segments are
chosen, the boundary-tolerant distance of every segment to each landmark is computed
(the formula and arithmetic of :func:`~core.vocab.distance.segment_distances`, S x L
instead of S x S), the L x L block is embedded by classical MDS with every direction of
positive variance kept, as :func:`~core.vocab.distance.distance_points` does, and every
segment is placed by distance-based triangulation:

.. math:: y_i = -\\tfrac12\\, \\Lambda_+^{-1/2} V_+^\\top (\\delta_i - \\bar\\delta)

with :math:`\\delta_i` the squared distances of segment i to the landmarks and
:math:`\\bar\\delta` each landmark's mean squared distance to the landmarks. A landmark
lands where the MDS of the block puts it. The points go down the same path as below
``memory_mb`` (ST-Isomap of points, sweep-and-prune).

How close it comes (``bench/manifold_scaling.py``, 30 fps pieces of CMU 86 and generated
routines): the primitives agree with the all-pairs path's on 0.86 of 1000 segments and
0.83 of 5000 with 400 landmarks, where the index of :mod:`core.vocab.neighbours` agreed on
0.76 and 0.71. More landmarks do not close the gap (5000 segments: 0.81 with 300, 600 or
1000), because that path is itself this sensitive: its distances perturbed by 0.1%
(relative normal noise) move its own primitives to 0.88-0.90 agreement, by 1% to 0.66
(``--perturb``); triangulation is off by about that much.

Cost: S x L distances, 225 s for 20000 segments at 30 fps (255 s in all, 1.3 GB peak),
367 s for 50000 (466 s, 3.1 GB); there one primitive takes 0.80 and 0.93 of the segments
(sweep-and-prune joins them, as it did on the index's distances: 0.94 at 50000). An hour of
120 fps files (5071 segments, ``bench/derive_scaling.py --collection --jobs 2``) derives
in 134 s wall, 90 s CPU, 2.64 GB at a load of 3.3 (the index: 115 s, 67 s, 2.61 GB at 6.5).
In the collection of 86_01 and 86_09 (95 segments) the walks stay one primitive with all
of them as landmarks and with 40, not with 20 or 80 (the index split them too).

References:
    V. de Silva, J. B. Tenenbaum, "Sparse multidimensional scaling using landmark points",
    Stanford technical report, 2004.
"""

from __future__ import annotations

import uuid

import numpy as np
import numpy.typing as npt
from threadpoolctl import threadpool_limits

from core.errors import DataError
from core.manifold import classical_mds
from core.parallel import Executor, blocks, cached, current, run_all, run_here
from core.vocab.distance import (
    DISTANCE_BLOCKS,
    _variants,
    nearest_recut_sq,
    positive_directions,
    shifted_cuts,
)
from core.vocab.neighbours import principal_scores
from core.vocab.normalize import time_normalise

__all__ = ["choose_landmarks", "landmark_distances", "landmark_points", "N_LANDMARKS"]

N_LANDMARKS = 400
"""Landmark segments. On 1000 segments (``bench/manifold_scaling.py``) the primitives'
agreement with the all-pairs path went 0.75, 0.73, 0.86, 0.88 with 100, 200, 400 and 700
landmarks; on 5000, 0.81 with 300, 600 and 1000: 400 is where it stops gaining, and the
distances cost S x L."""


def choose_landmarks(exemplars: npt.NDArray[np.float64], n_landmarks: int,
                     n_components: int = 24) -> npt.NDArray[np.int64]:
    """(L,) int64 sorted indices of ``n_landmarks`` segments chosen by max-min (each next
    one the segment furthest from those chosen) on the exemplars' leading principal
    components, starting from the segment furthest from their mean: spread over every
    kind of segment, repeatable.

    Args:
        exemplars: (S, F) time-normalised segments, flattened.
    """
    n = len(exemplars)
    k = min(n_landmarks, n)
    z = principal_scores(exemplars, n_components)  # (S, q)
    first = int(np.argmax(np.einsum("iq,iq->i", z, z)))
    chosen = np.empty(k, dtype=np.int64)
    chosen[0] = first
    near = np.linalg.norm(z - z[first], axis=1)  # (S,) distance to the nearest chosen
    for m in range(1, k):
        nxt = int(np.argmax(near))
        chosen[m] = nxt
        np.minimum(near, np.linalg.norm(z - z[nxt], axis=1), out=near)
    ret: npt.NDArray[np.int64] = np.sort(chosen)
    return ret


def _block_to_landmarks(values: npt.NDArray[np.float64], cuts: npt.NDArray[np.int64],
                        n_samples: int, base: npt.NDArray[np.float64],
                        lm_base: npt.NDArray[np.float64], lm_flat: npt.NDArray[np.float64]
                        ) -> npt.NDArray[np.float64]:
    """(B, L) boundary-tolerant distances of a block of segments to the landmarks.

    Args:
        values: (T', d) the frames the block's (V^2, B, 2) ``cuts`` read (cuts relative).
        base: (B, F) the block's exemplars; lm_base (L, F) the landmarks'; lm_flat
            (L * V^2, F) the landmarks' re-cuts, landmark major.
    """
    with threadpool_limits(1):  # one task per core on an executor
        var = _variants(values, cuts, n_samples)  # (B, V^2, F)
        flat = var.reshape(-1, var.shape[2])
        # segment_distances' arithmetic, so the same round-off.
        a = nearest_recut_sq(lm_base, flat, len(var))  # (L, B) landmark vs re-cuts
        b = nearest_recut_sq(base, lm_flat, len(lm_base))  # (B, L) segment vs re-cuts
    ret: npt.NDArray[np.float64] = np.sqrt(np.maximum(np.minimum(a.T, b), 0.0))
    return ret


def _pool_block(key: str, lm_frames: npt.NDArray[np.float64], lm_cuts: npt.NDArray[np.int64],
                values: npt.NDArray[np.float64], cuts: npt.NDArray[np.int64], n_samples: int,
                base: npt.NDArray[np.float64], lm_base: npt.NDArray[np.float64]
                ) -> npt.NDArray[np.float64]:
    """:func:`_block_to_landmarks` in a worker, the landmarks' re-cuts made once there."""
    lm_flat = cached(key, lambda: _variants(lm_frames, lm_cuts, n_samples)
                     .reshape(-1, base.shape[1]))
    return _block_to_landmarks(values, cuts, n_samples, base, lm_base, lm_flat)


def landmark_distances(values: npt.ArrayLike, bounds: npt.ArrayLike, n_samples: int,
                       shifts: npt.ArrayLike, landmarks: npt.ArrayLike, *,
                       exemplars: npt.NDArray[np.float64] | None = None,
                       memory_mb: float = 1024.0, limits: npt.ArrayLike | None = None,
                       executor: Executor | None = None) -> npt.NDArray[np.float64]:
    """(S, L) boundary-tolerant distances of every segment to each landmark: the columns
    ``landmarks`` of :func:`~core.vocab.distance.segment_distances` (0 for a landmark and
    itself), made for blocks of segments within ``memory_mb``.

    Args:
        values: (T, d) the vocabulary's channels per frame, radians.
        bounds: (S, 2) [start, stop) frames of the segments.
        n_samples: frames per time-normalised segment.
        shifts: (V,) whole-frame moves tried at each end.
        landmarks: (L,) int indices of the landmark segments.
        exemplars: (S, n, d) or (S, n * d) the time-normalised segments, when made already.
        memory_mb: the re-cuts and products of a block stay within a quarter of this.
        limits: (S, 2) [first, stop) frames each segment's ends may reach (its file's, in
            a collection); None: the motion's.
        executor: the blocks run there (default :func:`core.parallel.current`), with the
            same distances bit for bit.
    """
    v = np.asarray(values, dtype=np.float64)
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    sh = np.asarray(shifts, dtype=np.int64).ravel()
    lm = np.asarray(landmarks, dtype=np.int64).ravel()
    n = len(b)
    if n < 1 or not len(sh) or not len(lm):
        raise DataError("landmark distances need at least one segment, shift and landmark.")
    if lm.min() < 0 or lm.max() >= n:
        raise DataError(f"landmarks must index the {n} segments; got {lm.min()} to "
                        f"{lm.max()}.")
    base = (time_normalise(v, b, n_samples) if exemplars is None else exemplars
            ).reshape(n, -1)  # (S, F)
    cuts = shifted_cuts(b, len(v), sh, limits)  # (V^2, S, 2) frames
    v2, f = len(cuts), base.shape[1]
    per = 8 * v2 * (f + 2 * len(lm))  # a segment's re-cuts and its two products
    # At least DISTANCE_BLOCKS blocks, here or on an executor: the same blocks, so the
    # same round-off either way.
    size = int(max(1, min(memory_mb * 2**20 / 4 // per, -(-n // DISTANCE_BLOCKS))))
    pool = current() if executor is None else executor
    lm_base = base[lm]  # (L, F), one copy that every block shares
    spans = [(int(cuts[:, a:e, 0].min()), int(cuts[:, a:e, 1].max()))
             for a, e in blocks(n, size)]
    if pool is None:
        lm_flat = _variants(v, cuts[:, lm], n_samples).reshape(-1, f)  # (L V^2, F)
        parts = run_here(_block_to_landmarks,
                         [(v[lo:hi], cuts[:, a:e] - lo, n_samples, base[a:e], lm_base,
                           lm_flat)
                          for (a, e), (lo, hi) in zip(blocks(n, size), spans, strict=True)])
    else:
        # The landmarks' re-cuts (L V^2 F numbers, 250 MB at an hour of 120 fps motion)
        # are made once in each worker from their frames, not shipped with every task.
        lo_l, hi_l = cuts[:, lm, 0].min(axis=0), cuts[:, lm, 1].max(axis=0)  # (L,)
        at = np.r_[0, np.cumsum(hi_l - lo_l)[:-1]]  # (L,) each one's frames in lm_frames
        lm_frames = np.concatenate([v[a:e] for a, e in zip(lo_l, hi_l, strict=True)])
        lm_cuts = cuts[:, lm] - (lo_l - at)[None, :, None]  # (V^2, L, 2)
        key = f"p2v-landmarks-{uuid.uuid4().hex}"
        tasks = [(key, lm_frames, lm_cuts, v[lo:hi], cuts[:, a:e] - lo, n_samples,
                  base[a:e], lm_base)
                 for (a, e), (lo, hi) in zip(blocks(n, size), spans, strict=True)]
        parts = run_all(pool, _pool_block, tasks)
    d = np.concatenate(parts, axis=0)  # (S, L)
    d[lm, np.arange(len(lm))] = 0.0
    # The landmark block symmetric, as segment_distances makes every pair.
    block = d[lm]
    d[lm] = np.minimum(block, block.T)
    return d


def landmark_points(values: npt.ArrayLike, bounds: npt.ArrayLike, n_samples: int,
                    shifts: npt.ArrayLike, *, n_landmarks: int | None = None,
                    exemplars: npt.NDArray[np.float64] | None = None,
                    memory_mb: float = 1024.0, limits: npt.ArrayLike | None = None,
                    executor: Executor | None = None) -> npt.NDArray[np.float64]:
    """(S, q) segments as points by landmark MDS of their boundary-tolerant distances, q
    the landmark block's directions of positive variance; arguments as
    :func:`landmark_distances`, ``n_landmarks`` of them (:func:`choose_landmarks`;
    None: :data:`N_LANDMARKS`)."""
    v = np.asarray(values, dtype=np.float64)
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    n = len(b)
    base = (time_normalise(v, b, n_samples) if exemplars is None else exemplars
            ).reshape(n, -1)
    if n < 2:
        return np.zeros((n, 1))
    lm = choose_landmarks(base, max(2, N_LANDMARKS if n_landmarks is None else n_landmarks))
    delta = landmark_distances(v, b, n_samples, shifts, lm, exemplars=base,
                               memory_mb=memory_mb, limits=limits, executor=executor)
    core_d = delta[lm]  # (L, L)
    res = classical_mds(core_d, len(lm) - 1)
    keep = positive_directions(res.eigenvalues)  # as distance_points keeps them
    if not keep.any():
        return np.zeros((n, 1))
    pinv = res.embedding[:, keep] / res.eigenvalues[keep]  # (L, q): V / sqrt(lambda)
    sq = np.square(core_d).mean(axis=0)  # (L,) mean squared distance to each landmark
    ret: npt.NDArray[np.float64] = -0.5 * (np.square(delta) - sq[None, :]) @ pinv
    return ret
