"""Offscreen rendering to MP4, GIF and PNG strips (needs EGL or OSMesa)."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
cv2 = pytest.importorskip("cv2")

from core.sim import (  # noqa: E402
    RenderError,
    render_frames,
    render_gif,
    render_mp4,
    render_strip,
    retarget_direct,
)


@pytest.fixture(scope="module")
def qpos(model, motion_01):
    return retarget_direct(model, motion_01.frames(0, 24)).qpos[::2]  # 12 frames


def test_mp4_reads_back_with_its_frame_count_and_size(model, qpos, tmp_path):
    path = render_mp4(model, qpos, 60.0, tmp_path / "out" / "walk.mp4", size=(160, 120))
    cap = cv2.VideoCapture(str(path))
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(60.0)
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    assert len(frames) == 12 and frames[0].shape == (120, 160, 3)
    assert sorted(p.name for p in path.parent.iterdir()) == ["walk.mp4"]  # no temp file left


def test_the_tracking_camera_sees_the_humanoid(model, qpos):
    img = next(render_frames(model, qpos[:1], size=(64, 48)))
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    assert img.std() > 5  # not a blank frame


def test_a_named_camera_and_an_unknown_one(model, qpos):
    img = next(render_frames(model, qpos[:1], size=(64, 48), camera="side"))
    assert img.shape == (48, 64, 3)
    with pytest.raises(RenderError, match=r"Camera 'top' not in the model\. Available: "
                                          r"\['back', 'side', 'egocentric'\]"):
        next(render_frames(model, qpos[:1], camera="top"))


def test_gif_and_strip(model, qpos, tmp_path):
    from PIL import Image

    gif = render_gif(model, qpos, 60.0, tmp_path / "walk.gif", size=(64, 48), step=3)
    with Image.open(gif) as im:
        assert im.n_frames == 4 and im.size == (64, 48)
    png = render_strip(model, qpos, tmp_path / "walk.png", n=3, size=(40, 30))
    with Image.open(png) as im:
        assert im.size == (120, 30)


def test_bad_shapes_are_refused(model, tmp_path):
    with pytest.raises(RenderError, match=r"qpos must have shape \(T, 63\)"):
        render_mp4(model, np.zeros((3, 7)), 30.0, tmp_path / "x.mp4")
