"""The whole capture on a tiny rendered session (4 frames, 6 cameras of 160x120)."""

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from core.capture.errors import CaptureError
from core.capture.kinematic import FrameKinematics
from core.capture.nss import NonlinearSphericalShells
from core.capture.pipeline import capture, frame_outcome
from core.capture.session import CaptureSession, open_session
from core.io import load_motion, save_motion


@pytest.fixture(scope="module")
def session(tiny_session):
    return open_session(tiny_session)


@pytest.fixture(scope="module")
def result(session):
    return capture(session, resolution=96, keep_intermediate=["models"])


def test_the_common_model_is_a_torso_with_five_chains(result):
    assert result.model.chain_names() == ("torso", "head", "arm1", "arm2", "leg1", "leg2")
    sk = result.motion.skeleton
    assert sk.names == result.model.names and result.motion.n_frames == 4
    assert result.positions.shape == (4, result.model.n_joints, 3)
    assert len(result.frame_models) == 4 and result.volumes is None
    assert result.timings["wall"] > 0 and result.timings["nss"] > 0


def test_joints_match_the_humanoid_within_a_bound(result, session):
    gt = np.load(session.root / "ground_truth.npz")["joint_positions"][result.frames]
    fk = result.motion.positions()
    joints = [j for j, n in enumerate(result.model.names) if not n.endswith(("_end", "_base"))]
    cost = np.linalg.norm(fk[:, joints, None] - gt[:, None], axis=3).mean(axis=0)
    rows, cols = linear_sum_assignment(cost)
    # 4 cm voxels and 160x120 images: far coarser than the benchmark's 128^3 at 640x480.
    assert cost[rows, cols].mean() < 0.12
    feet = [result.model.names.index(n) for n in ("leg1_end", "leg2_end")]
    lowest = gt[:, :, 2].min(axis=1)  # the toes (on the floor, or in the air: frame 3 jumps)
    assert np.all(np.abs(result.positions[:, feet, 2] - lowest[:, None]) < 0.1)


def test_the_motion_is_written_as_bvh_and_read_back(result, tmp_path):
    path = tmp_path / "capture.bvh"
    save_motion(result.motion, path)
    back = load_motion(path)
    names = result.motion.skeleton.names
    kept = [n for n in names if not n.endswith("_end")]  # BVH end sites have no names
    assert [n for n in back.skeleton.names if n in kept] == kept
    assert len(back.skeleton.names) == len(names)
    assert back.n_frames == 4 and back.fps == pytest.approx(result.motion.fps)
    assert np.allclose(back.positions(), result.motion.positions(), atol=1e-4)


def test_an_empty_frame_is_reported_and_interpolated(session, result):
    @dataclasses.dataclass
    class Blank(CaptureSession):
        def masks(self, frame):
            ms = super().masks(frame)
            return [np.zeros_like(m) for m in ms] if frame == 1 else ms

    s = Blank(**{f.name: getattr(session, f.name) for f in dataclasses.fields(session)})
    calls = []
    # No low-pass over four frames: it would blend them all, and the interpolation is
    # what is tested here.
    res = capture(s, resolution=96, jobs=2, keep_intermediate=True,
                  progress=lambda f, msg: calls.append(f), smooth_s=0.0)
    assert calls == [0.25, 0.5, 0.75, 1.0]
    assert res.volumes[1] is None and res.volumes[0] is not None and res.curves[2] is not None
    assert res.status[1].startswith("empty") and 1 in res.bad_frames
    assert np.all(np.isfinite(res.positions))
    # From the frames around it (halfway before the running median over 3 frames, which
    # moves frame 2 towards frame 3): within the box of frames 0 and 2.
    lo = np.minimum(res.positions[0], res.positions[2]) - 0.05
    hi = np.maximum(res.positions[0], res.positions[2]) + 0.05
    assert np.all((lo <= res.positions[1]) & (res.positions[1] <= hi))
    # Other frames as alone (the pool gives the same answer as one process).
    assert res.status[0] == result.status[0] and res.status[3] == result.status[3]


def test_a_subject_leaving_the_capture_volume_is_reported(person):
    nss, kin = NonlinearSphericalShells(), FrameKinematics()

    class Vol:
        def __init__(self, pts):
            self.points, self.voxel_size = pts, 0.02

    bounds = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]])
    inside = frame_outcome(Vol(person()), bounds, nss, kin)
    assert inside.status == "ok"
    # Walked half out through the +x side: much of the volume lies on that face.
    pts = person(shift=(1.0, 0, 0))
    pts = pts[pts[:, 0] <= bounds[1, 0]]
    out = frame_outcome(Vol(pts), bounds, nss, kin)
    assert out.status.startswith("outside") and out.model is None
    # Only the bent arm's hand reaches the side: that chain alone is cut.
    cut = frame_outcome(Vol(person()), [[-1.0, -1.0, 0.0], [0.31, 1.0, 2.0]], nss, kin)
    assert "cut by the edge" in cut.status and len(cut.model.chains) == 5
    assert frame_outcome(None, bounds, nss, kin).status.startswith("empty")


def test_bad_arguments(session):
    with pytest.raises(CaptureError, match="frames must be a non-empty list of frames 0 to 3"):
        capture(session, frames=[7])
    with pytest.raises(CaptureError, match="keep_intermediate takes some of"):
        capture(session, keep_intermediate=["voxels"])


def test_a_camera_whose_silhouettes_are_implausible_is_left_out(tiny_session, tmp_path):
    """Silhouettes from frames and plates: a camera whose frames went black (its plate no
    longer matches) is left out with a warning naming it; the other five carve."""
    import shutil

    import cv2

    root = tmp_path / "session"
    shutil.copytree(tiny_session, root, ignore=shutil.ignore_patterns("*_masks"))
    for png in sorted((root / "cam3").glob("*.png")):
        cv2.imwrite(str(png), np.zeros_like(cv2.imread(str(png))))
    from core.capture.pipeline import _drop_implausible

    s = open_session(root)
    with pytest.warns(UserWarning, match="cam3"):
        kept, dropped = _drop_implausible(s, list(range(s.n_frames)))
    assert len(dropped) == 1 and "cam3" in dropped[0]
    assert [c.name for c in kept.cameras] == ["cam1", "cam2", "cam4", "cam5", "cam6"]
    assert len(kept.masks(0)) == 5
    fewer = s.subset(range(4))
    with pytest.warns(UserWarning, match="kept"):  # it would leave three: kept, warned
        assert _drop_implausible(fewer, [0])[1] == ()


def test_given_masks_are_not_second_guessed(result):
    assert result.dropped == ()


def test_the_session_reads_its_legs_one_way():
    """Both readings of every frame are made; a session whose frames mostly read alike is
    read standing in every frame, one whose readings mostly differ by the tree's shape."""
    from core.capture.kinematic import FrameModel
    from core.capture.pipeline import FrameOutcome, _legs_reading

    def fm(foot):
        legs = {"leg1": np.array([[0, 0, 0.9], foot]), "leg2": np.array([[0, 0, 0.9],
                                                                         [0.2, 0, 0]])}
        return FrameModel(legs, {c: np.zeros(0) for c in legs}, "", 0.4)

    same, other = fm([-0.2, 0, 0]), fm([0.5, 0.5, 1.2])
    mostly_alike = [FrameOutcome(same, "ok", upright=same) for _ in range(8)] + \
        [FrameOutcome(other, "ok", upright=same) for _ in range(2)]
    out, share = _legs_reading(mostly_alike)
    assert share == pytest.approx(0.8) and all(o.model is same for o in out)
    mostly_not = [FrameOutcome(other, "ok", upright=same) for _ in range(9)] + \
        [FrameOutcome(same, "ok", upright=same)]
    out, share = _legs_reading(mostly_not)
    assert share == pytest.approx(0.1) and out[0].model is other
    assert np.isnan(_legs_reading([FrameOutcome(same, "ok")])[1])


def test_a_capture_on_an_executor_is_the_one_in_process_bit_for_bit(session):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    here = capture(session, resolution=64, smooth_s=0.0)
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        # Spawned: the workers inherit nothing and build their state from the tasks.
        there = capture(session, resolution=64, smooth_s=0.0, executor=ex)
    assert np.array_equal(here.motion.values, there.motion.values)
    assert np.array_equal(here.positions, there.positions)
    assert here.status == there.status and np.array_equal(here.fitted, there.fitted)
