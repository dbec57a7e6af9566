"""The vocabulary's view of z-up skeletons like the captured ones (core.capture)."""

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from core.motion import Motion
from core.skeleton import Skeleton
from core.vocab.export import to_motion
from core.vocab.features import (
    distal_extents,
    extent_weights,
    find_limbs,
    up_axis,
    vocabulary_features,
)

ROT = ("rz", "ry", "rx")


def captured_like(n: int = 120) -> tuple[Motion, np.ndarray, float, float]:
    """A z-up humanoid named as the capture names it (``*_base`` joints at no offset), turning
    all the way round while leaning forward; also the heading and the constant pitch, roll."""
    joints = [  # name, parent, offset (z up, metres)
        ("root", -1, (0, 0, 0)), ("neck", 0, (0, 0, 0.45)), ("head_end", 1, (0, 0, 0.25)),
        ("arm1_base", 1, (0, 0, 0)), ("arm1_1", 3, (0.2, 0, -0.05)),
        ("arm1_2", 4, (0, 0, -0.3)), ("arm1_end", 5, (0, 0, -0.25)),
        ("arm2_base", 1, (0, 0, 0)), ("arm2_1", 7, (-0.2, 0, -0.05)),
        ("arm2_2", 8, (0, 0, -0.3)), ("arm2_end", 9, (0, 0, -0.25)),
        ("leg1_base", 0, (0, 0, 0)), ("leg1_1", 11, (0.1, 0, -0.1)),
        ("leg1_2", 12, (0, 0, -0.42)), ("leg1_end", 13, (0, 0.05, -0.42)),
        ("leg2_base", 0, (0, 0, 0)), ("leg2_1", 15, (-0.1, 0, -0.1)),
        ("leg2_2", 16, (0, 0, -0.42)), ("leg2_end", 17, (0, 0.05, -0.42)),
    ]
    names = [j[0] for j in joints]
    chans = [("tx", "ty", "tz") + ROT if p < 0 else (() if n_.endswith("_end") else ROT)
             for n_, p, _ in joints]
    sk = Skeleton(names, [j[1] for j in joints], np.array([j[2] for j in joints], float),
                  chans, ["ZYX" if c else "" for c in chans])
    motion = Motion(np.zeros((n, len(sk.channel_names()))), sk.channel_names(), 30.0, sk)
    values = motion.values.copy()
    heading = np.linspace(0, 2 * np.pi, n)
    pitch, roll = 0.3, -0.1
    zyx = Rotation.from_euler("ZXY", np.stack([heading, np.full(n, pitch), np.full(n, roll)],
                                              axis=1)).as_euler("ZYX")
    col = {c: i for i, c in enumerate(motion.channels)}
    for k, a in enumerate(("rz", "ry", "rx")):
        values[:, col[f"root.{a}"]] = zyx[:, k]
    values[:, col["root.tx"]] = np.linspace(-1, 1, n)
    values[:, col["root.tz"]] = 0.95
    knee = 0.5 + 0.4 * np.sin(np.linspace(0, 8 * np.pi, n))
    values[:, col["leg1_1.rx"]] = knee
    values[:, col["arm2_1.ry"]] = -knee
    return Motion(values, motion.channels, 30.0, sk), heading, pitch, roll


def test_the_up_axis_is_found_from_the_body():
    motion = captured_like()[0]
    assert up_axis(motion) == "z"
    # The same body in a y-up world: offsets and root translation turned about x.
    r = Rotation.from_euler("x", -90, degrees=True)
    sk = motion.skeleton
    y_up = Skeleton(sk.names, sk.parents, r.apply(np.array(sk.offsets)), sk.channels,
                    sk.rotation_orders)
    assert up_axis(Motion(np.zeros_like(motion.values), motion.channels, 30.0, y_up)) == "y"


def test_limbs_of_a_captured_skeleton_are_its_arms_and_legs():
    motion = captured_like()[0]
    limbs = [[motion.skeleton.names[j] for j in lb] for lb in find_limbs(motion)]
    assert sorted(lb[0] for lb in limbs) == ["arm1_base", "arm2_base", "leg1_base",
                                             "leg2_base"]
    assert all(len(lb) >= 4 for lb in limbs)


def test_root_tilt_drops_the_heading_about_the_up_axis():
    motion, _, pitch, roll = captured_like()
    feats = vocabulary_features(motion)
    tilt = feats.select(["root.pitch", "root.roll"]).values
    np.testing.assert_allclose(tilt, np.broadcast_to([pitch, roll], tilt.shape), atol=1e-9)
    # No root channel and nothing of where it walks; the joint angles pass unchanged.
    assert not any(c.startswith("root.") and c not in ("root.pitch", "root.roll")
                   for c in feats.channels)
    np.testing.assert_allclose(feats.select(["leg1_1.rx"]).values,
                               motion.select(["leg1_1.rx"]).values)


def test_exported_postures_keep_the_tilt_and_stand_at_the_performers_height():
    from core.vocab.derive import _root_position

    motion, _, pitch, roll = captured_like()
    feats = vocabulary_features(motion)
    vocab = SimpleNamespace(skeleton=motion.skeleton, channels=feats.channels, fps=30.0,
                            params={"up_axis": "z"},
                            root_position=_root_position(motion, "z"))
    out = to_motion(feats.values[:3], vocab)
    rot, _ = out.skeleton.local_transforms(out.values, out.channels)
    want = Rotation.from_euler("ZXY", [0, pitch, roll]).as_matrix()
    np.testing.assert_allclose(rot[:, 0], np.broadcast_to(want, (3, 3, 3)), atol=1e-9)
    np.testing.assert_allclose(out.select(["root.tz"]).values, 0.95)
    np.testing.assert_allclose(out.select(["root.tx", "root.ty"]).values, 0.0)


def test_a_knee_near_gimbal_lock_is_seen_as_a_rotation_vector(bvh_files):
    # test_mocapbank.bvh bends its knees to 89 degrees about x in ZXY order, where z and y
    # swing 2.65 rad in one frame while the knee turns 2.7 degrees.
    from core.io import load_motion
    from core.vocab.features import body_frame_positions, rotation_vector_joints

    motion = load_motion(next(p for p in bvh_files if p.name == "test_mocapbank.bvh"))
    euler = vocabulary_features(motion, rotation_vectors=())
    assert np.abs(np.diff(euler.select(["LeftKnee.rz"]).values, axis=0)).max() > 2.5
    feats = vocabulary_features(motion)
    assert {"LeftKnee", "RightKnee"} <= set(rotation_vector_joints(feats.channels))
    assert "LeftKnee.rz" not in feats.channels and "LeftElbow.rz" in feats.channels
    assert np.abs(np.diff(feats.values, axis=0)).max() < 0.5
    # The same joint rotations come back as Euler angles on export.
    vocab = SimpleNamespace(skeleton=motion.skeleton, channels=feats.channels, fps=motion.fps,
                            params={"up_axis": "y"}, root_position=None)
    back = to_motion(feats.values, vocab)
    np.testing.assert_allclose(body_frame_positions(back), body_frame_positions(motion),
                               atol=1e-9)
    # A motion compared with the vocabulary sees the same channels.
    again = vocabulary_features(motion.frames(0, 100),
                                rotation_vectors=rotation_vector_joints(feats.channels))
    assert again.channels == feats.channels


def test_cmu_joints_stay_euler_angles(motion_09):
    assert not [c for c in vocabulary_features(motion_09).channels if c.endswith(".vx")]


# -- channel weights by the body beyond each joint ---------------------------------------------

def chain() -> Skeleton:
    """root -> hip (0.1 m) -> knee (0.4 m) -> ankle (0.4 m) -> toe (0.05 m) -> toe_end (0.02 m)."""
    names = ["root", "hip", "knee", "ankle", "toe", "toe_end"]
    offsets = np.array([[0, 0, 0], [0, -0.1, 0], [0, -0.4, 0], [0, -0.4, 0], [0, 0, 0.05],
                        [0, 0, 0.02]], float)
    chans = [("tx", "ty", "tz", "rx")] + [("rx",)] * 4 + [()]
    return Skeleton(names, [-1, 0, 1, 2, 3, 4], offsets, chans,
                    ["X", "X", "X", "X", "X", ""])


def test_distal_extents_sum_the_bones_beyond_each_joint():
    np.testing.assert_allclose(distal_extents(chain()), [0.97, 0.87, 0.47, 0.07, 0.02, 0.0])
    sk = captured_like()[0].skeleton
    ext = dict(zip(sk.names, distal_extents(sk), strict=True))
    # Both legs and an arm hang below the root; the neck carries the head and both arms.
    assert ext["leg1_1"] == pytest.approx(0.42 + np.hypot(0.05, 0.42))
    assert ext["neck"] == pytest.approx(0.25 + 2 * (np.hypot(0.2, 0.05) + 0.3 + 0.25))
    assert ext["arm1_end"] == 0.0


def test_extent_weights_scale_down_the_small_joints_only():
    channels = ["hip.rx", "knee.rx", "ankle.rx", "toe.rx", "root.pitch"]
    # Extents 0.87, 0.47, 0.07, 0.02 and the root's 0.97 (its tilt turns the whole body):
    # median 0.47.
    w = extent_weights(chain(), channels, 0.5)
    np.testing.assert_allclose(w, [1.0, 1.0, 0.07 / 0.235, 0.02 / 0.235, 1.0])
    np.testing.assert_array_equal(extent_weights(chain(), channels, 0.0), np.ones(5))
    np.testing.assert_array_equal(extent_weights(None, channels, 0.5), np.ones(5))
    np.testing.assert_array_equal(extent_weights(chain(), ["a.rx", "b.ry"], 0.5), np.ones(2))
    assert extent_weights(chain(), [], 0.5).shape == (0,)


@given(st.floats(0.0, 10.0), st.lists(st.sampled_from(
    ["hip.rx", "knee.rx", "ankle.rx", "toe.rx", "root.rx", "toe_end.rx", "x.ry"]), max_size=8))
def test_extent_weights_lie_in_zero_one_and_grow_with_the_extent(share, channels):
    w = extent_weights(chain(), channels, share)
    assert w.shape == (len(channels),)
    assert np.all((w >= 0) & (w <= 1))
    ext = dict(zip(chain().names, distal_extents(chain()), strict=True))
    known = [(ext[c.split(".")[0]], wi) for c, wi in zip(channels, w, strict=True)
             if c.split(".")[0] in ext]
    for (ea, wa) in known:
        for (eb, wb) in known:
            if ea < eb:
                assert wa <= wb


def test_limb_centroids_do_not_depend_on_where_the_blocks_of_frames_are_cut(motion_09):
    from core.vocab.features import FK_BLOCK, find_limbs, limb_centroids

    m = motion_09.frames(0, 2 * FK_BLOCK + 300)  # three blocks, the last one short
    cen = limb_centroids(m)
    assert cen.shape == (m.n_frames, len(find_limbs(m)), 3)
    # Cut 700 frames later, every block holds other frames: the same numbers, bit for bit
    # (a collection's blocks are cut from each file's start).
    assert np.array_equal(limb_centroids(m.frames(700, None)), cen[700:])
