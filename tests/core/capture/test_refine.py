"""The common model fitted to volumes: known poses recovered from voxelised capsules."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.capture.carve import Volume, VoxelGrid
from core.capture.errors import CaptureError
from core.capture.refine import VolumeRefiner, cloud_of

VOXEL = 0.02
PARENTS = (-1, 0, 1, 0, 3)
"""A root with two limbs of two bones each (a shoulder with an arm, a hip with a leg)."""


def pose(bend: float) -> np.ndarray:
    """(5, 3) joints [m]: a trunk bone up, the upper limb bending by ``bend`` [rad] at its
    middle joint, the lower limb straight down."""
    root = np.array([0.0, 0.0, 1.0])
    elbow = root + (0.3, 0.0, 0.0)
    hand = elbow + 0.28 * np.array([np.cos(bend), 0.0, -np.sin(bend)])
    knee = root + (0.0, 0.0, -0.45)
    foot = knee + (0.0, 0.0, -0.42)
    return np.stack([root, elbow, hand, knee, foot])


def voxelise(joints: np.ndarray, radius: float = 0.05, shift=(0.0, 0.0, 0.0)) -> Volume:
    """The volume of capsules of ``radius`` [m] around each bone."""
    lo = joints.min(axis=0) - 0.15 + shift
    hi = joints.max(axis=0) + 0.15 + shift
    n = int(np.ceil((hi - lo).max() / VOXEL))
    grid = VoxelGrid.covering(np.stack([lo, lo + n * VOXEL]), n)
    centres = grid.centres()
    inside = np.zeros(len(centres), dtype=bool)
    for j, p in enumerate(PARENTS):
        if p < 0:
            continue
        a, b = joints[p] + shift, joints[j] + shift
        v = b - a
        t = np.clip((centres - a) @ v / (v @ v), 0, 1)
        inside |= np.linalg.norm(centres - a - t[:, None] * v, axis=1) <= radius
    idx = np.flatnonzero(inside)
    return Volume(centres[idx], VOXEL, grid, idx)


def test_a_wrong_reading_of_a_bent_limb_is_fitted_back_to_the_volume():
    truth = np.stack([pose(b) for b in np.linspace(0.0, 1.2, 8)])  # (T, J, 3)
    clouds = [cloud_of(voxelise(x)) for x in truth]
    start = truth.copy()
    start[1:, 2] = truth[0, 2]  # the hand interpolated: the arm held straight
    hard = np.arange(8) > 0
    res = VolumeRefiner().refine(PARENTS, start, clouds, hard)
    before = np.linalg.norm(start[1:, 2] - truth[1:, 2], axis=1)
    after = np.linalg.norm(res.positions[1:, 2] - truth[1:, 2], axis=1)
    assert before.max() > 0.25
    assert after.max() < 2 * VOXEL
    assert np.all(res.source[1:] >= 0) and res.source[0] == -1
    np.testing.assert_array_equal(res.positions[0], truth[0])  # a good frame is kept
    # The radii are measured: the capsules' 5 cm, within a voxel.
    assert np.all(np.abs(res.radii - 0.05) < VOXEL)


def test_the_track_outvotes_a_reading_that_names_the_limb_wrongly():
    truth = np.stack([pose(b) for b in np.linspace(0.0, 0.6, 6)])
    clouds = [cloud_of(voxelise(x)) for x in truth]
    start = truth.copy()
    start[1:, 2] = start[1:, 0] + (0.0, 0.0, 0.5)  # the hand read above the head
    res = VolumeRefiner().refine(PARENTS, start, clouds, np.arange(6) > 0)
    assert np.all(res.source[1:] == 1)  # the previous frame's fit won
    assert np.linalg.norm(res.positions[1:, 2] - truth[1:, 2], axis=1).max() < 2 * VOXEL


def test_runs_of_hard_frames_fitted_in_parallel_give_the_same_fit():
    truth = np.stack([pose(b) for b in np.linspace(0.0, 1.0, 7)])
    clouds = [cloud_of(voxelise(x)) for x in truth]
    start = truth.copy()
    start[:, 2] = truth[0, 2]
    hard = np.array([0, 1, 1, 0, 1, 0, 1], dtype=bool)  # three runs
    one = VolumeRefiner().refine(PARENTS, start, clouds, hard)
    two = VolumeRefiner().refine(PARENTS, start, clouds, hard, jobs=2)
    np.testing.assert_array_equal(one.positions, two.positions)
    np.testing.assert_array_equal(one.source, two.source)
    assert np.all((one.source >= 0) == hard)


def test_frames_without_a_volume_keep_their_positions():
    truth = np.stack([pose(0.3)] * 3)
    clouds = [cloud_of(voxelise(truth[0])), None, cloud_of(voxelise(truth[0]))]
    start = truth + 0.03
    res = VolumeRefiner().refine(PARENTS, start, clouds, np.ones(3, dtype=bool))
    np.testing.assert_array_equal(res.positions[1], start[1])
    assert res.source[1] == -1 and np.isnan(res.energy[1])
    assert np.linalg.norm(res.positions[2] - truth[2], axis=1).max() < 2 * VOXEL


@settings(max_examples=10, deadline=None)
@given(st.tuples(*[st.floats(-0.5, 0.5)] * 3), st.floats(0.0, 1.2))
def test_refinement_moves_with_the_subject(shift, bend):
    """Translating the subject and its reading translates the fit (no term depends on
    where the subject stands)."""
    truth = pose(bend)[None]
    start = truth.copy()
    start[0, 1:3] += 0.04
    d = np.array(shift)
    a = VolumeRefiner().refine(PARENTS, start, [cloud_of(voxelise(truth[0]))], [True])
    b = VolumeRefiner().refine(PARENTS, start + d, [cloud_of(voxelise(truth[0], shift=d))],
                               [True])
    np.testing.assert_allclose(b.positions - d, a.positions, atol=0.5 * VOXEL)


def test_bad_arguments_say_what_was_expected():
    truth = pose(0.2)[None]
    with pytest.raises(CaptureError, match="one cloud and one hard flag per frame"):
        VolumeRefiner().refine(PARENTS, truth, [], [True])
    with pytest.raises(CaptureError, match="one parent per joint"):
        VolumeRefiner().refine(PARENTS[:3], truth, [None], [True])
    with pytest.raises(Exception, match="iterations"):
        VolumeRefiner(iterations=0).refine(PARENTS, truth, [None], [True])
