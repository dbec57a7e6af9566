"""What one connected browser tab is looking at, and the colours shared by the panels."""

from __future__ import annotations

import colorsys
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["ClientState", "palette", "EMBEDDING_SIZE", "EMBEDDING_CENTRE", "FIGURE_OFFSET",
           "GRAPH_OFFSET", "COLOUR_BY"]

EMBEDDING_SIZE = 1.6
"""Edge of the cube the embedding is scaled into, in viewer metres."""
EMBEDDING_CENTRE = np.array([-1.1, 0.0, 1.0])
"""Left of the humanoid by more than a walking segment's stride (about 1.5 m), so the
figure never walks over the points."""
FIGURE_OFFSET = np.array([0.9, 0.0, 0.0])
"""Where the stick figure stands, beside the embedding (metres)."""
GRAPH_OFFSET = np.array([-2.9, 0.0, 1.0])
"""Centre of the transition graph."""


def palette(n: int) -> npt.NDArray[np.uint8]:
    """(n, 3) uint8 distinct colours (golden-angle hues)."""
    out = np.empty((max(n, 1), 3), dtype=np.uint8)
    for i in range(max(n, 1)):
        r, g, b = colorsys.hsv_to_rgb((i * 0.618034) % 1.0, 0.65, 0.92)
        out[i] = (int(r * 255), int(g * 255), int(b * 255))
    return out[:n]


UNASSIGNED_COLOUR = (150, 150, 150)
COLOUR_BY = ("primitive", "behaviour", "motion")
"""What the embedding's points can be coloured by; "motion": the file of each segment (a
vocabulary of several motions)."""
"""Grey of segments that fit no primitive."""


def label_colours(labels: npt.ArrayLike, n: int) -> npt.NDArray[np.uint8]:
    """(S, 3) uint8 colour of each label under :func:`palette`, grey for -1 (unassigned)."""
    lab = np.asarray(labels, dtype=np.int64)
    out = np.empty((len(lab), 3), dtype=np.uint8)
    out[:] = UNASSIGNED_COLOUR
    ok = lab >= 0
    out[ok] = palette(max(n, 1))[lab[ok]]
    return out


@dataclass
class ClientState:
    """One browser tab's view; guarded by ``lock`` (viser callbacks run on a thread pool)."""

    client: Any
    session: str | None = None
    color_by: str = "primitive"
    """What the embedding's points are coloured by: one of :data:`COLOUR_BY`."""
    selected: set[int] = field(default_factory=set)
    """Selected segments."""
    checked: set[int] = field(default_factory=set)
    """Primitives ticked in the primitives panel."""
    playing: int | None = None
    """Segment being played, if any."""
    frame: int = 0
    """Frame shown, counted from the start of the segment being played."""
    clock: float = 0.0
    """Where playback is within the segment, in (fractional) frames."""
    speed: float = 1.0
    """Playback speed, 1 = real time."""
    loop: bool = True
    """Loop the segment (else play on into the next)."""
    gui: dict[str, Any] = field(default_factory=dict)
    primitive_boxes: dict[int, Any] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)
    version: int = 0
    """Bumped at every redraw; stale work items compare it and give up."""
