"""The Middlebury multi-view layout: ``*_par.txt`` (K, R, t per image) beside the images."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from core.capture.cameras import Camera
from core.capture.errors import CalibrationError

__all__ = ["read_par", "find_par"]


def find_par(folder: str | os.PathLike[str]) -> Path:
    """The one ``*_par.txt`` in a folder."""
    found = sorted(Path(folder).glob("*_par.txt"))
    if len(found) != 1:
        raise CalibrationError(f"expected one *_par.txt in {folder}, found {len(found)}")
    return found[0]


def read_par(path: str | os.PathLike[str]) -> list[tuple[Camera, Path]]:
    """Cameras and their image paths. Line format: ``name k11..k33 r11..r33 t1 t2 t3``,
    projection ``K [R t]``; the first line is the image count."""
    p = Path(path)
    if not p.is_file():
        raise CalibrationError("file not found", path=p)
    lines = [ln.split() for ln in p.read_text().splitlines() if ln.strip()]
    if not lines:
        raise CalibrationError("empty parameter file", path=p)
    body = lines[1:] if len(lines[0]) == 1 else lines
    out = []
    for i, tok in enumerate(body, start=2 if len(lines[0]) == 1 else 1):
        if len(tok) != 22:
            raise CalibrationError(f"expected an image name and 21 numbers, found {len(tok)} "
                                   "fields", path=p, line=i)
        try:
            nums = np.array([float(x) for x in tok[1:]])
        except ValueError:
            raise CalibrationError("a field is not a number", path=p, line=i) from None
        image = p.parent / tok[0]
        if not image.is_file():
            raise CalibrationError(f"image {tok[0]} is missing", path=p, line=i)
        h, w = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE).shape
        r = nums[9:18].reshape(3, 3)
        cam = Camera(Path(tok[0]).stem, (w, h), nums[:9].reshape(3, 3), np.zeros(5),
                     cv2.Rodrigues(r)[0].ravel(), nums[18:21])
        out.append((cam, image))
    return out
