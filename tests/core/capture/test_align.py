import numpy as np
import pytest

from core.capture.align import align_frames, resample_polyline
from core.capture.errors import CaptureError
from core.capture.kinematic import FrameModel
from core.errors import ParameterError


def line(a, b, k=5):
    return np.linspace(a, b, k)


def model(t, swap=False, drop=(), long_arm=False):
    """A frame: torso up, head, arms out left and right, legs down; moving along x by t."""
    x = 0.01 * t
    arm_l = line((x, 0, 1.4), (x - (1.2 if long_arm else 0.6), 0, 1.4))
    arm_r = line((x, 0, 1.4), (x + 0.6, 0, 1.4))
    if swap:
        arm_l, arm_r = arm_r, arm_l
    chains = {"torso": line((x, 0, 0.9), (x, 0, 1.4)), "head": line((x, 0, 1.4), (x, 0, 1.7)),
              "arm1": arm_l, "arm2": arm_r,
              "leg1": line((x, 0, 0.9), (x - 0.1, 0, 0)),
              "leg2": line((x, 0, 0.9), (x + 0.1, 0, 0))}
    joints = {c: np.array([0.5]) for c in chains}
    for c in drop:
        chains.pop(c)
        joints.pop(c)
    return FrameModel(chains, joints, "", 0.3)


def test_resampling_a_polyline_by_arc_length():
    p = resample_polyline([[0, 0, 0], [1, 0, 0], [1, 1, 0]], [0, 0.25, 0.5, 1])
    assert np.allclose(p, [[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_arms_keep_their_names_when_a_frame_lists_them_the_other_way_round():
    al = align_frames([model(0), model(1, swap=True), model(2)])
    arm1 = al.samples[:, al.index("arm1"), -1]
    assert np.all(arm1[:, 0] < 0)  # arm1 is always the arm out to -x
    assert al.valid.all()


def test_a_missing_chain_is_interpolated_from_the_frames_around_it():
    al = align_frames([model(0), model(1, drop=("arm2",)), model(2), None])
    c = al.index("arm2")
    assert list(al.valid[:, c]) == [True, False, True, False]
    assert np.allclose(al.samples[1, c], (al.samples[0, c] + al.samples[2, c]) / 2)
    assert np.allclose(al.samples[3, c], al.samples[2, c])  # held after the last
    assert np.isnan(al.centre[3]) and al.centre[0] == 0.3


def test_a_chain_of_implausible_length_is_invalid():
    al = align_frames([model(0), model(1, long_arm=True), model(2), model(3)])
    assert not al.valid[1, al.index("arm1")] and al.valid[1, al.index("arm2")]
    assert len(al.joints[al.index("arm1")]) == 3  # only the valid frames' joints count


def test_no_frame_with_chains_is_an_error():
    with pytest.raises(CaptureError, match="none of the 2 frames"):
        align_frames([None, FrameModel()])
    with pytest.raises(ParameterError, match="'n_samples' parameter of align_frames"):
        align_frames([model(0)], n_samples=1)


def test_a_lone_outlier_frame_is_removed_by_the_running_median_and_steady_motion_kept():
    frames = [model(t) for t in range(5)]
    jump = model(2)  # frame 2's right leg ends 0.15 m off (a foot end found in the wrong place)
    leg = jump.chains["leg2"].copy()
    leg[-1] += (0.15, 0, 0)
    frames[2] = FrameModel({**jump.chains, "leg2": leg}, jump.joints, "", 0.3)
    al = align_frames(frames)
    c = al.index("leg2")
    assert al.valid[2, c]
    assert np.allclose(al.samples[2, c, -1], (0.13, 0, 0))  # the nearer of its neighbours
    assert np.allclose(al.samples[:, al.index("torso"), 0, 0], 0.01 * np.arange(5))
    raw = align_frames(frames, median=1)
    assert np.allclose(raw.samples[2, c, -1], (0.27, 0, 0))
    with pytest.raises(ParameterError, match="must be odd"):
        align_frames(frames, median=2)


def test_a_limb_a_fifth_short_is_interpolated_but_a_head_as_short_is_kept():
    """Known answer: limbs are held to ``short_tolerance`` (15%), the head to
    ``length_tolerance`` (30%)."""
    frames = [model(t) for t in range(5)]
    m = frames[2]
    chains = dict(m.chains)
    chains["arm2"] = line(chains["arm2"][0], chains["arm2"][0] + (0.48, 0, 0))  # 0.6 -> 0.48
    chains["head"] = line(chains["head"][0], chains["head"][0] + (0, 0, 0.24))  # 0.3 -> 0.24
    frames[2] = FrameModel(chains, m.joints, "", m.centre)
    al = align_frames(frames)
    assert not al.valid[2, al.index("arm2")] and al.valid[2, al.index("head")]
    assert np.allclose(al.samples[2, al.index("arm2"), -1], (0.02 + 0.6, 0, 1.4))
    loose = align_frames(frames, short_tolerance=None)
    assert loose.valid[2, al.index("arm2")]


def turning(t, hide=range(5, 26)):
    """A performer walking along x who turns round while the arm on leg1's side is held
    against the body (missing) and comes back when the turn is over."""
    x = 0.05 * t
    a = np.pi * np.clip((t - 5) / 20, 0, 1)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    def body(*pts):
        return np.array([rot @ np.asarray(p, dtype=float) + (x, 0, 0) for p in pts])

    chains = {"torso": line(*body((0, 0, 0.9), (0, 0, 1.4))),
              "head": line(*body((0, 0, 1.4), (0, 0, 1.7))),
              "arm1": line(*body((0, 0, 1.4), (-0.6, 0, 1.4))),
              "arm2": line(*body((0, 0, 1.4), (0.6, 0, 1.4))),
              "leg1": line(*body((-0.1, 0, 0.9), (-0.1, 0, 0))),
              "leg2": line(*body((0.1, 0, 0.9), (0.1, 0, 0)))}
    if t in hide:
        chains.pop("arm1")
    return FrameModel(chains, {c: np.zeros(0) for c in chains}, "", 0.3)


@pytest.mark.parametrize("rule", [True, False])
def test_an_arm_back_after_a_turn_keeps_its_side(monkeypatch, rule):
    """Continuity alone names the returning arm after the other arm's track (the old
    track of its own was left a metre behind); the side of the hips keeps it."""
    from core.capture import align

    if not rule:
        monkeypatch.setattr(align, "SIDE_COS", 2.0)  # never decisive: continuity only
    al = align_frames([turning(t) for t in range(31)], median=1)
    hip = al.samples[:, al.index("leg1"), 0]
    elbow = al.samples[:, al.index("arm1"), 2]
    neck = al.samples[:, al.index("torso"), -1]
    lateral = hip - al.samples[:, al.index("leg2"), 0]
    same_side = np.einsum("ti,ti->t", elbow - neck, lateral) > 0
    assert same_side[26:].all() == rule
    assert same_side[:5].all()


def _tree(t, arm_drop=0.0):
    """Frame t's skeleton curve as (nodes, edges): the chains of :func:`model` joined at the
    neck and the hip, the -x arm lowered by ``arm_drop`` m at its hand."""
    m = model(t)
    x = 0.01 * t
    arm = line((x, 0, 1.4), (x - 0.6, 0, 1.4 - arm_drop))
    parts = [m.chains["torso"], m.chains["head"][1:], arm[1:], m.chains["arm2"][1:],
             m.chains["leg1"][1:], m.chains["leg2"][1:]]
    nodes = np.concatenate(parts)
    edges, start = [], 0
    neck, hip = 4, 0  # the torso's top and bottom nodes
    for k, p in enumerate(parts):
        idx = list(range(start, start + len(p)))
        if k:
            edges.append((neck if k < 4 else hip, idx[0]))
        edges.extend(zip(idx[:-1], idx[1:], strict=True))
        start += len(p)
    return nodes, np.array(edges)


def test_a_chain_the_model_lost_is_followed_into_the_curve():
    """Frames 3-5 have no -x arm in their model (against the body); their curves still hold
    it, a little lower each frame: it is followed there, not interpolated, and marked."""
    drops = [0, 0, 0, 0.03, 0.06, 0.09, 0.0, 0.0]
    models = [model(t, drop=("arm1",) if 3 <= t <= 5 else ()) for t in range(8)]
    trees = [_tree(t, d) for t, d in enumerate(drops)]
    al = align_frames(models, trees=trees, median=1)
    arm = al.index("arm1") if al.samples[0, al.index("arm1"), -1, 0] < 0 else al.index("arm2")
    assert al.tracked[3:6, arm].all() and not al.tracked[:3].any() and al.valid[:, arm].all()
    assert np.allclose(al.samples[5, arm, -1, 2], 1.4 - 0.09)  # where the curve had it
    plain = align_frames(models, median=1)
    assert not plain.valid[3:6, arm].any() and np.allclose(plain.samples[5, arm, -1, 2], 1.4)
    far = [_tree(t, 0.5 if 3 <= t <= 5 else 0.0) for t in range(8)]  # a jump: not the arm
    assert not align_frames(models, trees=far, median=1).tracked.any()



def _legs_frame(t):
    """A body standing still, legs 0.9 m long."""
    p = np.array([0.0, 0.0, 0.9])
    chains = {"torso": line(p, p + (0, 0, 0.5)), "head": line(p + (0, 0, 0.5), p + (0, 0, 0.8)),
              "arm1": line(p + (0, 0, 0.5), p + (-0.6, 0, 0.5)),
              "arm2": line(p + (0, 0, 0.5), p + (0.6, 0, 0.5)),
              "leg1": line(p + (-0.1, 0, 0), p + (-0.1, 0, -0.9), 9),
              "leg2": line(p + (0.1, 0, 0), p + (0.1, 0, -0.9), 9)}
    return FrameModel(chains, {c: np.zeros(0) for c in chains}, "", 0.3)


def _leg2_on_its_side(al):
    hip = al.samples[:, al.index("leg2"), 0]
    pelvis = al.samples[:, al.index("torso"), 0]
    return (hip - pelvis)[:, 0] > 0

def test_folded_legs_do_not_lead_their_tracks_astray():
    """Kneeling (frames 3-6): each leg is a thigh folded under the body towards the
    midline, 0.15 or 0.45 m long by turns (a tenth to a half of its 0.9). Matched by
    equal fractions of such chains the thighs swap names; standing again, each leg keeps
    its own, since a track keeps its last whole chain."""
    frames = [_legs_frame(t) for t in range(3)]
    for t in range(3, 7):
        fm = _legs_frame(t)
        chains = dict(fm.chains)
        short, long_ = (0.15, 0.45) if t % 2 else (0.45, 0.15)
        chains["leg1"] = line((-0.1, 0, 0.9), (-0.01, 0, 0.9 - short))
        chains["leg2"] = line((0.1, 0, 0.9), (0.01, 0, 0.9 - long_))
        frames.append(FrameModel(chains, fm.joints, "", 0.3))
    frames += [_legs_frame(t) for t in range(7, 10)]
    al = align_frames(frames, median=1)
    assert _leg2_on_its_side(al)[7:].all()
