"""How far ahead a prediction looks: a number of frames, or seconds at the motion's rate.

A horizon is written as frames (``10``) or as seconds with an ``s`` (``0.5s``, ``0.25 s``);
the same text is accepted on the command line and over HTTP (where a JSON number is frames).
Seconds become frames only when the motion's rate is known (:meth:`Horizon.frames`), so a
horizon of 0.5 s is 60 frames of a 120 fps capture and 15 of a 30 fps one.

Examples:
    >>> Horizon.parse("0.5s").frames(120.0)
    60
    >>> Horizon.parse(10).frames(30.0)
    10
    >>> Horizon.parse("-1s")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    core.errors.ParameterError: a horizon is ... longer than 0; got '-1s'.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from core.errors import ParameterError

__all__ = ["Horizon", "MAX_FRAMES", "MAX_SECONDS"]

MAX_FRAMES = 10_000
"""Longest horizon in frames (minutes at 120 fps; more is a typo, not a request)."""
MAX_SECONDS = 600.0
"""Longest horizon in seconds."""

_TEXT = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(s|sec|seconds?|"
                   r"f|frames?)?\s*", re.IGNORECASE)
_FORMS = "frames (e.g. 10) or seconds with an s (e.g. 0.5s)"


@dataclass(frozen=True)
class Horizon:
    """A horizon in frames or in seconds."""

    value: float
    """How many frames (a whole number) or seconds, > 0."""
    unit: str
    """``"frames"`` or ``"s"``."""

    METAVAR = "N|SECONDSs"
    """How the command line shows it."""

    def __post_init__(self) -> None:
        if self.unit not in ("frames", "s"):
            raise ParameterError(f"a horizon's unit is 'frames' or 's'; got {self.unit!r}.")
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v <= 0:
            raise ParameterError(f"a horizon is {_FORMS}, longer than 0; got {v!r} "
                                 f"{self.unit}.")
        if self.unit == "frames" and v != int(v):
            raise ParameterError(f"a horizon in frames is a whole number from 1 to "
                                 f"{MAX_FRAMES} (for seconds write {v:g}s); got {v:g}.")
        if self.unit == "frames" and v > MAX_FRAMES:
            raise ParameterError(f"a horizon in frames is a whole number from 1 to "
                                 f"{MAX_FRAMES}; got {v:g}.")
        if self.unit == "s" and v > MAX_SECONDS:
            raise ParameterError(f"a horizon in seconds is at most {MAX_SECONDS:g} s; "
                                 f"got {v:g}s.")

    @classmethod
    def parse(cls, value: Any) -> Horizon:
        """A horizon from ``10`` / ``"10"`` (frames) or ``"0.5s"`` (seconds).

        Raises:
            ParameterError: anything else (``"abc"``, ``"-1s"``, ``"2.5"``, ``0``), with the
                forms a horizon takes.
        """
        if isinstance(value, Horizon):
            return value
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value) or value <= 0:
                raise ParameterError(f"a horizon is {_FORMS}, longer than 0; got {value!r}.")
            return cls(value, "frames")
        if isinstance(value, str):
            m = _TEXT.fullmatch(value)
            if m is None:
                raise ParameterError(f"a horizon is {_FORMS}; got {value!r}.")
            number = float(m.group(1))
            if number <= 0:
                raise ParameterError(f"a horizon is {_FORMS}, longer than 0; got {value!r}.")
            unit = "s" if m.group(2) and m.group(2).lower().startswith("s") else "frames"
            return cls(number, unit)
        raise ParameterError(f"a horizon is {_FORMS}; got {value!r}.")

    def frames(self, fps: float) -> int:
        """Frames ahead at ``fps`` [frames/s]: seconds rounded to the nearest frame, at
        least one."""
        if self.unit == "frames":
            return int(self.value)
        if not fps > 0:
            raise ParameterError(f"a horizon in seconds needs the motion's frame rate; got "
                                 f"{fps!r} frames/s.")
        return max(1, int(round(self.value * fps)))

    def __str__(self) -> str:
        if self.unit == "frames" and isinstance(self.value, (int, float)) \
                and math.isfinite(self.value) and self.value == int(self.value):
            return str(int(self.value))
        return f"{self.value!r}{'s' if self.unit == 's' else ''}"
