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


def make_plate_session(tmp_path, frames=2):
    """The sphere of :func:`make_mask_session` as orange frames over blue checker plates
    (with a shadow beside it), 6 cameras of 300x300; returns the folder and the masks."""
    from tests.core.capture.test_carve import sphere_masks

    cams = axis_cameras()
    write_calibration(cams, tmp_path / "calibration.toml")
    yy, xx = np.mgrid[:300, :300]
    check = ((yy // 25 + xx // 25) % 2).astype(bool)
    plate = np.where(check[..., None], [90, 65, 40], [110, 80, 50]).astype(np.uint8)
    masks = sphere_masks(cams)
    for c, m in zip(cams, masks, strict=True):
        cv2.imwrite(str(tmp_path / f"{c.name}_background.png"), plate)
        (tmp_path / c.name).mkdir()
        img = plate.copy()
        shadow = np.roll(m, (20, 30), axis=(0, 1)) & ~m
        img[shadow] = img[shadow] // 2
        img[m] = (60, 130, 190)
        for f in range(frames):
            cv2.imwrite(str(tmp_path / c.name / f"{f + 1:06d}.png"), img)
    return tmp_path, masks


def test_plate_session_silhouettes_and_their_check(tmp_path):
    root, truth = make_plate_session(tmp_path)
    s = open_session(root)
    for m, t in zip(s.masks(1), truth, strict=True):
        assert (m & t).sum() / (m | t).sum() > 0.98  # the shadow is not foreground
    assert all(c.ok for c in s.check_silhouettes())
    # c2 given a plate of another scene: most of its image turns foreground.
    cv2.imwrite(str(root / "c2_background.png"), np.full((300, 300, 3), (30, 160, 60), np.uint8))
    checks = open_session(root).check_silhouettes()
    assert [c.ok for c in checks] == [True, True, False, True, True, True]
    assert checks[2].reason.startswith("camera 'c2': more than 50% of the image is foreground "
                                       "in 2 of 2 checked frames")
