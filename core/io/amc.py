"""Acclaim motion files (AMC): per frame, each bone's dof values, read against an ASF."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from core.errors import FormatError
from core.io._text import atomic_write_text, parse_floats, read_lines, short_list
from core.io.asf import AsfSkeleton, read_asf
from core.motion import Motion, is_translation

__all__ = ["read_amc", "find_asf", "write_amc"]

CMU_FPS = 120.0
"""The CMU database's capture rate; AMC files do not store one."""


def find_asf(amc_path: str | os.PathLike[str]) -> Path:
    """The one ``.asf`` beside an AMC file; a FormatError saying to pass ``--asf`` otherwise."""
    folder = Path(amc_path).parent
    found = sorted(folder.glob("*.asf")) + sorted(folder.glob("*.ASF"))
    found = sorted(set(found))
    if len(found) == 1:
        return found[0]
    if not found:
        raise FormatError(f"no .asf skeleton in {folder}; pass --asf SKELETON.asf",
                          path=amc_path)
    raise FormatError(f"{len(found)} .asf files in {folder} ({', '.join(p.name for p in found)});"
                      " pass --asf to choose one", path=amc_path)


def read_amc(path: str | os.PathLike[str], asf: str | os.PathLike[str] | AsfSkeleton | None
             = None, *, fps: float | None = None) -> Motion:
    """Read an AMC motion; angles become radians and translations metres.

    Args:
        path: the ``.amc`` file.
        asf: its skeleton, a path or an already read :class:`AsfSkeleton`; by default the one
            ``.asf`` in the same folder.
        fps: frame rate in [Hz]; AMC files carry none, CMU's are 120.
    """
    if not isinstance(asf, AsfSkeleton):
        asf = read_asf(find_asf(path) if asf is None else asf)
    sk = asf.skeleton
    channels = sk.channel_names()
    col = {c: i for i, c in enumerate(channels)}
    dofs = asf.dofs
    lines = read_lines(path)
    degrees = asf.degrees
    frames: list[np.ndarray] = []
    seen: set[str] = set()
    current: np.ndarray | None = None
    frame_line = 0

    def finish(lineno: int) -> None:
        missing = [b for b in dofs if dofs[b] and b not in seen]
        if missing:
            raise FormatError(f"frame {len(frames)} (starting line {frame_line}) lacks bones "
                              f"{missing}; the file may be truncated", path=path, line=lineno)

    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            word = line[1:].upper()
            if word == "DEGREES":
                degrees = True
            elif word == "RADIANS":
                degrees = False
            continue
        tokens = line.split()
        if len(tokens) == 1 and tokens[0].isascii() and tokens[0].isdigit():
            if current is not None:
                finish(lineno)
                frames.append(current)
            current = np.zeros(len(channels))
            seen = set()
            frame_line = lineno
            continue
        if current is None:
            raise FormatError(f"expected a frame number, found {tokens[0]!r}", path=path,
                              line=lineno)
        name, rest = tokens[0], tokens[1:]
        if name not in dofs:
            raise FormatError(f"unknown bone {name!r}; the skeleton {Path(asf.path).name} has "
                              f"{short_list(sorted(dofs), 40)}", path=path, line=lineno)
        want = dofs[name]
        if len(rest) != len(want):
            raise FormatError(f"bone {name!r} needs {len(want)} values ({' '.join(want)}), "
                              f"found {len(rest)}", path=path, line=lineno)
        vals = parse_floats(rest, path, lineno, f"bone {name!r}")
        for d, v in zip(want, vals, strict=True):
            current[col[f"{name}.{d}"]] = v
        seen.add(name)
    if current is None:
        raise FormatError("no frames found; expected a frame number line such as '1'",
                          path=path)
    finish(len(lines))
    frames.append(current)
    values = np.array(frames)
    trans = np.array([is_translation(c) for c in channels], dtype=bool)
    values[:, trans] *= asf.metres_per_unit
    if degrees:
        values[:, ~trans] = np.deg2rad(values[:, ~trans])
    return Motion(values, channels, CMU_FPS if fps is None else fps, sk)


def write_amc(motion: Motion, path: str | os.PathLike[str], asf: AsfSkeleton) -> None:
    """Write a motion over an ASF's channels as AMC, in the ASF's units and degrees."""
    lines = [":FULLY-SPECIFIED", ":DEGREES" if asf.degrees else ":RADIANS"]
    col = {c: i for i, c in enumerate(motion.channels)}
    for t in range(motion.n_frames):
        lines.append(str(t + 1))
        for bone, want in asf.dofs.items():
            if not want:
                continue
            out = []
            for d in want:
                i = col.get(f"{bone}.{d}")
                v = 0.0 if i is None else motion.values[t, i]
                v = v / asf.metres_per_unit if d.startswith("t") else \
                    (np.rad2deg(v) if asf.degrees else v)
                out.append(f"{v:.6f}")
            lines.append(f"{bone} {' '.join(out)}")
    atomic_write_text(path, "\n".join(lines) + "\n")
