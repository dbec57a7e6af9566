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
    # Chains start where they attach: arms and head at the neck, legs at the hips (below
    # the torso's base, the fork of the curve at the crotch, and beside it).
    assert np.allclose(fm.chains["arm1"][0], fm.chains["torso"][-1])
    for leg in ("leg1", "leg2"):
        assert fm.chains[leg][0][2] > fm.chains["torso"][0][2]
    assert np.allclose(fm.chains["head"][0], fm.chains["torso"][-1])
    assert 0 <= fm.centre <= 1


def _off_line(p, a, b):
    u = (np.subtract(b, a)) / np.linalg.norm(np.subtract(b, a))
    r = np.subtract(p, a)
    return float(np.linalg.norm(r - (r @ u) * u))


@pytest.mark.parametrize("swing", [0.0, 0.3, 0.45])
def test_a_leg_chain_starts_at_its_hip_on_the_thigh_not_at_the_crotch(person, hips, swing):
    """Known answer: the stick person's legs run from its hips (0.08 m to each side, at the
    torso's bottom, hidden inside it) to its feet; the curve forks at the crotch between
    them. The hip goes on the thigh's axis (within a voxel or so), beside the fork and at
    the crotch's height or above, 0.1 m or less from the true hip; the fork is not."""
    true_hips, feet = hips
    fm = frame_model(person(swing=swing))
    fork = fm.chains["torso"][0]
    legs = sorted(("leg1", "leg2"), key=lambda c: -fm.chains[c][-1][0])  # +x leg first
    for leg, hip, foot in zip(legs, true_hips, feet(swing), strict=True):
        poly = fm.chains[leg]
        assert np.linalg.norm(poly[-1] - foot) < 0.08  # the leg, its end at the foot
        assert _off_line(poly[0], hip, foot) < 0.025  # on the thigh's axis
        assert abs(poly[0][0] - hip[0]) < 0.02 and abs(fork[0]) < 0.02  # beside the fork
        assert poly[0][2] >= fork[2] - 0.01
        assert np.linalg.norm(poly[0] - hip) < 0.1 < np.linalg.norm(fork - hip)
        assert len(fm.joints[leg]) == 0  # a straight leg: no bend at its top


def test_the_hip_moves_up_the_thigh_by_hip_lift(person):
    curve = NonlinearSphericalShells().fit(person(), VS)
    low = FrameKinematics(hip_lift=0.0).fit(curve)
    high = FrameKinematics(hip_lift=0.05).fit(curve)
    for leg in ("leg1", "leg2"):
        # hip_lift is a fraction of the chain from the fork, a little longer than from the hip
        length = np.linalg.norm(np.diff(low.chains[leg], axis=0), axis=1).sum()
        up = high.chains[leg][0] - low.chains[leg][0]
        assert 0.05 * length < np.linalg.norm(up) < 0.05 * 1.1 * length
        assert up[2] > 0.98 * np.linalg.norm(up)  # up the (vertical) thigh
        assert np.allclose(high.chains[leg][1:], low.chains[leg][1:])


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
    with pytest.raises(ParameterError, match="'thigh' parameter of FrameKinematics must be "
                       "two fractions"):
        FrameKinematics(thigh=(0.4, 0.2)).fit(None)
    with pytest.raises(ParameterError, match="'hip_lift' parameter"):
        FrameKinematics(hip_lift=-0.1).fit(None)


def _tree(nodes, edges, voxels):
    """A skeleton curve of the given nodes and edges, ``voxels`` (M,) voxels per node."""
    nodes = np.asarray(nodes, dtype=np.float64)
    m = len(nodes)
    point_node = np.repeat(np.arange(m), voxels)
    return SkeletonCurve(nodes, nodes.copy(), np.asarray(edges), np.zeros(m, dtype=np.int64),
                         point_node, nodes[point_node])


def _polyline(a, b, n):
    return [list(a + (b - a) * k / n) for k in range(1, n + 1)]


def test_a_kicking_foot_above_the_hands_is_a_leg_not_an_arm():
    """Known answer: a foot kicked up to 1.05 m, above both hands (0.9 m), is the leg whose
    path from the standing foot branches off at the crotch, not at the shoulders."""
    crotch, neck = np.array([0.0, 0.0, 0.9]), np.array([0.0, 0.0, 1.4])
    ends = {"stand": np.array([0.1, 0.0, 0.0]), "kick": np.array([0.9, 0.0, 1.05]),
            "hand1": np.array([-0.3, 0.5, 0.9]), "hand2": np.array([-0.3, -0.5, 0.9]),
            "head": np.array([0.0, 0.0, 1.7])}
    nodes = [list(crotch), *_polyline(crotch, neck, 5)]
    edges = [(k, k + 1) for k in range(5)]
    voxels = [8] * 6
    for name, end in ends.items():
        base, at = (crotch, 0) if name in ("stand", "kick") else (neck, 5)
        start = len(nodes)
        nodes += _polyline(base, end, 6)
        edges += [(at, start)] + [(k, k + 1) for k in range(start, start + 5)]
        voxels += [6 if name == "head" else 2] * 6  # the head is the thickest
    fm = FrameKinematics(corner=0.0).fit(_tree(nodes, edges, voxels))
    tips = {c: p[-1] for c, p in fm.chains.items()}
    legs = sorted(tuple(np.round(tips[c], 2)) for c in ("leg1", "leg2"))
    assert legs == sorted([tuple(ends["stand"]), tuple(ends["kick"])])
    arms = sorted(tuple(np.round(tips[c], 2)) for c in ("arm1", "arm2"))
    assert arms == sorted([tuple(ends["hand1"]), tuple(ends["hand2"])])
    assert np.allclose(tips["head"], ends["head"])


def test_a_bent_joint_moves_to_where_its_parts_axes_meet():
    """Known answer: a chain bent at a right angle at (0, 0, 0.5) whose corner node was cut
    inwards (a section's centroid inside the bend) gets its joint node back at the corner."""
    from core.capture.kinematic import _corners

    up = [[0.0, 0.0, z] for z in (0.0, 0.1, 0.2, 0.3, 0.4)]
    out = [[x, 0.0, 0.5] for x in (0.1, 0.2, 0.3, 0.4, 0.5)]
    cut_node = [0.04, 0.0, 0.46]
    poly = np.array(up + [cut_node] + out)
    fixed = _corners(poly, [5], reach=0.08, min_turn=0.8, span=0.25)
    assert np.allclose(fixed[5], [0.0, 0.0, 0.5], atol=1e-9)
    assert np.allclose(np.delete(fixed, 5, axis=0), np.delete(poly, 5, axis=0))
    # a joint that barely turns, or further than ``reach`` from where the axes meet, stays
    assert np.allclose(_corners(poly, [5], reach=0.03, min_turn=0.8, span=0.25), poly)
    assert np.allclose(_corners(poly, [5], reach=0.08, min_turn=1.7, span=0.25), poly)


def test_a_joint_whose_upper_part_has_one_node_still_moves_to_the_corner():
    """Known answer: an arm bent at a right angle at the origin whose chain runs from the
    neck straight to a node on the upper arm by the elbow (the upper arm's other sections
    went to the torso), so fewer than two nodes of the upper part lie within ``span``: the
    joint node still moves to where the upper arm's line and the forearm's axis meet."""
    from core.capture.kinematic import _corners

    forearm = [[0.0, y, 0.0] for y in (0.08, 0.16, 0.24, 0.32)]
    # one node of the upper arm within span: its axis runs through it and the joint node
    poly = np.array([[0.40, 0.0, 0.0], [0.12, 0.0, 0.0], [0.04, 0.0, 0.0]] + forearm)
    fixed = _corners(poly, [2], reach=0.08, min_turn=0.8, span=0.25)
    assert np.allclose(fixed[2], [0.0, 0.0, 0.0], atol=1e-9)
    assert np.allclose(np.delete(fixed, 2, axis=0), np.delete(poly, 2, axis=0))
    # none within span: the axis runs through the two nodes nearest the joint
    poly = np.array([[0.60, 0.0, 0.0], [0.35, 0.0, 0.0], [0.04, 0.0, 0.0]] + forearm)
    assert np.allclose(_corners(poly, [2], reach=0.08, min_turn=0.8, span=0.25)[2], 0.0,
                       atol=1e-9)
    # the joint right after the chain's base: the base and the joint node give the axis
    poly = np.array([[0.40, 0.0, 0.0], [0.04, 0.0, 0.0]] + forearm)
    assert np.allclose(_corners(poly, [1], reach=0.08, min_turn=0.8, span=0.25)[1], 0.0,
                       atol=1e-9)


def test_the_legs_are_found_from_the_trees_shape_in_any_posture():
    """A body lying on its side with the hands lower than the feet (z plays no part): the
    legs are the two leaves whose part of the tree lies furthest from the rest's (the
    torso between them), the hip where that way starts; with one arm left (four leaves)
    the thickest end, the head, marks the upper pair."""
    from core.capture.kinematic import _adjacency, _legs_by_topology

    pts = {0: (0, 0, 0.3), 1: (0.2, 0, 0.3), 2: (0.4, 0, 0.3), 3: (0.55, 0, 0.3),
           4: (-0.4, 0.1, 0.4), 5: (-0.8, 0.1, 0.5), 6: (-0.4, -0.1, 0.4), 7: (-0.8, -0.1, 0.5),
           8: (0.7, 0, 0.3), 9: (0.8, 0, 0.3), 10: (0.6, 0.3, 0.1), 11: (0.5, 0.6, 0.0),
           12: (0.6, -0.3, 0.1), 13: (0.5, -0.6, 0.0)}
    edges = [(0, 1), (1, 2), (2, 3), (0, 4), (4, 5), (0, 6), (6, 7), (3, 8), (8, 9),
             (3, 10), (10, 11), (3, 12), (12, 13)]
    nodes = np.array([pts[i] for i in range(14)], dtype=float)
    lengths = {(a, b): float(np.linalg.norm(nodes[a] - nodes[b])) for a, b in edges}
    adj = _adjacency(np.array(edges), 14)
    thick = {5: 20.0, 7: 20.0, 9: 60.0, 11: 10.0, 13: 10.0}
    legs, hip = _legs_by_topology(adj, lengths, [5, 7, 9, 11, 13], thick)
    assert sorted(legs) == [5, 7] and hip == 0
    one_arm = _adjacency(np.array(edges[:-2]), 14)
    lengths_one = {k: v for k, v in lengths.items() if k not in ((3, 12), (12, 13))}
    legs, hip = _legs_by_topology(one_arm, lengths_one, [5, 7, 9, 11],
                                  {k: v for k, v in thick.items() if k != 13})
    assert sorted(legs) == [5, 7] and hip == 0
    assert _legs_by_topology(adj, lengths, [5, 7, 9], thick) is None


def _grid_points(inside, lo=(-0.6, -0.3, 0.8), hi=(0.6, 0.3, 1.9)):
    axes = [np.arange(a, b, VS) for a, b in zip(lo, hi, strict=True)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return g[inside(g)]


def _upper_body(x, y, z, raised_arm=False):
    """A torso widening up to the shoulders at z = 1.45, a neck up to 1.57, a head; with
    ``raised_arm`` a slab beside the neck and head, touching nothing, whose sections are
    wider than the shoulders'."""
    half = 0.10 + 0.08 * np.clip((z - 1.0) / 0.45, 0, 1)  # half-width, widest at 1.45
    body = (z >= 1.0) & (z < 1.45) & (np.abs(x) < half) & (np.abs(y) < 0.1)
    neck = (z >= 1.45) & (z < 1.57) & (x ** 2 + y ** 2 < 0.055 ** 2)
    head = x ** 2 + y ** 2 + (z - 1.66) ** 2 < 0.1 ** 2
    arm = raised_arm & (np.abs(x - 0.33) < 0.1) & (np.abs(y) < 0.2) & (z > 1.5)
    return body | neck | head | arm


@pytest.mark.parametrize("raised_arm", [False, True])
def test_the_neck_base_is_the_widest_section_below_the_fork(raised_arm):
    from core.capture.kinematic import neck_base

    pts = _grid_points(lambda g: _upper_body(*g.T, raised_arm=raised_arm))
    torso = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.3], [0.0, 0.0, 1.56]])  # forks at 1.56
    head = np.array([[0.0, 0.0, 1.56], [0.0, 0.0, 1.75]])
    f = neck_base(torso, head, pts, VS)
    assert abs(1.0 + f * 0.56 - 1.45) <= 1.5 * VS  # at the shoulders, not at the fork
    short = np.array([[0.0, 0.0, 1.4], [0.0, 0.0, 1.56]])  # a torso shorter than the reach
    assert np.isnan(neck_base(short, head, pts, VS))
