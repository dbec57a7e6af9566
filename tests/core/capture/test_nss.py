import numpy as np
import pytest

from core.capture.errors import EmptyVolumeError
from core.capture.nss import NonlinearSphericalShells
from tests.core.capture.conftest import VS, stick


def figure():
    """A stick person: torso, head, one arm out, one arm bent down, two legs."""
    parts = [stick((0, 0, 0.9), (0, 0, 1.5), 0.12), stick((0, 0, 1.45), (0, 0, 1.75), 0.07),
             stick((0, 0, 1.4), (0.3, 0, 1.4), 0.04), stick((0.3, 0, 1.4), (0.3, 0, 1.1), 0.04),
             stick((0, 0, 1.4), (-0.6, 0, 1.4), 0.04),
             stick((0.08, 0, 0.9), (0.1, 0, 0.0), 0.06),
             stick((-0.08, 0, 0.9), (-0.1, 0, 0.0), 0.06)]
    return np.unique(np.round(np.concatenate(parts) / VS).astype(int), axis=0) * VS


def test_a_stick_person_has_five_ends_where_its_limbs_end():
    curve = NonlinearSphericalShells().fit(figure(), VS)
    ends = np.array([(0, 0, 1.75), (0.3, 0, 1.1), (-0.6, 0, 1.4), (0.1, 0, 0), (-0.1, 0, 0)])
    leaves = curve.nodes[curve.leaves]
    assert len(leaves) == 5
    d = np.linalg.norm(leaves[:, None] - ends[None], axis=2)
    assert np.all(d.min(axis=0) < 0.1)  # every limb's end has a leaf within 10 cm
    # A tree over the nodes it keeps (pruned bumps drop out), every voxel on a node.
    assert len(curve.edges) == len(np.unique(curve.edges)) - 1
    assert np.all(curve.point_node >= 0)


def test_the_bent_arm_is_straight_in_the_da_vinci_posture():
    pts = figure()
    curve = NonlinearSphericalShells().fit(pts, VS)
    hand = np.argmin(np.linalg.norm(pts - (0.3, 0, 1.1), axis=1))
    elbow = np.argmin(np.linalg.norm(pts - (0.3, 0, 1.4), axis=1))
    shoulder = np.argmin(np.linalg.norm(pts - (0.05, 0, 1.4), axis=1))
    e = curve.embedding[[shoulder, elbow, hand]]
    bend = np.dot(e[1] - e[0], e[2] - e[1]) / (np.linalg.norm(e[1] - e[0])
                                               * np.linalg.norm(e[2] - e[1]))
    assert bend > 0.8  # nearly straight (90 degrees in the pose)


def test_too_small_a_volume():
    with pytest.raises(EmptyVolumeError, match="too small"):
        NonlinearSphericalShells().fit(np.zeros((3, 3)), VS)


def test_a_head_squeezed_into_one_node_is_kept_as_a_limb_end(person):
    """The embedding squeezes the short thick head into one shell: its node still links to
    the torso (shells may be skipped) and is not pruned as a bump (it is heavy)."""
    curve = NonlinearSphericalShells().fit(person(bend=-0.45), VS)
    leaves = curve.nodes[curve.leaves]
    assert len(leaves) == 5
    head = leaves[np.argmin(np.abs(leaves[:, 0]) + np.abs(leaves[:, 2] - 1.6))]
    assert abs(head[0]) < 0.05 and 1.5 < head[2] < 1.85
    assert (curve.degrees() == 0).sum() <= 1  # only the pruned centre ball is left alone


def test_landmarks_and_parameters():
    from core.errors import ParameterError

    pts = figure()
    few = NonlinearSphericalShells(landmarks=8).fit(pts, VS)
    assert len(few.leaves) >= 4  # farthest-point landmarks hold the limbs' ends
    with pytest.raises(ParameterError, match="The 'min_share' parameter of "
                       "NonlinearSphericalShells must be a float in"):
        NonlinearSphericalShells(min_share=2.0).fit(pts, VS)
