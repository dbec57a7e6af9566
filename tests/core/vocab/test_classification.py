import numpy as np
import pytest

from core.errors import ParameterError
from core.vocab.classification import (
    behaviors_of,
    check_method,
    classify_frames,
    majority_filter,
)


def test_classify_frames_sums_the_cost_over_the_window_before_choosing():
    # Frame 2 alone prefers primitive 1; summed over 3 frames primitive 0 wins there.
    cost = np.array([[0.0, 1.0], [0.0, 1.0], [1.0, 0.5], [0.0, 1.0], [0.0, 1.0]])
    np.testing.assert_array_equal(classify_frames(cost, 1), [0, 0, 1, 0, 0])
    np.testing.assert_array_equal(classify_frames(cost, 3), [0, 0, 0, 0, 0])
    assert classify_frames(cost, 3).dtype == np.int64


def test_behaviors_of_maps_primitives_and_absorbs_short_runs():
    prims = np.r_[np.zeros(20, int), np.ones(2, int), np.zeros(20, int)]
    # Primitive 0 belongs to behaviour 1, primitive 1 to behaviour 0; at 10 fps a 1 s filter
    # (11 frames) absorbs the 2-frame run.
    np.testing.assert_array_equal(behaviors_of([1, 0], prims, fps=10.0), np.ones(42))
    np.testing.assert_array_equal(behaviors_of([1, 0], prims, fps=10.0, min_run_s=0.0),
                                  1 - prims)


def test_check_method_names_the_choices():
    check_method("kalman")
    with pytest.raises(ParameterError, match="method must be 'window' or 'kalman'; got 'hmm'"):
        check_method("hmm")


def test_majority_filter_refuses_an_even_width_as_a_parameter_error():
    with pytest.raises(ParameterError, match="positive odd integer, got 4"):
        majority_filter([0, 1], 4)
