from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist

from core.errors import DataError
from core.vocab.distance import boundary_shifts, distance_points, segment_distances
from core.vocab.landmarks import choose_landmarks, landmark_distances, landmark_points
from core.vocab.normalize import time_normalise
from core.vocab.primitives import cluster_primitives
from tests.core.vocab.test_neighbours import kinds, random_segments


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 12), st.sampled_from([[0], [-2, 0, 2]]),
       st.floats(16, 64))
def test_landmark_distances_are_the_all_pairs_columns(seed, n_seg, shifts, memory_mb):
    values, bounds = random_segments(seed, n_seg)
    full = segment_distances(values, bounds, 20, shifts)
    lm = np.arange(0, len(bounds), 2)
    d = landmark_distances(values, bounds, 20, shifts, lm, memory_mb=memory_mb)
    assert np.allclose(d, full[:, lm], rtol=1e-9, atol=1e-9)
    assert np.all(d[lm, np.arange(len(lm))] == 0)


def test_landmark_distances_on_an_executor_and_within_files_are_the_same():
    values, bounds = random_segments(4, 30)
    shifts = [-2, 0, 2]
    n = len(values)
    limits = np.where(bounds[:, :1] < n // 2, [[0, n // 2]], [[n // 2, n]])
    ok = (bounds[:, 0] >= limits[:, 0]) & (bounds[:, 1] <= limits[:, 1])
    bounds, limits = bounds[ok], limits[ok]
    lm = [1, 7, 20]
    here = landmark_distances(values, bounds, 20, shifts, lm, limits=limits)
    with ThreadPoolExecutor(2) as pool:
        there = landmark_distances(values, bounds, 20, shifts, lm, limits=limits,
                                   executor=pool)
    np.testing.assert_array_equal(here, there)
    full = segment_distances(values, bounds, 20, shifts, limits)
    assert np.allclose(here, full[:, lm], rtol=1e-9, atol=1e-9)


def test_every_segment_a_landmark_gives_the_all_pairs_points():
    values, bounds, _ = kinds()
    shifts = boundary_shifts(0.1, 30.0)
    exact = distance_points(segment_distances(values, bounds, 30, shifts))
    lmds = landmark_points(values, bounds, 30, shifts, n_landmarks=len(bounds))
    assert lmds.shape == exact.shape
    assert np.allclose(pdist(lmds), pdist(exact), atol=1e-8)


def test_few_landmarks_keep_the_kinds_apart():
    values, bounds, kind = kinds()
    shifts = boundary_shifts(0.1, 30.0)
    pts = landmark_points(values, bounds, 30, shifts, n_landmarks=9)
    assert pts.shape[1] <= 8
    labels, _, _ = cluster_primitives(pts, n_neighbors=5, c_ctn=10.0, c_offset=1.0,
                                      ctn_support=2, n_components=6, gap=0.5,
                                      threshold=None)
    # Known answer: three shapes, no primitive mixes them.
    assert all(len(set(kind[labels == p])) == 1 for p in np.unique(labels))


def test_landmarks_are_repeatable_and_spread_over_the_kinds():
    values, bounds, kind = kinds()
    x = time_normalise(values, bounds, 30).reshape(len(bounds), -1)
    a = choose_landmarks(x, 6)
    assert np.array_equal(a, choose_landmarks(x, 6))
    assert len(np.unique(a)) == 6 and set(kind[a]) == {0, 1, 2}


def test_landmarks_outside_the_segments_are_refused():
    values, bounds = random_segments(0, 5)
    with pytest.raises(DataError, match="landmarks must index the 5 segments"):
        landmark_distances(values, bounds, 20, [0], [0, 5])


def test_the_index_is_chosen_by_a_parameter_and_a_wrong_name_is_refused():
    from core.errors import ParameterError
    from core.params import DeriveParams

    assert DeriveParams().large == "landmarks"
    assert DeriveParams(large="index").large == "index"
    with pytest.raises(ParameterError, match="large"):
        DeriveParams(large="kdtree")
