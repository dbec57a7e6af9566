"""A tiny synthetic session: the MuJoCo humanoid from two cameras (needs EGL or OSMesa)."""

import numpy as np
import pytest

from core.capture.carve import Carver
from core.capture.session import open_session
from core.io import load_motion

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def session(tmp_path_factory, amc_01):
    from core.capture.synth import make_session

    out = tmp_path_factory.mktemp("synth") / "s"
    make_session(load_motion(amc_01), out, cameras=3, size=(160, 120), frames=(0, 2))
    return out


def test_the_session_has_frames_masks_calibration_and_ground_truth(session):
    names = sorted(p.name for p in session.iterdir())
    assert {"calibration.toml", "ground_truth.npz", "session.toml", "cam1", "cam1_masks",
            "cam1_background.png"} <= set(names)
    s = open_session(session)
    assert s.n_frames == 2 and len(s.cameras) == 3 and s.bounds is not None
    masks = s.masks(0)
    assert all(0.01 < m.mean() < 0.5 for m in masks)  # a person, not the whole frame
    gt = np.load(session / "ground_truth.npz")
    assert gt["joint_positions"].shape[:2] == (2, len(gt["joint_names"]))


def test_the_humanoid_projects_inside_its_masks(session):
    s = open_session(session)
    gt = np.load(session / "ground_truth.npz")
    joints = gt["joint_positions"][0]
    for cam, mask in zip(s.cameras, s.masks(0), strict=True):
        uv = np.floor(cam.project(joints)).astype(int)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < cam.size[0]) & (uv[:, 1] >= 0) & \
            (uv[:, 1] < cam.size[1])
        assert ok.all()
        assert mask[uv[:, 1], uv[:, 0]].mean() > 0.9


def test_carving_the_session_holds_the_joints(session):
    s = open_session(session)
    vol = Carver(s.cameras, s.bounds, resolution=64).carve(s.masks(1))
    joints = np.load(session / "ground_truth.npz")["joint_positions"][1]
    occ = vol.occupancy()
    ijk = np.round((joints - vol.grid.origin) / vol.voxel_size).astype(int)
    assert occ[tuple(ijk.T)].mean() > 0.9
