import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.capture.align import align_frames
from core.capture.kinematic import FrameModel
from core.capture.model import LIMB_JOINTS, CommonModeller, joint_density
from core.capture.reapply import reapply
from core.errors import ParameterError

rng = np.random.default_rng(0)


def bent(a, b, c, k=11):
    return np.concatenate([np.linspace(a, b, k)[:-1], np.linspace(b, c, k)])


def frame(t):
    """A walking-like frame: elbows and knees bent at half their chain, found in 2 of 3
    frames (straight limbs show no joint), small noise on the joint fractions."""
    x = 0.02 * t
    s = 0.1 * np.sin(t / 3)
    chains = {
        "torso": np.linspace((x, 0, 0.9), (x, 0, 1.4), 6),
        "head": np.linspace((x, 0, 1.4), (x, 0, 1.7), 4),
        "arm1": bent((x, 0, 1.4), (x - 0.3, 0, 1.4), (x - 0.3, s, 1.1)),
        "arm2": bent((x, 0, 1.4), (x + 0.3, 0, 1.4), (x + 0.3, -s, 1.1)),
        "leg1": bent((x, 0, 0.9), (x - 0.1, s, 0.45), (x - 0.1, 0, 0)),
        "leg2": bent((x, 0, 0.9), (x + 0.1, -s, 0.45), (x + 0.1, 0, 0)),
    }
    seen = t % 3 != 0
    joints = {c: (np.array([0.5 + 0.01 * rng.normal()]) if seen and c not in ("torso", "head")
                  else np.zeros(0)) for c in chains}
    return FrameModel(chains, joints, "", 0.4)


@pytest.fixture(scope="module")
def aligned():
    return align_frames([frame(t) for t in range(30)])


def test_the_density_is_one_where_every_frame_has_the_joint():
    d = joint_density(np.full(10, 0.5), 10, 0.03, [0.5, 0.6])
    assert d[0] == pytest.approx(1.0) and d[1] < 0.01


def test_the_common_model_has_a_torso_and_five_chains_with_elbows_and_knees(aligned):
    m = CommonModeller(complete_limbs=(), reach_limbs=()).fit(aligned)
    assert m.chain_names() == ("torso", "head", "arm1", "arm2", "leg1", "leg2")
    assert m.names[0] == "root" and m.parents[0] == -1
    for limb in ("arm1", "arm2", "leg1", "leg2"):
        inner = [j for j, (c, n) in enumerate(zip(m.chains, m.names, strict=True))
                 if c == limb and not n.endswith(("_end", "_base", "_hip"))]
        assert len(inner) == 1 and m.fractions[inner[0]] == pytest.approx(0.5, abs=0.02)
        assert m.peaks[inner[0]] == pytest.approx(2 / 3, abs=0.1)
    assert m.fractions[0] == pytest.approx(0.4)  # the volume's centre
    assert not any(n.startswith("leg") and n.endswith("_base") for n in m.names)
    for leg in ("leg1", "leg2"):  # the leg's chain starts at its hip, a child of the root
        hip = m.names.index(f"{leg}_hip")
        assert m.chains[hip] == leg and m.fractions[hip] == 0.0
        assert m.parents[hip] == 0
        assert m.parents[m.names.index(f"{leg}_1")] == hip
    assert all(p < j for j, p in enumerate(m.parents) if j)


def test_reapplied_motion_reproduces_the_joint_positions(aligned):
    m = CommonModeller().fit(aligned)
    motion, pos = reapply(m, aligned, 30.0)
    assert motion.n_frames == 30 and motion.skeleton.names == m.names
    fk = motion.positions()
    # Bones are rigid and the chains here keep their lengths: forward kinematics is exact
    # up to the snapping of joints to each frame's own (noisy) joint.
    assert np.abs(fk - pos).max() < 0.02
    el = m.names.index("arm1_1")
    assert np.allclose(pos[:, el, 2], 1.4, atol=0.02)  # at the elbow


def test_parameters_are_checked(aligned):
    with pytest.raises(ParameterError, match="'bandwidth' parameter of CommonModeller"):
        CommonModeller(bandwidth=0).fit(aligned)


def test_bone_length_errors_do_not_add_up_down_a_chain():
    """The observed knee slides +-2 cm along the thigh from frame to frame, the foot stays
    put, the knee bent by 60 degrees: the rigid thigh misses the knee by up to 2 cm, but
    the shank is aimed at the foot from where the skeleton put the knee, so the foot is hit
    (aimed from the observed knee, it would be missed by about 2 cm x sin 60)."""
    frames = []
    for t in range(30):
        fm = frame(t)
        x, d = 0.02 * t, 0.02 * (-1) ** t
        chains, joints = dict(fm.chains), dict(fm.joints)
        for leg, side in (("leg1", -1), ("leg2", 1)):
            hip = np.array([x + 0.1 * side, 0, 0.9])
            up = np.array([0.0, np.sin(np.radians(30)), -np.cos(np.radians(30))])
            knee = hip + 0.45 * up
            foot = knee + 0.45 * np.array([0.0, -np.sin(np.radians(30)),
                                           -np.cos(np.radians(30))])
            seen = knee + d * up
            chains[leg] = bent(hip, seen, foot)
            thigh, shank = np.linalg.norm(seen - hip), np.linalg.norm(foot - seen)
            joints[leg] = np.array([thigh / (thigh + shank)])
        frames.append(FrameModel(chains, joints, "", 0.4))
    al = align_frames(frames, median=1)  # the jitter as observed, no running median
    m = CommonModeller().fit(al)
    motion, pos = reapply(m, al, 30.0, smooth_s=0.0)
    err = np.linalg.norm(motion.positions() - pos, axis=2)
    for leg in ("leg1", "leg2"):
        knee, foot = m.names.index(f"{leg}_1"), m.names.index(f"{leg}_end")
        assert 0.015 < err[:, knee].max() < 0.025
        assert err[:, foot].max() < 0.003


class _Placed:
    """A common model whose joints are placed at given positions."""

    def __init__(self, model, positions):
        self._model, self._positions = model, positions

    def __getattr__(self, key):
        return getattr(self._model, key)

    def positions(self, aligned, snap=0.05):
        return self._positions


def test_a_chain_base_a_hair_off_its_parent_does_not_twist_the_parent(aligned):
    """The arms' bases sit on the neck; placed a few tenths of a millimetre off it (the
    round-off of smoothing, say) they must not be bones the neck's twist is fitted to."""
    m = CommonModeller().fit(aligned)
    exact, pos = reapply(m, aligned, 30.0)
    off = pos.copy()
    jitter = np.random.default_rng(1).normal(0, 2e-4, (len(pos), 3))
    for arm in ("arm1_base", "arm2_base"):
        off[:, m.names.index(arm)] += jitter
    moved, _ = reapply(_Placed(m, off), aligned, 30.0)
    assert np.linalg.norm(moved.skeleton.offsets[m.names.index("arm1_base")]) == 0.0
    neck = [f"neck.r{a}" for a in "zyx"]
    assert np.abs(moved.select(neck).values - exact.select(neck).values).max() < 0.01


def test_joint_angles_come_back_after_a_glitch(aligned):
    """A thigh that the capture swings once round the hip over three frames (a glitch)
    leaves no 2 pi offset behind in the hip's angles."""
    from scipy.spatial.transform import Rotation

    m = CommonModeller().fit(aligned)
    exact, pos = reapply(m, aligned, 30.0, smooth_s=0.0)  # the glitch as it was seen
    bad = pos.copy()
    knee, hip = m.names.index("leg1_1"), m.names.index("leg1_hip")
    for t, turn in ((10, 1), (11, 2)):  # a third and two thirds of a turn
        spin = Rotation.from_rotvec([2 * np.pi * turn / 3, 0, 0])
        bad[t, knee] = pos[t, hip] + spin.apply(pos[t, knee] - pos[t, hip])
    glitched, _ = reapply(_Placed(m, bad), aligned, 30.0, smooth_s=0.0)
    cols = [c for c in exact.channels if c.startswith("leg1_hip.")]
    diff = np.abs(glitched.select(cols).values - exact.select(cols).values)
    assert np.delete(diff, [10, 11, 12], axis=0).max() < 0.05


def test_smoothing_takes_out_frame_to_frame_noise_and_keeps_steady_motion(aligned):
    """The fixture's walking-like motion with 1 cm of independent noise per frame on every
    joint: the default low-pass brings the fitted joints nearer the truth, and without
    noise the slow motion comes out nearly as it went in."""
    m = CommonModeller().fit(aligned)
    _, truth = reapply(m, aligned, 30.0, smooth_s=0.0)
    noisy = truth + np.random.default_rng(2).normal(0, 0.01, truth.shape)
    raw, _ = reapply(_Placed(m, noisy), aligned, 30.0, smooth_s=0.0)
    smooth, _ = reapply(_Placed(m, noisy), aligned, 30.0)
    err_raw = np.linalg.norm(raw.positions() - truth, axis=2).mean()
    err_smooth = np.linalg.norm(smooth.positions() - truth, axis=2).mean()
    assert err_smooth < 0.7 * err_raw
    steady, _ = reapply(_Placed(m, truth), aligned, 30.0)
    inner = slice(5, -5)  # the ends are held, not extrapolated
    assert np.abs(steady.positions()[inner] - truth[inner]).max() < 0.02


def test_a_negative_smoothing_width_is_refused(aligned):
    from core.capture.errors import CaptureError

    with pytest.raises(CaptureError, match="must be >= 0 seconds"):
        reapply(CommonModeller().fit(aligned), aligned, 30.0, smooth_s=-1)


def test_the_hips_are_a_rigid_offset_from_the_root():
    """The root is the pelvis: hips that wobble by 3 cm each on their own (their error in a
    capture) stay a fixed width apart in the fitted motion, with no joints at no offset
    from the root, and the thighs still reach the observed knees."""
    frames = []
    for t in range(30):  # the fixture's frames with the hips 20 cm apart
        fm = frame(t)
        chains = dict(fm.chains)
        for leg, side in (("leg1", -1), ("leg2", 1)):
            p = chains[leg].copy()
            p[:, 0] += 0.1 * side * (p[:, 2] / 0.9)  # the top moves out, the foot stays
            chains[leg] = p
        frames.append(FrameModel(chains, fm.joints, "", 0.4))
    aligned = align_frames(frames)
    m = CommonModeller().fit(aligned)
    _, pos = reapply(m, aligned, 30.0, smooth_s=0.0)
    hips = [m.names.index(h) for h in ("leg1_hip", "leg2_hip")]
    assert [m.parents[h] for h in hips] == [0, 0]
    wobbly = pos.copy()
    wobbly[:, hips] += np.random.default_rng(3).normal(0, 0.03, (len(pos), 2, 3))
    motion, _ = reapply(_Placed(m, wobbly), aligned, 30.0, smooth_s=0.0)
    fk = motion.positions()
    width = np.linalg.norm(fk[:, hips[0]] - fk[:, hips[1]], axis=1)
    assert np.ptp(width) < 1e-9 and width[0] == pytest.approx(0.2, abs=0.03)
    knee = m.names.index("leg1_1")
    assert np.linalg.norm(fk[:, knee] - pos[:, knee], axis=1).max() < 0.06


def test_two_joints_a_few_centimetres_apart_are_one():
    """Every frame finds the elbow at half the arm and half of them a second bend 8 cm
    further on (an arm's chain of 0.7 m): one joint, at the elbow; two bends a third of the
    arm apart stay two."""
    def frames(second):
        out = []
        for t in range(30):
            fm = frame(t)
            joints = dict(fm.joints)
            for arm in ("arm1", "arm2"):
                joints[arm] = np.array([0.5, second]) if t % 2 else np.array([0.5])
            out.append(FrameModel(fm.chains, joints, "", 0.4))
        return align_frames(out)

    def arm_joints(m):
        return [f for f, c, n in zip(m.fractions, m.chains, m.names, strict=True)
                if c == "arm1" and not n.endswith(("_end", "_base"))]

    plain = CommonModeller(complete_limbs=(), reach_limbs=())
    assert arm_joints(plain.fit(frames(0.5 + 0.08 / 0.7))) == pytest.approx([0.5], abs=0.02)
    assert arm_joints(plain.fit(frames(0.83))) == pytest.approx([0.5, 0.83], abs=0.02)


def test_a_leg_ending_at_the_knee_keeps_its_own_joints():
    """leg1 stops at the knee (an amputee: half the other leg, no bend found on it): it
    does not take leg2's knee at its own half, which would put a joint mid-thigh."""
    frames = []
    for t in range(30):
        fm = frame(t)
        chains, joints = dict(fm.chains), dict(fm.joints)
        x = 0.02 * t
        chains["leg1"] = np.linspace((x, 0, 0.9), (x - 0.1, 0, 0.45), 11)
        joints["leg1"] = np.zeros(0)
        frames.append(FrameModel(chains, joints, "", 0.4))
    m = CommonModeller().fit(align_frames(frames))
    leg1 = [n for n, c in zip(m.names, m.chains, strict=True) if c == "leg1"]
    leg2 = [n for n, c in zip(m.names, m.chains, strict=True) if c == "leg2"]
    assert leg1 == ["leg1_hip", "leg1_end"] and leg2 == ["leg2_hip", "leg2_1", "leg2_end"]
    pooled = CommonModeller(pool_tolerance=1.0).fit(align_frames(frames))
    assert "leg1_1" in pooled.names  # pooled as before: the knee's fraction on the stump


def test_alike_limbs_that_show_one_joint_get_the_other_at_its_typical_fraction(aligned):
    """The synthetic limbs bend only at half their length (an elbow, a knee): the wrist and
    the ankle, never seen to bend, are added in the proportion a capture finds them when
    they do (the ankle at most a margin short of the chain's end)."""
    m = CommonModeller(complete_limbs=("arm", "leg"), reach_limbs=()).fit(aligned)
    elbow, wrist = LIMB_JOINTS["arm"]
    knee, ankle = LIMB_JOINTS["leg"]
    expected = {"arm": [0.5, wrist * 0.5 / elbow], "leg": [0.5, min(ankle * 0.5 / knee, 0.92)]}
    for limb, kind in (("arm1", "arm"), ("arm2", "arm"), ("leg1", "leg"), ("leg2", "leg")):
        inner = [j for j, (c, n) in enumerate(zip(m.chains, m.names, strict=True))
                 if c == limb and not n.endswith(("_end", "_base", "_hip"))]
        assert [m.fractions[j] for j in inner] == pytest.approx(expected[kind], abs=0.02)
        assert m.peaks[inner[0]] == pytest.approx(2 / 3, abs=0.1)  # seen: its density
        assert np.isnan(m.peaks[inner[1]])  # from the prior
        assert m.parents[inner[1]] == inner[0] and m.names[inner[1]] == f"{limb}_2"


def test_a_limb_never_seen_to_bend_gets_both_joints_and_a_found_one_keeps_its_place():
    frames = []
    for t in range(30):
        fm = frame(t)
        joints = dict(fm.joints)
        joints["leg1"] = joints["leg2"] = np.zeros(0)  # straight legs: no knee, no ankle
        joints["arm1"] = joints["arm2"] = np.array([0.8])  # a wrist, the elbow held straight
        frames.append(FrameModel(fm.chains, joints, "", 0.4))
    m = CommonModeller(complete_limbs=("arm", "leg"), reach_limbs=()).fit(align_frames(frames))

    def inner(limb):
        return [float(f) for f, c, n in zip(m.fractions, m.chains, m.names, strict=True)
                if c == limb and not n.endswith(("_end", "_base", "_hip"))]

    assert inner("leg1") == inner("leg2") == pytest.approx(list(LIMB_JOINTS["leg"]))
    elbow, wrist = LIMB_JOINTS["arm"]
    assert inner("arm1") == pytest.approx([elbow * 0.8 / wrist, 0.8], abs=0.01)


def test_by_default_the_legs_are_completed_and_the_arms_placed_by_reach(aligned):
    m = CommonModeller().fit(aligned)
    assert "leg1_2" in m.names and "leg2_2" in m.names
    for arm in ("arm1", "arm2"):  # elbow and wrist by reach, no joint by proportion
        assert [n for n, c in zip(m.names, m.chains, strict=True) if c == arm] == \
            [f"{arm}_base", f"{arm}_shoulder", f"{arm}_1", f"{arm}_2", f"{arm}_end"]
        assert np.isfinite(m.from_end[m.names.index(f"{arm}_1")])
    plain = CommonModeller(reach_limbs=()).fit(aligned)
    assert "arm1_2" not in plain.names and "arm1_shoulder" not in plain.names
    with pytest.raises(ParameterError, match="'complete_limbs'.*among 'arm', 'leg'"):
        CommonModeller(complete_limbs=("tail",)).fit(aligned)


def test_limbs_are_completed_only_when_most_frames_found_the_whole_body():
    """An arm lost in two frames of three (as a hull of few cameras loses and grows limbs):
    the legs' chains are not trusted with joints no frame showed."""
    frames = []
    for t in range(30):
        fm = frame(t)
        chains, joints = dict(fm.chains), dict(fm.joints)
        if t % 3:
            del chains["arm1"], joints["arm1"]
        frames.append(FrameModel(chains, joints, "", 0.4))
    aligned = align_frames(frames)
    assert "leg1_2" not in CommonModeller().fit(aligned).names
    assert "leg1_2" in CommonModeller(min_whole=0.3).fit(aligned).names


def _with_neck_base(t, f):
    m = frame(t)
    return FrameModel(m.chains, m.joints, m.note, m.centre, f)


def test_the_arms_hang_from_the_neck_base_at_each_frames_own_fraction():
    from core.capture.model import NECK_BASE

    own = [0.78 if t % 2 else 0.82 for t in range(30)]
    aligned = align_frames([_with_neck_base(t, f) for t, f in enumerate(own)], median=1)
    model = CommonModeller().fit(aligned)
    names = model.names
    base = names.index(NECK_BASE)
    assert model.parents[names.index("neck")] == base
    assert model.fractions[base] == pytest.approx(0.8)
    for arm in ("arm1_base", "arm2_base"):
        assert model.parents[names.index(arm)] == base
    pos = model.positions(aligned)
    # The torso runs straight up from z = 0.9 to 1.4: the base is at each frame's fraction.
    assert np.allclose(pos[:, base, 2], 0.9 + 0.5 * np.array(own))
    assert np.allclose(pos[:, names.index("arm1_base")], pos[:, base])
    assert np.allclose(pos[:, names.index("neck"), 2], 1.4)
    # The root keeps its share of the hips-to-base length (the fork above moves).
    assert np.allclose(pos[:, 0, 2], 0.9 + 0.5 * 0.4 * np.array(own) / 0.8)
    motion, _ = reapply(model, aligned, 30.0, smooth_s=0)
    fk = motion.positions()
    assert np.allclose(fk[:, names.index("arm2_base")], fk[:, base])


def test_without_a_measured_neck_base_the_arms_hang_from_the_neck(aligned):
    from core.capture.model import NECK_BASE

    measured = align_frames([_with_neck_base(t, 0.8) for t in range(30)])
    for model in (CommonModeller().fit(aligned), CommonModeller(neck_base=False).fit(measured)):
        assert NECK_BASE not in model.names
        neck = model.names.index("neck")
        assert model.parents[model.names.index("arm1_base")] == neck
    assert aligned.neck_base is None
    with pytest.raises(ParameterError, match="neck_base"):
        CommonModeller(neck_base="yes").fit(measured)


def test_the_neck_base_needs_most_frames_to_find_the_whole_body():
    from core.capture.model import NECK_BASE

    frames = []
    for t in range(30):
        m = _with_neck_base(t, 0.8)
        if t % 3:  # an arm against the body in two frames of three
            chains = {c: p for c, p in m.chains.items() if c != "arm2"}
            m = FrameModel(chains, {c: j for c, j in m.joints.items() if c != "arm2"},
                           "1 arm(s) not found", m.centre, m.neck_base)
        frames.append(m)
    aligned = align_frames(frames)
    assert NECK_BASE not in CommonModeller().fit(aligned).names
    assert NECK_BASE in CommonModeller(min_whole=0.3).fit(aligned).names


def _straight_arms(t, scale=1.0, stump=False):
    """The fixture's frame with straight arms (no bend found) out to the sides, their fork
    (the chain's base) moving 0-10 cm along the arm from frame to frame, the hand fixed at
    0.75 m from the neck, as a capture's arm does when the shoulder rises, and the neck's
    base 10 cm below the neck; all lengths times ``scale``. ``stump``: arm2 ends 0.3 m from
    the neck."""
    fm = frame(t)
    chains = {c: p.copy() for c, p in fm.chains.items()}
    joints = dict(fm.joints)
    x, fork = 0.02 * t, 0.1 * (t % 5) / 4
    for arm, side in (("arm1", -1), ("arm2", 1)):
        reach = 0.3 if stump and arm == "arm2" else 0.75
        chains[arm] = np.linspace((x + side * fork, 0, 1.4), (x + side * reach, 0, 1.4), 16)
        joints[arm] = np.zeros(0)
    return FrameModel({c: p * scale for c, p in chains.items()}, joints, "", 0.4, 0.8)


@settings(max_examples=8, deadline=None)
@given(st.floats(0.5, 2.0))
def test_the_body_size_scales_with_the_subject(k):
    from core.capture.model import body_size

    one = body_size(align_frames([_straight_arms(t) for t in range(20)]))
    # Arms 0.65-0.75 m, legs 0.9, torso and head 0.8: the median of the three readings.
    assert one == pytest.approx(0.8, abs=0.01)
    assert body_size(align_frames([_straight_arms(t, k) for t in range(20)])) == \
        pytest.approx(k * one, rel=1e-9)


def test_an_arm_gets_its_elbow_and_wrist_at_their_reach_from_the_hand():
    """Straight arms never show a joint, and their base moves: the elbow and the wrist are
    at fixed distances from the hand in every frame (at a fixed fraction they would slide
    by up to 5 cm)."""
    from core.capture.model import LIMB_REACH, body_size

    aligned = align_frames([_straight_arms(t) for t in range(30)], median=1)
    size = body_size(aligned)
    m = CommonModeller().fit(aligned)
    pos = m.positions(aligned)
    for arm in ("arm1", "arm2"):
        hand = pos[:, m.names.index(f"{arm}_end")]
        # The chain's length changes by 10 cm: a fixed fraction would slide with the fork.
        length = np.linalg.norm(hand - aligned.samples[:, aligned.index(arm), 0], axis=1)
        assert np.ptp(length) > 0.09
        for k, r in zip((1, 2), LIMB_REACH["arm"], strict=True):
            j = m.names.index(f"{arm}_{k}")
            assert np.linalg.norm(pos[:, j] - hand, axis=1) == pytest.approx(r * size, abs=1e-3)


def test_a_stump_keeps_what_it_shows():
    """arm2 ends 0.3 m from the neck (a forearm missing): it is no whole arm, so it gets no
    joints by reach (and no elbow in mid-air), while arm1 does."""
    m = CommonModeller().fit(align_frames([_straight_arms(t, stump=True) for t in range(30)]))
    assert [n for n, c in zip(m.names, m.chains, strict=True) if c == "arm2"] == \
        ["arm2_base", "arm2_end"]
    assert "arm1_2" in m.names and np.isfinite(m.from_end[m.names.index("arm1_2")])


def _swinging_arms(t):
    """Straight arms swinging from hanging to level about a shoulder 16 cm out and 7 cm up
    from the neck's base (the torso's 0.8), so the neck's base to the elbow changes by
    several cm; the body's proportions are :data:`SHOULDER`'s and :data:`LIMB_REACH`'s for
    a body size of 0.8 m."""
    fm = frame(t)
    chains, joints = dict(fm.chains), dict(fm.joints)
    x, phi = 0.02 * t, np.radians(-60 + 2.4 * t)
    for arm, side in (("arm1", -1), ("arm2", 1)):
        shoulder = np.array([x + side * 0.16, 0, 1.3 + 0.0733])
        hand = shoulder + 0.616 * np.array([side * np.cos(phi), 0, np.sin(phi)])
        chains[arm] = np.vstack([shoulder + (0, 0, 0.05), np.linspace(shoulder, hand, 15)])
        joints[arm] = np.zeros(0)
    return FrameModel(chains, joints, "", 0.4, 0.8)


def test_an_arm_placed_by_reach_hangs_from_a_shoulder_its_bones_reach():
    """The shoulder is at fixed distances from the neck's base and the elbow, out on the
    elbow's side and above the base; so the rigid skeleton's elbow is where the model put
    it, which one bone from the neck's base to the elbow cannot do as the arm swings."""
    from core.capture.model import SHOULDER, body_size

    aligned = align_frames([_swinging_arms(t) for t in range(30)], median=1)
    size = body_size(aligned)
    m = CommonModeller().fit(aligned)
    pos = m.positions(aligned)
    fk = reapply(m, aligned, 30.0, smooth_s=0.0)[0].positions()
    plain = dataclasses.replace(m, spans=())  # the same joints, no shoulder constraint
    for arm, side in (("arm1", -1), ("arm2", 1)):
        sh, el = m.names.index(f"{arm}_shoulder"), m.names.index(f"{arm}_1")
        base = pos[:, m.names.index(f"{arm}_base")]
        assert np.linalg.norm(pos[:, sh] - base, axis=1) == pytest.approx(SHOULDER[2] * size)
        assert np.linalg.norm(pos[:, el] - pos[:, sh], axis=1) == \
            pytest.approx(SHOULDER[3] * size)
        assert np.all(side * (pos[:, sh, 0] - base[:, 0]) > 0.1)  # out on its own side
        assert np.all(pos[:, sh, 2] > base[:, 2])
        assert np.linalg.norm(fk[:, el] - pos[:, el], axis=1).max() < 2e-3
    # Hung straight from the neck's base (the shoulder at the base), the elbow is missed.
    flat = plain.positions(aligned)
    for arm in ("arm1", "arm2"):
        j = plain.names.index(f"{arm}_shoulder")
        flat[:, j] = flat[:, plain.names.index(f"{arm}_base")]
    stiff = reapply(_Placed(plain, flat), aligned, 30.0, smooth_s=0.0)[0].positions()
    el = plain.names.index("arm1_1")
    assert np.linalg.norm(stiff[:, el] - flat[:, el], axis=1).max() > 0.01
