"""Known answers through the whole derivation, on the suite's generated exercise routines."""

from functools import cache

import numpy as np
import pytest

from bench.suite.exercises import ASF_PATH, make_routine, to_trial_labels
from core.evaluate.score import score_trial
from core.io import load_motion, read_asf, save_motion, write_amc
from core.motion import Motion, is_translation
from core.vocab.derive import VocabularyLearner
from core.vocab.segment import Segmenter

LIBRARY = ("jumping_jacks", "squats", "boxing")
"""Three exercises that move different limbs in different ways."""


@cache
def routine(seed):
    return make_routine(seed, n_exercises=3, repeat_prob=0.0, library=LIBRARY)


@cache
def derived(seed):
    return VocabularyLearner().fit(routine(seed).motion)


@pytest.mark.parametrize("seed", [0, 2, 5])
def test_three_exercises_are_three_behaviours(seed):
    r = routine(seed)
    vocab = derived(seed).vocabulary_
    assert sorted(r.bouts) == sorted(LIBRARY)
    assert vocab.params["behaviors"] == "windows"
    assert vocab.n_behaviors == 3
    scores = score_trial(vocab.frame_behaviors, to_trial_labels(r, f"routine {seed}"),
                         r.motion.fps)
    assert scores["accuracy"] >= 0.9
    # Each bout is one behaviour over its core (outside the blends), numbered in order.
    starts = np.r_[0, r.transitions[:, 1] + 1]
    stops = np.r_[r.transitions[:, 0], r.motion.n_frames]
    majority = [int(np.bincount(vocab.frame_behaviors[a:b]).argmax())
                for a, b in zip(starts, stops, strict=True)]
    assert majority == [0, 1, 2]


def _amc_and_csv(motion, folder):
    write_amc(motion, folder / "m.amc", read_asf(ASF_PATH))
    save_motion(motion, folder / "m.csv")  # angles in degrees
    return load_motion(folder / "m.amc", asf=ASF_PATH), load_motion(folder / "m.csv")


@pytest.mark.parametrize("source", ["86_09", "routine"])
def test_a_csv_of_cmu_channels_segments_as_its_amc(source, request, tmp_path):
    if source == "86_09":
        motion = request.getfixturevalue("motion_09").frames(0, 1500)
    else:
        motion = routine(0).motion
    amc, csv = _amc_and_csv(motion, tmp_path)
    assert csv.skeleton is not None  # the CMU rig, recognised from the channel names
    assert csv.skeleton.names == amc.skeleton.names
    assert csv.channels == amc.channels
    a = Segmenter().fit(amc)
    c = Segmenter().fit(csv)
    assert a.method_ == "kcs" and c.method_ == "kcs"
    assert c.segmentation_.n_segments == a.segmentation_.n_segments >= 10
    np.testing.assert_allclose(c.segmentation_.bounds, a.segmentation_.bounds, atol=2)


def test_editing_primitives_keeps_window_behaviours():
    vocab = derived(0).vocabulary_
    assert vocab.n_primitives >= 3
    merged = vocab.merge([0, 1])
    assert merged.n_primitives == vocab.n_primitives - 1
    assert not np.array_equal(merged.primitive_labels, vocab.primitive_labels)
    np.testing.assert_array_equal(merged.behavior_labels, vocab.behavior_labels)
    np.testing.assert_array_equal(merged.frame_behaviors, vocab.frame_behaviors)
    np.testing.assert_array_equal(merged.behavior_embedding, vocab.behavior_embedding)
    assert merged.behavior_names == vocab.behavior_names
    split = merged.split(0)
    np.testing.assert_array_equal(split.frame_behaviors, vocab.frame_behaviors)
    back = split.undo().undo()
    np.testing.assert_array_equal(back.primitive_labels, vocab.primitive_labels)
    np.testing.assert_array_equal(back.frame_behaviors, vocab.frame_behaviors)


def test_a_csv_of_unknown_joints_drops_the_free_joints_heading(tmp_path):
    motion = routine(0).motion
    joints = list(dict.fromkeys(c.rsplit(".", 1)[0] for c in motion.channels))
    assert joints[0] == "root"
    rename = {j: f"j{i:02d}" for i, j in enumerate(joints)}
    channels = tuple(f"{rename[j]}.{dof}" for j, dof in (c.rsplit(".", 1)
                                                         for c in motion.channels))
    # Only the root (now j00) has translation channels.
    assert {c.rsplit(".", 1)[0] for c in channels if is_translation(c)} == {"j00"}
    save_motion(Motion(motion.values, channels, motion.fps), tmp_path / "unknown.csv")
    loaded = load_motion(tmp_path / "unknown.csv")
    assert loaded.skeleton is None  # no rig knows these names
    learner = VocabularyLearner().fit(loaded)
    vocab = learner.vocabulary_
    assert learner.segmentation_.method == "angles"  # KCS on channel groups
    assert not {"j00.rx", "j00.ry", "j00.rz"} & set(vocab.channels)
    assert not any(c.startswith("j00.") or c.startswith("root.") for c in vocab.channels)
    # Every other joint angle is kept.
    expected = {c for c in channels if not is_translation(c) and not c.startswith("j00.")}
    assert set(vocab.channels) == expected
    assert vocab.features.shape == (motion.n_frames, len(vocab.channels))


def test_angles_alone_cut_near_where_kcs_cuts():
    """Without a skeleton, KCS on groups of channels that move together finds most of the
    boundaries KCS finds on the limbs (suite: F1 0.67 within 0.1 s, the z-function 0.18)."""
    from core.vocab.features import vocabulary_features
    from core.vocab.segment import Segmenter

    motion = routine(0).motion
    kcs = Segmenter(method="kcs").fit(motion).segmentation_.bounds[1:, 0]
    feats = vocabulary_features(motion)
    angles = Motion(feats.values, feats.channels, motion.fps)  # no skeleton
    seg = Segmenter().fit(angles)
    assert seg.method_ == "angles"
    cuts = seg.segmentation_.bounds[1:, 0]
    tol = int(0.1 * motion.fps)
    recall = np.mean([np.min(np.abs(cuts - b)) <= tol for b in kcs])
    precision = np.mean([np.min(np.abs(kcs - c)) <= tol for c in cuts])
    z = Segmenter(method="zfunction").fit(angles).segmentation_.bounds[1:, 0]
    z_recall = np.mean([np.min(np.abs(z - b)) <= tol for b in kcs])
    assert recall >= 0.5 and precision >= 0.5
    assert recall > z_recall + 0.2
