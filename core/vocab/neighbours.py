"""Nearest segments by an index: boundary-tolerant distances on candidate pairs only.

Not the path above ``memory_mb`` any more (that is the landmark MDS of
:mod:`core.vocab.landmarks`, which follows the all-pairs path's MDS points and keeps the
walks of 86_01 and 86_09 one primitive); ``DeriveParams(large="index")`` (``--large index``)
selects it.

:func:`~core.vocab.distance.segment_distances` compares every segment with every re-cut of
every other, S x S x V^2 distances held at once: 0.3 GB at ten minutes of motion (840
segments), 10 GB at an hour. The primitive-level ST-Isomap needs only each segment's few
nearest neighbours and the distance to the next segment in time. Those are found here:

1. every exemplar (time-normalised, n x d numbers) is projected on its leading principal
   components (a randomised SVD), where a KD-tree gives each segment its
   ``n_candidates`` nearest exemplars as candidates;
2. the boundary-tolerant distance (the same formula, the same arithmetic) is computed on
   the candidate pairs and on consecutive segments only, the re-cuts made for a block of
   segments at a time so that memory stays below ``memory_mb``;
3. the result is a sparse symmetric distance matrix (:class:`scipy.sparse.csr_matrix`)
   that :class:`~core.manifold.StIsomap` takes with ``metric="precomputed"``.

A neighbour the boundary tolerance brings in from far away in the plain distance (more
than ``n_candidates`` exemplars off) is missed. On pieces of CMU 86 and generated routines
(``bench/manifold_scaling.py``) the primitives agree with ST-Isomap on the all-pairs
distances on 0.968 of 1000 segments and 0.969 of 5000; with the all-pairs path as it stands
below ``memory_mb`` (classical MDS of the distances, then ST-Isomap of those points) on
0.76 and 0.71 only, because that MDS drops the distances' negative eigenvalues and moves the
neighbours (79% of the 5 nearest stay the same on ten minutes of motion). The all-pairs
distances given to ST-Isomap as they are would make both sides of ``memory_mb`` one method,
but were not taken (:mod:`core.vocab.distance`): in a collection of 86_01 and 86_09 they,
like this index, split the walks into a left and a right step where the MDS points keep
one walk primitive.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.spatial import cKDTree
from threadpoolctl import threadpool_limits

from core.errors import DataError
from core.vocab.distance import STORED_ZERO, shifted_exemplars
from core.vocab.normalize import time_normalise

__all__ = ["candidate_pairs", "pair_distances", "segment_neighbours", "principal_scores",
           "N_CANDIDATES", "N_INDEX_COMPONENTS", "STORED_ZERO"]

N_CANDIDATES = 64
"""Nearest exemplars in the index taken as candidates of each segment. The boundary
tolerance brings neighbours in from further off in the plain distance at low frame rates
(a 2-frame move of a 20-frame segment): on 1000 segments at 30 fps 24 candidates found
0.971 of the 5 nearest, 48 found 0.984 and 96 all of them."""

N_INDEX_COMPONENTS = 24
"""Principal components the index keeps (a KD-tree stays quick up to a few dozen)."""

def principal_scores(x: npt.NDArray[np.float64], n_components: int, *, seed: int = 0,
                     n_iter: int = 4) -> npt.NDArray[np.float64]:
    """(N, q) scores of the rows of ``x`` (N, F) on their leading q principal components,
    by a randomised range finder with ``n_iter`` power iterations (Halko et al. 2011),
    repeatable for one ``seed``."""
    n, f = x.shape
    q = max(1, min(n_components, n, f))
    mean = x.mean(axis=0)
    rng = np.random.default_rng(seed)
    width = min(f, q + 10)
    g = rng.standard_normal((f, width))
    y = x @ g - (mean @ g)[None, :]  # (N, w): the centred rows times a random matrix
    for _ in range(n_iter):
        y, _ = np.linalg.qr(y)
        z = x.T @ y - np.outer(mean, y.sum(axis=0))  # (F, w): centred x^T y
        z, _ = np.linalg.qr(z)
        y = x @ z - (mean @ z)[None, :]
    y, _ = np.linalg.qr(y)
    small = y.T @ x - np.outer(y.sum(axis=0), mean)  # (w, F): y^T of the centred rows
    _, _, vt = np.linalg.svd(small, full_matrices=False)
    ret: npt.NDArray[np.float64] = (x - mean) @ vt[:q].T
    return ret


def candidate_pairs(exemplars: npt.NDArray[np.float64], n_candidates: int = N_CANDIDATES,
                    n_components: int = N_INDEX_COMPONENTS) -> npt.NDArray[np.int64]:
    """(P, 2) int64 pairs i < j, unique: each segment with its ``n_candidates`` nearest
    exemplars on the leading principal components, and with the next segment in time.

    Args:
        exemplars: (S, F) time-normalised segments, flattened, in time order.
    """
    n = len(exemplars)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    z = principal_scores(exemplars, n_components)
    k = min(n_candidates + 1, n)
    _, idx = cKDTree(z).query(z, k=k)
    idx = np.asarray(idx, dtype=np.int64).reshape(n, k)
    rows = np.repeat(np.arange(n), k)
    i = np.r_[rows, np.arange(n - 1)]
    j = np.r_[idx.ravel(), np.arange(1, n)]
    a, b = np.minimum(i, j), np.maximum(i, j)
    keep = a != b
    key = np.unique(a[keep] * n + b[keep])
    return np.stack([key // n, key % n], axis=1)


def _directed(values: npt.NDArray[np.float64], bounds: npt.NDArray[np.int64],
              n_samples: int, shifts: npt.NDArray[np.int64], base: npt.NDArray[np.float64],
              owner: npt.NDArray[np.int64], target: npt.NDArray[np.int64],
              block: int, limits: npt.NDArray[np.int64] | None = None
              ) -> npt.NDArray[np.float64]:
    """min over the re-cuts v of ``owner`` of |x_owner^(v) - x_target|^2, per pair."""
    out = np.empty(len(owner))
    order = np.argsort(owner, kind="stable")
    own, tgt = owner[order], target[order]
    sq = np.einsum("if,if->i", base, base)
    starts = np.searchsorted(own, np.arange(0, len(bounds) + block, block))
    # Many small products: BLAS threads only wait on each other (and on other processes).
    with threadpool_limits(1):
        for lo in range(0, len(bounds), block):
            blk = np.arange(lo, min(lo + block, len(bounds)))
            a, e = starts[lo // block], starts[lo // block + 1]
            if a == e:
                continue
            var = shifted_exemplars(values, bounds[blk], n_samples, shifts,
                                    None if limits is None else limits[blk])  # (B, V^2, F)
            vsq = np.einsum("bvf,bvf->bv", var, var)
            seg_start = np.searchsorted(own[a:e], blk) + a
            seg_stop = np.searchsorted(own[a:e], blk, side="right") + a
            for s, (p, r) in zip(blk, zip(seg_start, seg_stop, strict=True), strict=True):
                if p == r:
                    continue
                t = tgt[p:r]
                # The same expansion as the all-pairs matrix, so the same round-off.
                d2 = sq[t][:, None] + vsq[s - lo][None, :] - 2.0 * base[t] @ var[s - lo].T
                out[order[p:r]] = d2.min(axis=1)
    return out


def _block(n_shifts: int, n_features: int, memory_mb: float) -> int:
    """Segments whose re-cuts fit in a quarter of ``memory_mb``."""
    per = 8 * n_shifts * n_shifts * n_features * 2  # the re-cuts and their products
    return int(max(1, min(4096, memory_mb * 2**20 / 4 // max(per, 1))))


def pair_distances(values: npt.ArrayLike, bounds: npt.ArrayLike, n_samples: int,
                   shifts: npt.ArrayLike, pairs: npt.ArrayLike, *,
                   exemplars: npt.NDArray[np.float64] | None = None,
                   memory_mb: float = 1024.0, limits: npt.ArrayLike | None = None
                   ) -> npt.NDArray[np.float64]:
    """(P,) boundary-tolerant distances of ``pairs`` (P, 2) of segments: the entries of
    :func:`~core.vocab.distance.segment_distances` at those pairs (0 where i == j).

    Args:
        values: (T, d) the vocabulary's channels per frame, radians.
        bounds: (S, 2) [start, stop) frames of the segments.
        n_samples: frames per time-normalised segment.
        shifts: (V,) whole-frame moves tried at each end.
        pairs: (P, 2) int segment indices.
        exemplars: (S, n, d) or (S, n * d) the time-normalised segments, when made already.
        memory_mb: the re-cuts are made for blocks of segments within this much memory.
        limits: (S, 2) [first, stop) frames each segment's ends may reach (its file's, in
            a collection); None: the motion's.
    """
    v = np.asarray(values, dtype=np.float64)
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    sh = np.asarray(shifts, dtype=np.int64).ravel()
    pr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if len(b) < 1 or not len(sh):
        raise DataError("segment distances need at least one segment and one shift.")
    if len(pr) and (pr.min() < 0 or pr.max() >= len(b)):
        raise DataError(f"pairs must index the {len(b)} segments; got indices from "
                        f"{pr.min()} to {pr.max()}.")
    base = (time_normalise(v, b, n_samples) if exemplars is None else exemplars
            ).reshape(len(b), -1)
    block = _block(len(sh), base.shape[1], memory_mb)
    both = _directed(v, b, n_samples, sh, base, np.r_[pr[:, 0], pr[:, 1]],
                     np.r_[pr[:, 1], pr[:, 0]], block,
                     None if limits is None else np.asarray(limits, dtype=np.int64)
                     ).reshape(2, -1)
    d = np.sqrt(np.maximum(both.min(axis=0), 0.0))
    ret: npt.NDArray[np.float64] = np.where(pr[:, 0] == pr[:, 1], 0.0, d)
    return ret


def segment_neighbours(values: npt.ArrayLike, bounds: npt.ArrayLike, n_samples: int,
                       shifts: npt.ArrayLike, *,
                       exemplars: npt.NDArray[np.float64] | None = None,
                       n_candidates: int = N_CANDIDATES, memory_mb: float = 1024.0,
                       limits: npt.ArrayLike | None = None) -> sp.csr_matrix:
    """Sparse symmetric (S, S) boundary-tolerant distances of each segment to its candidate
    neighbours (:func:`candidate_pairs`) and to the segments before and after it in time.

    Identical segments are stored as :data:`STORED_ZERO` (an absent entry reads as 0); the
    diagonal is empty. Arguments as :func:`pair_distances`.
    """
    v = np.asarray(values, dtype=np.float64)
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    base = (time_normalise(v, b, n_samples) if exemplars is None else exemplars
            ).reshape(len(b), -1)
    # Small products throughout: BLAS threads would only wait on each other.
    with threadpool_limits(1):
        pairs = candidate_pairs(base, n_candidates)
        d = np.maximum(pair_distances(v, b, n_samples, shifts, pairs, exemplars=base,
                                      memory_mb=memory_mb, limits=limits), STORED_ZERO)
    n = len(b)
    m = sp.coo_matrix((np.r_[d, d], (np.r_[pairs[:, 0], pairs[:, 1]],
                                     np.r_[pairs[:, 1], pairs[:, 0]])), shape=(n, n))
    return m.tocsr()
