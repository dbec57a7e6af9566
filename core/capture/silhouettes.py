"""Silhouettes: thresholding dark backgrounds, background plates, or a MOG2 model."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

__all__ = ["threshold_mask", "background_mask", "Mog2Masks"]


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def threshold_mask(image: npt.ArrayLike, threshold: float = 0.19, dilate: int = 10
                   ) -> npt.NDArray[np.bool_]:
    """(H, W) bool: pixels brighter than ``threshold`` (0..1 of full scale) in any channel,
    then dilated by ``dilate`` pixels (the Middlebury recipe for dark backgrounds)."""
    img = np.asarray(image)
    scale = 255.0 if img.dtype == np.uint8 else 1.0
    bright = (img.max(axis=2) if img.ndim == 3 else img) > threshold * scale
    if dilate > 0:
        bright = cv2.dilate(bright.astype(np.uint8), _disk(dilate)).astype(bool)
    return bright


def background_mask(image: npt.ArrayLike, background: npt.ArrayLike, threshold: float = 30.0,
                    open_px: int = 2, close_px: int = 4) -> npt.NDArray[np.bool_]:
    """(H, W) bool: colour difference to a background plate above ``threshold`` (0..255
    Euclidean), opened and closed to drop speckle and fill pinholes."""
    a = np.asarray(image, dtype=np.float32)
    b = np.asarray(background, dtype=np.float32)
    if a.shape != b.shape:
        from core.capture.errors import CaptureError

        raise CaptureError(f"image {a.shape} and background {b.shape} differ in size.")
    diff = np.linalg.norm(a - b, axis=2) if a.ndim == 3 else np.abs(a - b)
    mask = (diff > threshold).astype(np.uint8)
    if open_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _disk(open_px))
    if close_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _disk(close_px))
    return mask.astype(bool)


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
