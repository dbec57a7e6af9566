import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from core.cluster import SweepAndPrune, radius_components, sweep_and_prune
from core.errors import ParameterError


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 5), st.integers(1, 3), st.floats(0.2, 1.0), st.integers(0, 10**6))
def test_boxes_apart_by_more_than_the_threshold_separate(n_boxes, dims, threshold, seed):
    rng = np.random.default_rng(seed)
    # Boxes of side 1 along the first axis, each gap 1.5 x threshold beyond the last box.
    pts, truth = [], []
    start = 0.0
    for b in range(n_boxes):
        p = rng.uniform(0, 1, size=(20, dims))
        p[:, 0] = np.linspace(0, 1, 20)  # a dense box: no inner gap above 1/19
        p[:, 0] += start
        pts.append(p)
        truth += [b] * 20
        start += 1 + 1.5 * threshold
    x = np.concatenate(pts)
    if dims > 1:
        x[:, 1:] = rng.uniform(0, 0.1, size=(len(x), dims - 1))  # no gap above 0.1
    labels = sweep_and_prune(x, threshold)
    assert labels.max() + 1 == n_boxes
    np.testing.assert_array_equal(labels, np.array(truth))


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 5), st.floats(0.2, 1.0), st.integers(0, 10**6))
def test_touching_boxes_stay_together(n_boxes, threshold, seed):
    rng = np.random.default_rng(seed)
    # Consecutive boxes overlap, and points are dense: no gap exceeds the threshold.
    x = np.concatenate([np.linspace(b * 0.9, b * 0.9 + 1, 40)[:, None] for b in range(n_boxes)])
    x = np.concatenate([x, rng.uniform(0, threshold / 2, size=(len(x), 1))], axis=1)
    assert sweep_and_prune(x, threshold).max() == 0


def test_split_on_any_axis_recursively():
    # Four corners of a square: split on x first, then each half on y.
    x = np.array([[0, 0], [0, 5], [5, 0], [5, 5]], dtype=float).repeat(3, axis=0)
    labels = SweepAndPrune(threshold=1.0).fit_predict(x)
    assert len(set(labels)) == 4
    assert list(labels[::3]) == [0, 1, 2, 3]


def test_default_threshold_comes_from_the_data():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(0, 0.05, (30, 2)), rng.normal(3, 0.05, (30, 2))])
    sp = SweepAndPrune().fit(x)
    assert sp.n_clusters_ == 2
    assert 0 < sp.threshold_ < 3


def test_bad_threshold():
    with pytest.raises(ParameterError, match="'threshold' parameter of SweepAndPrune"):
        SweepAndPrune(threshold=-1).fit(np.zeros((3, 2)))


def diagonal_squares(n_squares: int = 20, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Unit squares of 15 x 15 jittered grid points down a diagonal, each 1.15 further on
    both axes: 0.21 apart corner to corner, while their shadows on either axis leave gaps of
    0.15 only."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.linspace(0, 1, 15), np.linspace(0, 1, 15)), -1).reshape(-1, 2)
    x = np.concatenate([g + 1.15 * k + rng.uniform(-0.005, 0.005, g.shape)
                        for k in range(n_squares)])
    return x, np.repeat(np.arange(n_squares), len(g))


def test_reach_keeps_groups_apart_whose_shadows_overlap_on_every_axis():
    x, truth = diagonal_squares()
    assert sweep_and_prune(x, 0.2).max() == 0  # one interval on both axes
    labels = SweepAndPrune(threshold=0.2, reach=0.15).fit_predict(x)
    np.testing.assert_array_equal(labels, truth)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10**6), st.floats(0.05, 0.5))
def test_a_reach_beyond_every_distance_changes_nothing(seed, threshold):
    x = np.random.default_rng(seed).normal(0, 1, (60, 3))
    np.testing.assert_array_equal(sweep_and_prune(x, threshold, reach=100.0),
                                  sweep_and_prune(x, threshold))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10**6), st.floats(0.1, 1.5), st.integers(1, 400))
def test_radius_components_are_single_linkage_whatever_the_budget(seed, radius, budget):
    x = np.random.default_rng(seed).normal(0, 1, (80, 2))
    pairs = cKDTree(x).query_pairs(radius, output_type="ndarray")
    graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(80, 80))
    _, ref = connected_components(graph, directed=False)
    got = radius_components(x, radius, budget=budget)
    # The same partition, numbered by first appearance.
    _, first, inv = np.unique(ref, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(got, np.argsort(np.argsort(first))[inv])


def test_bad_reach():
    with pytest.raises(ParameterError, match="'reach' parameter of SweepAndPrune"):
        SweepAndPrune(threshold=1.0, reach=0.0).fit(np.zeros((3, 2)))
