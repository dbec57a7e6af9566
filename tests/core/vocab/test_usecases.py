import numpy as np
import pytest

from core.errors import DataError, ParameterError
from core.params import ClassifyParams, DeriveParams, PredictParams, SynthesisParams
from core.vocab.derive import derive
from core.vocab.forward import ForwardModels
from core.vocab.usecases import (
    classify,
    constant_velocity,
    observe,
    predict_report,
    synthesize,
)
from tests.utils.synthetic import repeated_behaviours


@pytest.fixture(scope="module")
def fitted():
    motion, truth = repeated_behaviours(blocks=False)
    result = derive(motion, DeriveParams(method="zfunction"))
    return motion, result.vocabulary, ForwardModels().fit(result.vocabulary)


def test_derive_is_the_learner_with_the_tables_parameters(fitted):
    motion, vocab, _ = fitted
    assert vocab.params["method"] == "zfunction" and vocab.n_primitives == 3
    assert vocab.params["n_neighbors"] == DeriveParams().n_neighbors


def test_constant_velocity_moves_on_by_the_last_difference():
    v = np.array([[0.0, 1.0], [1.0, 1.5], [2.0, 2.0]])
    np.testing.assert_allclose(constant_velocity(v, 1, 3), [[2, 2], [3, 2.5], [4, 3]])


def test_synthesize_takes_the_likeliest_path_without_a_seed_and_samples_with_one(fitted):
    _, vocab, models = fitted
    likely = synthesize(models, behavior=0, params=SynthesisParams(frames=150))
    again = synthesize(models, behavior=0, params=SynthesisParams(frames=150))
    np.testing.assert_array_equal(likely.values, again.values)
    np.testing.assert_array_equal(
        synthesize(models, behavior=0, params=SynthesisParams(frames=150, seed=4)).values,
        models.synthesize_behavior(0, frames=150, seed=4, mode="sample").values)
    assert len(synthesize(models, primitive=1).values) >= 3
    with pytest.raises(DataError, match="exactly one of 'primitive' or 'behavior'"):
        synthesize(models, primitive=0, behavior=0)
    with pytest.raises(ParameterError, match="'frames' parameter of synthesize"):
        SynthesisParams(frames=0)


def test_predict_report_holds_the_frames_segment_out_on_the_vocabularys_own_motion(fitted):
    motion, vocab, models = fitted
    own = observe(vocab, motion).values
    frame = int(vocab.bounds[2, 0]) + 5
    rep = predict_report(models, own, frame, PredictParams(horizon=5))
    assert rep.held_out == 2 and rep.held_out_primitive == vocab.primitive_labels[2]
    assert rep.errors.shape == (vocab.n_primitives,) and not rep.in_sample
    # The right primitive predicts better than constant velocity at a pause's end.
    assert rep.errors[vocab.primitive_labels[2]] < rep.constant_velocity
    other = predict_report(models, own[:-1], frame, PredictParams(horizon=5))
    assert other.held_out is None
    with pytest.raises(DataError, match="frame must leave 5 frames after it"):
        predict_report(models, own, len(own) - 2, PredictParams(horizon=5))
    # Seconds count frames at the rate given, by default the vocabulary's.
    secs = PredictParams(horizon="0.1s")
    assert predict_report(models, own, frame, secs).horizon == round(0.1 * vocab.fps)
    half = predict_report(models, own, frame, secs, fps=vocab.fps / 2)
    assert half.horizon == round(0.05 * vocab.fps)
    np.testing.assert_allclose(half.errors, predict_report(
        models, own, frame, PredictParams(horizon=half.horizon)).errors)


def test_classify_labels_every_frame_and_writes_the_csv(fitted):
    motion, vocab, models = fitted
    own = observe(vocab, motion)
    res = classify(models, own.values, own.fps, ClassifyParams(method="kalman"))
    assert res.primitives.shape == res.behaviors.shape == (motion.n_frames,)
    lines = res.csv().splitlines()
    assert lines[0] == "frame,primitive,behavior" and len(lines) == motion.n_frames + 1
    assert res.runs >= vocab.n_primitives


def test_observe_names_the_missing_channels(fitted):
    motion, vocab, _ = fitted
    from core.motion import Motion

    cut = Motion(motion.values[:, 1:], motion.channels[1:], motion.fps, motion.skeleton)
    with pytest.raises(DataError, match=r"walk.csv lacks the vocabulary's channels \['a.rx'\]"):
        observe(vocab, cut, name="walk.csv")
