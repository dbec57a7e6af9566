import numpy as np
import pytest

from core.errors import ParameterError
from core.vocab.adverbs import AdverbSpace, parse_coordinates
from core.vocab.interpolate import PrimitiveInterpolator


def arc_grid(length=40):
    """Arcs whose channel 0 swings ``a`` and channel 1 ``b`` (radians), the embedding being
    (a, b) itself: a 5 x 3 grid, wider in a than in b."""
    t = np.linspace(0, 1, length)
    emb, traj = [], []
    for a in np.linspace(0.5, 1.5, 5):
        for b in (0.8, 1.0, 1.2):
            emb.append((a, b))
            traj.append(np.stack([a * np.sin(np.pi * t), b * (1 - np.cos(np.pi * t)),
                                  0.1 * t], axis=1))
    return np.array(emb), np.array(traj)  # (15, 2), (15, L, 3)


def test_a_held_out_exemplar_is_reproduced_at_its_coordinates():
    emb, traj = arc_grid()
    spread = np.mean(np.linalg.norm(traj - traj.mean(axis=0), axis=2))
    interior = [i for i, (a, b) in enumerate(emb) if 0.5 < a < 1.5 and b == 1.0]
    for i in interior:
        rest = np.delete(np.arange(len(emb)), i)
        space = AdverbSpace.from_interpolator(
            PrimitiveInterpolator.from_exemplars(emb[rest], traj[rest], max_dims=2), length=40)
        u = space.coordinates_of(emb[i])[0]
        err = np.mean(np.linalg.norm(space.trajectory(u) - traj[i], axis=1))
        assert err < 0.05 * spread  # the grid's arcs are linear in (a, b): nearly exact


def test_coordinates_are_in_standard_deviations():
    emb, traj = arc_grid()
    space = AdverbSpace.from_interpolator(
        PrimitiveInterpolator.from_exemplars(emb, traj, max_dims=2),
        length=40)
    u = space.exemplar_coordinates()
    assert space.n_axes == 2
    np.testing.assert_allclose(u.mean(axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(u.std(axis=0, ddof=1), 1, rtol=1e-9)
    # The wider direction (a, 0.35 rad of standard deviation) is the first axis.
    np.testing.assert_allclose(space.sd[0], np.std(np.linspace(0.5, 1.5, 5).repeat(3), ddof=1),
                               rtol=1e-6)


@pytest.mark.parametrize("axis, channel", [(0, 0), (1, 1)])
def test_moving_along_an_axis_changes_its_main_joint_monotonically(axis, channel):
    emb, traj = arc_grid()
    space = AdverbSpace.from_interpolator(
        PrimitiveInterpolator.from_exemplars(emb, traj, max_dims=2),
        length=40)
    assert space.main_channel(axis) == channel
    steps = np.linspace(-2, 2, 9)
    peaks = []
    for s in steps:
        u = np.zeros(2)
        u[axis] = s
        peaks.append(np.max(np.abs(space.trajectory(u)[:, channel])))
    diffs = np.diff(peaks)
    assert np.all(diffs > 0) or np.all(diffs < 0)
    # And the other joint hardly moves: the axes are the grid's own directions.
    other = 1 - channel
    spans = [np.max(np.abs(space.trajectory(np.eye(2)[axis] * s)[:, other])) for s in (-2, 2)]
    assert abs(spans[1] - spans[0]) < 0.05 * abs(peaks[-1] - peaks[0])


def test_bad_coordinates_say_what_was_expected():
    emb, traj = arc_grid()
    space = AdverbSpace.from_interpolator(
        PrimitiveInterpolator.from_exemplars(emb, traj, max_dims=2),
                                          length=40, primitive=3)
    with pytest.raises(ParameterError, match=r"^primitive 3 has 2 adverb axes; got 3 "
                                             r"coordinates \(1,0,2\)\.$"):
        space.trajectory([1, 0, 2])
    with pytest.raises(ParameterError, match="finite and within"):
        space.trajectory([np.nan])
    assert space.trajectory([0.5]).shape == (40, 3)  # missing coordinates are 0
    np.testing.assert_allclose(space.trajectory([0.5]), space.trajectory([0.5, 0.0]))
    assert parse_coordinates("0.2,-0.5") == (0.2, -0.5)
    with pytest.raises(ParameterError, match=r"numbers separated by commas \(e.g. 0.2,-0.5\); "
                                             r"got '0.2;1'"):
        parse_coordinates("0.2;1")


def test_the_neighbourhood_surrounds_the_point():
    emb, traj = arc_grid()
    space = AdverbSpace.from_interpolator(
        PrimitiveInterpolator.from_exemplars(emb, traj, max_dims=2),
                                          length=30)
    ring = space.neighbourhood([0.4, -0.3], radius=0.2, count=8)
    assert ring.shape == (9, 30, 3)
    np.testing.assert_allclose(ring[0], space.trajectory([0.4, -0.3]), atol=1e-12)
    np.testing.assert_allclose(ring[1:].mean(axis=0), ring[0], atol=1e-3)  # linear in (a, b)
