import numpy as np
import pytest

from core.errors import FormatError, ParameterError
from core.io import load_motion, read_bvh, save_motion, write_csv, write_npz
from core.motion import Motion
from core.rigs import RIGS, rig_skeleton, standard_skeleton, with_standard_skeleton
from core.vocab.features import body_frame_positions, find_limbs
from core.vocab.segment import Segmenter

# Joint names as the tools write them; the right side mirrors the left.
_SIDED = {
    "mixamo": (["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2",
                "mixamorig:Neck", "mixamorig:Head"],
               ["mixamorig:{}Shoulder", "mixamorig:{}Arm", "mixamorig:{}ForeArm",
                "mixamorig:{}Hand", "mixamorig:{}UpLeg", "mixamorig:{}Leg", "mixamorig:{}Foot",
                "mixamorig:{}ToeBase"], ("Left", "Right")),
    "lafan": (["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head"],
              ["{}Shoulder", "{}Arm", "{}ForeArm", "{}Hand", "{}UpLeg", "{}Leg", "{}Foot",
               "{}Toe"], ("Left", "Right")),
    "biovision": (["Hips", "Chest", "Chest2", "Neck", "Head"],
                  ["{}Collar", "{}Shoulder", "{}Elbow", "{}Wrist", "{}Hip", "{}Knee",
                   "{}Ankle"], ("Left", "Right")),
    "blender": (["hips", "spine", "chest", "neck", "head"],
                ["shoulder.{}", "upper_arm.{}", "forearm.{}", "hand.{}", "thigh.{}", "shin.{}",
                 "foot.{}", "toe.{}"], ("L", "R")),
    "smpl": (["pelvis", "spine1", "spine2", "spine3", "neck", "head"],
             ["{}_hip", "{}_knee", "{}_ankle", "{}_foot", "{}_collar", "{}_shoulder",
              "{}_elbow", "{}_wrist", "{}_hand"], ("left", "right")),
    "cmu_bvh": (["Hips", "LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head"],
                ["{0}HipJoint", "{1}UpLeg", "{1}Leg", "{1}Foot", "{1}ToeBase", "{1}Shoulder",
                 "{1}Arm", "{1}ForeArm", "{1}Hand", "{1}FingerBase", "{1}HandIndex1",
                 "{0}Thumb"], (("L", "Left"), ("R", "Right"))),
}
_LIMB_ROOTS = {
    "mixamo": {"mixamorig:Neck", "mixamorig:LeftShoulder", "mixamorig:RightShoulder",
               "mixamorig:LeftUpLeg", "mixamorig:RightUpLeg"},
    "lafan": {"Neck", "LeftShoulder", "RightShoulder", "LeftUpLeg", "RightUpLeg"},
    "biovision": {"Neck", "LeftCollar", "RightCollar", "LeftHip", "RightHip"},
    "blender": {"neck", "shoulder.L", "shoulder.R", "thigh.L", "thigh.R"},
    "smpl": {"neck", "left_collar", "right_collar", "left_hip", "right_hip"},
    "cmu_bvh": {"Neck", "LeftShoulder", "RightShoulder", "LHipJoint", "RHipJoint"},
}


def _names(rig: str) -> list[str]:
    middle, sided, sides = _SIDED[rig]
    out = list(middle)
    for side in sides:
        args = side if isinstance(side, tuple) else (side,)
        out += [t.format(*args) for t in sided]
    return out


def _channels(joints: list[str], order: str = "zxy") -> list[str]:
    return [f"{joints[0]}.t{a}" for a in "xyz"] + [f"{j}.r{a}" for j in joints for a in order]


def _walk(n_frames: int, channels: list[str], seed: int = 0) -> np.ndarray:
    """(T, D) smooth swings of 0.3 rad (translations 0.1 m) with a different phase each."""
    t = np.arange(n_frames)[:, None] / 60.0
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, len(channels))
    return 0.3 * np.sin(2 * np.pi * 1.2 * t + phase)


@pytest.fixture(scope="module")
def walk(motion_09):
    return motion_09.frames(0, 600)


# -- (a) CMU CSV ----------------------------------------------------------------------------
def test_cmu_csv_gets_the_asf_skeleton_and_the_same_joint_positions(walk, tmp_path):
    path = tmp_path / "walk.csv"
    write_csv(walk, path)
    back = load_motion(path)
    sk, want = back.skeleton, walk.skeleton
    assert sk is not None and back.channels == walk.channels
    assert sk.names == want.names and sk.parents == want.parents
    assert sk.channels == want.channels and sk.rotation_orders == want.rotation_orders
    np.testing.assert_allclose(sk.axes, want.axes, atol=1e-12)
    np.testing.assert_allclose(sk.offsets, want.offsets, atol=1e-6)
    err = np.linalg.norm(back.positions() - walk.positions(), axis=2)  # (T, J) metres
    assert err.max() < 1e-5  # asked: 1 cm; the table keeps the ASF's offsets to 0.1 um


def test_column_order_does_not_matter(walk, tmp_path):
    path = tmp_path / "shuffled.csv"
    order = list(np.random.default_rng(1).permutation(walk.channels))
    write_csv(walk.select(order), path)
    back = load_motion(path)
    assert back.channels == tuple(order)
    assert back.skeleton.rotation_orders == walk.skeleton.rotation_orders  # ASF order kept
    np.testing.assert_allclose(back.positions(), walk.positions(), atol=1e-5)


def test_npz_without_a_skeleton_gets_one(walk, tmp_path):
    path = tmp_path / "bare.npz"
    write_npz(Motion(walk.values, walk.channels, walk.fps), path)
    back = load_motion(path)
    assert back.skeleton is not None
    np.testing.assert_allclose(back.positions(), walk.positions(), atol=1e-5)
    assert load_motion(path, rig="none").skeleton is None


# -- (b) other rigs ---------------------------------------------------------------------------
@pytest.mark.parametrize("rig", sorted(_SIDED))
def test_rig_names_are_recognised_and_have_five_limbs(rig):
    channels = _channels(_names(rig))
    got = standard_skeleton(channels)
    assert got is not None and got[0] == rig
    sk = got[1]
    assert set(channels) <= set(sk.channel_names())
    limbs = find_limbs(sk)
    assert {sk.names[limb[0]] for limb in limbs} == _LIMB_ROOTS[rig]
    assert all(len(limb) >= 3 for limb in limbs)  # each limb down to its end site
    # BVH-style rigs take each joint's rotation order from its columns.
    assert {o for o in sk.rotation_orders if o} == {"ZXY"}
    assert standard_skeleton(_channels(_names(rig), "yxz"))[1].rotation_orders[0] == "YXZ"


@pytest.mark.parametrize("names", [
    ["upper_arm.L", "forearm.L", "thigh.L", "shin.L", "upper_arm.R", "forearm.R", "thigh.R",
     "shin.R"],
    ["upperarm_l", "forearm_l", "thigh_l", "calf_l", "upperarm_r", "forearm_r", "thigh_r",
     "calf_r", "pelvis"],
    ["L_UpperArm", "L_LowerArm", "L_UpperLeg", "L_LowerLeg", "R_UpperArm", "R_LowerArm",
     "R_UpperLeg", "R_LowerLeg"],
    ["LeftUpperArm", "LeftLowerArm", "LeftUpperLeg", "LeftLowerLeg", "LeftToes",
     "RightUpperArm", "RightLowerArm", "RightUpperLeg", "RightLowerLeg", "Hips"],
    ["DEF-upper_arm.L", "DEF-forearm.L", "DEF-thigh.L", "DEF-upper_arm.R", "DEF-forearm.R",
     "DEF-thigh.R"],
])
def test_blender_spellings_are_one_rig(names):
    rig, sk = standard_skeleton([f"{n}.rx" for n in names])
    assert rig == "blender"
    rest = sk.rest_positions()
    elbow = sk.index(names[1])  # the left forearm: the left side is +x
    assert rest[elbow, 0] > 0.3


def test_prefixed_motion_names_its_missing_joints_alike():
    rig, sk = standard_skeleton(_channels(["mixamorig1:Hips", "mixamorig1:LeftArm",
                                           "mixamorig1:RightArm", "mixamorig1:LeftUpLeg",
                                           "mixamorig1:RightUpLeg"]))
    assert rig == "mixamo"
    assert "mixamorig1:Spine2" in sk.names and "mixamorig1:LeftHandThumb4" in sk.names


@pytest.mark.parametrize("file, rig, order", [("test_freebvh.bvh", "mixamo", "ZYX"),
                                              ("test_mocapbank.bvh", "biovision", "ZXY")])
def test_real_bvh_as_csv_moves_like_the_file(bvh_files, tmp_path, file, rig, order):
    src = read_bvh(next(p for p in bvh_files if p.name == file))
    path = tmp_path / "m.csv"
    save_motion(src, path)
    back = load_motion(path, fps=src.fps)
    assert back.skeleton is not None
    assert standard_skeleton(back.channels)[0] == rig
    sk = back.skeleton
    assert {o for o, c in zip(sk.rotation_orders, sk.channels, strict=True) if c} == {order}
    # Joint positions in the body frame, with the rig's proportions instead of the file's.
    common = [n for n, c in zip(src.skeleton.names, src.skeleton.channels, strict=True) if c]
    a = body_frame_positions(src)[:, [src.skeleton.index(n) for n in common]]
    b = body_frame_positions(back)[:, [sk.index(n) for n in common]]
    err = np.linalg.norm(a - b, axis=2)
    assert np.median(err) < 0.1 and err.max() < 0.25


# -- (c) no rig -------------------------------------------------------------------------------
@pytest.mark.parametrize("channels", [
    ["a.rx", "b.ry", "c.rz"],
    _channels(["Hips", "Spine", "Neck", "Head"]),  # no limbs
    _channels(["Hips", "LeftUpLeg", "RightUpLeg", "LeftArm", "RightArm", "Cape1", "Cape2",
               "Cape3", "Cape4"]),  # 5 of 9 joints: under 60%
    _channels(["Hips", "LeftUpLeg", "RightUpLeg", "LeftArm"]),  # one arm
    ["lfemur.rx", "rfemur.rx", "lhumerus.rz", "rhumerus.rz", "root.pitch"],  # not a dof
    [],
])
def test_unknown_names_give_none(channels):
    assert standard_skeleton(channels) is None
    m = Motion(np.zeros((3, len(channels))), channels, 30)
    assert with_standard_skeleton(m) is m


def test_unknown_joints_hang_off_the_root_without_length():
    joints = _names("lafan") + ["Prop"]
    rig, sk = standard_skeleton(_channels(joints))
    j = sk.index("Prop")
    assert rig == "lafan" and sk.parents[j] == 0 and not sk.offsets[j].any()
    assert sk.channels[j] == ("rz", "rx", "ry")


def test_named_rig_and_bad_names(tmp_path, walk):
    path = tmp_path / "walk.csv"
    write_csv(walk.frames(0, 5), path)
    assert load_motion(path, rig="cmu").skeleton is not None
    assert load_motion(path, rig="none").skeleton is None
    with pytest.raises(FormatError, match=r"walk\.csv: the motion does not follow the smpl rig: "
                                          r"\d of 29 joints \(\d+%\)"):
        load_motion(path, rig="smpl")
    with pytest.raises(FormatError, match=r"unknown rig 'cmu2'; expected auto, none or one of "
                                          r"cmu mixamo lafan"):
        load_motion(path, rig="cmu2")
    with pytest.raises(ParameterError, match="unknown rig 'x'"):
        standard_skeleton(["a.rx"], rig="x")


def test_synthetic_csv_stays_without_skeleton(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("a.rx,a.ry,b.rx\n0,1,2\n3,4,5\n")
    assert load_motion(path).skeleton is None


# -- (d) a few channels -----------------------------------------------------------------------
def test_a_dozen_cmu_channels_get_the_cmu_skeleton(walk, tmp_path):
    few = ["root.tx", "root.ty", "root.tz", "root.rx", "root.ry", "root.rz", "lfemur.rx",
           "rfemur.rx", "ltibia.rx", "rtibia.rx", "lhumerus.rz", "rhumerus.rz"]
    path = tmp_path / "few.csv"
    write_csv(walk.select(few), path)
    back = load_motion(path)
    assert standard_skeleton(back.channels)[0] == "cmu"
    sk = back.skeleton
    assert sk.names == walk.skeleton.names and set(sk.channel_names()) == set(few)
    # The other joints rest: positions as the ASF skeleton's with only these channels.
    want = walk.skeleton.forward_kinematics(walk.select(few).values, few)
    np.testing.assert_allclose(back.positions(), want, atol=1e-5)
    assert len(find_limbs(back)) == 5
    seg = Segmenter().fit(back)
    assert seg.method_ == "kcs" and seg.segmentation_.n_segments >= 3


# -- (e) rest pose ----------------------------------------------------------------------------
@pytest.mark.parametrize("rig", RIGS)
def test_rest_skeleton_is_an_upright_adult(rig):
    sk = rig_skeleton(rig)
    rest = sk.rest_positions()  # (J, 3) metres
    height = rest[:, 1].max() - rest[:, 1].min()
    assert (1.55 if rig.startswith("cmu") else 1.6) < height < 1.9
    head = next(j for j, n in enumerate(sk.names) if n.lower() == "head")
    assert rest[head, 1] - rest[0, 1] > 0.5  # the head is well above the root...
    assert rest[0, 1] - rest[:, 1].min() > 0.8  # ... and the feet well below it
    assert np.ptp(rest[:, 2]) < 0.3  # thin front to back
    # Every rest skeleton recognises itself.
    name, again = standard_skeleton(sk.channel_names())
    assert name == rig and again == sk


def test_cmu_rig_is_the_asf_skeleton(walk):
    sk, want = rig_skeleton("cmu"), walk.skeleton
    assert sk.names == want.names and sk.channels == want.channels
    np.testing.assert_allclose(sk.rest_positions(), want.rest_positions(), atol=1e-6)
