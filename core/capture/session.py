"""Capture sessions on disk: a calibrated folder of cameras, or a Middlebury folder.

See ``docs/sessions.md`` for the layout.
"""

from __future__ import annotations

import dataclasses
import os
import reprlib
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import cv2
import numpy as np
import numpy.typing as npt

from core.capture._files import (
    SessionFolder,
    check_video,
    check_video_size,
    plain_name,
    read_image,
    read_text,
)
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


def _images(folder: SessionFolder, sub: Path) -> list[Path]:
    """The images in the folder ``sub`` (resolved, inside ``folder``), each resolved; a
    link among them leading out of the session is refused."""
    try:
        names = sorted(p.name for p in sub.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    except OSError as e:
        raise CaptureError(f"{folder.shown(sub)}/: cannot be listed "
                           f"({e.strerror or type(e).__name__}).") from None
    rel = sub.relative_to(folder.real)
    return [folder.path(n, CaptureError, what="image", under=rel) for n in names]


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
    _folder: SessionFolder | None = field(default=None, repr=False)

    def image(self, camera: int, frame: int) -> npt.NDArray[np.uint8]:
        """(H, W, 3) uint8 BGR frame ``frame`` of camera ``camera`` (an index)."""
        if not 0 <= frame < self.n_frames:
            raise CaptureError(f"frame {frame} is outside the session (0 to {self.n_frames - 1}).")
        src = self._sources[camera]
        if src.kind == "video":
            assert src.video is not None
            shown = self._shown(src.video)
            if src.frames is None:
                src.frames = _read_video(src.video, shown, self.n_frames)
            if frame >= len(src.frames):
                raise CaptureError(f"{shown}: only {len(src.frames)} frames could be read, its "
                                   f"header says {self.n_frames}; re-encode the video.")
            return src.frames[frame]
        path = src.paths[frame]
        return read_image(path, cv2.IMREAD_COLOR, self._shown(path), CaptureError)

    def masks(self, frame: int) -> list[npt.NDArray[np.bool_]]:
        """One (H, W) bool silhouette per camera for ``frame``."""
        if not 0 <= frame < self.n_frames:
            raise CaptureError(f"frame {frame} is outside the session (0 to {self.n_frames - 1}).")
        out: list[npt.NDArray[np.bool_]] = []
        for i, (cam, src) in enumerate(zip(self.cameras, self._sources, strict=True)):
            m: npt.NDArray[np.uint8] | npt.NDArray[np.bool_]
            if src.kind == "masks":
                path = src.paths[frame]
                m = read_image(path, cv2.IMREAD_GRAYSCALE, self._shown(path), CaptureError)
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

    def _shown(self, path: Path) -> str:
        """``path`` relative to the session folder, for messages."""
        if self._folder is None:
            self._folder = SessionFolder.of(self.root)
        return self._folder.shown(path)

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


MAX_VIDEO_BYTES = 4 * 2**30
"""Most memory one camera's decoded video frames may take [bytes]."""


def _read_video(path: Path, shown: str, limit: int) -> list[npt.NDArray[np.uint8]]:
    """The first ``limit`` (H, W, 3) uint8 BGR frames of a video (FFmpeg only: OpenCV's
    other back-ends read image sequences and devices under a file's name)."""
    check_video(path, shown, CaptureError)
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        check_video_size(cap, shown, CaptureError)
        # The decoded frames stay in memory for the whole capture: bound them up front.
        size = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) * int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if size * 3 * limit > MAX_VIDEO_BYTES:
            raise CaptureError(f"{shown}: {limit} frames of {size} pixels decode to "
                               f"{size * 3 * limit / 2**30:.1f} GiB, more than the "
                               f"{MAX_VIDEO_BYTES / 2**30:.0f} GiB a camera's video may take; "
                               "capture fewer frames (frames in session.toml) or give the "
                               "frames as images.")
        frames: list[npt.NDArray[np.uint8]] = []
        while len(frames) < limit:
            ok, img = cap.read()
            if not ok:
                break
            frames.append(cast(npt.NDArray[np.uint8], img))  # BGR uint8
    finally:
        cap.release()
    if not frames:
        raise CaptureError(f"{shown}: no frames could be read (codec?).")
    return frames


def _video_length(path: Path, shown: str) -> int:
    """The frame count a video's header gives, once its container and size are checked."""
    check_video(path, shown, CaptureError)
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        if not cap.isOpened():
            raise CaptureError(f"{shown}: cannot be opened (corrupt, or a codec FFmpeg does "
                               "not have); give the frames as images.")
        check_video_size(cap, shown, CaptureError)
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    if n <= 0:
        raise CaptureError(f"{shown}: its header gives no frame count; re-encode it, or give "
                           "the frames as images.")
    return n


def _read_meta(folder: SessionFolder) -> tuple[float, npt.NDArray[np.float64] | None]:
    """The frame rate [Hz] and the (2, 3) capture volume [m] (or None) of ``session.toml``."""
    path = folder.path("session.toml", CaptureError)
    if not path.is_file():
        return 30.0, None
    try:
        meta = tomllib.loads(read_text(path, "session.toml", CaptureError))
    except tomllib.TOMLDecodeError as e:
        raise CaptureError(f"session.toml: not valid TOML ({e}).") from None
    fps = meta.get("fps", 30.0)
    # bool is an int to Python; "fps = true" is a mistake, not 1 Hz.
    if isinstance(fps, bool) or not isinstance(fps, int | float) or \
            not (np.isfinite(fps) and fps > 0):
        raise CaptureError(f"session.toml: fps must be a positive number of frames per "
                           f"second; got {reprlib.repr(fps)}.")
    if "bounds" not in meta:
        return float(fps), None
    expected = "bounds must be [[xmin, ymin, zmin], [xmax, ymax, zmax]] in metres"
    try:
        bounds = np.asarray(meta["bounds"], dtype=np.float64)
    except (TypeError, ValueError):
        raise CaptureError(f"session.toml: {expected}; got "
                           f"{reprlib.repr(meta['bounds'])}.") from None
    if bounds.shape != (2, 3):
        raise CaptureError(f"session.toml: {expected}; got shape {bounds.shape}.")
    if not np.all(np.isfinite(bounds)) or not np.all(bounds[0] < bounds[1]):
        raise CaptureError(f"session.toml: {expected}, finite, each min below its max; got "
                           f"{bounds.tolist()}.")
    return float(fps), bounds


def open_session(path: str | os.PathLike[str]) -> CaptureSession:
    """Open a session folder (``calibration.toml``) or a Middlebury folder (``*_par.txt``).

    Every file the session names (camera folders, videos, plates, par entries) must lie in
    the folder, links resolved; messages name files relative to it.

    Raises:
        CoreError: a :class:`~core.capture.errors.CaptureError` or a
            :class:`~core.capture.errors.CalibrationError` with a one-line message: the
            folder is not a session, a file is missing, outside the folder, unreadable or
            too large (``core.capture._files.MAX_PIXELS``), or the cameras disagree.
    """
    root = Path(path)
    name = root.name or os.fspath(root)
    if not root.is_dir():
        raise CaptureError(f"{name}: not a folder; a session is a folder with "
                           "calibration.toml (or a Middlebury *_par.txt).")
    folder = SessionFolder.of(root)
    calibration = folder.path("calibration.toml", CaptureError)
    if not calibration.is_file():
        if list(root.glob("*_par.txt")):
            return _open_middlebury(folder)
        raise CaptureError(f"{name}: no calibration.toml (nor a Middlebury *_par.txt).")
    cams = read_calibration(calibration, shown="calibration.toml")
    for i, c in enumerate(cams):
        # A camera's name becomes file names: checked by its spelling (never echoed, it may
        # be a server path) before any file is looked for.
        if not plain_name(c.name):
            raise CaptureError(f"calibration.toml: the name of camera {i + 1} (in file order) "
                               "is a path, not a plain name; its files are <name>/, "
                               "<name>_masks/ and <name>.mp4 in the session folder, so name "
                               "it like 'cam1' (no '/', '\\', ':' or '..').")
    fps, bounds = _read_meta(folder)
    sources, counts = [], []
    for c in cams:
        masks = folder.path(f"{c.name}_masks", CaptureError, what="camera folder")
        frames = folder.path(c.name, CaptureError, what="camera folder")
        bg_path = folder.path(f"{c.name}_background.png", CaptureError, what="image")
        videos = [v for v in (folder.path(f"{c.name}{s}", CaptureError, what="video")
                              for s in VIDEO_SUFFIXES) if v.is_file()]
        background = read_image(bg_path, cv2.IMREAD_COLOR, folder.shown(bg_path),
                                CaptureError) if bg_path.is_file() else None
        mask_images = _images(folder, masks) if masks.is_dir() else []
        frame_images = _images(folder, frames) if frames.is_dir() and not mask_images else []
        if mask_images:
            src = _Source("masks", mask_images)
            counts.append(len(src.paths))
        elif frame_images:
            src = _Source("frames", frame_images, background)
            counts.append(len(src.paths))
        elif videos:
            src = _Source("video", background=background, video=videos[0])
            counts.append(_video_length(videos[0], folder.shown(videos[0])))
        else:
            raise CaptureError(f"camera {c.name!r} has no frames: expected {c.name}_masks/, "
                               f"{c.name}/000001.png or {c.name}.mp4 in the session folder.")
        sources.append(src)
    if len(set(counts)) != 1:
        detail = ", ".join(f"{c.name}: {n}" for c, n in zip(cams, counts, strict=True))
        raise CaptureError(f"cameras have different numbers of frames ({detail}).")
    return CaptureSession(root, cams, fps, counts[0], bounds, "folder", sources,
                          _folder=folder)


def _open_middlebury(folder: SessionFolder) -> CaptureSession:
    par = find_par(folder.root)
    pairs = read_par(par, root=folder.root)
    good_file = sorted(folder.root.glob("*_good_silhouette_images.txt"))
    if good_file:
        path = folder.path(good_file[0].name, CaptureError)
        text = read_text(path, folder.shown(path), CaptureError)
        good = {ln.strip() for ln in text.splitlines()
                if ln.strip().lower().endswith(IMAGE_SUFFIXES)}
        pairs = [(c, p) for c, p in pairs if p.name in good]
    if not pairs:
        raise CaptureError(f"{folder.shown(par)}: no image is listed (or none is in the "
                           "*_good_silhouette_images.txt list).")
    cams = [c for c, _ in pairs]
    sources = [_Source("still", [p]) for _, p in pairs]
    return CaptureSession(folder.root, cams, 1.0, 1, None, "middlebury", sources,
                          _folder=folder)
