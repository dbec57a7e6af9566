import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from core.errors import DataError
from core.motion import Motion


def make(values, fps=10.0):
    values = np.asarray(values, float)
    return Motion(values, tuple(f"j.r{i}" if i % 2 else f"j.t{i}" for i in
                                range(values.shape[1])), fps)


def test_values_are_read_only_copies():
    src = np.zeros((3, 2))
    m = make(src)
    src[0, 0] = 5
    assert m.values[0, 0] == 0
    with pytest.raises(ValueError):
        m.values[0, 0] = 1


def test_frames_select_and_concatenate():
    m = Motion(np.arange(12.0).reshape(6, 2), ("a.rx", "a.tx"), 30)
    part = m.frames(1, 3)
    assert part.n_frames == 2 and part.values[0, 0] == 2
    sel = m.select(["a.tx"])
    assert sel.channels == ("a.tx",) and sel.values[:, 0].tolist() == [1, 3, 5, 7, 9, 11]
    both = Motion.concatenate([m.frames(0, 3), m.frames(3, None)])
    assert both == m
    with pytest.raises(DataError, match="different channels"):
        Motion.concatenate([m, sel])


def test_resample_to_double_rate_interpolates_a_cubic_exactly():
    t = np.arange(11) / 10.0
    m = Motion(np.stack([t**3, 2 * t], axis=1), ("a.tx", "a.ty"), 10)
    r = m.resample(fps=20)
    tt = np.arange(21) / 20.0
    assert r.n_frames == 21 and r.fps == 20
    np.testing.assert_allclose(r.values[:, 1], 2 * tt, atol=1e-12)
    np.testing.assert_allclose(r.values[:, 0], tt**3, atol=1e-3)


def test_resample_unwraps_angles():
    m = Motion(np.array([[3.0], [-3.0]]) * [[1]], ("a.rz",), 1)
    r = m.resample(n_frames=3)
    # Half way from 3 rad to -3 rad the short way round is pi, not 0.
    assert abs(abs(r.values[1, 0]) - (3 + (2 * np.pi - 6) / 2)) < 1e-9


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(3, 40), st.integers(1, 4)),
              elements=st.floats(-1, 1)), st.integers(2, 60))
def test_resample_keeps_endpoints_and_identity(values, n):
    m = make(values)
    r = m.resample(n_frames=n)
    assert r.n_frames == n
    np.testing.assert_allclose(r.values[0], m.values[0], atol=1e-9)
    unwrapped = m.values.copy()
    unwrapped[:, m.rotation_mask()] = np.unwrap(m.values[:, m.rotation_mask()], axis=0)
    np.testing.assert_allclose(r.values[-1], unwrapped[-1], atol=1e-9)
    same = m.resample(n_frames=m.n_frames)
    np.testing.assert_allclose(same.values[:, ~m.rotation_mask()],
                               m.values[:, ~m.rotation_mask()], atol=1e-9)
    np.testing.assert_allclose(same.values[:, m.rotation_mask()],
                               np.unwrap(m.values[:, m.rotation_mask()], axis=0), atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(4, 30), st.integers(1, 3)),
              elements=st.floats(-1, 1)))
def test_resample_there_and_back_is_close_for_smooth_data(noise):
    t = np.linspace(0, 1, 200)
    base = np.sin(2 * np.pi * t)[:, None] * (1 + 0.1 * np.arange(noise.shape[1]))
    m = Motion(base, tuple(f"a.t{i}" for i in range(noise.shape[1])), 200)
    back = m.resample(fps=400).resample(fps=200)
    assert back.n_frames == m.n_frames
    np.testing.assert_allclose(back.values, m.values, atol=1e-6)


def test_bad_construction_says_what_is_wrong():
    with pytest.raises(DataError, match="3 value columns but 2 channel names"):
        Motion(np.zeros((2, 3)), ("a", "b"), 10)
    with pytest.raises(DataError, match="fps must be a positive"):
        Motion(np.zeros((2, 1)), ("a",), 0)
    with pytest.raises(DataError, match="repeated"):
        Motion(np.zeros((2, 2)), ("a", "a"), 10)
    with pytest.raises(DataError, match="exactly one of fps or n_frames"):
        make(np.zeros((4, 2))).resample()


def test_continuous_angles_leave_no_offset_after_a_glitch():
    from core.motion import continuous_angles

    x = np.full(200, 0.1)
    x[50:52] = [2.5, -2.5]  # a glitch that goes once round: np.unwrap keeps a 2 pi offset
    assert abs(np.unwrap(x)[-1] - 0.1) > 6
    out = continuous_angles(x[:, None])[:, 0]
    assert np.allclose(np.delete(out, [50, 51]), 0.1)


def test_continuous_angles_unwrap_a_channel_that_goes_round():
    from core.motion import continuous_angles

    heading = np.angle(np.exp(1j * np.linspace(0, 6 * np.pi, 300)))
    out = continuous_angles(heading[:, None])[:, 0]
    assert np.allclose(out, np.linspace(0, 6 * np.pi, 300))


def test_continuous_angles_keep_a_channel_near_pi_where_it_was():
    from core.motion import continuous_angles

    x = np.pi - 0.05 + 0.1 * np.sin(np.linspace(0, 20, 400))  # an AMC joint near 180 deg
    x = np.angle(np.exp(1j * x))  # crossing +-pi back and forth
    out = continuous_angles(x[:, None])[:, 0]
    assert np.allclose(out, np.pi - 0.05 + 0.1 * np.sin(np.linspace(0, 20, 400)))


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (40, 3), elements=st.floats(-10, 10)))
def test_continuous_angles_are_the_same_rotations(x):
    from core.motion import continuous_angles

    out = continuous_angles(x)
    assert np.allclose(np.exp(1j * out), np.exp(1j * x), atol=1e-9)
