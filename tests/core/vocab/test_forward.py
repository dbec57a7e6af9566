import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import DataError, NotFittedError, ParameterError
from core.motion import Motion
from core.vocab.correction import PredictionCorrection
from core.vocab.derive import VocabularyLearner
from core.vocab.flow import PULL_CAP, FlowField, FlowSet, Projection
from core.vocab.forward import ForwardModels
from core.vocab.interpolate import PrimitiveInterpolator, sample_ellipsoid
from core.vocab.matching import InstanceMatcher
from tests.utils.noise import noisy_30fps
from tests.utils.synthetic import repeated_behaviours


def arcs(amplitudes, length=60):
    t = np.linspace(0, 1, length)
    return np.stack([np.stack([a * np.sin(np.pi * t), a * (1 - np.cos(np.pi * t)), 0 * t], 1)
                     for a in amplitudes])  # (R, L, 3)


def test_flow_field_reproduces_sinusoid_arcs():
    traj = arcs(np.linspace(0.8, 1.2, 9))
    flow = FlowField.from_trajectories(traj, Projection.from_postures(traj.reshape(-1, 3), 3))
    target = arcs([1.0])[0]
    x, phase = target[0].copy(), 0.0
    path = [x]
    for _ in range(len(target) - 1):
        dx, dp = flow(x[None], np.array([phase]))
        x = x + dx[0]
        phase += float(dp[0])
        path.append(x)
    err = np.linalg.norm(np.array(path) - target, axis=1)
    assert err.max() < 0.05  # the unit arc, within 5% of its size


def test_the_pull_brings_a_posture_off_the_samples_back_to_them():
    traj = arcs(np.linspace(0.8, 1.2, 9))
    flow = FlowField.from_trajectories(traj, Projection.from_postures(traj.reshape(-1, 3), 3))
    start = arcs([1.0])[0, 0] + np.array([0.0, 0.0, 0.1])  # channel 2 is 0 in every sample
    for pull, left in ((0.0, 0.1), (0.2, 0.1 * 0.8**20)):
        x, phase = start.copy(), np.zeros(1)
        for _ in range(20):
            nxt, dp = flow.step(x[None], phase, pull)
            x, phase = nxt[0], phase + dp
        assert x[2] == pytest.approx(left, rel=1e-6, abs=1e-9)


def test_the_pull_of_one_step_is_at_most_two_typical_steps():
    traj = arcs(np.linspace(0.8, 1.2, 9))
    flow = FlowField.from_trajectories(traj, Projection.from_postures(traj.reshape(-1, 3), 3))
    far = arcs([1.0])[0, 30] + np.array([0.0, 0.0, 5.0])  # far off every sample
    plain, _ = flow.step(far[None], np.array([0.5]))
    pulled, _ = flow.step(far[None], np.array([0.5]), pull=0.2)
    moved = np.linalg.norm(pulled - plain)
    assert moved == pytest.approx(PULL_CAP * flow.typical_step())
    assert moved < 0.2 * 5.0 / 5  # far less than a fifth of the way


def test_a_flow_set_steps_each_field_as_the_field_alone():
    fields = [FlowField.from_trajectories(arcs(np.linspace(0.8, 1.2, 5) * a),
                                          Projection.from_postures(arcs([1.0])[0], 3))
              for a in (1.0, -0.5, 2.0)]
    flows = FlowSet.from_flows(fields)
    x = np.array([[0.3, 0.2, 0.0], [0.3, 0.2, 0.0], [-0.1, 1.0, 0.05]])
    phase = np.array([0.2, 0.5, 0.9])
    nxt, dp = flows.step(x, phase, pull=0.2)
    for i, field in enumerate(fields):
        alone, dp_alone = field.step(x[i], phase[i:i + 1], pull=0.2)
        np.testing.assert_allclose(nxt[i], alone[0], atol=1e-12)
        assert dp[i] == pytest.approx(dp_alone[0])


def test_lookahead_follows_the_samples():
    traj = arcs([1.0])
    flow = FlowField.from_trajectories(traj, Projection.from_postures(traj.reshape(-1, 3), 3))
    ahead = flow.lookahead(traj[0, 10], 5)
    np.testing.assert_allclose(ahead[0, 1:], traj[0, 11:16], atol=1e-6)


def _recorded(traj):
    """A matcher over trajectories (R, L, d) recorded one after another, each its own run."""
    values = np.concatenate([np.vstack([x, x[-1:]]) for x in traj])  # a gap row after each
    ok = np.ones(len(values), bool)
    ok[traj.shape[1]::traj.shape[1] + 1] = False
    return InstanceMatcher.build(values, ok, ok, (np.arange(traj.shape[2]),), 60.0, 6)


def _points(matcher, obs, at, horizon=5, history=3):
    """Proposals, recent differences and what followed at frames ``at`` of ``obs``."""
    prop = [matcher(obs[t], obs[t - 1], horizon) for t in at]
    diff = [obs[t - history + 1:t + 1][::-1] - obs[t - history:t][::-1] for t in at]
    target = [obs[t + 1:t + 1 + horizon] - obs[t] for t in at]
    return np.array(prop), np.array(diff), np.array(target)


def test_correction_trusts_the_recent_motion_only_where_it_knows_better():
    # Samples: unit arcs on channels 0 and 1, channel 2 still. Observed: the arc with white
    # noise on channel 0 (its frame-to-frame velocity is noise), and a steady drift on
    # channel 2 the samples never saw (only the recent motion predicts it).
    recorded = _recorded(arcs(np.linspace(0.8, 1.2, 9)))

    def observed(seed):
        obs = arcs([1.0])[0].copy()
        obs[:, 0] += 0.01 * np.random.default_rng(seed).standard_normal(len(obs))
        obs[:, 2] = 0.004 * np.arange(len(obs))
        return obs

    corr = PredictionCorrection.from_samples(*_points(recorded, observed(0), range(3, 50)))
    assert corr.history == 3 and corr.horizon == 5
    obs = observed(1)  # new noise
    prop, diff, target = _points(recorded, obs, range(3, 50))
    fixed = np.array([corr(p, g) for p, g in zip(prop, diff, strict=True)])
    const = np.arange(1, 6)[None, :, None] * diff[:, :1]  # constant velocity

    def err(pred, c):
        return np.abs(pred[..., c] - target[..., c]).mean()

    # Channel 0: better than the proposal (it also knows the current frame's noise) and
    # than the noisy velocity.
    assert err(fixed, 0) < err(prop, 0) and err(fixed, 0) < 0.5 * err(const, 0)
    # Channel 2: the drift, which the proposal misses.
    assert err(fixed, 2) < 1e-3 and err(prop, 2) > 0.01


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_correction_recovers_the_mix_that_made_the_targets(seed):
    rng = np.random.default_rng(seed)
    n, h, d, k = 60, 4, 3, 2
    prop = rng.normal(size=(n, h, d))
    diff = rng.normal(size=(n, k, d))
    mix = rng.uniform(-1, 2, size=(h, d, 1 + k))
    target = mix[..., 0] * prop + np.einsum("hdj,njd->nhd", mix[..., 1:], diff)
    corr = PredictionCorrection.from_samples(prop, diff, target, ridge=1e-12)
    np.testing.assert_allclose(corr.coef[k - 1], mix, atol=1e-6)
    # Past the fitted horizon the proposal's own steps continue.
    longer = np.concatenate([prop[0], prop[0, -1] + np.cumsum(rng.normal(size=(3, d)), 0)])
    out = corr(longer, diff[0])
    np.testing.assert_allclose(out[:h], target[0], atol=1e-6)
    np.testing.assert_allclose(np.diff(out[h - 1:], axis=0), np.diff(longer[h - 1:], axis=0))


def test_correction_rejects_mismatched_shapes():
    with pytest.raises(DataError, match=r"proposals and targets \(N, H, d\)"):
        PredictionCorrection.from_samples(np.zeros((10, 5, 3)), np.zeros((10, 2, 3)),
                                 np.zeros((10, 4, 3)))
    with pytest.raises(DataError, match="at least 6 observed points; got 4"):
        PredictionCorrection.from_samples(np.zeros((4, 5, 3)), np.zeros((4, 2, 3)),
                                 np.zeros((4, 5, 3)))


def test_ellipsoid_samples_stay_inside():
    rng = np.random.default_rng(0)
    axes = np.diag([2.0, 0.5])
    pts = sample_ellipsoid(np.zeros(2), axes, 2000, rng)
    assert np.all((pts[:, 0] / 2) ** 2 + (pts[:, 1] / 0.5) ** 2 <= 1 + 1e-9)
    assert abs(pts[:, 0]).max() > 1.8  # and fill it


def test_rbf_interpolation_returns_the_exemplars_at_their_points():
    rng = np.random.default_rng(1)
    emb = rng.normal(size=(6, 3))
    ex = rng.normal(size=(6, 20, 4))
    interp = PrimitiveInterpolator.from_exemplars(emb, ex, max_dims=3)
    np.testing.assert_allclose(interp.trajectories(interp.local), ex, atol=1e-3)
    assert interp.sample(10, rng).shape == (16, 20, 4)


@pytest.fixture(scope="module")
def cyclic():
    # Cut at every pause (z-function), each movement is one segment and one primitive.
    motion, _ = repeated_behaviours(blocks=False)
    vocab = VocabularyLearner(method="zfunction").fit(motion).vocabulary_
    return vocab, ForwardModels().fit(vocab)


def test_synthesis_from_an_exemplar_start_stays_near_it(cyclic):
    vocab, models = cyclic
    for p in vocab.primitives:
        s = p.segments[1]
        a, b = vocab.bounds[s]
        syn = models.synthesize(p.id, vocab.features[a])
        assert syn.reached_end
        # Compared in normalised time: the model runs at the primitive's typical pace.
        same = Motion(syn.values, vocab.channels, 60).resample(n_frames=b - a).values
        err = np.linalg.norm(same - vocab.features[a:b], axis=1).mean()
        size = np.linalg.norm(vocab.features[a:b] - vocab.features[a:b].mean(0), axis=1).mean()
        assert err < 0.35 * size  # within a third of the movement's own size


def test_synthesis_from_where_an_instance_ends_performs_the_movement_again(cyclic):
    # One instance ends where the next begins: from an exemplar's last posture the
    # primitive runs its whole course, not its last frame.
    vocab, models = cyclic
    for p in vocab.primitives:
        a, b = vocab.bounds[p.segments[0]]
        syn = models.synthesize(p.id, vocab.features[b - 1])
        assert len(syn.values) >= 0.8 * models.models_[p.id].length


def test_behaviour_runs_its_primitives_in_order(cyclic):
    vocab, models = cyclic
    syn = models.synthesize_behavior(0, frames=400)
    runs = syn.primitives[np.r_[True, syn.primitives[1:] != syn.primitives[:-1]]]
    assert len(syn.values) == 400
    assert list(runs[:4]) == [0, 1, 2, 0]


def test_classification_of_the_own_motion(cyclic):
    vocab, models = cyclic
    truth = vocab.frame_table()[:, 2]
    assert np.mean(models.classify(vocab.features) == truth) > 0.9
    assert np.mean(models.classify(vocab.features, method="kalman") == truth) > 0.85


def test_prediction_shapes_and_errors(cyclic):
    vocab, models = cyclic
    x = vocab.features[30]
    assert models.predict(x, 5).shape == (3, 5, len(vocab.channels))
    assert models.predict(x, 5, previous=vocab.features[29]).shape == (3, 5, len(vocab.channels))
    assert models.predict(x, 5, previous=vocab.features[25:30]).shape == (3, 5,
                                                                          len(vocab.channels))
    with pytest.raises(DataError, match=r"previous postures are \(k, 4\) or \(4,\); got "
                                        r"shape \(2,\)"):
        models.predict(x, 5, previous=x[:2])
    # The mix of proposal and recent motion: learned once, kept; none when switched off.
    assert models.correction() is models.correction() is not None
    plain = ForwardModels(correction_folds=0).fit(vocab)
    assert plain.correction() is None
    with pytest.raises(ParameterError, match="no primitive 9; primitives are 0 to 2"):
        models.synthesize(9)
    with pytest.raises(ParameterError, match="method must be 'window' or 'kalman'"):
        models.classify(vocab.features, method="hmm")
    with pytest.raises(NotFittedError, match="not fitted yet"):
        ForwardModels().synthesize(0)


def test_kalman_classification_of_a_capture_like_86_01(motion_01):
    """30 fps with 0.02 rad of noise correlated over a frame: with process noise not capped
    at the primitives' mean, a one-off primitive with wide steps took the walk (0.61)."""
    noisy = noisy_30fps(motion_01, 1, 0.02, correlated=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vocab = VocabularyLearner().fit(noisy).vocabulary_
    models = ForwardModels().fit(vocab)
    truth = vocab.frame_table()[:, 2]
    assert np.mean(models.classify(vocab.features, method="kalman") == truth) >= 0.85


def test_learned_state_ends_in_an_underscore(cyclic):
    vocab, _ = cyclic
    models = ForwardModels(correction_folds=2).fit(vocab)
    params = set(models.get_params())
    assert {k for k in vars(models) if not k.endswith("_")} == params
    assert not hasattr(models, "correction_")  # learned on the first prediction only
    models.predict(vocab.features[30], 3, previous=vocab.features[25:30])
    assert hasattr(models, "correction_")
    models.fit(vocab)  # a new fit forgets the old correction
    assert not hasattr(models, "correction_")
    assert len(models.flows_.flows) == len(models.models_) == vocab.n_primitives


def test_the_split_modules_answer_as_the_estimator_does(cyclic):
    from core.vocab.classification import window_errors
    from core.vocab.prediction import predict_next
    from core.vocab.synthesis import synthesize_primitive

    vocab, models = cyclic
    a, _ = vocab.bounds[0]
    np.testing.assert_array_equal(
        synthesize_primitive(models.models_[0], vocab.features[a], pull=models.pull).values,
        models.synthesize(0, vocab.features[a]).values)
    np.testing.assert_array_equal(
        predict_next(models.models_, vocab.features[a], 4, history=3, pull=models.pull),
        models.predict(vocab.features[a], 4))
    np.testing.assert_array_equal(
        window_errors(models.models_, models.projection_, vocab.features, models.window),
        models.window_errors(vocab.features))


def _line_field(step=0.1, length=30):
    """A field of straight lines along channel 0, ``step`` rad a frame, and its end."""
    from types import SimpleNamespace

    from scipy.spatial import cKDTree

    t = np.arange(length) * step
    traj = np.stack([np.stack([t, o + 0 * t, 0 * t], 1) for o in (-0.01, 0.0, 0.01)])
    flow = FlowField.from_trajectories(traj, Projection.from_postures(traj.reshape(-1, 3), 3))
    return SimpleNamespace(flow=flow, end_tree=cKDTree(traj[:, -1]), end_radius=0.05,
                           length=length)


def test_an_eased_entry_speeds_up_to_the_fields_pace_along_its_path():
    from core.vocab.synthesis import run_primitive

    field = _line_field()
    plain, done = run_primitive(field, np.zeros(3), 0.0, 100, 0.0)
    assert done
    np.testing.assert_allclose(np.diff(np.array(plain)[:, 0])[:5], 0.1, atol=1e-9)
    eased, done = run_primitive(field, np.zeros(3), 0.0, 100, 0.0, ease=(0.02, 0.02))
    steps = np.linalg.norm(np.diff(np.array(eased), axis=0), axis=1)
    # 0.04, 0.06, 0.08, 0.10 (the field's pace), then the field's own steps.
    np.testing.assert_allclose(steps[:6], [0.04, 0.06, 0.08, 0.1, 0.1, 0.1], atol=1e-9)
    np.testing.assert_allclose(np.array(eased)[:, 1:], 0.0, atol=1e-9)  # the field's path
    # The phase ran slower by the same share (1.2 steps' worth over the first three): it
    # still ends at the end of the line, a frame or two later.
    assert done and np.array(eased)[-1, 0] == pytest.approx(np.array(plain)[-1, 0], abs=0.11)
    assert len(eased) - len(plain) in (1, 2)


@pytest.fixture(scope="module")
def alternating():
    # A B A B ...: every A is followed by a B, every B by an A.
    motion, _ = repeated_behaviours(order=("A", "B"), blocks=False)
    return VocabularyLearner(method="zfunction").fit(motion).vocabulary_


def test_a_prediction_past_its_instances_end_goes_on_into_the_next_primitive(alternating):
    vocab = alternating
    lab = vocab.primitive_labels
    assert lab.tolist() == [lab[0], lab[1]] * (len(lab) // 2)  # A B alternate
    held = 5  # a B; the A before it is the last of its run of training segments
    use = np.setdiff1d(np.arange(vocab.n_segments), [held])
    f = vocab.features
    a, b = (int(x) for x in vocab.bounds[held - 1])
    t, horizon = b - 6, 40  # 5 frames of A left, then B's circle (channels 2 and 3)
    truth = f[t + 1:t + 1 + horizon] - f[t]
    err = {}
    for chain in ("likely", "mix", "match", "hold"):
        models = ForwardModels(chain=chain, correction_folds=0).fit(vocab, use)
        pred = models.predict(f[t], horizon, previous=f[t - 3:t])[lab[held - 1]] - f[t]
        err[chain] = np.linalg.norm(pred - truth, axis=1)
    moved = np.linalg.norm(truth, axis=1)
    # Chained, it follows B's circle, a few frames off (where a cut falls in the pause
    # differs between instances); held, it misses all of it.
    for chain in ("likely", "mix"):  # only B follows A
        assert err[chain][10:].mean() < 0.4 * moved[10:].mean()
        assert err[chain][10:].mean() < 0.4 * err["hold"][10:].mean()
    assert err["hold"][10:].mean() > 0.8 * moved[10:].mean()
    # Matched by posture and velocity in a pause, the entry is less sure of the phase.
    assert err["match"][10:].mean() < 0.6 * err["hold"][10:].mean()


def test_jumps_follow_the_recorded_next_segment_or_the_likely_next_primitive(alternating):
    from core.vocab.synthesis import continuation_jumps

    vocab = alternating
    lab, bounds = vocab.primitive_labels, vocab.bounds
    use = np.setdiff1d(np.arange(vocab.n_segments), [5])
    jump = continuation_jumps(vocab, use)[0][:, 0]
    e = bounds[4, 1] - 1
    assert jump[e] >= 0
    entered = int(vocab.frame_table()[jump[e], 1])
    assert entered != 5 and lab[entered] == lab[5] and bounds[entered, 0] == jump[e]
    # Nowhere else: the training segments run on into each other, and the last one is
    # followed by nothing recorded but by an A or B as the transitions say.
    others = np.flatnonzero(jump >= 0)
    assert set(others.tolist()) <= {e, bounds[-1, 1] - 1}
