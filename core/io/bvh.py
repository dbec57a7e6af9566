"""Biovision hierarchy files (BVH): read and write, round trip exact to 1e-6."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from core.errors import DataError, FormatError
from core.io._text import atomic_write_text, one_line, parse_count, parse_floats, read_lines
from core.motion import Motion, is_translation
from core.skeleton import Skeleton

__all__ = ["read_bvh", "write_bvh", "UNITS", "bvh_units"]

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
"""Metres per file unit for the ``units`` argument."""

_TO_DOF = {"xposition": "tx", "yposition": "ty", "zposition": "tz",
           "xrotation": "rx", "yrotation": "ry", "zrotation": "rz"}
_FROM_DOF = {"tx": "Xposition", "ty": "Yposition", "tz": "Zposition",
             "rx": "Xrotation", "ry": "Yrotation", "rz": "Zrotation"}


class _Tokens:
    """Whitespace tokens with their line numbers, for error messages, split on demand.

    Lines are split a chunk (~64 KB) at a time as the reader asks for tokens, so the MOTION
    rows after the hierarchy are not tokenised here too; the caller reads them from the
    lines.
    """

    _CHUNK = 1 << 16  # characters split per refill

    def __init__(self, lines: list[str], path: str) -> None:
        self.lines = lines
        self.path = path
        self.items: list[str] = []
        self.where: list[int] = []  # 1-based line of each token
        self.row = 0  # index of the next line to split
        self.pos = 0

    def _fill(self) -> bool:
        if self.row >= len(self.lines):
            return False
        size = 0
        while self.row < len(self.lines) and size < self._CHUNK:
            line = self.lines[self.row]
            self.row += 1
            size += len(line) + 1
            toks = line.replace("{", " { ").replace("}", " } ").split()
            self.items.extend(toks)
            self.where.extend([self.row] * len(toks))
        return True

    def next(self, what: str) -> tuple[str, int]:
        while self.pos >= len(self.items):
            if not self._fill():
                last = self.where[-1] if self.where else 1
                raise FormatError(f"file ends early; expected {what}", path=self.path,
                                  line=last)
        pos = self.pos
        self.pos += 1
        return self.items[pos], self.where[pos]

    @property
    def line(self) -> int:
        """Line of the last token handed out."""
        return self.where[self.pos - 1] if self.pos else 1

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok.upper() != word.upper():
            raise FormatError(f"expected {word!r}, found {tok!r}", path=self.path, line=line)
        return line

    def floats(self, n: int, what: str, *, finite: bool = False) -> list[float]:
        out = []
        for _ in range(n):
            tok, line = self.next(what)
            out.extend(parse_floats([tok], self.path, line, what, finite=finite))
        return out


def _guess_units(offsets: npt.NDArray[np.float64], parents: list[int]) -> str:
    # Rest-pose extent in file units: a person is ~1.7 in metres, ~170 in cm, ~1700 in mm.
    pos = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        pos[j] = offsets[j] + (pos[p] if p >= 0 else 0.0)
    extent = float(np.max(pos.max(axis=0) - pos.min(axis=0))) if len(pos) else 0.0
    if extent <= 5.0:
        return "m"
    return "cm" if extent <= 500.0 else "mm"


def bvh_units(path: str | os.PathLike[str]) -> str:
    """The length unit ``read_bvh(units="auto")`` picks for a file."""
    ret: str = _parse(path)[-1]
    return ret


_MAX_CHANNELS = len(_TO_DOF)
"""A joint has each of the six channels at most once."""


@dataclass
class _Open:
    """A joint whose ``{`` has been read and whose ``}`` has not."""

    idx: int
    name: str
    is_end: bool
    chans: tuple[str, ...] = ()


def _parse(path: str | os.PathLike[str]) -> tuple[Any, ...]:
    p = os.fspath(path)
    lines = read_lines(p)
    tk = _Tokens(lines, p)
    tk.expect("HIERARCHY")
    names: list[str] = []
    taken: set[str] = set()  # the names so far, for O(1) duplicate checks
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    orders: list[str] = []
    file_channels: list[str] = []  # Motion channel per value column, in file order
    recorded: set[int] = set()

    def channels_so_far(j: _Open) -> None:
        # A joint's channels come before its children's in the MOTION columns.
        if j.idx in recorded:
            return
        recorded.add(j.idx)
        while len(channels) <= j.idx:
            channels.append(())
            orders.append("")
        channels[j.idx] = j.chans
        orders[j.idx] = "".join(c[1].upper() for c in j.chans if c.startswith("r"))
        file_channels.extend(f"{names[j.idx]}.{c}" for c in j.chans)

    def open_joint(parent: int, name: str, is_end: bool) -> _Open:
        idx = len(names)
        while name in taken:  # a repeated name (or a clash with a renamed one) gets the index
            name = f"{name}_{idx}"
        names.append(name)
        taken.add(name)
        parents.append(parent)
        tk.expect("{")
        tk.expect("OFFSET")
        offsets.append(tk.floats(3, f"OFFSET of {name!r}", finite=True))
        return _Open(idx, name, is_end)

    tok, line = tk.next("ROOT")
    if tok.upper() != "ROOT":
        raise FormatError(f"expected 'ROOT', found {tok!r}", path=p, line=line)
    root, _ = tk.next("the root's name")
    # The hierarchy is walked with an explicit stack, not recursion: a chain thousands of
    # joints deep is as readable as a wide tree.
    stack = [open_joint(-1, root, False)]
    while stack:
        top = stack[-1]
        name = top.name
        tok, line = tk.next(f"CHANNELS, JOINT, End Site or '}}' in {name!r}")
        up = tok.upper()
        if up == "CHANNELS" and not top.is_end:
            n_tok, n_line = tk.next("a channel count")
            n = parse_count(n_tok, p, n_line, "a channel count", _MAX_CHANNELS,
                            f"the {_MAX_CHANNELS} a joint can have")
            got = []
            for _ in range(n):
                c, c_line = tk.next("a channel name")
                if c.lower() not in _TO_DOF:
                    raise FormatError(f"unknown channel {c!r}; expected one of "
                                      f"{sorted(_FROM_DOF.values())}", path=p, line=c_line)
                got.append(_TO_DOF[c.lower()])
            if len(set(got)) != len(got):
                raise FormatError(f"repeated channel in {name!r}", path=p, line=line)
            top.chans = tuple(got)
        elif up == "JOINT" and not top.is_end:
            child, _ = tk.next("a joint name")
            channels_so_far(top)
            stack.append(open_joint(top.idx, child, False))
        elif up == "END" and not top.is_end:
            tk.expect("Site")
            channels_so_far(top)
            stack.append(open_joint(top.idx, f"{name}_end", True))
        elif up == "}":
            channels_so_far(top)
            stack.pop()
        else:
            raise FormatError(f"unexpected {tok!r} in joint {name!r}", path=p, line=line)

    tk.expect("MOTION")
    tk.expect("Frames:")
    n_tok, n_line = tk.next("the frame count")
    # A frame takes a line, so a count over the file's lines is a lie to refuse before use.
    n_frames = parse_count(n_tok, p, n_line, "the frame count", len(lines),
                           f"a file of {len(lines)} lines can hold")
    if n_frames == 0:
        raise FormatError("the file holds no frames (Frames: 0); a motion needs at least one",
                          path=p, line=n_line)
    tk.expect("Frame")
    tk.expect("Time:")
    dt = tk.floats(1, "Frame Time")[0]
    # 1 / dt must be a positive finite rate too: 5e-324 is positive but its inverse is not.
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(1.0 / dt)):
        raise FormatError(f"Frame Time must be a positive number of seconds, found {dt}",
                          path=p, line=tk.line)
    start_line = tk.line + 1  # the rows start on the line after Frame Time's
    width = len(file_channels)
    rows: list[list[float]] = []
    for lineno in range(start_line, len(lines) + 1):
        toks = lines[lineno - 1].split()
        if not toks:
            continue
        if len(toks) != width:
            raise FormatError(f"frame {len(rows)} has {len(toks)} values; the hierarchy has "
                              f"{width} channels", path=p, line=lineno)
        rows.append(parse_floats(toks, p, lineno, f"frame {len(rows)}"))
    if len(rows) != n_frames:
        raise FormatError(f"header says {n_frames} frames but {len(rows)} follow; the file may "
                          "be truncated", path=p, line=len(lines))
    off = np.array(offsets, dtype=float)
    values = np.array(rows, dtype=float).reshape(n_frames, width)
    return names, parents, off, channels, orders, file_channels, values, 1.0 / dt, \
        _guess_units(off, parents)


def read_bvh(path: str | os.PathLike[str], *, units: str = "auto") -> Motion:
    """Read a BVH file; angles become radians, lengths metres.

    Args:
        path: the ``.bvh`` file.
        units: the file's length unit, one of ``m cm mm in``; ``auto`` guesses from the rest
            pose's size (a person is about 1.7 m: under 5 units means metres, under 500 cm,
            else mm).
    """
    names, parents, off, chans, orders, file_channels, values, fps, guess = _parse(path)
    unit = guess if units == "auto" else units
    if unit not in UNITS:
        raise FormatError(f"unknown units {units!r}; expected auto or one of {sorted(UNITS)}",
                          path=path)
    scale = UNITS[unit]
    trans = np.array([is_translation(c) for c in file_channels], dtype=bool)
    values[:, trans] *= scale
    values[:, ~trans] = np.deg2rad(values[:, ~trans])
    if abs(fps - round(fps)) < 1e-4 * fps:
        fps = float(round(fps))  # Frame Time is printed rounded: 0.0333333 means 30 Hz
    try:
        sk = Skeleton(tuple(names), tuple(parents), off * scale, tuple(chans), tuple(orders))
        motion = Motion(values, tuple(file_channels), fps, sk)
    except DataError as e:  # the parser should leave none; if one slips through, say the file
        raise FormatError(one_line(e, 500), path=path) from None
    # Reorder to the skeleton's channel order (identical for well-formed files).
    order = sk.channel_names()
    return motion if motion.channels == order else motion.select(order)


_MAX_INDENT = 64
"""Tabs of indentation at most: a chain thousands deep would otherwise make the file grow with
the square of its depth (indentation is cosmetic in BVH)."""


def _fmt(v: float) -> str:
    s = f"{v:.6f}"
    return "0.000000" if s == "-0.000000" else s


def write_bvh(motion: Motion, path: str | os.PathLike[str], *, units: str = "m") -> None:
    """Write a motion with a skeleton as BVH, lengths in ``units`` and angles in degrees.

    Skeletons with ASF axes or extrinsic Euler orders are converted to intrinsic ZYX
    channels first, keeping every joint position.
    """
    if motion.skeleton is None:
        raise FormatError("BVH needs a skeleton; this motion has none (write CSV or NPZ, or "
                          "load it from ASF/AMC or BVH)", path=path)
    if units not in UNITS:
        raise FormatError(f"unknown units {units!r}; expected one of {sorted(UNITS)}",
                          path=path)
    sk = motion.skeleton
    values = motion.values
    channels = motion.channels
    plain = np.allclose(sk.axes, np.eye(3)) and all(o == "" or o.isupper()
                                                    for o in sk.rotation_orders)
    if not plain:
        sk, values = sk.to_intrinsic(values, channels)
        channels = sk.channel_names()
    else:
        order = sk.channel_names()
        if channels != order:
            missing = sorted(set(order) - set(channels))
            if missing:
                raise FormatError(f"motion lacks skeleton channels {missing[:5]}...", path=path)
            col = {c: i for i, c in enumerate(channels)}
            values = values[:, [col[c] for c in order]]
            channels = order
    scale = 1.0 / UNITS[units]
    out: list[str] = ["HIERARCHY"]

    # Depth first with an explicit stack (no recursion, so any depth writes): an entry is
    # (joint, depth, whether its header is out and only its closing brace is left).
    todo: list[tuple[int, int, bool]] = [(0, 0, False)]
    while todo:
        j, depth, opened = todo.pop()
        pad = "\t" * min(depth, _MAX_INDENT)
        if opened:
            out.append(pad + "}")
            continue
        kids = sk.children(j)
        is_end = not sk.channels[j] and not kids and j > 0
        if is_end:
            out.append(f"{pad}End Site")
        else:
            out.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} {sk.names[j]}")
        out.append(pad + "{")
        o = sk.offsets[j] * scale
        out.append(f"{pad}\tOFFSET {_fmt(o[0])} {_fmt(o[1])} {_fmt(o[2])}")
        if not is_end:
            chans = sk.channels[j]
            out.append(f"{pad}\tCHANNELS {len(chans)} "
                       + " ".join(_FROM_DOF[c] for c in chans).rstrip())
        todo.append((j, depth, True))
        todo.extend((k, depth + 1, False) for k in reversed(kids))

    # MOTION columns follow the hierarchy's depth-first order, not the skeleton's index order.
    dfs: list[int] = []
    stack = [0]
    while stack:
        j = stack.pop()
        dfs.append(j)
        stack.extend(reversed(sk.children(j)))
    file_channels = [f"{sk.names[j]}.{c}" for j in dfs for c in sk.channels[j]]
    col = {c: i for i, c in enumerate(channels)}
    perm = [col[c] for c in file_channels]
    channels = tuple(file_channels)
    vals = np.array(values, dtype=float)[:, perm]
    trans = np.array([is_translation(c) for c in channels], dtype=bool)
    vals[:, trans] *= scale
    vals[:, ~trans] = np.rad2deg(vals[:, ~trans])
    out += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {1.0 / motion.fps:.8f}"]
    out += [" ".join(_fmt(v) for v in row) for row in vals]
    atomic_write_text(path, "\n".join(out) + "\n")
