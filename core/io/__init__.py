"""Motion files: one loader and one saver, the format chosen by the file's extension."""

from __future__ import annotations

import os
from pathlib import Path

from core.errors import CoreError, FormatError
from core.io._text import atomic_write_bytes as atomic_write_bytes
from core.io._text import atomic_write_text as atomic_write_text
from core.io._text import is_file, one_line
from core.io.amc import find_asf as find_asf
from core.io.amc import read_amc as read_amc
from core.io.amc import write_amc as write_amc
from core.io.asf import AsfSkeleton as AsfSkeleton
from core.io.asf import read_asf as read_asf
from core.io.bvh import UNITS as UNITS
from core.io.bvh import bvh_units as bvh_units
from core.io.bvh import read_bvh as read_bvh
from core.io.bvh import write_bvh as write_bvh
from core.io.csv import read_csv as read_csv
from core.io.csv import write_csv as write_csv
from core.io.npz import read_npz as read_npz
from core.io.npz import write_npz as write_npz
from core.motion import Motion
from core.rigs import RIGS, with_standard_skeleton

__all__ = ["load_motion", "save_motion", "MOTION_SUFFIXES", "AsfSkeleton", "UNITS",
           "find_asf", "read_amc", "write_amc", "read_asf", "read_bvh", "write_bvh",
           "bvh_units", "read_csv", "write_csv", "read_npz", "write_npz",
           "atomic_write_text", "atomic_write_bytes"]

MOTION_SUFFIXES = (".amc", ".bvh", ".csv", ".npz")
"""Extensions :func:`load_motion` reads."""
SAVE_SUFFIXES = (".bvh", ".csv", ".npz")


def _suffix(path: str | os.PathLike[str], allowed: tuple[str, ...]) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in allowed:
        raise FormatError(f"unknown motion format {suffix or '(no extension)'!r}; expected one "
                          f"of {' '.join(allowed)}", path=path)
    return suffix


def load_motion(path: str | os.PathLike[str], *, asf: str | os.PathLike[str] | None = None,
                fps: float | None = None, radians: bool = False,
                units: str = "auto", rig: str = "auto") -> Motion:
    """Read any motion file p2v knows.

    Args:
        path: ``.amc`` (with ``asf``, by default the one ``.asf`` beside it), ``.bvh``,
            ``.csv`` or ``.npz``.
        asf: the ASF skeleton of an AMC file.
        fps: frame rate in [Hz] of formats that carry none (AMC: 120, CSV: 120); for the
            others it overrides the file's.
        radians: CSV angles are in radians, not degrees.
        units: BVH length unit (``auto``, ``m``, ``cm``, ``mm``, ``in``).
        rig: the standard skeleton (:mod:`core.rigs`) given to a CSV or NPZ motion that has
            none: ``auto`` for the rig its joint names follow (none when no rig matches), a
            rig of :data:`core.rigs.RIGS` (an error when the names do not follow it), or
            ``none`` to keep such motions without a skeleton.
    """
    suffix = _suffix(path, MOTION_SUFFIXES)
    if rig not in ("auto", "none", *RIGS):
        raise FormatError(f"unknown rig {rig!r}; expected auto, none or one of "
                          f"{' '.join(RIGS)}", path=path)
    if not is_file(path):
        raise FormatError("file not found", path=path)
    if suffix == ".amc":
        motion = read_amc(path, asf, fps=fps)
    elif suffix == ".bvh":
        motion = read_bvh(path, units=units)
    elif suffix == ".csv":
        motion = read_csv(path, fps=fps, radians=radians)
    else:
        motion = read_npz(path)
    if fps is not None and suffix in (".bvh", ".npz") and fps != motion.fps:
        motion = Motion(motion.values, motion.channels, fps, motion.skeleton)
    if suffix in (".csv", ".npz") and motion.skeleton is None and rig != "none":
        try:
            motion = with_standard_skeleton(motion, rig=rig)
        except CoreError as e:  # a named rig the channels do not follow, said about the file
            raise FormatError(one_line(e, 500), path=path) from None
    return motion


def save_motion(motion: Motion, path: str | os.PathLike[str], *, units: str = "m",
                radians: bool = False) -> None:
    """Write a motion as ``.bvh`` (lengths in ``units``), ``.csv`` or ``.npz``."""
    suffix = _suffix(path, SAVE_SUFFIXES)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".bvh":
        write_bvh(motion, path, units=units)
    elif suffix == ".csv":
        write_csv(motion, path, radians=radians)
    else:
        write_npz(motion, path)
