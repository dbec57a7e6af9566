import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.cluster import SweepAndPrune, sweep_and_prune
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
