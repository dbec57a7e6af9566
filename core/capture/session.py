"""Capture sessions on disk: a calibrated folder of cameras, or a Middlebury folder.

See ``docs/sessions.md`` for the layout.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from core.capture.cameras import Camera, read_calibration
from core.capture.errors import CaptureError
from core.capture.middlebury import find_par, read_par
from core.capture.silhouettes import (
    CameraCheck,
    Mog2Masks,
    check_silhouettes,
    plate_mask,
    threshold_mask,
)

__all__ = ["CaptureSession", "open_session"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")


def _images(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)


@dataclass
class _Source:
    """Where one camera's masks come from."""

    kind: str  # masks | frames | video | still
    paths: list[Path] = field(default_factory=list)
    background: npt.NDArray[np.uint8] | None = None
    video: Path | None = None
    frames: list[npt.NDArray[np.uint8]] | None = None


@dataclass
class CaptureSession:
    """An opened session: its cameras and a way to get each frame's masks."""

    root: Path
    cameras: list[Camera]
    fps: float
    n_frames: int
    bounds: npt.NDArray[np.float64] | None
    """(2, 3) capture volume from ``session.toml``, metres, or None."""
    kind: str
    _sources: list[_Source] = field(default_factory=list, repr=False)
    _mog: list[Mog2Masks] | None = field(default=None, repr=False)

    def image(self, camera: int, frame: int) -> npt.NDArray[np.uint8]:
        src = self._sources[camera]
        if src.kind == "video":
            if src.frames is None:
                src.frames = _read_video(src.video, self.cameras[camera])
            return src.frames[frame]
        path = src.paths[frame]
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise CaptureError(f"{path}: not a readable image.")
        return img

    def masks(self, frame: int) -> list[npt.NDArray[np.bool_]]:
        """One (H, W) bool silhouette per camera for ``frame``."""
        if not 0 <= frame < self.n_frames:
            raise CaptureError(f"frame {frame} is outside the session (0 to {self.n_frames - 1}).")
        out = []
        for i, (cam, src) in enumerate(zip(self.cameras, self._sources, strict=True)):
            if src.kind == "masks":
                m = cv2.imread(str(src.paths[frame]), cv2.IMREAD_GRAYSCALE)
                if m is None:
                    raise CaptureError(f"{src.paths[frame]}: not a readable image.")
                m = m > 127
            elif src.kind == "still":
                m = threshold_mask(self.image(i, frame))
            elif src.background is not None:
                m = plate_mask(self.image(i, frame), src.background)
            else:
                if self._mog is None:
                    self._mog = [Mog2Masks() for _ in self.cameras]
                m = self._mog[i](self.image(i, frame))
            if m.shape != (cam.size[1], cam.size[0]):
                raise CaptureError(f"camera {cam.name!r} frame {frame}: {m.shape[1]}x"
                                   f"{m.shape[0]} pixels, the calibration says "
                                   f"{cam.size[0]}x{cam.size[1]}.")
            out.append(m)
        return out

    def subset(self, cameras: Sequence[int]) -> CaptureSession:
        """The same session seen by some of its cameras (indices, in the order given)."""
        keep = [int(i) for i in cameras]
        return dataclasses.replace(self, cameras=[self.cameras[i] for i in keep],
                                   _sources=[self._sources[i] for i in keep], _mog=None)

    def check_silhouettes(self, frames: list[int] | None = None, n: int = 7
                          ) -> list[CameraCheck]:
        """Per camera, whether its silhouettes are plausible (:func:`check_silhouettes`).

        Args:
            frames: session frames to check; ``n`` spread over the session when None.
            n: how many frames to check when ``frames`` is None.

        Returns:
            One :class:`CameraCheck` per camera; ``ok`` False with a ``reason`` for a camera
            to drop or to tolerate when carving.
        """
        if frames is None:
            frames = sorted({int(round(x)) for x in np.linspace(0, self.n_frames - 1,
                                                                 min(n, self.n_frames))})
        masks = [self.masks(f) for f in frames]
        centre = None if self.bounds is None else self.bounds.mean(axis=0)
        return check_silhouettes(masks, self.cameras, centre)


def _read_video(path: Path, cam: Camera) -> list[npt.NDArray[np.uint8]]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    if not frames:
        raise CaptureError(f"{path}: no frames could be read (codec?).")
    return frames


def _video_length(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    return n


def open_session(path: str | os.PathLike[str]) -> CaptureSession:
    """Open a session folder (``calibration.toml``) or a Middlebury folder (``*_par.txt``)."""
    root = Path(path)
    if not root.is_dir():
        raise CaptureError(f"{root}: not a folder; a session is a folder with "
                           "calibration.toml (or a Middlebury *_par.txt).")
    if not (root / "calibration.toml").is_file():
        if list(root.glob("*_par.txt")):
            return _open_middlebury(root)
        raise CaptureError(f"{root}: no calibration.toml (nor a Middlebury *_par.txt).")
    cams = read_calibration(root / "calibration.toml")
    meta = {}
    if (root / "session.toml").is_file():
        try:
            meta = tomllib.loads((root / "session.toml").read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as e:
            raise CaptureError(f"{root / 'session.toml'}: not valid TOML ({e})") from None
    sources, counts = [], []
    for c in cams:
        masks = root / f"{c.name}_masks"
        frames = root / c.name
        bg_path = root / f"{c.name}_background.png"
        videos = [root / f"{c.name}{s}" for s in VIDEO_SUFFIXES
                  if (root / f"{c.name}{s}").is_file()]
        background = cv2.imread(str(bg_path), cv2.IMREAD_COLOR) if bg_path.is_file() else None
        if masks.is_dir() and _images(masks):
            src = _Source("masks", _images(masks))
            counts.append(len(src.paths))
        elif frames.is_dir() and _images(frames):
            src = _Source("frames", _images(frames), background)
            counts.append(len(src.paths))
        elif videos:
            src = _Source("video", background=background, video=videos[0])
            counts.append(_video_length(videos[0]))
        else:
            raise CaptureError(f"camera {c.name!r} has no frames: expected {c.name}_masks/, "
                               f"{c.name}/000001.png or {c.name}.mp4 in {root}.")
        sources.append(src)
    if len(set(counts)) != 1:
        detail = ", ".join(f"{c.name}: {n}" for c, n in zip(cams, counts, strict=True))
        raise CaptureError(f"cameras have different numbers of frames ({detail}).")
    bounds = None
    if "bounds" in meta:
        bounds = np.asarray(meta["bounds"], dtype=np.float64)
        if bounds.shape != (2, 3):
            raise CaptureError("session.toml: bounds must be [[xmin, ymin, zmin], [xmax, ymax, "
                               f"zmax]]; got shape {bounds.shape}.")
    return CaptureSession(root, cams, float(meta.get("fps", 30.0)), counts[0], bounds, "folder",
                          sources)


def _open_middlebury(root: Path) -> CaptureSession:
    par = find_par(root)
    pairs = read_par(par)
    good_file = sorted(root.glob("*_good_silhouette_images.txt"))
    if good_file:
        good = {ln.strip() for ln in good_file[0].read_text().splitlines()
                if ln.strip().lower().endswith(IMAGE_SUFFIXES)}
        pairs = [(c, p) for c, p in pairs if p.name in good]
    cams = [c for c, _ in pairs]
    sources = [_Source("still", [p]) for _, p in pairs]
    return CaptureSession(root, cams, 1.0, 1, None, "middlebury", sources)
