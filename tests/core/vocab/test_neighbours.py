import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline
from scipy.sparse.csgraph import shortest_path

from core.errors import DataError
from core.manifold import StIsomap, sparse_knn
from core.vocab.distance import boundary_shifts, exact_distance_bytes, segment_distances
from core.vocab.neighbours import (
    STORED_ZERO,
    candidate_pairs,
    pair_distances,
    principal_scores,
    segment_neighbours,
)
from core.vocab.normalize import time_normalise
from core.vocab.primitives import (
    close_pairs,
    cluster_primitives,
    join_close_clusters,
    unassign_rare,
)


def random_segments(seed, n_seg, channels=3):
    """A random walk cut into ``n_seg`` segments of at least 6 frames."""
    rng = np.random.default_rng(seed)
    values = np.cumsum(rng.normal(0, 0.1, (n_seg * 12 + 5, channels)), axis=0)
    edges = np.sort(rng.choice(np.arange(6, len(values) - 6), n_seg - 1, replace=False))
    edges = np.unique(np.r_[0, edges, len(values)])
    bounds = np.stack([edges[:-1], edges[1:]], axis=1)
    return values, bounds[bounds[:, 1] - bounds[:, 0] >= 2]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 12), st.sampled_from([[0], [-2, 0, 2]]),
       st.floats(16, 64))
def test_candidate_pair_distances_are_the_all_pairs_entries(seed, n_seg, shifts, memory_mb):
    values, bounds = random_segments(seed, n_seg)
    full = segment_distances(values, bounds, 20, shifts)
    i, j = np.triu_indices(len(bounds), 1)
    pairs = np.stack([np.r_[i, j[:3]], np.r_[j, j[:3]]], axis=1)  # and a few i == j
    d = pair_distances(values, bounds, 20, shifts, pairs, memory_mb=memory_mb)
    assert np.allclose(d, full[pairs[:, 0], pairs[:, 1]], rtol=1e-9, atol=1e-9)


def test_pairs_outside_the_segments_are_refused():
    values, bounds = random_segments(0, 5)
    with pytest.raises(DataError, match="pairs must index the 5 segments"):
        pair_distances(values, bounds, 20, [0], [[0, 5]])


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 40), st.integers(2, 30))
def test_time_normalise_is_the_cubic_spline_of_each_segment(seed, length, n_samples):
    rng = np.random.default_rng(seed)
    values = rng.normal(size=(length + 7, 3))
    bounds = np.array([[3, 3 + length], [0, 2], [1, length + 1]])
    out = time_normalise(values, bounds, n_samples)
    u = np.linspace(0, 1, n_samples)
    for s, (a, b) in enumerate(bounds):
        seg = values[a:b]
        t = np.linspace(0, 1, len(seg))
        want = CubicSpline(t, seg, axis=0)(u) if len(seg) >= 4 else \
            np.stack([np.interp(u, t, seg[:, c]) for c in range(3)], axis=1)
        assert np.allclose(out[s], want, atol=1e-10)


def test_principal_scores_are_the_leading_components():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 3)) @ np.diag([5.0, 2.0, 0.5]) @ rng.normal(size=(3, 40))
    x += 1e-3 * rng.normal(size=x.shape) + 7.0
    z = principal_scores(x, 3)
    c = x - x.mean(axis=0)
    # Three components hold everything: the scores keep every distance.
    assert np.allclose(np.linalg.norm(z[:, None] - z[None], axis=2),
                       np.linalg.norm(c[:, None] - c[None], axis=2), atol=0.01)
    w = np.linalg.svd(c, compute_uv=False)
    assert np.allclose(np.sort(np.linalg.norm(z, axis=0))[::-1], w[:3], rtol=1e-6)


def kinds(n_each=20, channels=3, seed=0):
    """Three swings of different shapes, each performed ``n_each`` times in turn, with 0.02
    of noise and a frame of jitter at the cuts; (T, channels) values, (S, 2) bounds and the
    (S,) kind of each segment."""
    rng = np.random.default_rng(seed)
    period = 20
    parts, kind = [], []
    for r in range(3 * n_each):
        k = r % 3
        u = 2 * np.pi * np.arange(period) / period
        parts.append(np.stack([np.sin((k + 1) * u + c) * (c + 1) for c in range(channels)],
                              axis=1))
        kind.append(k)
    values = np.concatenate(parts) + rng.normal(0, 0.02, (3 * n_each * period, channels))
    edges = np.arange(0, len(values) + 1, period)
    edges[1:-1] += rng.integers(-1, 2, len(edges) - 2)
    return values, np.stack([edges[:-1], edges[1:]], axis=1), np.array(kind)


def test_candidates_are_exact_and_hold_the_neighbours_of_a_kind():
    values, bounds, kind = kinds()
    shifts = boundary_shifts(0.1, 30.0)
    full = segment_distances(values, bounds, 30, shifts)
    g = segment_neighbours(values, bounds, 30, shifts, n_candidates=8)
    assert (g != g.T).nnz == 0 and g.diagonal().sum() == 0
    dense = g.toarray()
    n = len(bounds)
    assert np.all(dense[np.arange(n - 1), np.arange(1, n)] > 0)  # consecutive segments
    stored = dense > 0
    # Round-off of the expansion, square-rooted, is about 1e-7 near 0.
    assert np.allclose(dense[stored], np.maximum(full[stored], STORED_ZERO), atol=1e-6)
    _, nearest = sparse_knn(g, 5)
    assert np.all(kind[nearest] == kind[:, None])
    # Candidates for every pair: the all-pairs matrix itself.
    every = segment_neighbours(values, bounds, 30, shifts, n_candidates=n).toarray()
    off = ~np.eye(n, dtype=bool)
    assert np.allclose(every[off], np.maximum(full[off], STORED_ZERO), atol=1e-6)
    pairs = candidate_pairs(time_normalise(values, bounds, 30).reshape(n, -1), 6)
    assert np.all(pairs[:, 0] < pairs[:, 1]) and len(np.unique(pairs, axis=0)) == len(pairs)


def euclidean_graph(x):
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    return sp.csr_matrix(np.where(np.eye(len(x), dtype=bool), 0.0, np.maximum(d, 1e-12)))


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(12, 40))
def test_precomputed_distances_give_the_points_embedding(seed, n):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 4 * np.pi, n))
    x = np.stack([np.cos(t), np.sin(t), 0.1 * rng.normal(size=n)], axis=1)
    kw = dict(n_neighbors=4, n_components=2, ctn_support=1)
    a = StIsomap(**kw).fit(x)
    b = StIsomap(**kw, metric="precomputed").fit(euclidean_graph(x))
    assert b.scale_ == pytest.approx(a.scale_)
    assert (a.graph_ != b.graph_).nnz == 0 or np.allclose(a.graph_.toarray(),
                                                           b.graph_.toarray())
    assert np.allclose(np.abs(a.embedding_), np.abs(b.embedding_), atol=1e-6)


def test_precomputed_input_is_checked():
    with pytest.raises(DataError, match="sparse"):
        StIsomap(metric="precomputed").fit(np.zeros((5, 5)))
    g = sp.csr_matrix(np.triu(np.ones((5, 5)), 2))  # no neighbours in time stored
    with pytest.raises(DataError, match="no entry for points"):
        StIsomap(n_neighbors=1, metric="precomputed").fit(g + g.T)
    d, i = sparse_knn(euclidean_graph(np.arange(6.0)[:, None]), 2)
    assert i[0].tolist() == [1, 2] and d[5].tolist() == [1.0, 2.0]


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.05, 2.0))
def test_close_pairs_are_the_geodesics_below_the_threshold(seed, threshold):
    rng = np.random.default_rng(seed)
    g = sp.random(30, 30, density=0.15, random_state=rng, format="csr") * 0.5
    g = (g + g.T).tocsr()
    full = shortest_path(g, directed=True)
    near = close_pairs(g, threshold, block=7).toarray()
    assert np.array_equal(near > 0, full < threshold)
    assert np.allclose(near[full < threshold], np.maximum(full[full < threshold], 1e-300))


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_rare_primitives_dissolve_alike_from_points_and_from_stored_distances(seed):
    rng = np.random.default_rng(seed)
    centres = rng.normal(0, 5, (4, 3))
    sizes = [12, 9, 2, 1]
    x = np.concatenate([c + rng.normal(0, 0.5, (k, 3)) for c, k in zip(centres, sizes,
                                                                     strict=True)])
    labels = np.repeat(np.arange(4), sizes)
    a = unassign_rare(labels, x, min_instances=3)
    b = unassign_rare(labels, euclidean_graph(x), min_instances=3)
    assert np.array_equal(a, b)


def test_primitives_from_neighbours_are_those_of_all_pairs():
    values, bounds, kind = kinds()
    shifts = boundary_shifts(0.1, 30.0)
    full = segment_distances(values, bounds, 30, shifts)
    n = len(full)
    kw = dict(n_neighbors=5, c_ctn=10.0, c_offset=1.0, ctn_support=2, n_components=6,
              gap=0.5, threshold=None)
    every = sp.csr_matrix(np.where(np.eye(n, dtype=bool), 0.0, np.maximum(full, 1e-12)))
    a, st_a, _ = cluster_primitives(every, **kw)
    # Every pair a candidate: the graph, the landmark-free embedding and the labels agree.
    b, st_b, _ = cluster_primitives(segment_neighbours(values, bounds, 30, shifts,
                                                       n_candidates=n), **kw)
    assert np.allclose(st_a.graph_.toarray(), st_b.graph_.toarray(), atol=1e-6)
    assert np.array_equal(a, b)
    # Primitives never mix the three kinds.
    assert all(len(set(kind[a == p])) == 1 for p in np.unique(a))


def test_the_exact_path_is_kept_while_its_matrices_fit():
    # Ten minutes of 120 fps motion cut into 842 segments of 50 x 62 numbers fit in 1 GB.
    assert exact_distance_bytes(842, 5, 50 * 62) < 2**30 < exact_distance_bytes(1100, 5, 3100)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.05, 1.0))
def test_clusters_join_alike_from_close_pairs_and_from_all_geodesics(seed, threshold):
    rng = np.random.default_rng(seed)
    g = sp.random(40, 40, density=0.1, random_state=rng, format="csr")
    g = (g + g.T).tocsr()
    labels = rng.integers(0, 6, 40)
    labels[:6] = np.arange(6)
    dense = join_close_clusters(labels, shortest_path(g, directed=True), threshold)
    sparse = join_close_clusters(labels, close_pairs(g, threshold), threshold)
    assert np.array_equal(dense, sparse)
