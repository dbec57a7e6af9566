"""The capture use cases, ``capture`` and ``carve`` of a session, over their parameter
tables (:class:`core.params.CaptureParams`, :class:`core.params.CarveParams`): what the
command line, the capture jobs and the benches call alike."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from core.capture.carve import Carver, Volume
from core.capture.errors import EmptyVolumeError
from core.capture.pipeline import CaptureResult, session_bounds
from core.capture.pipeline import capture as _capture
from core.capture.session import CaptureSession
from core.errors import DataError
from core.parallel import Executor
from core.params import CaptureParams, CarveParams

__all__ = ["capture", "carve", "Carving", "write_session"]

Progress = Callable[[float, str], None]
"""Called with the fraction done (0..1) and what is happening."""


def capture(session: CaptureSession, params: CaptureParams | None = None, *,
            frames: Sequence[int] | None = None, progress: Progress | None = None,
            keep_intermediate: bool = False, executor: Executor | None = None
            ) -> CaptureResult:
    """Capture ``frames`` of ``session`` (all when None) with ``params`` (defaults when
    None): carving, skeleton curves, a common model, its joint angles
    (:func:`core.capture.pipeline.capture`). ``executor``: runs the frames there
    instead of ``params.jobs`` processes (a cluster's, :mod:`core.parallel`)."""
    p = params or CaptureParams()
    return _capture(session, frames=frames, resolution=p.resolution, jobs=p.jobs,
                    progress=progress, keep_intermediate=keep_intermediate, track=p.track,
                    smooth_s=p.smooth_s, refine=p.refine, executor=executor)


@dataclass(frozen=True, eq=False)
class Carving:
    """Carved volumes of a session's frames."""

    frames: tuple[int, ...]
    """Session frames carved, in order."""
    volumes: tuple[Volume | None, ...]
    """One per frame; None where nothing was left (the frame is in :attr:`empty`)."""
    empty: tuple[int, ...]
    """Frames whose silhouettes left no voxel."""
    bounds: npt.NDArray[np.float64]
    """(2, 3) capture volume in [m], world frame."""
    bounds_from_hull: bool
    """The bounds were found from the cameras' hull (neither given nor in session.toml)."""
    voxel_size: float
    """Edge of a fine voxel in [m]."""


def carve(session: CaptureSession, params: CarveParams | None = None, *,
          frames: Sequence[int] | None = None, bounds: npt.ArrayLike | None = None,
          progress: Progress | None = None) -> Carving:
    """Carve the visual hull of each of ``frames`` (all when None) of ``session``.

    Args:
        session: an opened session.
        params: resolution and tolerance (defaults when None).
        frames: session frames, in order.
        bounds: (2, 3) capture volume in [m]; default the session's (session.toml), else
            the volume every camera sees over ``frames``.
        progress: called after each frame.
    """
    p = params or CarveParams()
    todo = list(range(session.n_frames)) if frames is None else [int(f) for f in frames]
    from_hull = bounds is None and session.bounds is None
    if bounds is not None:
        box = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
    elif session.bounds is not None:
        box = np.asarray(session.bounds, dtype=np.float64)
    else:
        box = np.asarray(session_bounds(session, todo), dtype=np.float64)
    carver = Carver(session.cameras, box, resolution=p.resolution, tolerance=p.tolerance)
    report = progress or (lambda f, m: None)
    volumes: list[Volume | None] = []
    empty: list[int] = []
    for k, f in enumerate(todo):
        try:
            volumes.append(carver.carve(list(session.masks(f))))
        except EmptyVolumeError:
            volumes.append(None)
            empty.append(f)
        report((k + 1) / max(len(todo), 1), f"frame {f}")
    return Carving(tuple(todo), tuple(volumes), tuple(empty), box, from_hull,
                   float(carver.fine.voxel_size))


def write_session(session: CaptureSession, out: str | os.PathLike[str]) -> Path:
    """Write ``session`` (a Middlebury folder, say) as a session folder at ``out``: each
    camera's frames and masks as PNG, and ``calibration.toml``. Written beside ``out`` and
    renamed into place, so an interrupted write leaves no half session.

    Raises:
        DataError: ``out`` exists and is not empty.
    """
    import shutil

    import cv2

    from core.capture.cameras import write_calibration

    dest = Path(out)
    if dest.exists() and any(dest.iterdir()):
        raise DataError(f"{dest} exists and is not empty; choose a new folder.")
    tmp = dest.parent / f".{dest.name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for cam in session.cameras:
        (tmp / cam.name).mkdir()
        (tmp / f"{cam.name}_masks").mkdir()
    for f in range(session.n_frames):
        masks = session.masks(f)  # every camera's at once: computed once per frame
        for i, cam in enumerate(session.cameras):
            cv2.imwrite(str(tmp / cam.name / f"{f + 1:06d}.png"), session.image(i, f))
            cv2.imwrite(str(tmp / f"{cam.name}_masks" / f"{f + 1:06d}.png"),
                        masks[i].astype("uint8") * 255)
    write_calibration(session.cameras, tmp / "calibration.toml")
    if dest.exists():
        dest.rmdir()
    tmp.rename(dest)
    return dest
