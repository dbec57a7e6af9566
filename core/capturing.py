"""The capture use cases, ``capture`` and ``carve`` of a session, over their parameter
tables (:class:`core.params.CaptureParams`, :class:`core.params.CarveParams`): what the
command line, the capture jobs and the benches call alike."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from core.capture.carve import Carver, Volume
from core.capture.errors import EmptyVolumeError
from core.capture.pipeline import CaptureResult, session_bounds
from core.capture.pipeline import capture as _capture
from core.capture.session import CaptureSession
from core.params import CaptureParams, CarveParams

__all__ = ["capture", "carve", "Carving"]

Progress = Callable[[float, str], None]
"""Called with the fraction done (0..1) and what is happening."""


def capture(session: CaptureSession, params: CaptureParams | None = None, *,
            frames: Sequence[int] | None = None, progress: Progress | None = None,
            keep_intermediate: bool = False) -> CaptureResult:
    """Capture ``frames`` of ``session`` (all when None) with ``params`` (defaults when
    None): carving, skeleton curves, a common model, its joint angles
    (:func:`core.capture.pipeline.capture`)."""
    p = params or CaptureParams()
    return _capture(session, frames=frames, resolution=p.resolution, jobs=p.jobs,
                    progress=progress, keep_intermediate=keep_intermediate, track=p.track,
                    smooth_s=p.smooth_s)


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
