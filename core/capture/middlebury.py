"""The Middlebury multi-view layout: ``*_par.txt`` (K, R, t per image) beside the images."""

from __future__ import annotations

import os
from pathlib import Path
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from core.capture._files import SessionFolder, image_size, read_text
from core.capture.cameras import Camera
from core.capture.errors import CalibrationError

__all__ = ["read_par", "find_par"]

_ROTATION_TOL = 1e-3
"""How far R R^T may be from the identity [max abs entry]: the data sets print R to 6 or
more decimals (the dino's is within 2e-6); a matrix farther off is not a rotation."""


def find_par(folder: str | os.PathLike[str]) -> Path:
    """The one ``*_par.txt`` in a folder."""
    found = sorted(Path(folder).glob("*_par.txt"))
    if len(found) != 1:
        names = [p.name for p in found]
        raise CalibrationError(f"expected one *_par.txt in the session folder, found "
                               f"{len(found)}: {names}")
    return found[0]


def read_par(path: str | os.PathLike[str], *, root: str | os.PathLike[str] | None = None
             ) -> list[tuple[Camera, Path]]:
    """Cameras and their image paths. Line format: ``name k11..k33 r11..r33 t1 t2 t3``,
    projection ``K [R t]``; the first line is the image count.

    Args:
        path: the ``*_par.txt``.
        root: the session folder every image must lie in (its entries are relative to the
            par file's folder, without ``..``; links may not lead out of ``root``);
            messages name files relative to it. The par file's folder by default.

    Returns:
        Per image line, its camera (named after the image, sized by the image's header) and
        the image's path (inside ``root``).

    Raises:
        CalibrationError: the file is missing or malformed, a value is not finite, R is not
            a rotation, or an image is outside ``root``, missing, unreadable or too large
            (the same class whether an outside path exists or not).
    """
    p = Path(path)
    folder = SessionFolder.of(p.parent if root is None else root)
    shown = folder.shown(p)
    # Outside first: a link out gets the same answer whether its target exists or not.
    parent = Path(os.path.realpath(p.parent))
    if not (Path(os.path.realpath(p)).is_relative_to(folder.real)
            and parent.is_relative_to(folder.real)):
        raise CalibrationError("outside the session folder (a link?); put the file itself "
                               "in the folder", path=shown)
    if not p.is_file():
        raise CalibrationError("file not found", path=shown)
    # Entries are relative to the par file's folder, which may be below the session's.
    base = parent.relative_to(folder.real)
    lines = [ln.split() for ln in read_text(p, shown, CalibrationError).splitlines()
             if ln.strip()]
    if not lines:
        raise CalibrationError("empty parameter file", path=shown)
    body = lines[1:] if len(lines[0]) == 1 else lines
    out = []
    for i, tok in enumerate(body, start=2 if len(lines[0]) == 1 else 1):
        if len(tok) != 22:
            raise CalibrationError(f"expected an image name and 21 numbers, found {len(tok)} "
                                   "fields", path=shown, line=i)
        try:
            nums = np.array([float(x) for x in tok[1:]])
        except ValueError:
            raise CalibrationError("a field is not a number", path=shown, line=i) from None
        if not np.all(np.isfinite(nums)):
            raise CalibrationError("a value is not finite (inf or nan); K, R and t must be "
                                   "numbers", path=shown, line=i)
        # The entry is checked by its spelling before the file system is asked, so an
        # outside path gets the same answer whether it exists or not.
        image = folder.path(tok[0], CalibrationError, what="image", under=base,
                            named_in=shown, line=i)
        if not image.is_file():
            raise CalibrationError(f"image {tok[0]} is missing", path=shown, line=i)
        w, h = image_size(image, folder.shown(image), CalibrationError)
        r = nums[9:18].reshape(3, 3)
        off = float(np.abs(r @ r.T - np.eye(3)).max())
        if off > _ROTATION_TOL or np.linalg.det(r) <= 0:
            raise CalibrationError(f"R is not a rotation (R R^T is {off:.2g} from the "
                                   "identity, det R must be +1)", path=shown, line=i)
        try:
            cam = Camera(Path(tok[0]).stem, (w, h), nums[:9].reshape(3, 3), np.zeros(5),
                         cast(npt.NDArray[np.float64], cv2.Rodrigues(r)[0]).ravel(), nums[18:21])
        except CalibrationError as e:
            raise CalibrationError(e.message, path=shown, line=i) from None
        # The path as the par file spells it (its name matches the good-images lists).
        out.append((cam, p.parent / tok[0]))
    return out
