import warnings

import numpy as np
import pytest

from core.errors import DataError, EditError, FormatError, ParameterError
from core.evaluate.score import hungarian_accuracy, load_labels, score_trial
from core.motion import Motion
from core.vocab.derive import VocabularyLearner
from core.vocab.segment import Segmenter
from core.vocab.vocabulary import load_vocabulary
from tests.utils.noise import noisy_30fps
from tests.utils.synthetic import repeated_behaviours


@pytest.fixture(scope="module")
def synthetic():
    # A, B, C, A, B, C, ...: three primitives that together make one behaviour.
    # The z-function cuts at every pause, so each movement is one segment (by default a
    # motion without a skeleton is cut by KCS on channel groups, at each swing's far end).
    motion, truth = repeated_behaviours(blocks=False)
    learner = VocabularyLearner(method="zfunction").fit(motion)
    return motion, truth, learner


def segment_truth(vocab, truth):
    return truth[(vocab.bounds[:, 0] + vocab.bounds[:, 1]) // 2]


def test_three_repeated_movements_give_exactly_three_primitives(synthetic):
    motion, truth, learner = synthetic
    vocab = learner.vocabulary_
    assert learner.segmentation_.method == "zfunction"
    assert learner.segmentation_.n_segments == 18
    assert vocab.n_primitives == 3
    assert hungarian_accuracy(vocab.primitive_labels, segment_truth(vocab, truth)) == 1.0
    # The cycle recurs as a whole, so the meta level collapses it into one behaviour.
    assert vocab.n_behaviors == 1
    assert vocab.behaviors[0].primitives == (0, 1, 2)


def test_three_behaviours_performed_one_after_another():
    motion, truth = repeated_behaviours(blocks=True)
    vocab = VocabularyLearner().fit(motion).vocabulary_
    assert vocab.n_behaviors == 3
    assert hungarian_accuracy(vocab.frame_behaviors, truth) > 0.95


def test_transitions_follow_the_cycle(synthetic):
    tr = synthetic[2].vocabulary_.transitions
    np.testing.assert_allclose(tr, [[0, 1, 0], [0, 0, 1], [1, 0, 0]])


def test_86_01_behaviours_match_the_human_labels(motion_01, labels_path):
    vocab = VocabularyLearner().fit(motion_01).vocabulary_
    scores = score_trial(vocab.frame_behaviors, load_labels(labels_path, "86_01"), 120)
    assert scores["accuracy"] >= 0.85
    assert scores["nmi"] >= 0.75
    assert scores["boundary_f1"] >= 0.7
    assert vocab.frame_table().shape == (4579, 4)


def test_86_09_entry_movements_join_the_behaviour_they_lead_into(motion_09, labels_path):
    """86_09 walks, sits down and looks around, claps seated, stands up and claps standing.
    The labels put sitting down in looking around and standing up in clapping standing; a
    window over either resembles neither side and the split gave it to the behaviour
    before (boundaries 1250 and 2918 for 1020 and 2830: F1 0.5). Frames that resemble
    neither behaviour for ``entry_s`` (1 s) or more are the entry into the next one."""
    labels = load_labels(labels_path, "86_09")
    vocab = VocabularyLearner().fit(motion_09).vocabulary_
    scores = score_trial(vocab.frame_behaviors, labels, 120)
    assert scores["accuracy"] >= 0.9
    assert scores["boundary_f1"] >= 0.8
    split = VocabularyLearner(entry_s=0.0).fit(motion_09).vocabulary_
    assert score_trial(split.frame_behaviors, labels, 120)["boundary_f1"] <= 0.5


def test_a_vocabulary_saved_before_entries_derives_again_without_them():
    from core.vocab.derive import learner_from_params

    assert VocabularyLearner().entry_s == 1.0
    assert learner_from_params({"refine_s": 0.5}).entry_s == 0.0
    assert learner_from_params({"entry_s": 1.0}).entry_s == 1.0
    with pytest.raises(ParameterError, match="entry_s"):
        VocabularyLearner(entry_s=-1.0).check_params()


def accuracy_86_01(motion, labels_path, **params):
    """Behaviour accuracy of a 30 fps copy of 86_01, scored on the labels' 120 fps frames."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vocab = VocabularyLearner(**params).fit(motion).vocabulary_
    frames = np.repeat(vocab.frame_behaviors, 4)[:4579]
    frames = np.concatenate([frames, np.full(4579 - len(frames), frames[-1])])
    return score_trial(frames, load_labels(labels_path, "86_01"), 120)["accuracy"]


def test_86_01_keeps_its_behaviours_under_noise(motion_01, labels_path):
    """At 30 fps with 0.01 rad of white noise on every angle (a capture's jitter), the
    windowed behaviours keep 86_01's four behaviours (0.99 on each seed; before channels
    were weighted by the body beyond their joint, one walk stretch of seed 0 stayed a
    behaviour of its own, 0.86)."""
    acc = [accuracy_86_01(noisy_30fps(motion_01, seed, 0.01), labels_path) for seed in (0, 3, 4)]
    assert min(acc) >= 0.95


@pytest.mark.parametrize("seed", [1, 3])
def test_86_01_keeps_its_behaviours_under_a_capture_like_error(motion_01, labels_path, seed):
    """At 30 fps with 0.02 rad of noise correlated over a frame (a capture's error persists
    a few frames), the segmentation's boundaries move by a few frames. Behaviours joined by
    the primitives their segments share (``share`` 0.85, the default until the channels
    were weighted) joined the kicks to walking or punching unless segments were compared
    with their ends moved (``max_shift_s``): 0.81 with the exemplars compared as cut. The
    windowed behaviours alone do not depend on the primitives (0.99 either way)."""
    noisy = noisy_30fps(motion_01, seed, 0.02, correlated=1.0)
    assert accuracy_86_01(noisy, labels_path) >= 0.95
    assert accuracy_86_01(noisy, labels_path, max_shift_s=0.0) >= 0.95
    assert accuracy_86_01(noisy, labels_path, max_shift_s=0.0, share=0.85) < 0.9


def test_86_01_derives_again_from_its_own_and_from_edited_bounds(motion_01):
    """Given the bounds KCS found, fit skips segmentation and gives the same vocabulary bit
    for bit (so undoing an edit of the segmentation, which derives again from the earlier
    bounds, restores it exactly); a moved boundary re-derives and undoes exactly."""
    learner = VocabularyLearner().fit(motion_01)
    vocab = learner.vocabulary_
    again = VocabularyLearner().fit(motion_01, bounds=vocab.bounds)
    assert again.segmentation_.method == "given" and again.timings_["segmentation"] < 0.01
    assert again.vocabulary_.to_dict() == vocab.to_dict()
    for k in ("exemplars", "embedding", "features", "frame_behaviors", "behavior_embedding"):
        np.testing.assert_array_equal(getattr(again.vocabulary_, k), getattr(vocab, k))
    f = int(vocab.bounds[10, 1]) + 6
    moved = vocab.move_boundary(10, f, motion=motion_01)
    assert moved.bounds[10, 1] == f and moved.n_segments == vocab.n_segments
    assert moved.primitive_names == vocab.primitive_names  # all survive a 0.05 s move
    back = moved.undo(motion=motion_01)
    assert back.to_dict() == dict(vocab.to_dict(), redo=moved.to_dict()["history"][-1:])
    np.testing.assert_array_equal(back.embedding, vocab.embedding)


def test_a_negative_boundary_shift_is_refused(motion_01):
    with pytest.raises(ParameterError, match="max_shift_s"):
        VocabularyLearner(max_shift_s=-0.1).fit(motion_01)


def test_save_and_load_round_trip(synthetic, tmp_path):
    vocab = synthetic[2].vocabulary_.rename(0, "swing")
    path = vocab.save(tmp_path / "v.json")
    back = load_vocabulary(path)
    assert back.primitive_names == vocab.primitive_names
    assert back.behavior_names == vocab.behavior_names
    np.testing.assert_array_equal(back.primitive_labels, vocab.primitive_labels)
    np.testing.assert_array_equal(back.frame_behaviors, vocab.frame_behaviors)
    np.testing.assert_allclose(back.exemplars, vocab.exemplars)
    assert back.to_dict() == vocab.to_dict()
    assert [e.description for e in back.history] == ["rename primitive 0"]
    assert back.undo().primitive_names[0] == "primitive A"


def consistent(vocab):
    table = vocab.segment_table()
    assert sorted(s for p in vocab.primitives for s in p.segments) == list(range(len(table)))
    for p in vocab.primitives:
        assert all(table[s]["primitive"] == p.id for s in p.segments)
    assert [p.id for p in vocab.primitives] == list(range(vocab.n_primitives))
    assert vocab.transitions.shape == (vocab.n_primitives,) * 2
    assert len(vocab.behavior_names) == vocab.n_behaviors


def test_merge_split_undo_redo_keep_the_table_consistent(synthetic):
    vocab = synthetic[2].vocabulary_
    merged = vocab.merge([0, 2])
    consistent(merged)
    assert merged.n_primitives == 2
    assert set(merged.primitives[0].segments) == set(vocab.primitives[0].segments) | set(
        vocab.primitives[2].segments)
    split = merged.split(0, list(vocab.primitives[2].segments))
    consistent(split)
    assert split.n_primitives == 3
    assert set(split.primitives[2].segments) == set(vocab.primitives[2].segments)
    auto = vocab.split(1)
    consistent(auto)
    assert auto.n_primitives == 4
    back = split.undo().undo()
    consistent(back)
    np.testing.assert_array_equal(back.primitive_labels, vocab.primitive_labels)
    again = back.redo()
    np.testing.assert_array_equal(again.primitive_labels, merged.primitive_labels)
    assert [e.description for e in again.history] == ["merge P0 + P2"]


def test_edit_errors_say_what_is_there(synthetic):
    vocab = synthetic[2].vocabulary_
    with pytest.raises(EditError, match=r"no primitive 7; primitives are 0 to 2\."):
        vocab.merge([0, 7])
    with pytest.raises(EditError, match="at least two different primitives"):
        vocab.merge([1, 1])
    with pytest.raises(EditError, match=r"are not in primitive 0"):
        vocab.split(0, list(vocab.primitives[1].segments))
    with pytest.raises(EditError, match="nothing to undo"):
        vocab.undo()
    with pytest.raises(EditError, match="cannot be empty"):
        vocab.rename(0, "  ")


def test_short_constant_and_nan_motions():
    short = Motion(np.random.default_rng(0).normal(size=(30, 3)), ("a.rx", "a.ry", "a.rz"), 60)
    with pytest.raises(DataError, match="segmentation needs at least"):
        VocabularyLearner(method="zfunction").fit(short)
    still = Motion(np.ones((600, 3)), ("a.rx", "a.ry", "a.rz"), 60)
    with pytest.raises(DataError, match="constant"):
        VocabularyLearner().fit(still)
    motion, _ = repeated_behaviours()
    values = motion.values.copy()
    values[100:105, 1] = np.nan
    holes = Motion(values, motion.channels, motion.fps)
    with pytest.warns(UserWarning, match="NaN or infinite values .* interpolated"):
        vocab = VocabularyLearner(method="zfunction").fit(holes).vocabulary_
    assert np.all(np.isfinite(vocab.exemplars))
    nothing = Motion(np.full((600, 2), np.nan), ("a.rx", "a.ry"), 60)
    with pytest.raises(DataError, match="hold no numbers at all"):
        VocabularyLearner().fit(nothing)


def test_too_few_segments():
    motion, _ = repeated_behaviours(order=("A",), reps=4)
    with pytest.raises(DataError, match="only 4 segments; a vocabulary needs at least 6"):
        VocabularyLearner(method="zfunction").fit(motion)


def test_learner_parameters_are_checked_in_fit():
    learner = VocabularyLearner(n_samples=1)  # stored as given
    assert learner.n_samples == 1
    with pytest.raises(ParameterError, match=r"'n_samples' parameter of VocabularyLearner must "
                                             r"be an int in \[2, 2000\]\. Got 1 instead\."):
        learner.fit(repeated_behaviours()[0])


def test_kcs_cuts_walking_into_steps(motion_01):
    seg = Segmenter(method="kcs").fit(motion_01.frames(0, 550)).segmentation_
    lengths = np.diff(seg.bounds, axis=1).ravel() / 120
    assert 4 <= seg.n_segments <= 12
    assert np.all(lengths >= 0.2) and np.median(lengths) < 1.0
    assert seg.bounds[0, 0] == 0 and seg.bounds[-1, 1] == 550


def test_vocabulary_files_are_checked(tmp_path, synthetic):
    bad = tmp_path / "v.json"
    bad.write_text("{\"schema\": \"other\"}")
    with pytest.raises(FormatError, match="not a p2v vocabulary"):
        load_vocabulary(bad)
    path = synthetic[2].vocabulary_.save(tmp_path / "w.json")
    path.with_suffix(".npz").unlink()
    with pytest.raises(FormatError, match=r"arrays file w\.npz is missing"):
        load_vocabulary(path)
    warnings.simplefilter("default")


@pytest.mark.parametrize("n_landmarks", [12, 24, 36])
def test_86_01_derives_its_behaviours_alike_from_fewer_landmarks_than_segments(
        motion_01, labels_path, n_landmarks, monkeypatch):
    import core.vocab.landmarks as landmarks_module

    exact = VocabularyLearner().fit(motion_01).vocabulary_
    # Above memory_mb with 12-36 of its 48 segments as landmarks.
    monkeypatch.setattr(landmarks_module, "N_LANDMARKS", n_landmarks)
    approx = VocabularyLearner(memory_mb=16).fit(motion_01).vocabulary_
    assert np.array_equal(approx.frame_behaviors, exact.frame_behaviors)
    labels = load_labels(labels_path, "86_01")
    assert score_trial(approx.frame_behaviors, labels, motion_01.fps)["accuracy"] > 0.95
    # The primitives move (0.81-0.98 of the segments keep theirs), as the all-pairs path's
    # own do when its distances are off by 0.1% (bench/manifold_scaling.py --perturb).
    assert hungarian_accuracy(approx.primitive_labels + 1, exact.primitive_labels + 1) >= 0.75


def test_86_01_derives_alike_from_landmarks_when_all_pairs_do_not_fit(motion_01, labels_path):
    exact = VocabularyLearner().fit(motion_01).vocabulary_
    # 16 MB cannot hold the all-pairs distances of 48 segments: landmark MDS, every
    # segment a landmark.
    indexed = VocabularyLearner(memory_mb=16).fit(motion_01).vocabulary_
    # Unassigned (-1) is one more label.
    assert hungarian_accuracy(indexed.primitive_labels + 1, exact.primitive_labels + 1) >= 0.9
    assert np.array_equal(indexed.frame_behaviors, exact.frame_behaviors)
    labels = load_labels(labels_path, "86_01")
    assert score_trial(indexed.frame_behaviors, labels, motion_01.fps)["accuracy"] > 0.95
    # A resource, not a result: the vocabulary does not keep it.
    assert "memory_mb" not in indexed.params
