"""The motion files a vocabulary was derived from, and where each lies in their concatenation.

A collection of motions is derived as one long motion: the files one after another at one
frame rate, each file a contiguous span of frames. Every index a vocabulary holds (segment
bounds, frame behaviours) is a frame of that concatenation, so the tools that read a
vocabulary see one motion; what must not run across a file's end (segments, temporal
neighbours, transitions, windows) is told the spans. A vocabulary of one motion has no
spans recorded and is one file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from core.errors import DataError, FormatError

__all__ = ["SourceFile", "file_starts", "segment_files", "segment_breaks", "segment_limits",
           "frame_files", "check_within_files", "check_files"]


@dataclass(frozen=True)
class SourceFile:
    """One motion file of a collection."""

    name: str
    """The file's name (no folder), as given."""
    start: int
    """Its first frame in the concatenation."""
    n_frames: int
    """Its frames, at the collection's rate."""
    fps: float
    """Its own frame rate in [Hz] before any resampling to the collection's rate."""

    def __post_init__(self) -> None:
        if self.start < 0 or self.n_frames < 1:
            raise DataError(f"file {self.name!r}: start {self.start} and {self.n_frames} "
                            "frames; a file starts at frame 0 or later and has frames.")

    @property
    def stop(self) -> int:
        """One past its last frame in the concatenation."""
        return self.start + self.n_frames

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "start": self.start, "frames": self.n_frames,
                "fps": self.fps}

    @classmethod
    def from_dict(cls, d: Any) -> SourceFile:
        if not isinstance(d, dict):
            raise FormatError(f"a file of a collection must be an object; got {d!r}")
        return cls(str(d["name"]), int(d["start"]), int(d["frames"]), float(d["fps"]))


def check_files(files: Sequence[SourceFile], n_frames: int) -> tuple[SourceFile, ...]:
    """``files`` as a tuple after checking they tile frames 0..``n_frames`` in order."""
    out = tuple(files)
    at = 0
    for f in out:
        if f.start != at:
            raise DataError(f"file {f.name!r} starts at frame {f.start}; the files of a "
                            f"collection follow one another, so it must start at {at}.")
        at = f.stop
    if out and at != n_frames:
        raise DataError(f"the files of the collection cover {at} frames; the motion has "
                        f"{n_frames}.")
    return out


def file_starts(files: Sequence[SourceFile]) -> npt.NDArray[np.int64]:
    """(F,) int64 first frame of each file (``[0]`` for none: one motion)."""
    return np.array([f.start for f in files] or [0], dtype=np.int64)


def frame_files(starts: npt.ArrayLike, n_frames: int) -> npt.NDArray[np.int64]:
    """(T,) int64 file of every frame, given the (F,) files' first frames."""
    s = np.asarray(starts, dtype=np.int64)
    ret: npt.NDArray[np.int64] = np.searchsorted(s, np.arange(n_frames), side="right") - 1
    return ret


def segment_files(bounds: npt.ArrayLike, starts: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """(S,) int64 file of each segment of (S, 2) [start, stop) ``bounds``."""
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    s = np.asarray(starts, dtype=np.int64)
    ret: npt.NDArray[np.int64] = np.searchsorted(s, b[:, 0], side="right") - 1
    return ret


def segment_limits(bounds: npt.ArrayLike, starts: npt.ArrayLike, n_frames: int
                   ) -> npt.NDArray[np.int64]:
    """(S, 2) int64 [first, stop) frames of the file each segment lies in: how far a
    segment's ends may move (:func:`core.vocab.distance.shifted_cuts`)."""
    s = np.asarray(starts, dtype=np.int64)
    f = segment_files(bounds, s)
    return np.stack([s[f], np.r_[s[1:], n_frames][f]], axis=1)


def segment_breaks(bounds: npt.ArrayLike, starts: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """(S,) bool, True where segment i + 1 lies in another file than segment i (and for
    the last segment): the ``breaks`` of :meth:`core.manifold.StIsomap.fit` and of
    :func:`core.vocab.primitives.transition_matrix`."""
    f = segment_files(bounds, starts)
    out = np.ones(len(f), dtype=bool)
    out[:-1] = f[1:] != f[:-1]
    return out


def check_within_files(bounds: npt.ArrayLike, files: Sequence[SourceFile]) -> None:
    """Raise :class:`~core.errors.DataError` for the first segment that runs across the
    end of a file."""
    b = np.asarray(bounds, dtype=np.int64).reshape(-1, 2)
    if len(files) < 2:
        return
    starts = file_starts(files)
    first = segment_files(b, starts)
    last = np.searchsorted(starts, b[:, 1] - 1, side="right") - 1
    for s in np.flatnonzero(first != last)[:1]:
        a, z = files[int(first[s])], files[int(first[s]) + 1]
        raise DataError(f"segment {s} [{int(b[s, 0])}, {int(b[s, 1])}) runs from "
                        f"{a.name} into {z.name} (which starts at frame {z.start}); a "
                        "segment lies within one file: end it there or start it after.")
