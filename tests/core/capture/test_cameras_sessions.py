from pathlib import Path

import cv2
import numpy as np
import pytest

from core.capture.cameras import read_calibration, write_calibration
from core.capture.carve import Carver
from core.capture.errors import CalibrationError, CaptureError
from core.capture.session import open_session
from tests.core.capture.test_carve import axis_cameras

DINO = Path(__file__).resolve().parents[2] / "data" / "middlebury_dino"
TIGHT = np.array([[-0.061897, -0.018874, -0.057845], [0.010897, 0.068227, 0.015495]])


def test_calibration_round_trip(tmp_path):
    cams = axis_cameras()
    write_calibration(cams, tmp_path / "calibration.toml")
    back = read_calibration(tmp_path / "calibration.toml")
    assert [c.name for c in back] == [c.name for c in cams]
    pts = np.random.default_rng(0).uniform(-0.5, 0.5, (20, 3))
    for a, b in zip(cams, back, strict=True):
        np.testing.assert_allclose(a.project(pts), b.project(pts), atol=1e-6)


def test_calibration_in_millimetres(tmp_path):
    cams = axis_cameras()
    write_calibration(cams, tmp_path / "c.toml")
    text = (tmp_path / "c.toml").read_text().replace('unit = "m"', 'unit = "mm"')
    (tmp_path / "c.toml").write_text(text)
    back = read_calibration(tmp_path / "c.toml")
    np.testing.assert_allclose(back[0].translation, cams[0].translation / 1000)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('name = "c1"\n', ""), r"\[cam_1\] has no 'name'"),
    (lambda t: t.replace("matrix = [[4000", "matrix = [[1, 2], [4000"),
     r"\[cam_0\] .*matrix must have shape \(3, 3\)|\[cam_0\] has a value of the wrong kind"),
    (lambda t: "not toml ===", "not valid TOML"),
    (lambda t: t.replace("[cam_", "[lens_"), r"no \[cam_N\] tables"),
])
def test_bad_calibration(tmp_path, edit, message):
    write_calibration(axis_cameras(), tmp_path / "calibration.toml")
    p = tmp_path / "calibration.toml"
    p.write_text(edit(p.read_text()))
    with pytest.raises(CalibrationError, match=message):
        read_calibration(p)


def make_mask_session(tmp_path, frames=(2, 2, 2, 2, 2, 2), size=(300, 300)):
    from tests.core.capture.test_carve import sphere_masks

    cams = axis_cameras()
    write_calibration(cams, tmp_path / "calibration.toml")
    masks = sphere_masks(cams)
    for c, m, n in zip(cams, masks, frames, strict=True):
        (tmp_path / f"{c.name}_masks").mkdir()
        for f in range(n):
            img = cv2.resize(m.astype(np.uint8) * 255, size, interpolation=cv2.INTER_NEAREST)
            cv2.imwrite(str(tmp_path / f"{c.name}_masks" / f"{f + 1:06d}.png"), img)
    return tmp_path


def test_mask_session_carves(tmp_path):
    s = open_session(make_mask_session(tmp_path))
    assert s.n_frames == 2 and len(s.cameras) == 6
    vol = Carver(s.cameras, [[-0.6] * 3, [0.6] * 3], resolution=32).carve(s.masks(1))
    assert len(vol.points) > 100


def test_session_errors(tmp_path):
    with pytest.raises(CaptureError, match="no calibration.toml"):
        open_session(tmp_path)
    a = tmp_path / "a"
    a.mkdir()
    make_mask_session(a, frames=(2, 2, 2, 2, 2, 3))
    with pytest.raises(CaptureError, match=r"different numbers of frames \(c0: 2, .*c5: 3\)"):
        open_session(a)
    b = tmp_path / "b"
    b.mkdir()
    make_mask_session(b)
    for p in (b / "c5_masks").iterdir():
        p.unlink()
    (b / "c5_masks").rmdir()
    with pytest.raises(CaptureError, match=r"camera 'c5' has no frames: expected c5_masks/"):
        open_session(b)
    c = tmp_path / "c"
    c.mkdir()
    s = open_session(make_mask_session(c, size=(100, 100)))
    with pytest.raises(CaptureError, match=r"camera 'c0' frame 0: 100x100 pixels, the "
                                           r"calibration says 300x300"):
        s.masks(0)


def test_middlebury_dino_hull_covers_every_silhouette():
    s = open_session(DINO)
    assert s.kind == "middlebury" and len(s.cameras) == 15
    masks = s.masks(0)
    vol = Carver(s.cameras, TIGHT, resolution=128).carve(masks)
    assert np.all(vol.points >= TIGHT[0]) and np.all(vol.points <= TIGHT[1])
    from bench.carving import reprojection_iou

    ious = [reprojection_iou(c, vol, m) for c, m in zip(s.cameras, masks, strict=True)]
    assert min(ious) >= 0.95
