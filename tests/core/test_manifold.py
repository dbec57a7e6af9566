import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist, squareform

from core.errors import DataError, ParameterError
from core.manifold import Isomap, StIsomap, classical_mds, common_temporal_neighbours, landmark_mds


def grid(n=5):
    return np.stack(np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float)),
                    -1).reshape(-1, 2)


def test_mds_preserves_distances_on_a_grid():
    x = grid()
    d = squareform(pdist(x))
    res = classical_mds(d, 2)
    np.testing.assert_allclose(squareform(pdist(res.embedding)), d, atol=1e-9)
    assert res.eigenvalues[0] >= res.eigenvalues[1] > 0


def test_mds_uses_arpack_for_large_inputs_with_the_same_answer():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(700, 3))
    d = squareform(pdist(x))
    res = classical_mds(d, 3)
    np.testing.assert_allclose(squareform(pdist(res.embedding)), d, atol=1e-6)


def test_landmark_mds_matches_full_mds_on_euclidean_data():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(300, 3))
    d = squareform(pdist(x))
    lm = np.arange(0, 300, 10)
    res = landmark_mds(d[lm], lm, 3)
    np.testing.assert_allclose(squareform(pdist(res.embedding)), d, atol=1e-6)


def test_isomap_unrolls_a_curved_strip():
    # A strip bent into a half cylinder: geodesic distances are those of the flat strip.
    u, v = np.meshgrid(np.linspace(0, np.pi, 40), np.linspace(0, 1, 8))
    u, v = u.ravel(), v.ravel()
    x = np.stack([np.cos(u), np.sin(u), v], axis=1)
    emb = Isomap(n_neighbors=8, n_components=2, landmarks=None).fit_transform(x)
    flat = np.stack([u, v], axis=1)
    err = np.abs(pdist(emb) - pdist(flat))
    assert np.median(err) < 0.05 * np.pi


@settings(max_examples=50, deadline=None)
@given(st.integers(5, 30), st.integers(1, 4), st.integers(0, 1000))
def test_ctn_relation_is_symmetric_and_non_trivial(n, k, seed):
    rng = np.random.default_rng(seed)
    nbrs = np.stack([rng.choice(np.delete(np.arange(n), i), size=min(k, n - 1),
                                replace=False) for i in range(n)])
    breaks = rng.random(n) < 0.1
    ctn = common_temporal_neighbours(nbrs, breaks, ends=False)
    assert (ctn != ctn.T).nnz == 0
    rows, cols = ctn.nonzero()
    assert np.all(np.abs(rows - cols) > 1)
    nb = {(i, j) for i in range(n) for j in nbrs[i]}
    for i, j in zip(rows, cols, strict=True):
        # Either direction satisfies the definition, with i+1 following i in time.
        ok = any((a, b) in nb and (a + 1, b + 1) in nb and not breaks[a] and not breaks[b]
                 for a, b in ((i, j), (j, i)) if a + 1 < n and b + 1 < n)
        assert ok


def test_a_point_with_no_successor_takes_the_backward_test():
    # Points 0..5: two laps of (a, b, c); the last c has no successor.
    nbrs = np.array([[3], [4], [5], [0], [1], [2]])
    breaks = np.zeros(6, dtype=bool)
    plain = common_temporal_neighbours(nbrs, breaks, ends=False)
    assert plain[5, 2] == 0 and plain[0, 3] and plain[1, 4]
    with_ends = common_temporal_neighbours(nbrs, breaks)
    assert with_ends[5, 2] and with_ends[2, 5]


def test_st_isomap_collapses_repeated_loops():
    # Three laps of a circle: CTN link the laps, so corresponding points collapse.
    t = np.linspace(0, 6 * np.pi, 300, endpoint=False)
    x = np.stack([np.cos(t), np.sin(t)], axis=1)
    rng = np.random.default_rng(0)
    x = x + 0.01 * rng.standard_normal(x.shape)
    st_ = StIsomap(n_neighbors=6, n_components=2, c_ctn=100.0, landmarks=None).fit(x)
    assert st_.n_ctn_components_ >= 1
    assert st_.ctn_.nnz > 0
    e = st_.embedding_
    same_phase = np.linalg.norm(e[:100] - e[100:200], axis=1).mean()
    spread = np.linalg.norm(e - e.mean(axis=0), axis=1).mean()
    assert same_phase < 0.2 * spread


def test_parameter_errors_say_what_was_expected():
    with pytest.raises(ParameterError, match=r"The 'n_neighbors' parameter of StIsomap must "
                                             r"be an int in \[1, inf\)\. Got 0 instead\."):
        StIsomap(n_neighbors=0).fit(np.zeros((5, 2)))
    with pytest.raises(ParameterError, match=r"'c_ctn' parameter of StIsomap must be a float"):
        StIsomap(c_ctn=0.5).fit(np.zeros((5, 2)))


def test_bad_points():
    with pytest.raises(DataError, match="NaN"):
        Isomap().fit(np.array([[0, 1], [np.nan, 2], [3, 4]]))
    with pytest.raises(DataError, match="at least 3 points"):
        StIsomap().fit(np.zeros((2, 2)))
    # Transductive, as scikit-learn's SpectralEmbedding: fit_transform, and no transform(x)
    # that would ignore x.
    assert not hasattr(Isomap(), "transform") and not hasattr(StIsomap(), "transform")


def test_disconnected_graph_is_joined_with_a_warning():
    x = np.concatenate([np.zeros((5, 2)) + np.arange(5)[:, None] * 0.1,
                        np.zeros((5, 2)) + 10 + np.arange(5)[:, None] * 0.1])
    with pytest.warns(UserWarning, match="2 connected components"):
        iso = Isomap(n_neighbors=2, n_components=1, landmarks=None).fit(x)
    assert np.all(np.isfinite(iso.geodesic_dist_))
    assert sp.issparse(iso.graph_)


def test_landmark_variant_is_close_to_the_full_one():
    rng = np.random.default_rng(2)
    t = np.sort(rng.uniform(0, 3 * np.pi, 1200))
    x = np.stack([t * np.cos(t), t * np.sin(t), rng.uniform(0, 5, len(t))], axis=1)
    full = StIsomap(n_neighbors=8, n_components=2, landmarks=None).fit(x)
    lm = StIsomap(n_neighbors=8, n_components=2, landmarks=200).fit(x)
    a = pdist(full.embedding_)
    b = pdist(lm.embedding_)
    assert np.corrcoef(a, b)[0, 1] > 0.99


def test_parallel_geodesics_match_serial():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(600, 3))
    a = StIsomap(n_neighbors=6, landmarks=None, n_jobs=1).fit(x).geodesic_dist_
    b = StIsomap(n_neighbors=6, landmarks=None, n_jobs=2).fit(x).geodesic_dist_
    np.testing.assert_allclose(a, b)



@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 3))
def test_ctn_support_keeps_the_pairs_that_share_neighbours(seed, support):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 8 * np.pi, 120, endpoint=False)
    x = np.stack([np.cos(t), np.sin(2 * t)], axis=1) + 0.1 * rng.standard_normal((120, 2))
    loose = StIsomap(n_neighbors=5, n_components=2, landmarks=None).fit(x)
    strict = StIsomap(n_neighbors=5, n_components=2, ctn_support=support,
                      landmarks=None).fit(x)
    kept, every = strict.ctn_.astype(bool), loose.ctn_.astype(bool)
    assert (kept > every).nnz == 0  # a subset of the published relation
    knn = np.argsort(squareform(pdist(x)), axis=1)[:, 1:6]
    nb = np.zeros((120, 120), dtype=bool)
    nb[np.repeat(np.arange(120), 5), knn.ravel()] = True
    nb |= nb.T
    for i, j in zip(*sp.triu(kept, 1).nonzero(), strict=True):
        assert (nb[i] & nb[j]).sum() >= support
    # Laps of one loop still correspond: support prunes chance pairs, not repetitions.
    assert kept.nnz > 0.5 * every.nnz
