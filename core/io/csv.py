"""CSV motion files: a header row of channel names, one row per frame."""

from __future__ import annotations

import csv
import io
import os

import numpy as np

from core.errors import FormatError
from core.io._text import atomic_write_text, one_line, parse_floats, read_lines, short_list
from core.motion import Motion, is_translation

__all__ = ["read_csv", "write_csv", "DEFAULT_CSV_FPS"]

DEFAULT_CSV_FPS = 120.0
"""Frame rate in [Hz] assumed for CSV files, which carry none."""

_INDEX_COLUMNS = ("frame", "time")


def read_csv(path: str | os.PathLike[str], *, fps: float | None = None,
             radians: bool = False) -> Motion:
    """Read a CSV motion.

    Columns ending ``.tx .ty .tz`` are translations in metres; every other column is an angle,
    in degrees unless ``radians``. A leading ``frame`` or ``time`` column is skipped.
    """
    lines = read_lines(path)
    reader = csv.reader(lines)
    try:
        rows = list(reader)
    except csv.Error as e:  # a field over the csv module's size limit, a stray quote...
        raise FormatError(f"not a readable CSV row ({one_line(e)})", path=path,
                          line=reader.line_num) from None
    header = [h.strip() for h in rows[0]]
    if not header or any(not h for h in header):
        raise FormatError("the header row must name every column (e.g. root.tx,root.rx,...)",
                          path=path, line=1)
    try:
        parse_floats(header[:1], path, 1, "")
        raise FormatError("the first row holds numbers; expected a header row of channel "
                          "names", path=path, line=1)
    except FormatError as e:
        if "header" in e.message:
            raise
    keep = [i for i, h in enumerate(header) if h.lower() not in _INDEX_COLUMNS]
    channels = [header[i] for i in keep]
    if not channels:
        raise FormatError(f"no channel columns; the header has only {short_list(header)}",
                          path=path, line=1)
    data = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise FormatError(f"row has {len(row)} values; the header has {len(header)} "
                              "columns", path=path, line=lineno)
        data.append(parse_floats([row[i].strip() for i in keep], path, lineno, "row"))
    if not data:
        raise FormatError("no data rows after the header", path=path)
    values = np.array(data, dtype=float)
    if not radians:
        rot = np.array([not is_translation(c) for c in channels], dtype=bool)
        values[:, rot] = np.deg2rad(values[:, rot])
    try:
        return Motion(values, tuple(channels), DEFAULT_CSV_FPS if fps is None else fps)
    except Exception as e:  # duplicate names and the like, said about the file
        raise FormatError(one_line(e, 500), path=path, line=1) from None


def write_csv(motion: Motion, path: str | os.PathLike[str], *, radians: bool = False) -> None:
    """Write a motion as CSV; angles in degrees unless ``radians``, translations in metres."""
    values = np.array(motion.values)
    if not radians:
        rot = motion.rotation_mask()
        values[:, rot] = np.rad2deg(values[:, rot])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(motion.channels)
    for row in values:
        w.writerow([f"{v:.9g}" for v in row])
    atomic_write_text(path, buf.getvalue())
