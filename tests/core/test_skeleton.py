import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from core.errors import DataError
from core.skeleton import Skeleton


def arm() -> Skeleton:
    # root at origin, shoulder 1 m up the y axis, elbow 1 m further along x.
    return Skeleton(("root", "shoulder", "hand"), (-1, 0, 1),
                    [[0, 0, 0], [0, 1, 0], [1, 0, 0]],
                    (("tx", "ty", "tz", "rz", "ry", "rx"), ("rz",), ()),
                    ("ZYX", "Z", ""))


def test_rest_positions_are_offsets_summed():
    np.testing.assert_allclose(arm().rest_positions(), [[0, 0, 0], [0, 1, 0], [1, 1, 0]])


def test_rotation_about_z_swings_the_hand():
    sk = arm()
    values = np.zeros((1, 7))
    values[0, 6] = np.pi / 2  # shoulder.rz
    p = sk.forward_kinematics(values, sk.channel_names())
    np.testing.assert_allclose(p[0, 2], [0, 2, 0], atol=1e-12)


def test_root_translation_moves_everything():
    sk = arm()
    values = np.zeros((2, 7))
    values[1, :3] = [1, 2, 3]
    p = sk.forward_kinematics(values, sk.channel_names())
    np.testing.assert_allclose(p[1] - p[0], np.tile([1, 2, 3], (3, 1)))


def test_axes_conjugate_the_rotation():
    # An ASF-style axis turning x onto y: a rotation about local x is a rotation about world y.
    c = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    sk = Skeleton(("root", "a", "b"), (-1, 0, 1), [[0, 0, 0], [0, 0, 0], [1, 0, 0]],
                  ((), ("rx",), ()), ("", "x", ""), [np.eye(3), c, np.eye(3)])
    p = sk.forward_kinematics([[np.pi / 2]], ["a.rx"])
    np.testing.assert_allclose(p[0, 2], [0, 0, -1], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=8, max_size=8),
       st.sampled_from(["XYZ", "ZXY", "YZX", "xyz", "zyx"]))
def test_to_intrinsic_keeps_positions(vals, order):
    sk = Skeleton(("root", "a", "b"), (-1, 0, 1), [[0, 0, 0], [0.3, 0.1, 0], [0, 0.5, 0.2]],
                  (("tx", "ty", "tz", "rx", "ry", "rz"), ("rx", "rz"), ()),
                  (order, order.replace("Y", "").replace("y", ""), ""),
                  [np.eye(3), Rotation.from_euler("xyz", [10, 20, 30], degrees=True)
                   .as_matrix(), np.eye(3)])
    values = np.array([vals[:8]])
    new_sk, new_values = sk.to_intrinsic(values, sk.channel_names())
    before = sk.forward_kinematics(values, sk.channel_names())
    after = new_sk.forward_kinematics(new_values, new_sk.channel_names())
    np.testing.assert_allclose(after, before, atol=1e-9)


def test_bad_parents_are_refused():
    with pytest.raises(DataError, match="parents first"):
        Skeleton(("a", "b"), (1, -1), np.zeros((2, 3)), ((), ()), ("", ""))


def test_unknown_joint_lists_the_available_ones():
    with pytest.raises(DataError, match=r"Joint 'elbow' not in skeleton. Available: \['root'"):
        arm().index("elbow")


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=14, max_size=14))
def test_one_joints_local_rotation_is_local_transforms_bit_for_bit(vals):
    sk = arm()
    values = np.array(vals).reshape(2, 7)
    rot, _ = sk.local_transforms(values, sk.channel_names())
    for j in range(3):  # ZYX, one axis, none
        assert np.array_equal(sk.local_rotation(values, sk.channel_names(), j), rot[:, j])
    # A channel it lacks counts as 0, as in local_transforms.
    assert np.array_equal(sk.local_rotation(values[:, :6], sk.channel_names()[:6], 1),
                          np.broadcast_to(np.eye(3), (2, 3, 3)))
