"""Primitive feature groups: spatio-temporal Isomap of segments, then sweep-and-prune."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from core.cluster import SweepAndPrune
from core.manifold import DIFF_BLOCK, StIsomap

__all__ = ["cluster_primitives", "transition_matrix", "renumber", "unassign_rare",
           "UNASSIGNED"]

UNASSIGNED = -1
"""Primitive label of a segment that fits no primitive."""

REACH = 8.0
"""Sweep-and-prune runs within the components of the embedded segments closer than this
many thresholds. Its groups kept to them on every trial of the suite and CMU 86 and at 1k
to 20k segments of ``bench/manifold_scaling.py`` (no label changed; 4 thresholds changed
some at 20k); with more segments the shadows of hundreds of such components filled every
gap on all six axes: one group held 55% of the 5242 segments of 60 minutes of
``bench/long_motion.py`` and 94% of 50k segments."""


def renumber(labels: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Labels renumbered 0, 1, ... in order of first appearance; negative ones stay -1."""
    lab = np.asarray(labels, dtype=np.int64)
    out = np.full(lab.shape, UNASSIGNED, dtype=np.int64)
    ok = lab >= 0
    if ok.any():
        _, first, inv = np.unique(lab[ok], return_index=True, return_inverse=True)
        order = np.argsort(np.argsort(first))
        out[ok] = order[inv]
    return out


def unassign_rare(labels: npt.ArrayLike, points: npt.ArrayLike, *, min_instances: int,
                  attach: float = 1.0) -> npt.NDArray[np.int64]:
    """Primitives performed fewer than ``min_instances`` times dissolved.

    A primitive is a movement done again and again; a group of one or two segments is a
    transition or a one-off. Each of their segments joins the primitive of its nearest
    segment among the frequent primitives when it lies as close to it as that
    primitive's instances lie to one another (``attach`` times the primitive's median
    nearest-neighbour distance), and is otherwise :data:`UNASSIGNED`.

    Args:
        labels: (S,) int primitive of each segment.
        points: (S, F) segments as points whose distances are the segment distances, or a
            sparse (S, S) matrix of the distances (every pair,
            :func:`core.vocab.distance.stored_distances`, or of candidate neighbours,
            :func:`core.vocab.neighbours.segment_neighbours`): nearest segments are then
            looked for among the stored entries.
        min_instances: fewest segments of a primitive; 1 keeps every primitive.

    Returns:
        (S,) int64 labels renumbered by first appearance, -1 for unassigned segments.
    """
    if sp.issparse(points):
        return _unassign_rare_sparse(np.asarray(labels, dtype=np.int64),
                                     sp.coo_matrix(points), min_instances, attach)
    lab = np.asarray(labels, dtype=np.int64).copy()
    pts = np.asarray(points, dtype=np.float64)
    sizes = np.bincount(lab[lab >= 0], minlength=1)
    rare = (lab < 0) | (sizes[np.maximum(lab, 0)] < min_instances)
    if not rare.any() or rare.all():  # nothing to dissolve, or nothing to join them to
        return renumber(lab)
    keep = np.flatnonzero(~rare)
    tree = cKDTree(pts[keep]) if pts.shape[1] <= 20 else None
    # Each frequent primitive's own scale: median distance of an instance to its nearest
    # other instance.
    scale = {}
    for p in np.unique(lab[keep]):
        m = pts[lab == p]
        scale[int(p)] = float(np.median(_nearest_other(m)))
    out = lab.copy()
    todo = np.flatnonzero(rare)
    if tree is None and len(keep) > _EXACT_MAX:
        # Nearest frequent segment by matrix products (BLAS) in blocks, its distance exact.
        pk = pts[keep]
        sq = np.einsum("ij,ij->i", pk, pk)
        for a in range(0, len(todo), 1024):
            s_blk = todo[a:a + 1024]
            q = pts[s_blk]
            j = (sq[None, :] - 2.0 * (q @ pk.T)).argmin(axis=1)  # (B,)
            dist = np.linalg.norm(q - pk[j], axis=1)
            p_blk = lab[keep[j]]
            ok = dist <= attach * np.array([scale[int(p)] for p in p_blk])
            out[s_blk] = np.where(ok, p_blk, UNASSIGNED)
        return renumber(out)
    for s in todo:
        if tree is not None:
            dist, j = tree.query(pts[s])
        else:
            dd = np.linalg.norm(pts[keep] - pts[s], axis=1)
            j = int(np.argmin(dd))
            dist = dd[j]
        p = int(lab[keep[int(j)]])
        out[s] = p if dist <= attach * scale[p] else UNASSIGNED
    return renumber(out)


_EXACT_MAX = 2048
"""Up to this many points the nearest other point is found from the differences
themselves; above it (a primitive of thousands of segments in hundreds of dimensions,
above memory_mb) by matrix products, in row blocks, the distance then taken exactly."""


def _nearest_other(m: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(M,) distance of each row of ``m`` (M, q) to its nearest other row."""
    near = np.empty(len(m))
    if len(m) <= _EXACT_MAX:
        # Rows in blocks of DIFF_BLOCK differences; the same numbers as whole.
        step = max(1, DIFF_BLOCK // max(1, m.size))
        for a in range(0, len(m), step):
            d = np.linalg.norm(m[a:a + step, None] - m[None], axis=2)  # (B, M)
            d[np.arange(len(d)), np.arange(a, a + len(d))] = np.inf
            near[a:a + step] = d.min(axis=1)
        return near
    sq = np.einsum("ij,ij->i", m, m)
    for a in range(0, len(m), 1024):
        b = min(len(m), a + 1024)
        d2 = sq[a:b, None] + sq[None, :] - 2.0 * (m[a:b] @ m.T)  # (B, M)
        d2[np.arange(b - a), np.arange(a, b)] = np.inf
        j = d2.argmin(axis=1)
        near[a:b] = np.linalg.norm(m[a:b] - m[j], axis=1)
    return near


def _unassign_rare_sparse(labels: npt.NDArray[np.int64], dist: sp.coo_matrix,
                         min_instances: int, attach: float) -> npt.NDArray[np.int64]:
    lab = labels.copy()
    sizes = np.bincount(lab[lab >= 0], minlength=1)
    rare = (lab < 0) | (sizes[np.maximum(lab, 0)] < min_instances)
    if not rare.any() or rare.all():
        return renumber(lab)
    r, c, w = dist.row, dist.col, dist.data
    off = r != c
    r, c, w = r[off], c[off], w[off]
    # Each frequent primitive's scale: median over its instances of the distance to the
    # nearest other instance among the stored neighbours.
    same = (lab[r] == lab[c]) & ~rare[r]
    nearest = np.full(len(lab), np.inf)
    np.minimum.at(nearest, r[same], w[same])
    scale = {}
    for p in np.unique(lab[~rare]):
        d = nearest[(lab == p) & np.isfinite(nearest)]
        scale[int(p)] = float(np.median(d)) if len(d) else 0.0
    out = lab.copy()
    out[rare] = UNASSIGNED
    to = rare[r] & ~rare[c]  # a rare segment and a frequent neighbour
    r, c, w = r[to], c[to], w[to]
    order = np.lexsort((c, w, r))
    r, c, w = r[order], c[order], w[order]
    first = np.r_[True, r[1:] != r[:-1]] if len(r) else np.zeros(0, dtype=bool)
    for s, j, d in zip(r[first], c[first], w[first], strict=True):
        p = int(lab[j])
        out[s] = p if d <= attach * scale[p] else UNASSIGNED
    return renumber(out)


def cluster_primitives(points: npt.NDArray[np.float64], *, n_neighbors: int, c_ctn: float,
                       c_offset: float, n_components: int, gap: float,
                       threshold: float | None, ctn_support: int = 0, n_jobs: int = 1,
                       breaks: npt.ArrayLike | None = None
                       ) -> tuple[npt.NDArray[np.int64], StIsomap, float]:
    """Primitive label of every segment.

    Args:
        points: (S, F) time-normalised segments, flattened, in time order; or a sparse
            (S, S) matrix of their distances (every pair,
            :func:`core.vocab.distance.stored_distances`, or each one's candidate
            neighbours, :func:`core.vocab.neighbours.segment_neighbours`).
        gap: sweep-and-prune threshold in units of the median nearest-neighbour distance
            (ST-Isomap collapses common temporal neighbours far below that unit, so a gap
            of half of it separates groups and nothing inside one). Groups never join
            points that no chain of steps shorter than :data:`REACH` thresholds links.
        threshold: an absolute threshold instead, in embedding units.
        ctn_support: spatial neighbours a CTN pair must share (``StIsomap``).
        breaks: (S,) bool, True where segment i + 1 does not follow segment i (another
            file of a collection); None: each follows the one before.

    Returns:
        (S,) int64 labels numbered by first appearance, the fitted ST-Isomap, the threshold.
    """
    st = StIsomap(n_neighbors=n_neighbors, n_components=n_components, c_ctn=c_ctn, c_atn=1.0,
                  c_offset=c_offset, ctn_support=ctn_support, n_jobs=n_jobs,
                  metric="precomputed" if sp.issparse(points) else "euclidean"
                  ).fit(points, breaks=breaks)
    thr = gap * st.scale_ if threshold is None else threshold
    labels = SweepAndPrune(threshold=thr, reach=REACH * thr).fit_predict(st.embedding_)
    geo = getattr(st, "geodesic_dist_", None)
    if geo is not None:
        labels = join_close_clusters(labels, geo, thr)
    elif sp.issparse(points):
        # Landmark geodesics: the pairs within the threshold by searches that stop there.
        labels = join_close_clusters(labels, close_pairs(st.graph_, thr), thr)
    return renumber(labels), st, float(thr)


def close_pairs(graph: sp.csr_matrix, threshold: float, block: int = 256) -> sp.csr_matrix:
    """Sparse (N, N) geodesic distances below ``threshold`` on ``graph`` (the others
    absent), by Dijkstra searches that stop at the threshold, ``block`` sources at a time."""
    n = graph.shape[0]
    rows, cols, vals = [], [], []
    for a in range(0, n, block):
        src = np.arange(a, min(n, a + block))
        d = dijkstra(graph, directed=True, indices=src, limit=threshold)
        i, j = np.nonzero(d < threshold)
        rows.append(src[i])
        cols.append(j)
        vals.append(np.maximum(d[i, j], 1e-300))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, n))


def join_close_clusters(labels: npt.NDArray[np.int64],
                        geodesic: npt.NDArray[np.float64] | sp.csr_matrix,
                        threshold: float) -> npt.NDArray[np.int64]:
    """Join clusters that some pair of points connects within ``threshold`` along the graph.

    Classical MDS of geodesic distances is not exact (they are not Euclidean), and it can
    spread a collapsed group over an extra axis; a split is kept only where the groups are
    apart on the graph too. ``geodesic`` is (N, N) dense, or sparse holding the pairs
    within the threshold (:func:`close_pairs`).
    """
    from scipy.sparse.csgraph import connected_components

    k = int(labels.max()) + 1
    close = np.zeros((k, k), dtype=bool)
    if sp.issparse(geodesic):  # the pairs within the threshold only (close_pairs)
        g = sp.coo_matrix(geodesic)
        on = g.data < threshold
        close[labels[g.row[on]], labels[g.col[on]]] = True
        close[np.arange(k), np.arange(k)] = True
    else:
        near = geodesic < threshold
        for a in range(k):
            rows = near[labels == a]
            close[a] = np.bincount(labels[np.flatnonzero(rows.any(axis=0))], minlength=k) > 0
    _, comp = connected_components(close | close.T, directed=False)
    ret: npt.NDArray[np.int64] = comp[labels]
    return ret


def transition_matrix(labels: npt.ArrayLike, n_states: int,
                      breaks: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
    """Row-stochastic (P, P) transition probabilities between consecutive segments.

    Row p is the distribution of the primitive that follows an instance of p; a primitive
    that is never followed (the last one) has a row of zeros.
    """
    lab = np.asarray(labels, dtype=np.int64)
    counts = np.zeros((n_states, n_states))
    ok = (lab[:-1] >= 0) & (lab[1:] >= 0)  # an unassigned segment is no transition
    if breaks is not None:
        ok &= ~np.asarray(breaks, dtype=bool)[:-1]
    np.add.at(counts, (lab[:-1][ok], lab[1:][ok]), 1.0)
    rows = counts.sum(axis=1, keepdims=True)
    ret: npt.NDArray[np.float64] = np.divide(counts, rows, out=np.zeros_like(counts),
                                             where=rows > 0)
    return ret
