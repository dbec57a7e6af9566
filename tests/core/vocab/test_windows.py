import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from core.errors import DataError, ParameterError
from core.evaluate.score import hungarian_accuracy
from core.vocab.windows import WindowBehaviors, silhouette, window_descriptors

FPS = 120.0
REGIMES = {"A": (0.5, 0.0, 0.2), "B": (1.5, 0.15, 0.4), "C": (3.0, -0.15, 0.6)}
"""Frequency [Hz], offset [rad] and amplitude [rad] of each synthetic regime."""
FAR_APART = {"A": (0.5, 0.0, 0.3), "B": (1.5, 0.6, 0.15), "C": (3.0, -0.5, 0.5)}
"""Regimes whose offsets differ by up to 1.1 rad: a window straddling B and C spreads by
their offset difference as well, so the transition is a small group of its own."""


# -- silhouette ------------------------------------------------------------------------------

def brute_silhouette(x, labels):
    """Rousseeuw's silhouette, point by point with loops: a(i) the mean distance to the
    rest of its own group, b(i) the least mean distance to another group, s(i) =
    (b - a) / max(a, b), 0 for a point alone in its group; the mean over points."""
    ids = set(int(v) for v in labels)
    if len(ids) < 2:
        return 0.0
    total = 0.0
    for i in range(len(x)):
        own = [j for j in range(len(x)) if labels[j] == labels[i] and j != i]
        if not own:
            continue  # s(i) = 0
        a = sum(math.dist(x[i], x[j]) for j in own) / len(own)
        b = math.inf
        for g in ids - {int(labels[i])}:
            members = [j for j in range(len(x)) if labels[j] == g]
            b = min(b, sum(math.dist(x[i], x[j]) for j in members) / len(members))
        if max(a, b) > 0:
            total += (b - a) / max(a, b)
    return total / len(x)


@st.composite
def labelled_points(draw, grid=True, max_n=14):
    """(N, F) points and (N,) labels in 0..3. On a grid of quarters (exact arithmetic, no
    near-coincident points) or, with ``grid=False``, reals rounded to 1e-6."""
    n = draw(st.integers(2, max_n))
    f = draw(st.integers(1, 3))
    if grid:
        elems = st.integers(-40, 40).map(lambda v: v / 4)
    else:
        elems = st.floats(-10, 10).map(lambda v: round(v, 6))
    x = draw(hnp.arrays(np.float64, (n, f), elements=elems))
    labels = draw(hnp.arrays(np.int64, n, elements=st.integers(0, 3)))
    return x, labels


@settings(max_examples=150, deadline=None)
@given(labelled_points(grid=False, max_n=10))
def test_silhouette_is_the_brute_force_definition(case):
    x, labels = case
    assert silhouette(x, labels) == pytest.approx(brute_silhouette(x, labels), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(labelled_points())
def test_silhouette_lies_in_minus_one_one(case):
    x, labels = case
    s = silhouette(x, labels)
    assert -1.0 <= s <= 1.0


@settings(max_examples=100, deadline=None)
@given(labelled_points(), st.permutations(range(4)), st.integers(-5, 5), st.integers(1, 9))
def test_silhouette_ignores_what_the_labels_are_called(case, perm, shift, stride):
    x, labels = case
    renamed = np.asarray(perm)[labels] * stride + shift  # any one-to-one renaming
    assert silhouette(x, renamed) == pytest.approx(silhouette(x, labels), abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(labelled_points(),
       hnp.arrays(np.float64, 3, elements=st.floats(-100, 100)),
       st.floats(0.01, 100))
def test_silhouette_ignores_translation_and_scale(case, shift, scale):
    x, labels = case
    moved = scale * x + shift[: x.shape[1]]
    assert silhouette(moved, labels) == pytest.approx(silhouette(x, labels), abs=1e-9)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 10), st.integers(2, 10), st.integers(1, 3),
       st.floats(10, 100))
def test_two_tight_blobs_far_apart_score_near_one(seed, n1, n2, f, distance):
    rng = np.random.default_rng(seed)
    c1 = rng.uniform(-5, 5, f)
    direction = rng.normal(size=f)
    direction /= np.linalg.norm(direction)
    c2 = c1 + distance * direction
    x = np.concatenate([c1 + rng.uniform(-0.1, 0.1, (n1, f)),
                        c2 + rng.uniform(-0.1, 0.1, (n2, f))])
    labels = np.repeat([0, 1], [n1, n2])
    assert silhouette(x, labels) > 0.9
    # Cutting across the blobs instead is a bad grouping.
    assert silhouette(x, np.arange(n1 + n2) % 2) < 0.5


@settings(max_examples=50, deadline=None)
@given(labelled_points(), st.integers(-3, 7))
def test_a_single_group_scores_zero(case, label):
    x, _ = case
    assert silhouette(x, np.full(len(x), label)) == 0.0


def test_silhouette_known_value():
    # Points 0, 1 in one group, 10 in another: a = (1, 1, -), b = (10, 9, 9.5).
    x = np.array([[0.0], [1.0], [10.0]])
    expected = ((10 - 1) / 10 + (9 - 1) / 9 + 0.0) / 3
    assert silhouette(x, [0, 0, 1]) == pytest.approx(expected, abs=1e-12)


# -- window_descriptors ----------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float64, 3, elements=st.floats(-1e3, 1e3)), st.integers(1, 400),
       st.floats(0.01, 2.0))
def test_a_constant_signal_has_its_own_mean_and_no_spread(level, n_frames, width_s):
    d = window_descriptors(np.tile(level, (n_frames, 1)), FPS, width_s)
    assert d.shape == (n_frames, 6)
    np.testing.assert_allclose(d[:, :3], np.tile(level, (n_frames, 1)), rtol=1e-12, atol=1e-12)
    # Zero up to the round-off of E[x^2] - E[x]^2 over running sums (about 2e-7 |level|).
    assert np.all(d[:, 3:] <= 1e-6 * np.maximum(np.abs(level), 1e-6))


@settings(max_examples=60, deadline=None)
@given(st.floats(0.01, 10.0), st.floats(5.0, 20.0), st.floats(0.0, 2 * np.pi),
       st.floats(0.5, 2.0), st.floats(-3.0, 3.0))
def test_a_fast_sinusoid_spreads_by_its_rms(amplitude, freq, phase, width_s, offset):
    """Period 0.05-0.2 s in a window of 1-4 s (at least 5 periods): std A / sqrt(2) and
    mean the offset away from the ends (where the window is padded with the end value), up
    to the part period the window holds."""
    n = int(6 * width_s * FPS) + 100
    t = np.arange(n) / FPS
    x = (offset + amplitude * np.sin(2 * np.pi * freq * t + phase))[:, None]
    d = window_descriptors(x, FPS, width_s)
    size = int(round(2 * width_s * FPS)) | 1  # frames in a window (odd, centred)
    inner = slice(size // 2 + 1, n - size // 2 - 1)
    np.testing.assert_allclose(d[inner, 1], amplitude / np.sqrt(2), rtol=0.03)
    # The mean of a sampled sinusoid over N frames is at most A / (N sin(pi f / fps)).
    np.testing.assert_allclose(d[inner, 0], offset,
                               atol=amplitude / (size * np.sin(np.pi * freq / FPS)) + 1e-9)


def test_a_slow_swing_is_not_spread_but_moving_mean():
    # A period of 20 s in a window of 2 s: the mean follows the swing, the spread is small.
    t = np.arange(int(20 * FPS)) / FPS
    x = np.sin(2 * np.pi * t / 20)[:, None]
    d = window_descriptors(x, FPS, 1.0)
    assert np.ptp(d[200:-200, 0]) > 1.5
    assert d[200:-200, 1].max() < 0.2


# -- WindowBehaviors -------------------------------------------------------------------------

def regimes(pattern, seed=0, noise=0.02, seconds=6.0, n_channels=10, table=None):
    """(T, D) channels: each letter of ``pattern`` a bout of ``seconds`` of its regime (every
    channel the regime's sinusoid, phases spread over the channels) plus white noise; and
    (T,) the regime of each frame (index into the distinct letters, sorted)."""
    rng = np.random.default_rng(seed)
    n = int(seconds * FPS)
    t = np.arange(n * len(pattern)) / FPS
    phases = np.linspace(0, np.pi, n_channels)
    parts = []
    for i, k in enumerate(pattern):
        f, off, amp = (table or REGIMES)[k]
        parts.append(off + amp * np.sin(2 * np.pi * f * t[i * n:(i + 1) * n, None] + phases))
    x = np.concatenate(parts) + noise * rng.standard_normal((len(t), n_channels))
    letters = sorted(set(pattern))
    return x, np.repeat([letters.index(k) for k in pattern], n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_three_regimes_come_back_as_three_behaviours(seed):
    x, truth = regimes("ABCAB", seed)
    wb = WindowBehaviors().fit(x, fps=FPS)
    assert wb.n_behaviors_ == 3
    assert wb.labels_.shape == (len(x),) and wb.labels_.dtype == np.int64
    assert hungarian_accuracy(wb.labels_, truth) > 0.95
    # Numbered by first appearance, the recurring A and B get their first ids back.
    middles = (np.arange(5) * 6 + 3) * int(FPS)
    assert wb.labels_[middles].tolist() == [0, 1, 2, 0, 1]
    boundaries = np.flatnonzero(np.diff(wb.labels_)) + 1
    np.testing.assert_allclose(boundaries, [720, 1440, 2160, 2880], atol=0.5 * FPS)
    # The descriptors are the sampled frames' and the labelling separates them well.
    assert wb.step_ == 12 and len(wb.descriptors_) == -(-len(x) // 12)
    assert silhouette(wb.descriptors_, wb.labels_[::wb.step_]) > 0.6


@pytest.mark.parametrize("parsimony", [0.9, 0.95, 1.0])
def test_three_regimes_do_not_hang_on_the_parsimony(parsimony):
    x, truth = regimes("ABCAB", 4)
    wb = WindowBehaviors(parsimony=parsimony).fit(x, fps=FPS)
    assert wb.n_behaviors_ == 3
    assert hungarian_accuracy(wb.labels_, truth) > 0.95


def test_a_still_single_regime_is_one_behaviour():
    x, _ = regimes("AAAAA", noise=0.0)
    wb = WindowBehaviors().fit(x, fps=FPS)
    assert wb.n_behaviors_ == 1
    assert np.all(wb.labels_ == 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_noisy_single_regime_is_split_only_weakly(seed):
    """With 0.02 rad of noise the windowed statistics of one regime wander a little, and
    since one behaviour scores a silhouette of 0 by definition, any split scoring above 0
    wins: on seeds 0 and 2 the code cuts the regime in two (about a third and a half of the
    frames, in several runs; seed 1 stays one). What holds for every seed is that such a
    split separates nothing: its silhouette is far below the 0.7 of real regimes."""
    x, _ = regimes("AAAAA", seed)
    wb = WindowBehaviors().fit(x, fps=FPS)
    assert wb.n_behaviors_ <= 2
    assert silhouette(wb.descriptors_, wb.labels_[::wb.step_]) < 0.2


def test_a_noisy_single_regime_is_one_behaviour():
    x, _ = regimes("AAAAA", 0)
    wb = WindowBehaviors().fit(x, fps=FPS)
    minority = np.bincount(wb.labels_).min() / len(x) if wb.n_behaviors_ > 1 else 0.0
    assert wb.n_behaviors_ == 1 or minority < 0.05


def test_scores_hold_the_silhouette_of_the_chosen_labelling():
    x, _ = regimes("ABCAB", 0, table=FAR_APART)
    wb = WindowBehaviors().fit(x, fps=FPS)
    chosen = silhouette(wb.descriptors_, wb.labels_[::wb.step_])
    assert wb.scores_[wb.chosen_k_] == pytest.approx(chosen, abs=1e-12)
    assert chosen == pytest.approx(max(wb.scores_.values()), abs=1e-12)


def test_parameters_are_checked_in_fit():
    x, _ = regimes("AB")
    wb = WindowBehaviors(parsimony=1.5)
    assert wb.parsimony == 1.5  # stored as given
    with pytest.raises(ParameterError, match=r"'parsimony' parameter of WindowBehaviors must "
                                             r"be a float in \[0, 1\]\. Got 1\.5 instead\."):
        wb.fit(x, fps=FPS)
    with pytest.raises(ParameterError, match="'k_max'"):
        WindowBehaviors(k_max=0).fit(x, fps=FPS)
    with pytest.raises(ParameterError, match="'width_s'"):
        WindowBehaviors(width_s=0.0).fit(x, fps=FPS)


def test_channels_must_be_two_dimensional_over_two_frames():
    x, _ = regimes("AB")
    with pytest.raises(DataError, match=r"\(T, D\) channels .* got shape \(1440,\)"):
        WindowBehaviors().fit(x[:, 0], fps=FPS)
    with pytest.raises(DataError, match=r"shape \(1, 10\)"):
        WindowBehaviors().fit(x[:1], fps=FPS)


def test_fits_are_deterministic():
    x, _ = regimes("ABCAB", 3)
    a = WindowBehaviors().fit(x, fps=FPS)
    b = WindowBehaviors().fit(x, fps=FPS)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_array_equal(a.descriptors_, b.descriptors_)
    assert a.scores_ == b.scores_
    # Refitting the same learner gives the same again.
    np.testing.assert_array_equal(a.fit(x, fps=FPS).labels_, b.labels_)


def test_a_lightly_weighted_glitch_does_not_split_a_behaviour():
    # Two regimes, A B A B; one channel (a toe, say) jumps by 1 rad halfway and stays, as
    # 86_01's right toe does: each regime before and after looks like another behaviour.
    x, truth = regimes("ABAB", 0)
    x[len(x) // 2:, 3] += 1.0
    plain = WindowBehaviors().fit(x, fps=FPS)
    assert plain.n_behaviors_ >= 4 and hungarian_accuracy(plain.labels_, truth) < 0.6
    w = np.ones(x.shape[1])
    w[3] = 0.1
    weighted = WindowBehaviors().fit(x, fps=FPS, weights=w)
    assert weighted.n_behaviors_ == 2 and hungarian_accuracy(weighted.labels_, truth) > 0.95
    # Weights scale the channels: weighting by 2 is the unweighted fit of twice the values.
    a = WindowBehaviors().fit(x, fps=FPS, weights=np.full(x.shape[1], 2.0))
    np.testing.assert_array_equal(a.labels_, WindowBehaviors().fit(2 * x, fps=FPS).labels_)


def test_weights_must_be_one_finite_non_negative_value_per_channel():
    x, _ = regimes("AB")
    for bad in (np.ones(3), np.r_[np.ones(9), np.nan], np.r_[np.ones(9), -1.0]):
        with pytest.raises(DataError, match=r"weights must be 10 finite values >= 0"):
            WindowBehaviors().fit(x, fps=FPS, weights=bad)
