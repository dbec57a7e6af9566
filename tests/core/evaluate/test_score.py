"""Tests for core.evaluate.score."""

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import FormatError
from core.evaluate.score import (
    TrialLabels,
    boundaries_from_labels,
    boundary_f1,
    coverage_scores,
    hungarian_accuracy,
    kmeans_baseline,
    load_labels,
    majority_filter,
    nmi,
    score_trial,
)


def make_trial(frames, boundaries, windows, seg_labels=None):
    """Build a TrialLabels from 0-based boundaries and inclusive windows."""
    b = np.asarray(boundaries, dtype=np.int64)
    w = np.asarray(windows, dtype=np.int64).reshape(-1, 2)
    seg_labels = list(range(len(b) + 1)) if seg_labels is None else seg_labels
    frame_labels = np.repeat(np.asarray(seg_labels, dtype=np.int64),
                             np.diff(np.concatenate([[0], b, [frames]])))
    in_tr = np.zeros(frames, dtype=bool)
    for first, last in w:
        in_tr[first:last + 1] = True
    names = tuple(str(i) for i in sorted(set(seg_labels)))
    return TrialLabels("t", frames, names, frame_labels, b, w, in_tr)


LABELS = {
    "fps": 120,
    "trials": {
        "x_01": {"frames": 10, "segments": [
            {"label": "walk", "end": 3, "transition": [2, 4]},
            {"label": "jump", "end": 7, "transition": [6, 8]},
            {"label": "walk", "end": 10, "transition": [10, 10]},
        ]},
        "x_02": {"frames": 4, "segments": [{"label": "stand", "end": 4, "transition": [4, 4]}]},
    },
}


def write(tmp_path, data):
    path = tmp_path / "labels.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_load_labels(tmp_path):
    trial = load_labels(write(tmp_path, LABELS), "x_01")
    assert trial.name == "x_01" and trial.frames == 10
    assert trial.labels == ("walk", "jump")
    assert trial.frame_labels.dtype == np.int64
    np.testing.assert_array_equal(trial.frame_labels, [0, 0, 0, 1, 1, 1, 1, 0, 0, 0])
    np.testing.assert_array_equal(trial.boundaries, [3, 7])
    np.testing.assert_array_equal(trial.windows, [[1, 3], [5, 7]])
    np.testing.assert_array_equal(np.flatnonzero(trial.in_transition), [1, 2, 3, 5, 6, 7])
    single = load_labels(write(tmp_path, LABELS), "x_02")
    assert single.boundaries.shape == (0,) and single.windows.shape == (0, 2)
    assert not single.in_transition.any()


def test_load_labels_missing_trial_lists_available(tmp_path):
    with pytest.raises(FormatError, match="x_01, x_02"):
        load_labels(write(tmp_path, LABELS), "nope")


@pytest.mark.parametrize("bad", [
    "{not json",
    {"fps": 120},
    {"trials": {"x_01": {"frames": 10}}},
    {"trials": {"x_01": {"frames": 10, "segments": [
        {"label": "a", "end": 5, "transition": [4, 6]},
        {"label": "b", "end": 9, "transition": [9, 9]}]}}},  # last end != frames
    {"trials": {"x_01": {"frames": 10, "segments": [
        {"label": "a", "end": 5, "transition": [4, 6]},
        {"label": "b", "end": 5, "transition": [4, 6]},
        {"label": "c", "end": 10, "transition": [10, 10]}]}}},  # ends not increasing
    {"trials": {"x_01": {"frames": 10, "segments": [
        {"label": "a", "end": 5, "transition": [6, 4]},
        {"label": "b", "end": 10, "transition": [10, 10]}]}}},  # bad window
])
def test_load_labels_malformed(tmp_path, bad):
    with pytest.raises(FormatError):
        load_labels(write(tmp_path, bad), "x_01")


def test_accuracy_and_nmi_permuted_labelling():
    truth = np.array([0, 0, 1, 1, 2, 2, 2])
    pred = np.array([5, 5, 3, 3, 9, 9, 9])
    assert hungarian_accuracy(pred, truth) == 1.0
    assert nmi(pred, truth) == pytest.approx(1.0)


def test_accuracy_known_values():
    truth = np.array([0, 0, 0, 1, 1, 1])
    assert hungarian_accuracy([0, 0, 1, 1, 1, -1], truth) == pytest.approx(4 / 6)
    assert hungarian_accuracy([0, 1, 2, 3, 4, 5], truth) == pytest.approx(2 / 6)
    assert hungarian_accuracy([-1] * 6, truth) == 0.0
    mask = np.array([1, 1, 0, 0, 1, 1], dtype=bool)
    assert hungarian_accuracy([0, 0, 1, 1, 1, 1], truth, mask) == 1.0
    assert np.isnan(hungarian_accuracy([0], [0], [False]))


def test_nmi_known_values():
    # H(truth) = ln 2, H(pred) = 1.5 ln 2, MI = ln 2  ->  ln2 / 1.25 ln2
    assert nmi([0, 0, 1, 2], [0, 0, 1, 1]) == pytest.approx(0.8)
    assert nmi([0, 0, 0, 0], [0, 0, 1, 1]) == 0.0
    assert nmi([3, 3, 3], [1, 1, 1]) == 1.0


def test_nmi_random_near_zero():
    rng = np.random.default_rng(0)
    assert nmi(rng.integers(0, 4, 20000), rng.integers(0, 3, 20000)) < 0.01


def test_boundary_each_true_boundary_counted_once():
    trial = make_trial(100, [50], [[48, 52]])
    assert boundary_f1([49, 50, 51], trial, fps=10) == pytest.approx((1 / 3, 1.0, 0.5))


def test_boundary_inside_window_counts_beyond_tolerance():
    trial = make_trial(200, [100], [[60, 110]])
    assert boundary_f1([65], trial, fps=10, tol_s=0.25) == (1.0, 1.0, 1.0)
    assert boundary_f1([120], trial, fps=10, tol_s=0.25)[2] == 0.0
    assert boundary_f1([120], trial, fps=10, tol_s=2.0)[2] == 1.0


def test_boundary_matching_is_maximal_not_greedy():
    # 39 can match either boundary (nearest is 40), 42 only the first: greedy
    # nearest-first would pair 39-40 and leave 42 unmatched; the best uses both.
    trial = make_trial(100, [40, 60], [[38, 42], [30, 41]])
    assert boundary_f1([39, 42], trial, fps=10) == (1.0, 1.0, 1.0)
    assert boundary_f1([39, 42, 43], trial, fps=10) == pytest.approx((2 / 3, 1.0, 0.8))


def test_boundary_empty_cases():
    flat = make_trial(20, [], [])
    assert boundary_f1([], flat, fps=10) == (1.0, 1.0, 1.0)
    assert boundary_f1([5], flat, fps=10) == (0.0, 1.0, 0.0)
    assert boundary_f1([], make_trial(20, [10], [[9, 11]]), fps=10) == (1.0, 0.0, 0.0)


def test_boundaries_from_labels():
    np.testing.assert_array_equal(boundaries_from_labels([0, 0, -1, -1, 0, 1, 1, -1, 2]), [5, 8])
    np.testing.assert_array_equal(boundaries_from_labels([-1, -1, 3, 3, 4]), [4])
    assert boundaries_from_labels([-1, -1]).size == 0
    assert boundaries_from_labels([]).size == 0


def test_coverage_perfect_and_known():
    trial = make_trial(10, [5], [[4, 5]])
    assert coverage_scores(trial.frame_labels, trial) == (1.0, 1.0)
    assert coverage_scores(7 - trial.frame_labels, trial) == (1.0, 1.0)
    # found [0,3) -> seg 0; found [3,10) overlaps seg 0 by 2, seg 1 by 5 -> seg 1
    strict, tolerant = coverage_scores([0, 0, 0, 1, 1, 1, 1, 1, 1, 1], trial)
    assert strict == pytest.approx((3 / 5 + 1) / 2)
    assert tolerant == pytest.approx((3 / 4 + 1) / 2)
    assert coverage_scores(np.zeros(10, dtype=int), trial)[0] == pytest.approx(0.5)
    assert coverage_scores([-1] * 10, trial) == (0.0, 0.0)


def test_majority_filter():
    np.testing.assert_array_equal(majority_filter([0, 0, 1, 0, 0], 3), [0, 0, 0, 0, 0])
    np.testing.assert_array_equal(majority_filter([2, 2, 2, 5, 5, 5, 5], 5), [2, 2, 2, 5, 5, 5, 5])
    np.testing.assert_array_equal(majority_filter([1, 0, 0], 3), [1, 0, 0])  # edge tie keeps own
    np.testing.assert_array_equal(majority_filter([4, 3], 1), [4, 3])
    with pytest.raises(ValueError):
        majority_filter([0, 1], 4)


def test_kmeans_baseline_two_blobs():
    rng = np.random.default_rng(1)
    values = np.concatenate([rng.normal(0, 1, (200, 3)), rng.normal(8, 1, (200, 3))])
    values = np.column_stack([values, np.full(400, 3.0)])  # constant column is skipped
    values[100] += 20.0  # outlier frame removed by the 1 s filter
    truth = np.repeat([0, 1], 200)
    labels = kmeans_baseline(values, 2, fps=10, seed=3)
    assert labels.shape == (400,) and labels.dtype == np.int64
    assert hungarian_accuracy(labels, truth) == 1.0
    np.testing.assert_array_equal(labels, kmeans_baseline(values, 2, fps=10, seed=3))


def test_score_trial_perfect(tmp_path):
    trial = load_labels(write(tmp_path, LABELS), "x_01")
    scores = score_trial(trial.frame_labels + 4, trial, fps=4)
    assert set(scores) == {"accuracy", "nmi", "boundary_precision", "boundary_recall",
                           "boundary_f1", "strict", "tolerant"}
    assert all(v == pytest.approx(1.0) for v in scores.values())
    assert all(isinstance(v, float) for v in scores.values())


def brute_accuracy(pred, truth):
    p_ids, t_ids = sorted(set(pred) - {-1}), sorted(set(truth))
    best = 0
    for perm in itertools.permutations(t_ids + [None] * len(p_ids), len(p_ids)):
        m = dict(zip(p_ids, perm, strict=True))
        best = max(best, sum(m.get(p) == t for p, t in zip(pred, truth, strict=True)))
    return best / len(pred)


pairs = st.integers(1, 30).flatmap(lambda n: st.tuples(
    st.lists(st.integers(-1, 3), min_size=n, max_size=n),
    st.lists(st.integers(0, 3), min_size=n, max_size=n)))


@settings(max_examples=150, deadline=None)
@given(pairs, st.permutations([-1, 0, 1, 2, 3]))
def test_accuracy_properties(pair, perm):
    pred, truth = np.array(pair[0]), np.array(pair[1])
    acc = hungarian_accuracy(pred, truth)
    assert acc == pytest.approx(brute_accuracy(list(pred), list(truth)))
    new_ids = np.array([10 + p for p in perm if p >= 0])
    relabel = np.where(pred >= 0, new_ids[np.maximum(pred, 0)], -1)
    assert hungarian_accuracy(relabel, truth) == pytest.approx(acc)


@settings(max_examples=150, deadline=None)
@given(pairs, st.permutations([0, 1, 2, 3]))
def test_nmi_properties(pair, perm):
    a, b = np.maximum(np.array(pair[0]), 0), np.array(pair[1])
    value = nmi(a, b)
    assert 0.0 <= value <= 1.0
    assert nmi(b, a) == pytest.approx(value, abs=1e-12)
    assert nmi(np.array(perm)[a] * 3 + 1, b) == pytest.approx(value, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(-1, 3), min_size=1, max_size=25), st.sampled_from([1, 3, 5, 7]))
def test_majority_filter_matches_brute_force(labels, width):
    out = majority_filter(labels, width)
    for t, value in enumerate(out):
        window = labels[max(t - width // 2, 0):t + width // 2 + 1]
        counts = {v: window.count(v) for v in set(window)}
        top = max(counts.values())
        modes = sorted(v for v, c in counts.items() if c == top)
        assert value == (labels[t] if labels[t] in modes else modes[0])


def test_boundary_agreement_matches_one_to_one_within_the_tolerance():
    from core.evaluate.score import boundary_agreement

    # 10 matches 8 or 12 (once); 50 matches 53; 90 matches nothing: 2 of 3 and 2 of 4.
    assert boundary_agreement([10, 50, 90], [8, 12, 53, 200], 3) == pytest.approx(
        2 * (2 / 3) * (2 / 4) / (2 / 3 + 2 / 4))
    assert boundary_agreement([], [], 3) == 1.0
    assert boundary_agreement([5], [], 3) == 0.0
