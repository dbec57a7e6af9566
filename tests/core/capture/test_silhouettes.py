import numpy as np
import pytest

from core.capture.cameras import common_bounds
from core.capture.errors import CaptureError
from core.capture.silhouettes import (
    Mog2Masks,
    background_mask,
    check_silhouettes,
    clean_mask,
    plate_mask,
    plate_statistics,
    threshold_mask,
)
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
    m = threshold_mask(img, 0.19, dilate=3, erode=0)
    assert m[20:30, 20:30].all() and m[17, 25] and not m[10, 25]


def test_threshold_mask_recipe_bridges_gaps_and_keeps_the_outline():
    """Middlebury's recipe (dilate 10, erode 7): a dark crack 6 px wide is bridged, and the
    outline grows by the 3 px the erosion does not take back, not by 10."""
    img = np.zeros((80, 80), np.uint8)
    img[20:60, 20:60] = 255
    img[20:60, 37:43] = 0  # a dark shadow across the object
    m = threshold_mask(img)
    assert m[20:60, 37:43].all()
    assert m[40, 17] and not m[40, 15] and not m[40, 10]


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


def floor_scene(gain=1.0, noise=0.0, seed=0):
    """A blue checker floor plate (80 x 100) and a frame of it with an orange block (the
    subject, rows 20:60, columns 30:60), its shadow (the plate at half brightness, rows
    60:75, columns 20:90), a reflection below it (20 % orange over the floor, rows 75:80),
    then a global ``gain`` and independent Gaussian ``noise`` [grey levels] on both."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:80, :100]
    check = ((yy // 10 + xx // 10) % 2).astype(bool)
    plate = np.where(check[..., None], [90.0, 65.0, 40.0], [110.0, 80.0, 50.0])  # BGR
    img = plate.copy()
    img[60:75, 20:90] *= 0.5
    img[75:80, 30:60] = 0.8 * img[75:80, 30:60] + 0.2 * np.array([60.0, 130.0, 190.0])
    img[20:60, 30:60] = (60.0, 130.0, 190.0)
    img = img * gain + rng.normal(0, noise, img.shape)
    plate = plate + rng.normal(0, noise, plate.shape)

    def u8(x):
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)

    truth = np.zeros((80, 100), bool)
    truth[20:60, 30:60] = True
    return u8(plate), u8(img), truth


@pytest.mark.parametrize("gain, noise", [(1.0, 0.0), (1.0, 8.0), (1.2, 3.0), (0.8, 3.0)])
def test_plate_mask_rejects_shadow_reflection_noise_and_gain(gain, noise):
    plate, img, truth = floor_scene(gain, noise)
    m = plate_mask(img, plate)
    assert (m & truth).sum() / (m | truth).sum() > 0.97
    assert not m[62:80].any()  # shadow and reflection are background
    stats = plate_statistics(img, plate, smooth=0.0)
    assert stats.gain == pytest.approx(gain, rel=0.02)
    # frame / gain - plate: both images' noise (and the rounding to grey levels).
    expected = np.sqrt((noise / gain) ** 2 + noise ** 2 + 2 / 12) if noise else 0.0
    assert stats.noise == pytest.approx(expected, rel=0.1, abs=0.3)


def test_plain_difference_keeps_the_shadow_and_the_gain():
    """The peer: the old background_mask marks the shadow (and a 20 % gain change)."""
    plate, img, _ = floor_scene()
    assert background_mask(img, plate)[62:72, 25:85].mean() > 0.9
    plate, img, _ = floor_scene(gain=1.3)
    assert background_mask(img, plate)[:15].mean() > 0.5


def test_clean_mask_keeps_a_thin_stick_and_drops_speckle():
    raw = np.zeros((60, 60), bool)
    raw[10:50, 20:30] = True  # a body
    raw[5:45, 40:42] = True  # a 2 px stick, not connected
    raw[15, 5] = raw[40, 52] = True  # speckle
    raw[30, 25] = False  # a pinhole
    m = clean_mask(raw)
    assert m[10:40, 40:42].all() and not m[15, 5] and not m[40, 52] and m[30, 25]


def test_plate_mask_size_mismatch():
    with pytest.raises(CaptureError, match=r"differ in size; the plate must come from the "
                                           r"same camera"):
        plate_mask(np.zeros((10, 10, 3), np.uint8), np.zeros((10, 12, 3), np.uint8))


def test_check_silhouettes_flags_the_implausible_camera():
    cams = axis_cameras()  # 6 cameras of 300x300, all 20 m from the origin
    good = np.zeros((300, 300), bool)
    good[100:200, 120:180] = True
    full = np.ones_like(good)
    small = np.zeros_like(good)
    small[140:160, 145:155] = True
    empty = np.zeros_like(good)
    frames = [[good, full, small, empty, good, good]] * 3
    checks = check_silhouettes(frames, cams, centre=(0, 0, 0))
    assert [c.ok for c in checks] == [True, False, False, False, True, True]
    names = [c.name for c in cams]
    assert checks[1].reason.startswith(f"camera {names[1]!r}: more than 50% of the image")
    assert checks[2].reason == (f"camera {names[2]!r}: its silhouettes are 30.0 times smaller "
                                "than the other cameras' (corrected for distance); check its "
                                "plate, its calibration and that it sees the whole subject.")
    assert checks[3].reason.startswith(f"camera {names[3]!r}: no silhouette in 3 of 3")
    assert checks[0].relative_area == pytest.approx(1.0)
