import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import DataError
from core.vocab.distance import (
    STORED_ZERO,
    boundary_shifts,
    distance_points,
    segment_distances,
    stored_distances,
)
from core.vocab.normalize import time_normalise


def swings(n_frames=200):
    """Two channels of a swing repeated every 20 frames (30 fps), as a (T, 2) motion."""
    t = np.arange(n_frames)
    phase = 2 * np.pi * t / 20
    return np.stack([np.sin(phase), 0.5 * np.cos(phase)], axis=1)


def test_a_copy_cut_two_frames_late_is_near_but_plainly_far():
    values = swings()
    bounds = np.array([[20, 40], [62, 82], [100, 120]])  # the middle one cut 2 frames late
    plain = segment_distances(values, bounds, 50, [0])
    tolerant = segment_distances(values, bounds, 50, boundary_shifts(0.1, 30.0))
    assert plain[0, 2] < 1e-6  # the same swing, cut at the same phase (round-off only)
    assert plain[0, 1] > 1.0
    assert tolerant[0, 1] < 0.02 * plain[0, 1]
    # Without shifts it is the Euclidean distance of the exemplars.
    ex = time_normalise(values, bounds, 50).reshape(3, -1)
    assert plain[0, 1] == pytest.approx(np.linalg.norm(ex[0] - ex[1]))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 8))
def test_distances_are_symmetric_zero_on_the_diagonal_and_at_most_the_plain_ones(seed, n_seg):
    rng = np.random.default_rng(seed)
    values = np.cumsum(rng.normal(0, 0.1, (n_seg * 12 + 5, 3)), axis=0)
    edges = np.sort(rng.choice(np.arange(6, len(values) - 6), n_seg - 1, replace=False))
    edges = np.unique(np.r_[0, edges, len(values)])
    bounds = np.stack([edges[:-1], edges[1:]], axis=1)
    bounds = bounds[bounds[:, 1] - bounds[:, 0] >= 2]
    d = segment_distances(values, bounds, 20, [-2, 0, 2])
    plain = segment_distances(values, bounds, 20, [0])
    assert np.allclose(d, d.T) and np.all(np.diag(d) == 0) and np.all(d >= 0)
    assert np.all(d <= plain + 1e-6)  # up to round-off of the matrix products


def test_boundary_shifts_are_whole_frames_around_zero():
    assert list(boundary_shifts(0.1, 30.0)) == [-3, -2, 0, 2, 3]
    assert list(boundary_shifts(0.1, 120.0)) == [-12, -6, 0, 6, 12]
    assert list(boundary_shifts(0.0, 120.0)) == [0]


def test_points_of_euclidean_distances_keep_them():
    x = np.random.default_rng(0).normal(size=(12, 4))
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    y = distance_points(d)
    assert y.shape[1] == 4  # four directions of positive variance
    assert np.allclose(np.linalg.norm(y[:, None] - y[None], axis=2), d, atol=1e-8)
    with pytest.raises(DataError, match="square"):
        distance_points(np.zeros((3, 4)))


def test_stored_distances_keep_every_pair_and_identical_segments():
    d = np.array([[0.0, 2.0, 0.0], [2.0, 0.0, 1.5], [0.0, 1.5, 0.0]])
    g = stored_distances(d)
    assert g.nnz == 6 and g.diagonal().sum() == 0  # every pair, no diagonal
    # Segments 0 and 2 are identical: stored, not absent (absent reads as unknown).
    assert g[0, 2] == g[2, 0] == STORED_ZERO
    assert g[0, 1] == 2.0 and g[2, 1] == 1.5
    with pytest.raises(DataError, match="square"):
        stored_distances(np.zeros((3, 4)))
