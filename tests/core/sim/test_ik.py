"""IK retargeting of any skeleton onto the humanoid (mink)."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mink")

from core.errors import ParameterError  # noqa: E402
from core.io import load_motion  # noqa: E402
from core.motion import Motion  # noqa: E402
from core.sim import (  # noqa: E402
    RetargetError,
    compare_poses,
    load_humanoid,
    match_joints,
    retarget_direct,
    retarget_ik,
)
from core.sim.humanoid import hinge_joints  # noqa: E402
from core.sim.ik import normalize_name  # noqa: E402


@pytest.fixture(scope="module")
def clip(motion_01):
    return motion_01.frames(0, 120)


@pytest.fixture(scope="module")
def ik_clip(model, clip):
    return retarget_ik(model, clip)


def test_ik_of_cmu_joint_positions_lands_within_40_mm_of_the_direct_path(model, clip,
                                                                         ik_clip):
    direct = retarget_direct(model, clip)
    err = compare_poses(model, direct.qpos, ik_clip.qpos, ik_clip.bodies)
    assert err.mean < 0.040
    assert ik_clip.residual.shape == (120,) and ik_clip.residual.mean() < 0.02


def test_ik_respects_joint_ranges(model, ik_clip):
    for j in hinge_joints(model):
        adr = model.jnt_qposadr[j]
        lo, hi = model.jnt_range[j]
        assert np.all((ik_clip.qpos[:, adr] >= lo - 1e-9) & (ik_clip.qpos[:, adr] <= hi + 1e-9))


def test_root_quaternions_are_unit(ik_clip):
    np.testing.assert_allclose(np.linalg.norm(ik_clip.qpos[:, 3:7], axis=1), 1.0, atol=1e-9)


@pytest.mark.parametrize("name,expected", [
    ("mixamorig:LeftUpLeg", "leftupleg"), ("Right_Fore-Arm", "rightforearm"), ("Hips", "hips")])
def test_normalize_name(name, expected):
    assert normalize_name(name) == expected


def test_bvh_rigs_are_matched_by_name_and_chain(model, bvh_files):
    mixamo = dict(match_joints(load_motion(bvh_files[0]).skeleton, model).pairs)
    assert mixamo["mixamorig:Hips"] == "root"
    assert mixamo["mixamorig:LeftShoulder"] == "lclavicle"  # its child LeftArm is the humerus
    assert mixamo["mixamorig:LeftArm"] == "lhumerus"
    assert mixamo["mixamorig:RightForeArm"] == "rradius"
    assert mixamo["mixamorig:LeftToeBase"] == "ltoes"
    assert mixamo["mixamorig:Spine1"] == "thorax"  # by arc length along the spine
    bank = match_joints(load_motion(bvh_files[1]).skeleton, model)
    pairs = dict(bank.pairs)
    assert pairs["LeftCollar"] == "lclavicle" and pairs["LeftShoulder"] == "lhumerus"
    assert pairs["LeftKnee"] == "ltibia" and pairs["RightWrist"] == "rhand"
    assert dict(zip(bank.source, bank.how, strict=True))["Chest"] == "chain"


def test_a_bvh_clip_is_retargeted_close_to_its_targets(model, bvh_files):
    motion = load_motion(bvh_files[0])
    out = retarget_ik(model, motion)
    assert out.qpos.shape == (motion.n_frames, model.nq)
    assert out.residual.mean() < 0.06
    assert out.n_clipped == 0


def test_an_explicit_mapping_wins(model, bvh_files):
    sk = load_motion(bvh_files[1]).skeleton
    pairs = dict(match_joints(sk, model, {"Chest2": "upperneck"}).pairs)
    assert pairs["Chest2"] == "upperneck"


def test_bad_mappings_say_what_exists(model, bvh_files):
    sk = load_motion(bvh_files[1]).skeleton
    with pytest.raises(RetargetError, match=r"Mapping names joint 'Pelvis', not in the "
                                            r"skeleton\. Available: \['Hips'"):
        match_joints(sk, model, {"Pelvis": "root"})
    with pytest.raises(RetargetError, match=r"Mapping sends 'Hips' to body 'pelvis', not in "
                                            r"the model\. Available: \['root'"):
        match_joints(sk, model, {"Hips": "pelvis"})


def test_a_motion_without_skeleton_is_refused(model):
    bare = Motion(np.zeros((3, 2)), ("a.rx", "b.rx"), 30.0)
    with pytest.raises(RetargetError, match=r"IK retargeting needs joint positions, so a "
                                            r"motion with a skeleton"):
        retarget_ik(model, bare)


def test_an_unrecognisable_skeleton_asks_for_a_mapping(model):
    from core.skeleton import Skeleton

    sk = Skeleton(("a", "b", "c"), (-1, 0, 1), np.eye(3), (("tx", "ty", "tz"), (), ()),
                  ("", "", ""))
    motion = Motion(np.zeros((2, 3)), sk.channel_names(), 30.0, sk)
    with pytest.raises(RetargetError, match=r"Only 1 joints of the skeleton could be matched"
                                            r".*pass mapping="):
        retarget_ik(model, motion)


def test_parameters_are_validated(model, clip):
    with pytest.raises(ParameterError, match=r"The 'targets' parameter of retarget_ik must be "
                                             r"one of 'bones', 'scaled'\. Got 'x' instead\."):
        retarget_ik(model, clip, targets="x")


def test_weights_must_name_matched_bodies(model, clip):
    with pytest.raises(RetargetError, match=r"weights name bodies without a target: "
                                            r"\['nose'\]"):
        retarget_ik(model, clip.frames(0, 2), weights={"nose": 2.0})


def test_a_captured_model_gets_its_sides_from_the_motion(tiny_session):
    """Capture names limbs arm1/arm2, leg1/leg2; the mapping's sides agree with the truth."""
    from core.capture.pipeline import capture
    from core.capture.session import open_session
    from core.sim import retarget
    from core.sim.ik import captured_mapping, is_captured_skeleton

    motion = capture(open_session(tiny_session)).motion
    assert is_captured_skeleton(motion.skeleton)
    mapping = captured_mapping(motion)
    assert {"lfemur", "rfemur", "lfoot", "rfoot"} <= set(mapping.values())
    truth = np.load(tiny_session / "ground_truth.npz")
    names = list(truth["joint_names"])
    gt = truth["joint_positions"]  # (T, B, 3), world z up
    pos = motion.positions()
    idx = {n: i for i, n in enumerate(motion.skeleton.names)}
    for src, body in mapping.items():
        if body[0] not in "lr" or body in ("lowerneck",):
            continue
        mirror = ("r" if body[0] == "l" else "l") + body[1:]
        d_same = np.linalg.norm(pos[:, idx[src]] - gt[:, names.index(body)], axis=1).mean()
        d_mirror = np.linalg.norm(pos[:, idx[src]] - gt[:, names.index(mirror)], axis=1).mean()
        assert d_same < d_mirror, (src, body, d_same, d_mirror)
    q = retarget(load_humanoid(), motion)  # IK, z up, sides from the mapping
    # Four frames 0.33 s apart: the captured rest pose is the mean of few, varied frames, so
    # single frames fit loosely (mean residual 0.086 m, 0.088 without the refinement).
    assert q.qpos.shape == (4, load_humanoid().nq) and np.mean(q.residual) < 0.1
