"""Segments that fit no primitive are unassigned (-1), counted, kept out of transitions and
editable; the windows classifier carries a vocabulary's behaviours to new motion."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from bench.suite.exercises import make_routine, to_trial_labels
from core.errors import EditError
from core.evaluate.score import hungarian_accuracy
from core.vocab.derive import VocabularyLearner
from core.vocab.primitives import UNASSIGNED, transition_matrix, unassign_rare
from core.vocab.vocabulary import load_vocabulary
from core.vocab.windows import WindowClassifier


def blobs(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two groups of 6 points, a pair near the first group, a lone far point."""
    a = rng.normal(0, 0.1, (6, 2))
    b = rng.normal(0, 0.1, (6, 2)) + [5.0, 0.0]
    near = rng.normal(0, 0.02, (2, 2)) + a.mean(axis=0)
    far = np.array([[0.0, 9.0]])
    pts = np.concatenate([a, b, near, far])
    labels = np.array([0] * 6 + [1] * 6 + [2, 2, 3])
    return pts, labels


def test_rare_primitives_join_a_close_primitive_or_are_unassigned():
    pts, labels = blobs(np.random.default_rng(0))
    out = unassign_rare(labels, pts, min_instances=3)
    assert out[:6].tolist() == [0] * 6 and out[6:12].tolist() == [1] * 6
    assert out[12:14].tolist() == [0, 0]  # as close to group 0 as its members are
    assert out[14] == UNASSIGNED  # far from everything
    assert unassign_rare(labels, pts, min_instances=1).tolist() == labels.tolist()


def test_transitions_skip_unassigned_segments():
    tr = transition_matrix([0, -1, 1, 0, 1, -1, 0, 0], 2)
    # Counted: 1 -> 0, 0 -> 1, 0 -> 0; every pair with an unassigned side is not.
    np.testing.assert_allclose(tr, [[0.5, 0.5], [1.0, 0.0]])


@pytest.fixture(scope="module")
def routine_vocab():
    r = make_routine(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vocab = VocabularyLearner().fit(r.motion).vocabulary_
    return r, vocab


def test_a_vocabulary_counts_its_unassigned_segments(routine_vocab, tmp_path):
    _, vocab = routine_vocab
    lab = vocab.primitive_labels
    assert set(vocab.unassigned) == set(np.flatnonzero(lab < 0).tolist())
    sizes = np.bincount(lab[lab >= 0])
    assert sizes.min() >= 1 and vocab.n_primitives == len(sizes)
    doc = vocab.to_dict()
    assert doc["unassigned"] == list(vocab.unassigned)
    assert sum(p["count"] for p in doc["primitives"]) + len(vocab.unassigned) == \
        vocab.n_segments
    back = load_vocabulary(vocab.save(tmp_path / "v.json"))
    assert back.unassigned == vocab.unassigned


def test_unassigned_segments_can_become_a_primitive(routine_vocab):
    _, vocab = routine_vocab
    if not vocab.unassigned:
        pytest.skip("this routine left no segment unassigned")
    segs = list(vocab.unassigned[:2])
    new = vocab.split(-1, segs)
    assert new.n_primitives == vocab.n_primitives + 1
    assert all(new.primitive_labels[s] == vocab.n_primitives for s in segs)
    assert len(new.unassigned) == len(vocab.unassigned) - len(segs)
    assert new.undo().unassigned == vocab.unassigned
    with pytest.raises(EditError, match="not in primitive -1"):
        vocab.split(-1, [int(np.flatnonzero(vocab.primitive_labels == 0)[0])])


def test_merge_keeps_unassigned_segments_unassigned(routine_vocab):
    _, vocab = routine_vocab
    merged = vocab.merge([0, 1])
    assert merged.unassigned == vocab.unassigned
    assert merged.n_primitives == vocab.n_primitives - 1


def test_a_vocabulary_classifies_another_routine_of_the_same_exercises(routine_vocab):
    r, vocab = routine_vocab
    names = tuple(dict.fromkeys(r.names))
    other = make_routine(103, library=names, n_exercises=len(names), repeat_prob=0.0)
    from core.vocab.features import rotation_vector_joints, vocabulary_features

    obs = vocabulary_features(other.motion, rotation_vectors=rotation_vector_joints(
        vocab.channels)).select(vocab.channels)
    pred = vocab.classify_behaviors(obs.values, obs.fps)
    truth = to_trial_labels(other, "other")
    assert pred is not None and pred.shape == (other.motion.n_frames,)
    # The floor for cross-routine classification (measured 0.78 here).
    assert hungarian_accuracy(pred, truth.frame_labels, ~truth.in_transition) >= 0.75


def test_window_classifier_known_answer():
    fps = 60.0
    t = np.arange(int(20 * fps)) / fps
    a = np.stack([np.sin(2 * np.pi * t), np.zeros_like(t)], axis=1)
    b = np.stack([np.zeros_like(t), 0.5 + 0.3 * np.sin(2 * np.pi * 1.5 * t)], axis=1)
    train = np.concatenate([a, b])
    labels = np.r_[np.zeros(len(t), int), np.ones(len(t), int)]
    clf = WindowClassifier().fit(train, labels, fps=fps)
    test = np.concatenate([b[:600], a[:600], b[600:900]])
    pred = clf.predict(test, fps=fps)
    truth = np.r_[np.ones(600, int), np.zeros(600, int), np.ones(300, int)]
    assert (pred == truth).mean() > 0.95


def test_window_classifier_sees_the_channels_as_weighted_in_fit():
    fps = 60.0
    t = np.arange(int(20 * fps)) / fps
    a = np.stack([np.sin(2 * np.pi * t), np.zeros_like(t)], axis=1)
    b = a + np.array([0.0, 0.3])  # b differs from a only by channel 1's level
    train, labels = np.concatenate([a, b]), np.r_[np.zeros(len(t), int), np.ones(len(t), int)]
    test = np.concatenate([b[:600], a[:600]])
    truth = np.r_[np.ones(600, int), np.zeros(600, int)]
    plain = WindowClassifier().fit(train, labels, fps=fps)
    assert (plain.predict(test, fps=fps) == truth).mean() > 0.95
    weighted = WindowClassifier().fit(train, labels, fps=fps, weights=[1.0, 0.5])
    np.testing.assert_array_equal(weighted.weights_, [1.0, 0.5])
    # Channel 1 weighs half in training and in prediction alike: the same answer.
    assert (weighted.predict(test, fps=fps) == truth).mean() > 0.95
    assert plain.weights_ is None
