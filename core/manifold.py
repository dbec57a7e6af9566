"""Isomap and spatio-temporal Isomap: neighbourhood graphs, geodesics, classical MDS.

Shared by vocabulary derivation (segments in time) and markerless capture (voxels in space).

References:
    J. B. Tenenbaum, V. de Silva, J. C. Langford, "A global geometric framework for nonlinear
    dimensionality reduction", Science 290, 2000.
    V. de Silva, J. B. Tenenbaum, "Sparse multidimensional scaling using landmark points",
    Stanford tech. report, 2004.
    O. C. Jenkins, M. J. Mataric, "A spatio-temporal extension to Isomap nonlinear dimension
    reduction", ICML 2004.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.linalg import eigh
from scipy.sparse.csgraph import connected_components, shortest_path
from scipy.sparse.linalg import eigsh
from scipy.spatial import cKDTree

from core._validation import Interval, Options, check_params
from core.errors import DataError
from core.parallel import Executor, blocks, current, run_all

__all__ = ["Isomap", "StIsomap", "classical_mds", "landmark_mds", "knn", "geodesic_distances",
           "common_temporal_neighbours", "connect_components", "MdsResult", "sparse_knn"]

_EPS_EDGE = 1e-12
"""Weight given to zero-length edges: csgraph reads an explicit 0 as 'no edge'."""

DIFF_BLOCK = 2**18
"""Elements of point differences held at once where distances are taken from the
differences themselves (about 2 MB: in cache, 3x faster than blocks of 32 MB, which also
page-faulted afresh in each derivation); each distance is the same number in any block."""

_DENSE_EIGH_MAX = 600
"""Above this many points MDS uses ARPACK for the few leading eigenvectors."""


@dataclass(frozen=True)
class MdsResult:
    """Classical MDS output."""

    embedding: npt.NDArray[np.float64]
    """(N, d) float64 coordinates, same unit as the input distances."""
    eigenvalues: npt.NDArray[np.float64]
    """(d,) float64 leading eigenvalues of the double-centred Gram matrix, descending."""


def _check_points(x: npt.ArrayLike, what: str = "X") -> npt.NDArray[np.float64]:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2:
        raise DataError(f"{what} must be a 2-D array (N points, F features); got shape "
                        f"{arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{what} holds NaN or infinite values; remove or interpolate them.")
    return arr


def _check_distances(x: Any) -> sp.csr_matrix:
    if not sp.issparse(x):
        raise DataError("metric='precomputed' takes a sparse (N, N) matrix of the distances "
                        "of candidate neighbours (scipy.sparse); give one, or points with "
                        "metric='euclidean'.")
    g = sp.csr_matrix(x, dtype=np.float64)
    if g.shape[0] != g.shape[1]:
        raise DataError(f"precomputed distances must be square; got shape {g.shape}.")
    if not np.all(np.isfinite(g.data)) or np.any(g.data < 0):
        raise DataError("precomputed distances must be finite and not negative.")
    g.eliminate_zeros()
    return g


def knn(x: npt.NDArray[np.float64], k: int) -> tuple[npt.NDArray[np.float64],
                                                     npt.NDArray[np.int64]]:
    """The k nearest other points of every point (a KD-tree for few features, else dense).

    Returns:
        distances (N, k) and indices (N, k), nearest first, the point itself excluded.
    """
    n = len(x)
    k = min(k, n - 1)
    if x.shape[1] <= 20:
        d, i = cKDTree(x).query(x, k=k + 1)
        # Drop the point itself; with duplicate points it need not come first.
        self_col = np.argmax(i == np.arange(n)[:, None], axis=1)
        has_self = i[np.arange(n), self_col] == np.arange(n)
        drop = np.where(has_self, self_col, k)
        keep = np.ones_like(i, dtype=bool)
        keep[np.arange(n), drop] = False
        return d[keep].reshape(n, k), i[keep].reshape(n, k).astype(np.int64)
    # Many features: exact brute force in row blocks (bounded memory), BLAS for the products.
    sq = np.einsum("ij,ij->i", x, x)
    out_d = np.empty((n, k))
    out_i = np.empty((n, k), dtype=np.int64)
    for a in range(0, n, 1024):
        b = min(n, a + 1024)
        d2 = sq[a:b, None] + sq[None, :] - 2.0 * (x[a:b] @ x.T)  # (B, N)
        d2[np.arange(b - a), np.arange(a, b)] = np.inf  # never one's own neighbour
        idx = np.argpartition(d2, k - 1, axis=1)[:, :k]
        dd = np.take_along_axis(d2, idx, axis=1)
        order = np.argsort(dd, axis=1)
        out_i[a:b] = np.take_along_axis(idx, order, axis=1)
        out_d[a:b] = np.sqrt(np.maximum(np.take_along_axis(dd, order, axis=1), 0.0))
    return out_d, out_i


def sparse_knn(distances: sp.csr_matrix, k: int) -> tuple[npt.NDArray[np.float64],
                                                          npt.NDArray[np.int64]]:
    """The k nearest other points of every point among the stored entries of a sparse
    (N, N) distance matrix (``metric="precomputed"``).

    Returns:
        distances (N, k) and indices (N, k), nearest first; a row with fewer than k stored
        entries repeats its farthest one (each point needs k candidates to be exact).
    """
    g = sp.csr_matrix(distances)
    g.sort_indices()
    n = g.shape[0]
    coo = g.tocoo()
    off = coo.row != coo.col
    r, c, w = coo.row[off], coo.col[off], coo.data[off]
    order = np.lexsort((c, w, r))  # by row, then distance (ties: lower index, as a tree)
    r, c, w = r[order], c[order], w[order]
    counts = np.bincount(r, minlength=n)
    if np.any(counts == 0):
        raise DataError(f"{int(np.sum(counts == 0))} points have no stored distance to "
                        "another point; give each point its candidate neighbours.")
    first = np.r_[0, np.cumsum(counts)[:-1]]
    take = first[:, None] + np.minimum(np.arange(k)[None, :], counts[:, None] - 1)
    return w[take], c[take].astype(np.int64)


def _lookup(distances: sp.csr_matrix, a: npt.NDArray[np.int64], b: npt.NDArray[np.int64]
            ) -> npt.NDArray[np.float64]:
    """Stored distances of the pairs (a, b); DataError naming a pair that has none."""
    out = np.asarray(distances[a, b], dtype=np.float64).ravel()
    missing = np.flatnonzero(out <= 0)
    if len(missing):
        i = int(missing[0])
        raise DataError(f"the precomputed distances have no entry for points {int(a[i])} and "
                        f"{int(b[i])} ({len(missing)} pairs in all); store the distance of "
                        "every pair of neighbours and of consecutive points.")
    return out


def classical_mds(distances: npt.ArrayLike, n_components: int) -> MdsResult:
    """Classical (Torgerson) MDS of a full distance matrix.

    .. math:: B = -\\tfrac12 J D^{\\circ 2} J, \\quad Y = V_d \\Lambda_d^{1/2}

    Args:
        distances: (N, N) symmetric distances.
        n_components: d, the embedding dimension.
    """
    d = np.asarray(distances, dtype=np.float64)
    n = len(d)
    b = np.square(d)  # a fresh array, centred in place to spare N x N temporaries
    row = b.mean(axis=1)
    b -= row[:, None]
    b -= row[None, :]
    b += row.mean()
    b *= -0.5
    k = min(n_components, n - 1) if n > 1 else 1
    if n <= _DENSE_EIGH_MAX or k >= n - 1:
        w, v = eigh(b, subset_by_index=[n - k, n - 1])
    else:
        rng = np.random.default_rng(0)  # ARPACK's start vector, for repeatable output
        w, v = eigsh(b, k=k, which="LA", v0=rng.uniform(-1, 1, n))
    order = np.argsort(w)[::-1]
    w, v = w[order], v[:, order]
    # Sign convention: the largest-magnitude entry of each axis is positive (repeatable).
    flip = np.sign(v[np.argmax(np.abs(v), axis=0), np.arange(v.shape[1])])
    v = v * np.where(flip == 0, 1, flip)
    y = v * np.sqrt(np.maximum(w, 0.0))
    if y.shape[1] < n_components:
        y = np.pad(y, ((0, 0), (0, n_components - y.shape[1])))
        w = np.pad(w, (0, n_components - len(w)))
    return MdsResult(y, w)


def landmark_mds(landmark_distances: npt.ArrayLike, landmarks: npt.ArrayLike,
                 n_components: int) -> MdsResult:
    """Landmark MDS (de Silva and Tenenbaum): MDS on landmarks, the rest triangulated.

    Args:
        landmark_distances: (L, N) distances from each landmark to every point.
        landmarks: (L,) indices of the landmarks among the N points.
        n_components: d.
    """
    delta = np.asarray(landmark_distances, dtype=np.float64)
    lm = np.asarray(landmarks)
    core_d = delta[:, lm]  # (L, L)
    base = classical_mds(core_d, n_components)
    w = np.maximum(base.eigenvalues, 1e-12)
    pinv = base.embedding / w  # (L, d): L^# transposed
    d2 = delta**2
    mean = (core_d**2).mean(axis=0)  # (L,)
    y = -0.5 * (d2 - mean[:, None]).T @ pinv  # (N, d)
    return MdsResult(y, base.eigenvalues)


def connect_components(graph: sp.csr_matrix,
                       x: npt.NDArray[np.float64] | sp.csr_matrix | None,
                       owner: str) -> sp.csr_matrix:
    """Join a disconnected graph by the shortest links between its components, with a warning.

    ``x`` is the points (N, F), or a sparse (N, N) matrix of stored distances (the links
    are then the shortest stored entries)."""
    n_comp, labels = connected_components(graph, directed=False)
    if n_comp == 1:
        return graph
    warnings.warn(f"{owner}: the neighbourhood graph has {n_comp} connected components; "
                  "joining them by their closest points. Increase n_neighbors to avoid this.",
                  stacklevel=3)
    g = graph.tolil()
    if x is None:
        raise DataError(f"{owner}: the graph is disconnected and no coordinates were given "
                        "to join it.")
    if sp.issparse(x):
        return _connect_by_entries(g, sp.coo_matrix(x), labels, n_comp, owner)
    for c in range(1, n_comp):
        a = np.flatnonzero(labels < c)
        b = np.flatnonzero(labels == c)
        tree = cKDTree(x[a]) if x.shape[1] <= 20 else None
        if tree is not None:
            dist, idx = tree.query(x[b])
        else:
            # Rows of b in blocks of DIFF_BLOCK differences (thousands of points in
            # hundreds of dimensions held 20 GB at once); the same numbers as whole.
            xa = x[a]
            step = max(1, DIFF_BLOCK // max(1, xa.size))
            idx = np.empty(len(b), dtype=np.int64)
            dist = np.empty(len(b))
            for s0 in range(0, len(b), step):
                dd = np.linalg.norm(x[b[s0:s0 + step]][:, None, :] - xa[None, :, :],
                                    axis=-1)  # (B, |a|)
                idx[s0:s0 + step] = dd.argmin(axis=1)
                dist[s0:s0 + step] = dd[np.arange(len(dd)), idx[s0:s0 + step]]
        j = int(np.argmin(dist))
        w = max(float(dist[j]), _EPS_EDGE)
        g[b[j], a[idx[j]]] = w
        g[a[idx[j]], b[j]] = w
    return g.tocsr()


def _connect_by_entries(g: Any, entries: sp.coo_matrix, labels: npt.NDArray[np.int32],
                        n_comp: int, owner: str) -> sp.csr_matrix:
    """Join components by the shortest stored distance between them (precomputed input)."""
    r, c, w = entries.row, entries.col, entries.data
    for comp in range(1, n_comp):
        across = ((labels[r] < comp) & (labels[c] == comp)) & (r != c)
        if not across.any():
            raise DataError(f"{owner}: the graph is disconnected and no stored distance "
                            "joins its parts; give more candidate neighbours.")
        j = np.flatnonzero(across)[np.argmin(w[across])]
        weight = max(float(w[j]), _EPS_EDGE)
        g[r[j], c[j]] = weight
        g[c[j], r[j]] = weight
    ret: sp.csr_matrix = g.tocsr()
    return ret


def _dijkstra_rows(graph: sp.csr_matrix, sources: npt.NDArray[np.int64]
                   ) -> npt.NDArray[np.float64]:
    # The graph is stored symmetric, so the directed search gives the undirected answer
    # without scipy symmetrising it again for every call.
    ret: npt.NDArray[np.float64] = shortest_path(graph, method="D", directed=True, indices=sources)
    return ret


GEODESIC_BLOCK = 250
"""Sources per cluster task of :func:`geodesic_distances`."""


def geodesic_distances(graph: sp.csr_matrix, sources: npt.ArrayLike | None = None,
                       *, n_jobs: int = 1, executor: Executor | None = None
                       ) -> npt.NDArray[np.float64]:
    """Dijkstra shortest paths on a symmetric weighted graph; (S, N) or (N, N).

    Args:
        graph: sparse (N, N) graph holding both directions of every edge.
        sources: indices to search from; all points when None.
        n_jobs: worker processes for many sources (scipy's Dijkstra holds the GIL, so
            threads would not help); -1 for one per core.
        executor: runs the searches in blocks of sources instead (a cluster's; default
            :func:`core.parallel.current`); each row is the same search, so the result is
            the same bit for bit.
    """
    n = graph.shape[0]
    src = np.arange(n) if sources is None else np.asarray(sources, dtype=np.int64)
    executor = current() if executor is None else executor
    if executor is not None and len(src) >= 500:
        parts = run_all(executor, _dijkstra_rows,
                        [(graph, src[a:b]) for a, b in blocks(len(src), GEODESIC_BLOCK)])
        return np.concatenate(parts, axis=0)
    jobs = (os.cpu_count() or 1) if n_jobs == -1 else max(1, int(n_jobs))
    if jobs == 1 or len(src) < 500 or mp.get_start_method(allow_none=True) not in (None, "fork"):
        return _dijkstra_rows(graph, src)
    chunks = np.array_split(src, jobs)
    with ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork")) as pool:
        parts = list(pool.map(_dijkstra_rows, [graph] * jobs, chunks))
    return np.concatenate(parts, axis=0)


def _symmetric_graph(rows: npt.ArrayLike, cols: npt.ArrayLike, weights: npt.ArrayLike,
                     n: int) -> sp.csr_matrix:
    w = np.maximum(np.asarray(weights, dtype=np.float64), _EPS_EDGE)
    g = sp.coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
    gt = g.T.tocsr()
    # Keep the smaller weight where both directions exist.
    both = g.minimum(gt)
    either = g.maximum(gt)
    mask = (g > 0).multiply(gt > 0)
    return (either - either.multiply(mask) + both.multiply(mask)).tocsr()


def _radius_pairs(x: npt.NDArray[np.float64], radius: float) -> npt.NDArray[np.int64]:
    sq = np.einsum("ij,ij->i", x, x)
    d2 = sq[:, None] + sq[None, :] - 2.0 * x @ x.T
    i, j = np.nonzero(np.triu(d2 <= radius * radius, k=1))
    return np.stack([i, j], axis=1)


def _choose_landmarks(n: int, n_landmarks: int, rng: np.random.Generator
                      ) -> npt.NDArray[np.int64]:
    return np.sort(rng.choice(n, size=min(n_landmarks, n), replace=False))


class _IsomapBase:
    """Shared fit machinery: build the graph, geodesics (all pairs or landmarks), MDS."""

    _constraints: dict[str, list[Any]] = {}
    # The parameters every variant has (set by the subclasses' __init__).
    landmarks: int | str | None
    n_components: int
    random_state: int | None
    n_jobs: int

    def fit(self, x: npt.ArrayLike, y: object = None) -> Any:
        raise NotImplementedError

    def _validate(self) -> None:
        check_params(self)

    def _embed(self, graph: sp.csr_matrix, n: int) -> None:
        lm = self.landmarks
        use_landmarks = lm is not None and (lm != "auto" or n > 3000)
        if use_landmarks:
            count = max(self.n_components + 1, 300 if lm == "auto" else int(lm or 0))
            rng = np.random.default_rng(self.random_state)
            idx = _choose_landmarks(n, count, rng)
            dist = geodesic_distances(graph, idx, n_jobs=self.n_jobs)
            self.landmarks_ = idx
            self.landmark_dist_ = dist
            res = landmark_mds(dist, idx, self.n_components)
        else:
            dist = geodesic_distances(graph, n_jobs=self.n_jobs)
            self.geodesic_dist_ = dist
            res = classical_mds(dist, self.n_components)
        self.embedding_ = res.embedding
        self.eigenvalues_ = res.eigenvalues

    def fit_transform(self, x: npt.ArrayLike, y: object = None) -> npt.NDArray[np.float64]:
        ret: npt.NDArray[np.float64] = self.fit(x).embedding_
        return ret


class Isomap(_IsomapBase):
    """Isomap: k-nearest-neighbour graph, Dijkstra geodesics, classical MDS.

    Args:
        n_neighbors: k of the neighbourhood graph.
        n_components: embedding dimension.
        landmarks: None for all-pairs geodesics; an int L for landmark MDS with L landmarks;
            ``"auto"`` for landmarks only above 3000 points.
        random_state: seed of the landmark choice.
        n_jobs: processes for the geodesic searches (-1: one per core).

    Attributes:
        embedding_: (N, n_components) float64.
        graph_: sparse (N, N) neighbourhood graph, edge weights in input units.
        geodesic_dist_: (N, N) float64 geodesic distances (all-pairs fits only).

    Examples:
        >>> import numpy as np
        >>> x = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), -1).reshape(-1, 2)
        >>> Isomap(n_neighbors=4, n_components=2).fit(x).embedding_.shape
        (25, 2)
    """

    _constraints = {
        "n_neighbors": [Interval("int", 1, None)],
        "n_components": [Interval("int", 1, None)],
        "landmarks": [None, Options(("auto",)), Interval("int", 2, None)],
        "random_state": [None, Interval("int", 0, None)],
        "n_jobs": [Interval("int", -1, None)],
    }

    def __init__(self, *, n_neighbors: int = 8, n_components: int = 3,
                 landmarks: int | str | None = "auto", random_state: int | None = 0,
                 n_jobs: int = 1) -> None:
        self.n_neighbors = n_neighbors
        self.n_components = n_components
        self.landmarks = landmarks
        self.random_state = random_state
        self.n_jobs = n_jobs

    def fit(self, x: npt.ArrayLike, y: object = None) -> Isomap:
        self._validate()
        pts = _check_points(x)
        n = len(pts)
        if n < 3:
            raise DataError(f"Isomap needs at least 3 points; got {n}.")
        d, i = knn(pts, self.n_neighbors)
        rows = np.repeat(np.arange(n), i.shape[1])
        graph = _symmetric_graph(rows, i.ravel(), d.ravel(), n)
        self.graph_ = connect_components(graph, pts, "Isomap")
        self._embed(self.graph_, n)
        return self


def common_temporal_neighbours(neighbours: sp.csr_matrix | npt.NDArray[np.int64],
                               breaks: npt.NDArray[np.bool_], *, both_directions: bool = False,
                               ends: bool = True) -> sp.csr_matrix:
    """The CTN relation: j is a CTN of i when j in nbhd(i) and j+1 in nbhd(i+1).

    With ``both_directions`` also when j in nbhd(i) and j-1 in nbhd(i-1) (the relation of
    Jenkins and Mataric, read backwards in time as well).

    Args:
        neighbours: spatial neighbourhoods, a sparse (N, N) bool matrix (row i marks
            nbhd(i)) or an (N, k) array of neighbour indices.
        breaks: (N,) bool, True where point i+1 does not follow point i in time.
        both_directions: test the following and the preceding points.
        ends: points with no successor take the preceding-point test.

    Returns:
        Symmetric boolean sparse (N, N) matrix, trivial pairs (|i - j| <= 1) left out.
    """
    n = len(breaks)
    if sp.issparse(neighbours):
        nb = sp.csr_matrix(neighbours, dtype=bool)
    else:
        idx = np.asarray(neighbours)
        nb = sp.csr_matrix((np.ones(idx.size, dtype=bool),
                            (np.repeat(np.arange(n), idx.shape[1]), idx.ravel())), shape=(n, n))
    follows = (~np.asarray(breaks, dtype=bool)[:-1]).astype(np.float64)  # i+1 follows i
    # Entry (i, j) of the product: j in nbhd(i) and j+1 in nbhd(i+1), both steps real.
    keep_steps = sp.diags(follows)
    fwd = keep_steps @ nb[:-1, :-1].multiply(nb[1:, 1:]).astype(np.float64) @ keep_steps
    fwd = sp.coo_matrix(fwd)  # (N-1, N-1): entry (i, j) for the pair i, j
    fwd_on = fwd.data > 0
    fr, fc = fwd.row[fwd_on], fwd.col[fwd_on]
    rows, cols = [fr], [fc]
    if both_directions or ends:
        # The same test one step back, (i, j): j-1 in nbhd(i-1) and j in nbhd(i).
        br, bc = fr + 1, fc + 1
        if not both_directions:
            # A point with no successor (the end of a recording) has no forward test; it
            # takes the backward one, so the last repetition is not cut off from its group.
            last = np.asarray(breaks, dtype=bool).copy()
            last[-1] = True  # the final point never has a successor
            on = last[br]
            br, bc = br[on], bc[on]
        rows.append(br)
        cols.append(bc)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    ctn = sp.coo_matrix((np.ones(len(r)), (r, c)), shape=(n, n)).tocsr()
    ctn = (ctn + ctn.T).tocoo()
    keep = (np.abs(ctn.row - ctn.col) > 1) & (ctn.data > 0)
    return sp.csr_matrix((np.ones(keep.sum(), dtype=bool), (ctn.row[keep], ctn.col[keep])),
                         shape=(n, n))


class StIsomap(_IsomapBase):
    """Spatio-temporal Isomap (Jenkins and Mataric 2004).

    Points are ordered in time. Edge weights of the neighbourhood graph, with :math:`D_{ij}`
    the input distance:

    .. math::
        W_{ij} = \\begin{cases}
            D_{ij} / c_{CTN} & j \\text{ a common temporal neighbour of } i \\\\
            D_{i,i+1} / c_{ATN} & j = i+1, \\text{ the pair has CTN} \\\\
            D_{i,i+1} + c_{offset} \\bar d & j = i+1 \\text{ not a spatial neighbour} \\\\
            D_{ij} & j \\in \\text{nbhd}(i)
        \\end{cases}

    where :math:`\\bar d` is the median k-nearest-neighbour distance, so ``c_offset`` is
    unit-free. Geodesics by Dijkstra, embedding by classical MDS (or landmark MDS).

    Args:
        n_neighbors: k of the spatial neighbourhood.
        n_components: embedding dimension.
        c_ctn: factor by which distances to common temporal neighbours shrink (>= 1).
        c_atn: factor by which adjacent temporal neighbours with CTN shrink (1: keep).
        c_offset: extra distance, in median neighbour distances, of temporally adjacent
            points that are not spatial neighbours.
        radius: when given, nbhd(i) is every point within this distance (epsilon-Isomap)
            instead of the k nearest; ``n_neighbors`` is then unused.
        ctn: ``"forward"`` (j+1 in nbhd(i+1), as published) or ``"both"`` (also j-1 in
            nbhd(i-1), which links the last repetition of a run but chains more readily).
        ctn_support: a CTN pair must also share at least this many spatial neighbours
            (0: any pair, as published). Two groups are then not collapsed into one through
            a single point that happens to lie near both (a transition, or noise); true
            repetitions of one motion share their neighbours.
        landmarks: as in :class:`Isomap`.
        random_state: seed of the landmark choice.
        n_jobs: processes for the geodesic searches (-1: one per core).
        metric: ``"euclidean"`` (``fit`` takes points) or ``"precomputed"`` (``fit`` takes
            a sparse matrix of distances: every pair,
            :func:`core.vocab.distance.stored_distances`, or those of candidate neighbours,
            :func:`core.vocab.neighbours.segment_neighbours`).

    Attributes:
        embedding_: (N, n_components) float64.
        ctn_: sparse (N, N) bool, symmetric CTN relation.
        ctn_components_: (N,) int64, connected components of the CTN relation.
        n_ctn_components_: number of those components.
        graph_: sparse (N, N) weighted graph.
        geodesic_dist_: (N, N) float64 (all-pairs fits only).
        scale_: median nearest-neighbour distance in the input, the natural unit of gaps
            between groups that CTN did not collapse.

    Examples:
        >>> import numpy as np
        >>> t = np.linspace(0, 8 * np.pi, 200)
        >>> x = np.stack([np.cos(t), np.sin(t)], axis=1)
        >>> StIsomap(n_neighbors=5, n_components=2).fit(x).embedding_.shape
        (200, 2)
    """

    _constraints = {
        "n_neighbors": [Interval("int", 1, None)],
        "n_components": [Interval("int", 1, None)],
        "c_ctn": [Interval("real", 1, None)],
        "c_atn": [Interval("real", 1, None)],
        "c_offset": [Interval("real", 0, None)],
        "radius": [None, Interval("real", 0, None, open_low=True)],
        "ctn": [Options(("forward", "both"))],
        "ctn_support": [Interval("int", 0, None)],
        "landmarks": [None, Options(("auto",)), Interval("int", 2, None)],
        "random_state": [None, Interval("int", 0, None)],
        "n_jobs": [Interval("int", -1, None)],
        "metric": [Options(("euclidean", "precomputed"))],
    }

    def __init__(self, *, n_neighbors: int = 8, n_components: int = 3, c_ctn: float = 10.0,
                 c_atn: float = 1.0, c_offset: float = 1.0, radius: float | None = None,
                 ctn: str = "forward", ctn_support: int = 0,
                 landmarks: int | str | None = "auto",
                 random_state: int | None = 0,
                 n_jobs: int = 1, metric: str = "euclidean") -> None:
        self.n_neighbors = n_neighbors
        self.n_components = n_components
        self.c_ctn = c_ctn
        self.c_atn = c_atn
        self.c_offset = c_offset
        self.radius = radius
        self.ctn = ctn
        self.ctn_support = ctn_support
        self.landmarks = landmarks
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.metric = metric

    def fit(self, x: npt.ArrayLike, y: object = None, *,
            breaks: npt.ArrayLike | None = None) -> StIsomap:
        """Fit on time-ordered points.

        Args:
            x: (N, F) points in time order; with ``metric="precomputed"`` a sparse (N, N)
                symmetric matrix of distances instead, holding each point's candidate
                neighbours (at least ``n_neighbors``) and its neighbours in time (absent
                entries are unknown, not 0: store identical points' distance as a tiny
                positive number).
            breaks: optional (N,) bool, True where point i+1 does not follow point i (the
                end of one recording and the start of another).
        """
        self._validate()
        pts: npt.NDArray[np.float64] | sp.csr_matrix
        if self.metric == "precomputed":
            pts = _check_distances(x)
            if self.radius is not None:
                raise DataError("StIsomap: radius needs points; with metric='precomputed' "
                                "the neighbourhoods are the n_neighbors nearest stored "
                                "entries. Leave radius unset.")
        else:
            pts = _check_points(x)
        n = pts.shape[0]
        if n < 3:
            raise DataError(f"StIsomap needs at least 3 points; got {n}.")
        brk = np.zeros(n, dtype=bool) if breaks is None else np.asarray(breaks, dtype=bool)
        if brk.shape != (n,):
            raise DataError(f"breaks must have shape ({n},); got {brk.shape}.")
        brk = brk.copy()
        brk[-1] = True
        if sp.issparse(pts):
            d, nbr = sparse_knn(pts, min(self.n_neighbors, n - 1))
        else:
            d, nbr = knn(pts, self.n_neighbors if self.radius is None else 1)
        scale = float(np.median(d[:, 0])) if d.size else 1.0
        scale = scale if scale > 0 else float(np.mean(d)) or 1.0
        self.scale_ = scale
        if self.radius is None:
            rows = np.repeat(np.arange(n), nbr.shape[1])
            is_nbr = sp.csr_matrix((np.ones(nbr.size, dtype=bool), (rows, nbr.ravel())),
                                   shape=(n, n))
        else:
            pairs = cKDTree(pts).query_pairs(self.radius, output_type="ndarray") \
                if pts.shape[1] <= 20 else _radius_pairs(pts, self.radius)
            is_nbr = sp.csr_matrix((np.ones(len(pairs), dtype=bool), (pairs[:, 0], pairs[:, 1])),
                                   shape=(n, n))
        is_nbr = (is_nbr + is_nbr.T).astype(bool)
        ctn = common_temporal_neighbours(is_nbr, brk, both_directions=self.ctn == "both",
                                         ends=self.radius is None)
        # A temporal pair (i, i+1) corresponds to another (j, j+1) only through the forward
        # relation; that is what c_atn rewards.
        pair_ctn = common_temporal_neighbours(is_nbr, brk, both_directions=False, ends=False)
        if self.ctn_support:
            nb_count = is_nbr.astype(np.int32)
            shared = (nb_count @ nb_count).multiply(ctn)  # common neighbours of CTN pairs
            ctn = sp.csr_matrix(shared >= self.ctn_support)
        self.ctn_ = ctn
        self.n_ctn_components_, self.ctn_components_ = connected_components(ctn,
                                                                            directed=False)

        def dist(a: npt.NDArray[np.int64], b: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
            if sp.issparse(pts):
                return _lookup(pts, a, b)
            ret: npt.NDArray[np.float64] = np.linalg.norm(pts[a] - pts[b], axis=1)
            return ret

        # Spatial edges, then CTN edges shrunk, then temporal edges; later ones win.
        nb_coo = sp.triu(is_nbr, k=1).tocoo()
        w_nb = dist(nb_coo.row, nb_coo.col)
        edges_r = [nb_coo.row]
        edges_c = [nb_coo.col]
        edges_w = [w_nb]
        ctn_coo = sp.triu(ctn, k=1).tocoo()
        if ctn_coo.nnz:
            edges_r.append(ctn_coo.row)
            edges_c.append(ctn_coo.col)
            edges_w.append(dist(ctn_coo.row, ctn_coo.col) / self.c_ctn)
        i = np.flatnonzero(~brk)  # pairs (i, i+1)
        if len(i):
            w_t = dist(i, i + 1)
            spatial = np.asarray(is_nbr[i, i + 1]).ravel()
            has_ctn = np.asarray(pair_ctn[i].sum(axis=1)).ravel() > 0
            w_t = np.where(has_ctn, w_t / self.c_atn,
                           np.where(spatial, w_t, w_t + self.c_offset * scale))
            edges_r.append(i)
            edges_c.append(i + 1)
            edges_w.append(w_t)
        r = np.concatenate(edges_r)
        c = np.concatenate(edges_c)
        w = np.concatenate(edges_w)
        # Later edge kinds override earlier ones for the same pair.
        key = r.astype(np.int64) * n + c
        _, last = np.unique(key[::-1], return_index=True)
        last = len(key) - 1 - last
        graph = _symmetric_graph(r[last], c[last], w[last], n)
        self.graph_ = connect_components(graph, pts, "StIsomap")
        self._embed(self.graph_, n)
        return self
