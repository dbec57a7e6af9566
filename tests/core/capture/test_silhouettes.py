import numpy as np

from core.capture.cameras import common_bounds
from core.capture.silhouettes import Mog2Masks, background_mask, threshold_mask
from tests.core.capture.test_carve import axis_cameras


def scene(offset=0):
    rng = np.random.default_rng(0)
    bg = rng.integers(60, 90, size=(80, 100, 3), dtype=np.uint8)
    img = bg.copy()
    img[20:60, 30 + offset:60 + offset] = (200, 40, 40)  # a red block in front
    return bg, img


def test_background_plate_difference():
    bg, img = scene()
    m = background_mask(img, bg)
    block = np.zeros_like(m)
    block[20:60, 30:60] = True
    assert (m & block).sum() / (m | block).sum() > 0.97  # corners rounded by the opening
    assert not m[:15].any()


def test_threshold_mask_dilates():
    img = np.zeros((50, 50), np.uint8)
    img[20:30, 20:30] = 255
    m = threshold_mask(img, 0.19, dilate=3)
    assert m[20:30, 20:30].all() and m[17, 25] and not m[10, 25]


def test_mog2_learns_the_background():
    bg, img = scene()
    mog = Mog2Masks(history=20)
    for _ in range(30):
        mog(bg)
    m = mog(img)
    inside = m[25:55, 35:55].mean()
    outside = np.concatenate([m[:15].ravel(), m[65:].ravel()]).mean()
    assert inside > 0.9 and outside < 0.05


def test_common_bounds_of_cameras_around_the_origin():
    b = common_bounds(axis_cameras())
    assert np.all(b[0] < 0) and np.all(b[1] > 0)
    assert np.all(b[1] - b[0] < 3.0)  # the 300 px views see about 1.1 m across
