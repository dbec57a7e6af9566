import numpy as np
import pytest

from core.capture.kinematic import CHAINS, FrameKinematics
from core.capture.nss import NonlinearSphericalShells, SkeletonCurve
from core.errors import ParameterError

VS = 0.02


def frame_model(points):
    return FrameKinematics().fit(NonlinearSphericalShells().fit(points, VS))


def test_a_stick_person_has_a_torso_and_five_chains(person):
    fm = frame_model(person())
    assert fm.complete and set(fm.chains) == set(CHAINS) and fm.note == ""
    tip = {c: p[-1] for c, p in fm.chains.items()}
    assert tip["head"][2] > 1.55 and abs(tip["head"][0]) < 0.05  # in the head, not a hand
    assert {round(float(tip[c][0]), 1) for c in ("leg1", "leg2")} == {-0.1, 0.1}
    assert all(tip[c][2] < 0.1 for c in ("leg1", "leg2"))
    hands = sorted(float(tip[c][0]) for c in ("arm1", "arm2"))
    assert hands[0] < -0.5 and abs(hands[1] - 0.3) < 0.06
    # Chains start where they attach: legs at the hips, arms and head at the neck.
    assert np.allclose(fm.chains["leg1"][0], fm.chains["torso"][0])
    assert np.allclose(fm.chains["arm1"][0], fm.chains["torso"][-1])
    assert np.allclose(fm.chains["head"][0], fm.chains["torso"][-1])
    assert 0 <= fm.centre <= 1


def test_the_bent_arm_gets_a_joint_at_its_elbow_and_the_straight_arm_none(person):
    fm = frame_model(person())
    bent = next(c for c in ("arm1", "arm2") if fm.chains[c][-1][0] > 0)
    straight = "arm2" if bent == "arm1" else "arm1"
    poly = fm.chains[bent]
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    assert len(fm.joints[bent]) >= 1
    elbow = [np.array([np.interp(f * arc[-1], arc, poly[:, k]) for k in range(3)])
             for f in fm.joints[bent]]
    assert min(np.linalg.norm(e - (0.3, 0, 1.4)) for e in elbow) < 0.06
    assert len(fm.joints[straight]) == 0


def test_the_head_is_found_when_the_arms_are_raised_above_it(person):
    pts = person(bend=-0.45)  # the bent arm now points up, its hand above the head
    fm = frame_model(pts)
    head = fm.chains["head"][-1]
    assert 1.5 < head[2] < 1.85 and abs(head[0]) < 0.05  # inside the head, not the hand
    assert max(fm.chains[c][-1][2] for c in ("arm1", "arm2") if c in fm.chains) > 1.8


def test_an_arm_against_the_body_is_left_out(sticks):
    parts = [sticks((0, 0, 0.9), (0, 0, 1.5), 0.12), sticks((0, 0, 1.45), (0, 0, 1.75), 0.08),
             sticks((0, 0, 1.4), (-0.6, 0, 1.4), 0.04),
             sticks((0.15, 0, 1.4), (0.15, 0, 0.95), 0.04),  # hangs against the torso
             sticks((0.08, 0, 0.9), (0.1, 0, 0.0), 0.06),
             sticks((-0.08, 0, 0.9), (-0.1, 0, 0.0), 0.06)]
    pts = np.unique(np.round(np.concatenate(parts) / VS).astype(int), axis=0) * VS
    fm = frame_model(pts)
    arms = [c for c in ("arm1", "arm2") if c in fm.chains]
    assert len(arms) == 1 and fm.chains[arms[0]][-1][0] < -0.5
    assert "arm" in fm.note and not fm.complete
    assert {"torso", "head", "leg1", "leg2"} <= set(fm.chains)


def test_a_curve_without_branches_gives_no_model():
    nodes = np.stack([np.zeros(5), np.zeros(5), np.linspace(0, 1, 5)], axis=1)
    curve = SkeletonCurve(nodes, nodes, np.array([[0, 1], [1, 2], [2, 3], [3, 4]]),
                          np.arange(5), np.arange(5), nodes)
    fm = FrameKinematics().fit(curve)
    assert not fm.chains and "limb ends" in fm.note and not fm.complete


def test_parameters_are_checked():
    with pytest.raises(ParameterError, match="The 'tolerance' parameter of FrameKinematics "
                       "must be a float in"):
        FrameKinematics(tolerance=0).fit(None)
