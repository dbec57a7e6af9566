"""Silhouettes: thresholding dark backgrounds, background plates, or a MOG2 model; and a
per-camera plausibility check of the silhouettes.

:func:`plate_mask` is the stage for frames with a background plate. A pixel is foreground
when it differs from the plate by more than the sensor noise *and* its colour, not only its
brightness, changed:

.. math::

    \\lVert I/g - B \\rVert > \\max(d_{min}, k\\,\\hat\\sigma) \\;\\wedge\\;
    \\Big(\\big\\lVert \\tfrac{I}{\\sum I} - \\tfrac{B}{\\sum B} \\big\\rVert > c
    \\;\\vee\\; \\alpha \\notin [\\alpha_{lo}, \\alpha_{hi}]\\Big),
    \\qquad \\alpha = \\frac{(I/g) \\cdot B}{B \\cdot B}

with ``I`` the frame and ``B`` the plate (both slightly smoothed), ``g`` the global gain
(median frame/plate brightness ratio over likely background), :math:`\\hat\\sigma` the
noise of the difference (median absolute deviation over likely background) and
:math:`\\alpha` the brightness ratio. A shadow is the plate darkened (:math:`\\alpha \\approx
0.5`, same chromaticity); a floor's reflection is the plate brightened and slightly tinted;
both fail the chromaticity test. The mask is then cleaned: a 3x3 median (isolated pixels),
a closing (radius 1: notches), components below a size dropped, small holes filled.

References:
    Horprasert, Harwood and Davis, "A statistical approach for real-time robust background
    subtraction and shadow detection", ICCV Frame-Rate Workshop, 1999 (brightness and
    chromaticity distortion). Cucchiara, Grana, Piccardi and Prati, "Detecting moving
    objects, ghosts and shadows in video streams", PAMI 25(10), 2003.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import cv2
import numpy as np
import numpy.typing as npt

from core.capture.errors import CaptureError

if TYPE_CHECKING:
    from core.capture.cameras import Camera

__all__ = ["threshold_mask", "background_mask", "plate_mask", "plate_statistics", "clean_mask",
           "PlateStatistics", "Mog2Masks", "CameraCheck", "check_silhouettes"]


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def threshold_mask(image: npt.ArrayLike, threshold: float = 0.19, dilate: int = 10,
                   erode: int = 7) -> npt.NDArray[np.bool_]:
    """(H, W) bool: pixels brighter than ``threshold`` (0..1 of full scale) in any channel,
    dilated by ``dilate`` pixels then eroded by ``erode`` (the Middlebury recipe for dark
    backgrounds: the dilation bridges dark cracks and shadows across the object, the
    erosion takes most of the growth of the outline back)."""
    img = np.asarray(image)
    scale = 255.0 if img.dtype == np.uint8 else 1.0
    bright = (img.max(axis=2) if img.ndim == 3 else img) > threshold * scale
    if dilate > 0:
        bright = cv2.dilate(bright.astype(np.uint8), _disk(dilate)).astype(bool)
    if erode > 0:
        bright = cv2.erode(bright.astype(np.uint8), _disk(erode)).astype(bool)
    return bright


def background_mask(image: npt.ArrayLike, background: npt.ArrayLike, threshold: float = 30.0,
                    open_px: int = 2, close_px: int = 4) -> npt.NDArray[np.bool_]:
    """(H, W) bool: colour difference to a background plate above ``threshold`` (0..255
    Euclidean), opened and closed to drop speckle and fill pinholes.

    The plain difference: shadows, reflections and a light change become foreground; see
    :func:`plate_mask` for the stage that rejects them.
    """
    a = np.asarray(image, dtype=np.float32)
    b = np.asarray(background, dtype=np.float32)
    if a.shape != b.shape:
        raise CaptureError(f"image {a.shape} and background {b.shape} differ in size.")
    diff = np.linalg.norm(a - b, axis=2) if a.ndim == 3 else np.abs(a - b)
    mask = (diff > threshold).astype(np.uint8)
    if open_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _disk(open_px))
    if close_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _disk(close_px))
    out: npt.NDArray[np.bool_] = mask.astype(bool)
    return out


@dataclass(frozen=True)
class PlateStatistics:
    """How a frame differs from its plate where the scene is background."""

    gain: float
    """Frame / plate brightness ratio (1 when the light did not change)."""
    noise: float
    """Per-channel standard deviation of (frame / gain - plate) [grey levels, 0..255],
    after smoothing: the frame's and the plate's noise together."""
    background: float
    """Fraction of the image (sampled in 3x3 blocks) used as likely background."""


_CHROMA_EPS = 30.0
"""Added to a pixel's channel sum before dividing [grey levels]: the chromaticity of a
near-black pixel is noise, so it is pulled towards grey."""


def _prepare(image: npt.ArrayLike, plate: npt.ArrayLike, smooth: float
             ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    a = np.asarray(image)
    b = np.asarray(plate)
    if a.shape != b.shape:
        raise CaptureError(f"image {a.shape} and background plate {b.shape} differ in size; "
                           "the plate must come from the same camera at the same resolution.")
    if a.ndim != 3 or a.shape[2] != 3:
        raise CaptureError(f"plate_mask needs colour images (H, W, 3); got {a.shape}.")
    a = a.astype(np.float32)
    b = b.astype(np.float32)
    if smooth > 0:
        # Averaging a few pixels cuts the sensor noise and JPEG blocking several times for a
        # blur of about a pixel, which the thresholds below place symmetrically.
        a = cv2.GaussianBlur(a, (0, 0), smooth)
        b = cv2.GaussianBlur(b, (0, 0), smooth)
    # cv2's stubs drop the dtype; GaussianBlur keeps float32.
    return cast(npt.NDArray[np.float32], a), cast(npt.NDArray[np.float32], b)


def _chroma_distance(a: npt.NDArray[np.float32], b: npt.NDArray[np.float32]
                     ) -> npt.NDArray[np.float32]:
    """(H, W) distance between the chromaticities ``I / (sum I + eps)`` of two images."""
    # Plane by plane: numpy reduces a last axis of 3 slowly.
    pa, pb = cv2.split(a), cv2.split(b)
    na = 1.0 / (pa[0] + pa[1] + pa[2] + _CHROMA_EPS)
    nb = 1.0 / (pb[0] + pb[1] + pb[2] + _CHROMA_EPS)
    acc = np.zeros_like(na)
    for x, y in zip(pa, pb, strict=True):
        acc += (x * na - y * nb) ** 2
    return np.sqrt(acc)


def _statistics(a: npt.NDArray[np.float32], b: npt.NDArray[np.float32], chroma: float
                ) -> tuple[PlateStatistics, npt.NDArray[np.float32]]:
    """The statistics, and the (H, W) chromaticity distance to the plate."""
    dc = _chroma_distance(a, b)  # (H, W)
    # Which pixels are background is decided on 3x3 block means (a third of the noise), so
    # that the noise measured on the pixels themselves is not cut to the selection's window;
    # one sample per block also makes the medians ten times cheaper.
    h, w = (a.shape[0] // 3) * 3, (a.shape[1] // 3) * 3
    ma = cast(npt.NDArray[np.float32], cv2.resize(a[:h, :w], (w // 3, h // 3),
                                                  interpolation=cv2.INTER_AREA)).reshape(-1, 3)
    mb = cast(npt.NDArray[np.float32], cv2.resize(b[:h, :w], (w // 3, h // 3),
                                                  interpolation=cv2.INTER_AREA)).reshape(-1, 3)
    d_c = _chroma_distance(ma[:, None], mb[:, None]).ravel()
    a, b = a[1:h:3, 1:w:3].reshape(-1, 3), b[1:h:3, 1:w:3].reshape(-1, 3)
    sa, sb = ma.sum(axis=1), mb.sum(axis=1)
    # Saturated or black plate pixels say nothing about the gain.
    valid = (sb > 30.0) & (sb < 3 * 250.0) & (sa < 3 * 250.0)
    ratio = sa / np.maximum(sb, 1.0)
    likely = valid & (d_c < chroma / 2)
    if likely.sum() < 50:
        likely = valid
    if likely.sum() < 50:
        return PlateStatistics(1.0, 0.0, 0.0), dc
    g0 = max(float(np.median(ratio[likely])), 1e-3)
    # Shadows and reflections keep their chromaticity; those far from the first gain go.
    near = likely & (np.abs(ratio / g0 - 1.0) < 0.15)
    if near.sum() >= 50:
        likely = near
    gain = max(float(np.median(ratio[likely])), 1e-3)
    d = a[likely] / gain - b[likely]  # (N, 3)
    mad = np.median(np.abs(d - np.median(d, axis=0)), axis=0)
    return PlateStatistics(gain, float(1.4826 * mad.mean()), float(likely.mean())), dc


def plate_statistics(image: npt.ArrayLike, plate: npt.ArrayLike, *, smooth: float = 0.5,
                     chroma: float = 0.2) -> PlateStatistics:
    """The gain and the noise of a frame against its plate, over likely background pixels.

    Args:
        image, plate: (H, W, 3) uint8 frame and background plate of one camera.
        smooth: Gaussian sigma [px] applied to both first (as :func:`plate_mask` does).
        chroma: chromaticity distance of :func:`plate_mask`; pixels under half of it and
            within 15 % of the first gain estimate count as background.
    """
    a, b = _prepare(image, plate, smooth)
    return _statistics(a, b, chroma)[0]


def plate_mask(image: npt.ArrayLike, plate: npt.ArrayLike, *, chroma: float = 0.2,
               dark: float = 0.25, bright: float = 2.5, k_noise: float = 5.0,
               min_diff: float = 15.0, smooth: float = 0.5, close_px: int = 1,
               min_area: float = 2e-4, max_hole: float = 2e-4) -> npt.NDArray[np.bool_]:
    """(H, W) bool silhouette of a frame against its camera's background plate, with
    shadows, floor reflections, sensor noise, JPEG artefacts and a global gain change
    suppressed (see the module docstring for the test).

    Args:
        image, plate: (H, W, 3) uint8 frame and background plate, same camera and size.
        chroma: chromaticity distance (``I / sum I``, 0..~1.4) above which a changed pixel is
            foreground; shadows stay near 0, the floor's reflection under ~0.15.
        dark, bright: brightness ratios to the plate outside which a changed pixel is
            foreground whatever its colour (darker than any shadow, brighter than any
            reflection).
        k_noise: the colour difference [grey levels, Euclidean over B, G, R] must exceed
            this many per-channel noise standard deviations (:class:`PlateStatistics`;
            Gaussian noise alone exceeds 5 in 1.5e-5 of the pixels), and ``min_diff``.
        min_diff: smallest colour difference that counts [grey levels, Euclidean].
        smooth: Gaussian sigma [px] applied to frame and plate before the test.
        close_px: radius [px] of the closing that fills notches.
        min_area: components smaller than this fraction of the image are dropped.
        max_hole: holes smaller than this fraction of the image are filled (larger ones,
            e.g. between an arm and the body, are kept).

    Raises:
        CaptureError: frame and plate differ in size or are not colour images.
    """
    a, b = _prepare(image, plate, smooth)
    stats, dc = _statistics(a, b, chroma)
    pa, pb = cv2.split(a), cv2.split(b)
    inv = 1.0 / stats.gain
    diff2 = np.zeros_like(dc)
    ab = np.zeros_like(dc)
    bb = np.zeros_like(dc)
    for x, y in zip(pa, pb, strict=True):
        x = x * inv
        diff2 += (x - y) ** 2
        ab += x * y
        bb += y * y
    alpha = ab / np.maximum(bb, 1.0)  # (H, W) brightness ratio to the plate
    changed = diff2 > max(min_diff, k_noise * stats.noise) ** 2
    raw = changed & ((dc > chroma) | (alpha < dark) | (alpha > bright))
    return clean_mask(raw, close_px=close_px, min_area=min_area, max_hole=max_hole)


def clean_mask(mask: npt.ArrayLike, *, close_px: int = 1, min_area: float = 2e-4,
               max_hole: float = 2e-4) -> npt.NDArray[np.bool_]:
    """(H, W) bool: a raw foreground mask with speckle removed (3x3 median: keeps lines 2 px
    wide, unlike an opening), notches closed, components under ``min_area`` (fraction of
    the image) dropped and holes under ``max_hole`` filled."""
    m = cv2.medianBlur(np.asarray(mask).astype(np.uint8) * 255, 3)
    if close_px:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _disk(close_px))
    h, w = m.shape
    # By keyword: cv2 reads a 2nd positional argument as ``labels`` (an output array).
    n, labels, st, _ = cv2.connectedComponentsWithStats((m > 0).astype(np.uint8),
                                                        connectivity=8)
    keep = np.flatnonzero(st[:, cv2.CC_STAT_AREA] >= max(8.0, min_area * h * w))
    keep = keep[keep > 0]
    fg = np.isin(labels, keep)
    # Holes: background components off the border, small enough to be noise.
    # 4-connected, so a hole that touches the background only at a corner is a hole.
    n, labels, st, _ = cv2.connectedComponentsWithStats((~fg).astype(np.uint8),
                                                        connectivity=4)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    small = np.flatnonzero(st[:, cv2.CC_STAT_AREA] <= max(4.0, max_hole * h * w))
    holes = np.setdiff1d(small, border)
    if holes.size:
        fg |= np.isin(labels, holes) & ~fg
    return fg


class Mog2Masks:
    """Masks from OpenCV's MOG2 background model, for videos without a background plate."""

    def __init__(self, history: int = 200, var_threshold: float = 16.0) -> None:
        self.model = cv2.createBackgroundSubtractorMOG2(history=history,
                                                        varThreshold=var_threshold,
                                                        detectShadows=True)

    def __call__(self, frame: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        fg = self.model.apply(np.asarray(frame))
        mask = (fg == 255).astype(np.uint8)  # 127 marks shadows
        return cv2.morphologyEx(mask, cv2.MORPH_OPEN, _disk(2)).astype(bool)


@dataclass(frozen=True)
class CameraCheck:
    """Whether one camera's silhouettes look like a subject (:func:`check_silhouettes`)."""

    camera: str
    """The camera's name."""
    ok: bool
    """False when the silhouettes are implausible; ``reason`` says why."""
    reason: str
    """Empty when ok; else which test failed, with the numbers, and what to check."""
    area: float
    """Median foreground fraction of the image over the checked frames."""
    relative_area: float
    """Median over frames of the distance-corrected foreground area (pixels x distance^2 /
    focal^2, about the silhouette's area in [m^2]) divided by the median of the other
    cameras; 1 for a camera like the others, NaN when unknown."""


def check_silhouettes(masks: Sequence[Sequence[npt.ArrayLike]], cameras: Sequence[Camera],
                      centre: npt.ArrayLike | None = None, *, max_area: float = 0.5,
                      max_ratio: float = 3.0, min_frames: float = 0.5
                      ) -> list[CameraCheck]:
    """Flag cameras whose silhouettes are implausible: empty, most of the image, or far
    larger or smaller than the other cameras' once corrected for distance.

    A flagged camera is usually a plate that no longer matches (the camera moved, the
    light changed), a wrong calibration entry or a camera that does not see the subject.

    Args:
        masks: ``masks[f][c]`` the (H, W) bool silhouette of camera ``c`` in checked frame
            ``f`` (a few frames spread over the session are enough).
        cameras: the :class:`~core.capture.cameras.Camera` of each column of ``masks``.
        centre: (3,) world point [m] the subject is near (the capture volume's centre), for
            the distance correction; None compares raw areas scaled by the focal length.
        max_area: a frame whose silhouette covers more than this fraction of the image is
            implausible.
        max_ratio: a camera whose corrected area is more than this factor from the others'
            median (either way) is implausible.
        min_frames: a camera is flagged when more than this fraction of the checked frames
            is empty or too large.

    Returns:
        One :class:`CameraCheck` per camera, in order.
    """
    n_cams = len(cameras)
    if not masks or any(len(row) != n_cams for row in masks):
        raise CaptureError(f"check_silhouettes needs, for each checked frame, one mask per "
                           f"camera ({n_cams}); got {[len(r) for r in masks]}.")
    frac = np.empty((len(masks), n_cams))
    comps = np.empty((len(masks), n_cams), dtype=np.int64)
    for f, row in enumerate(masks):
        for c, m in enumerate(row):
            m = np.asarray(m, dtype=bool)
            frac[f, c] = m.mean()
            comps[f, c] = cv2.connectedComponents(m.astype(np.uint8), connectivity=8)[0] - 1
    scale = np.empty(n_cams)
    for c, cam in enumerate(cameras):
        focal = float(np.sqrt(cam.matrix[0, 0] * cam.matrix[1, 1]))
        dist = 1.0 if centre is None else float(np.linalg.norm(cam.centre - np.asarray(centre)))
        scale[c] = cam.size[0] * cam.size[1] * dist ** 2 / focal ** 2
    corrected = frac * scale  # (F, C) about the silhouette's area [m^2]
    out = []
    for c, cam in enumerate(cameras):
        empty = float((comps[:, c] == 0).mean())
        huge = float((frac[:, c] > max_area).mean())
        others = np.delete(corrected, c, axis=1)
        ref = np.median(others, axis=1) if n_cams > 1 else np.full(len(masks), np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = float(np.nanmedian(np.where(ref > 0, corrected[:, c] / ref, np.nan))) \
                if np.any(ref > 0) else float("nan")
        reason = ""
        n_f = len(masks)
        if empty > min_frames:
            reason = (f"camera {cam.name!r}: no silhouette in {round(empty * n_f)} of {n_f} "
                      "checked frames; check that it sees the subject and that its plate is "
                      "not a frame with the subject.")
        elif huge > min_frames:
            reason = (f"camera {cam.name!r}: more than {max_area:.0%} of the image is "
                      f"foreground in {round(huge * n_f)} of {n_f} checked frames; its plate "
                      "does not match its frames (camera moved, light changed?).")
        elif np.isfinite(rel) and not 1 / max_ratio <= rel <= max_ratio:
            word = "larger" if rel > 1 else "smaller"
            reason = (f"camera {cam.name!r}: its silhouettes are {max(rel, 1 / rel):.1f} "
                      f"times {word} than the other cameras' (corrected for distance); check "
                      "its plate, its calibration and that it sees the whole subject.")
        out.append(CameraCheck(cam.name, not reason, reason, float(np.median(frac[:, c])),
                               rel))
    return out
