"""Direct retargeting of CMU ASF/AMC angles onto the humanoid."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from core.motion import Motion  # noqa: E402
from core.sim import (  # noqa: E402
    RetargetError,
    compare_to_skeleton,
    retarget_direct,
)
from core.sim.humanoid import ground_offset, hinge_joints  # noqa: E402


@pytest.fixture(scope="module")
def clip(motion_01):
    return motion_01.frames(0, 300)


def test_bodies_follow_the_skeleton_within_30_mm(model, clip):
    out = retarget_direct(model, clip)
    err = compare_to_skeleton(model, out.qpos, clip, fit="bones")
    assert err.mean < 0.030
    assert "lfemur" in err.bodies and "root" not in err.bodies
    assert err.errors.shape == (300, len(err.bodies))


def test_the_angle_mapping_is_exact_on_the_humanoids_own_geometry(model, clip):
    # Same bone vectors on both sides: only rounding in the MJCF's body frames is left
    # (and the thumbs, which the humanoid hangs off the hand, not its end).
    out = retarget_direct(model, clip, clip=False)
    per_body = compare_to_skeleton(model, out.qpos, clip, fit="humanoid").per_body()
    assert max(v for b, v in per_body.items() if "thumb" not in b) < 0.005
    assert per_body["lfemur"] < 1e-6 and per_body["head"] < 1e-6


def test_one_global_scale_is_worse_than_per_bone_lengths(model, clip):
    out = retarget_direct(model, clip)
    bones = compare_to_skeleton(model, out.qpos, clip, fit="bones")
    scale = compare_to_skeleton(model, out.qpos, clip, fit="scale")
    assert 0.85 < scale.scale < 1.0  # the humanoid is smaller than subject 86
    assert bones.mean < scale.mean


def test_joint_ranges_are_respected_and_clipping_counted(model, clip):
    out = retarget_direct(model, clip)
    raw = retarget_direct(model, clip, clip=False)
    for j in hinge_joints(model):
        adr = model.jnt_qposadr[j]
        lo, hi = model.jnt_range[j]
        assert np.all((out.qpos[:, adr] >= lo) & (out.qpos[:, adr] <= hi))
        outside = np.count_nonzero((raw.qpos[:, adr] < lo - 1e-12) |
                                   (raw.qpos[:, adr] > hi + 1e-12))
        assert out.clipped[out.joint_names.index(model.joint(j).name)] == outside
    assert out.n_clipped == raw.n_clipped > 0
    assert not out.qpos.flags.writeable


def test_the_first_frame_stands_on_the_floor(model, clip):
    out = retarget_direct(model, clip)
    assert ground_offset(model, out.qpos[0]) == pytest.approx(0.0, abs=1e-9)


def test_root_scale_scales_the_path(model, clip):
    a = retarget_direct(model, clip, ground=False)
    b = retarget_direct(model, clip, ground=False, root_scale=0.5)
    np.testing.assert_allclose(b.qpos[:, :3], 0.5 * a.qpos[:, :3])
    np.testing.assert_allclose(b.qpos[:, 3:], a.qpos[:, 3:])


def test_a_motion_without_cmu_channels_is_refused(model):
    bare = Motion(np.zeros((3, 2)), ("a.rx", "b.rx"), 30.0)
    with pytest.raises(RetargetError, match="Direct retargeting needs a CMU ASF/AMC motion"):
        retarget_direct(model, bare)


def test_a_bvh_motion_is_sent_to_ik(model, bvh_files):
    from core.io import load_motion

    with pytest.raises(RetargetError, match="Use retarget_ik for other skeletons"):
        retarget_direct(model, load_motion(bvh_files[0]))
