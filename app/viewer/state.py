"""What one connected browser tab is looking at, and the colours shared by the panels.

A tab's state is written from several threads (viser's callback pool, the viewer's worker,
the player), so every :class:`Guarded` object refuses a write unless the writing thread
holds the tab's :class:`StateLock` (``with state.lock:``); a forgotten lock is an
:class:`UnlockedWriteError` at the write, not a torn frame later. The GUI handles each
panel builds are frozen dataclasses of their own (``*Handles`` in the panel modules).
"""

from __future__ import annotations

import colorsys
import threading
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from app.viewer.adverb_panel import AdverbHandles
    from app.viewer.capture_panel import CaptureHandles
    from app.viewer.clusters_panel import ClustersHandles
    from app.viewer.curves_panel import CurvesHandles
    from app.viewer.humanoid_panel import HumanoidFigure, HumanoidHandles
    from app.viewer.program_panel import ProgramHandles
    from app.viewer.synthesis_panel import SynthesisHandles
    from app.viewer.timeline_panel import TimelineHandles
    from core.capture.record import CaptureRecord

__all__ = ["ClientState", "Playback", "StickFigure", "HumanoidPlay", "StateLock", "Guarded",
           "UnlockedWriteError", "palette", "label_colours", "EMBEDDING_SIZE",
           "EMBEDDING_CENTRE", "FIGURE_OFFSET", "GRAPH_OFFSET", "UNASSIGNED_COLOUR", "COLOUR_BY"]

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
"""Grey of segments that fit no primitive."""
COLOUR_BY = ("primitive", "behaviour", "motion")
"""What the embedding's points can be coloured by; "motion": the file of each segment (a
vocabulary of several motions)."""


def label_colours(labels: npt.ArrayLike, n: int) -> npt.NDArray[np.uint8]:
    """(S, 3) uint8 colour of each label under :func:`palette`, grey for -1 (unassigned)."""
    lab = np.asarray(labels, dtype=np.int64)
    out = np.empty((len(lab), 3), dtype=np.uint8)
    out[:] = UNASSIGNED_COLOUR
    ok = lab >= 0
    out[ok] = palette(max(n, 1))[lab[ok]]
    return out



class UnlockedWriteError(RuntimeError):
    """A tab's viewer state was written without holding its lock: a bug in the viewer."""


class StateLock:
    """A re-entrant lock that knows whether the calling thread holds it.

    ``with lock:`` takes it; :meth:`held` is what :class:`Guarded` checks at every write.
    Re-entrant, so a handler holding it may call a helper that takes it again.
    """

    __slots__ = ("_lock", "_owner", "_depth")

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._owner: int | None = None
        self._depth = 0

    def __enter__(self) -> StateLock:
        self._lock.acquire()
        self._owner = threading.get_ident()
        self._depth += 1
        return self

    def __exit__(self, *exc: object) -> None:
        self._depth -= 1
        if self._depth == 0:
            self._owner = None
        self._lock.release()

    def held(self) -> bool:
        """Whether the calling thread holds the lock."""
        return self._owner == threading.get_ident()


G = TypeVar("G", bound="Guarded")


class Guarded:
    """Base of the slotted dataclasses of a tab's state: a field is set freely once (at
    construction), and every later write needs ``self.lock`` held by the writing thread.

    Containers are immutable (frozenset, tuple, frozen dataclasses) so that every change
    is an assignment, and so passes the check.
    """

    __slots__ = ()
    lock: StateLock

    def __setattr__(self, name: str, value: Any) -> None:
        try:
            object.__getattribute__(self, name)
        except AttributeError:  # not set yet: the dataclass's __init__ is filling it
            object.__setattr__(self, name, value)
            return
        if not object.__getattribute__(self, "lock").held():
            raise UnlockedWriteError(
                f"{type(self).__name__}.{name} was written without the tab's lock (or on a "
                f"snapshot); write it inside `with state.lock:` or with `.update({name}=...)`.")
        object.__setattr__(self, name, value)

    def update(self, **changes: Any) -> None:
        """Set several fields at once, under the lock."""
        with self.lock:
            for name, value in changes.items():
                setattr(self, name, value)


@dataclass(frozen=True, eq=False)
class StickFigure:
    """A segment or a synthesis drawn as bones, ready to play."""

    frames: npt.NDArray[np.float64]
    """(F, J, 3) float64 joint positions, viewer frame (z up), metres."""
    bones: npt.NDArray[np.int64]
    """(B, 2) int64 parent, child joint indices."""
    colour: tuple[int, int, int] = (240, 240, 240)
    fps: float = 30.0
    """Frames per second of ``frames`` [Hz]."""


@dataclass(frozen=True, eq=False)
class HumanoidPlay:
    """A humanoid figure in the scene and the configurations it plays."""

    figure: HumanoidFigure
    qpos: npt.NDArray[np.float64]
    """(F, nq) float64 MuJoCo configurations."""
    step: int
    """Frames advanced per player tick (real time at the player's rate)."""
    fps: float
    """Frames per second of ``qpos`` [Hz]."""


@dataclass(slots=True, eq=False)
class Playback(Guarded):
    """What is playing in one tab; the player thread and the handlers both write it."""

    lock: StateLock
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
    advancing: bool = False
    """The end of a segment was reached and the next one asked for (not looping)."""
    at: int = 0
    """The playhead when no segment plays, a frame of the whole motion."""
    drawn: int | None = None
    """Frame of the whole motion the timeline last showed while playing."""
    figure: StickFigure | None = None
    """The segment as a stick figure (when not on the humanoid)."""
    humanoid: HumanoidPlay | None = None
    """The segment on the humanoid."""
    synth: HumanoidPlay | None = None
    """The synthesis on its humanoid."""
    synth_figure: StickFigure | None = None
    """The synthesis as a stick figure."""
    synth_frame: int = 0
    """Frame of the synthesis shown."""
    track_error: npt.NDArray[np.float64] | None = None
    """(F,) float64 joint RMS tracking error of the physics preview [rad], or None."""
    tracking_summary: str = ""
    fps_clock: tuple[float, int] | None = None
    """(start [s], frames drawn since) of the frames-per-second count."""
    shown_fps: float = 0.0
    """Frames drawn per second, last counted [Hz]."""
    capture: CaptureRecord | None = None
    """The session's capture record, when it has one."""
    capture_frame: int = 0
    """Row of ``capture`` shown."""

    def snapshot(self) -> Playback:
        """A consistent copy for drawing, taken under the lock; it refuses writes."""
        with self.lock:
            values = {f.name: getattr(self, f.name) for f in fields(self)}
        values["lock"] = StateLock()  # held by no one: the copy cannot be written
        return Playback(**values)


@dataclass(slots=True, eq=False)
class ClientState(Guarded):
    """One browser tab's view; every write under ``lock`` (viser callbacks run on a thread
    pool, the viewer's worker and player are threads of their own)."""

    client: Any
    session: str | None = None
    color_by: str = "primitive"
    """What the embedding's points are coloured by: one of :data:`COLOUR_BY`."""
    selected: frozenset[int] = frozenset()
    """Selected segments."""
    checked: frozenset[int] = frozenset()
    """Primitives ticked in the primitives panel."""
    lock: StateLock = field(default_factory=StateLock)
    playback: Playback = field(init=False)
    version: int = 0
    """Bumped at every redraw; stale work items compare it and give up."""
    framed: str | None = None
    """Session the camera was last framed on."""
    adverb_queued: bool = False
    """An adverb synthesis is queued (slider moves meanwhile only mark it)."""
    # The panels' handles, each set once by the panel's populate function.
    clusters: ClustersHandles | None = None
    timeline: TimelineHandles | None = None
    curves: CurvesHandles | None = None
    synthesis: SynthesisHandles | None = None
    program: ProgramHandles | None = None
    adverbs: AdverbHandles | None = None
    humanoid: HumanoidHandles | None = None
    capture: CaptureHandles | None = None
    # Controls remade as the vocabulary changes.
    primitive_boxes: tuple[tuple[int, Any], ...] = ()
    """(primitive id, checkbox) of the primitives panel."""
    timeline_slider: Any = None
    """The frame slider (remade with each vocabulary: viser cannot change its marks)."""
    timeline_bars: tuple[Any, npt.NDArray[np.uint8], npt.NDArray[np.int64]] | None = None
    """(vocabulary, its bars image, each frame's segment) drawn last."""
    curve_plot: Any = None
    """The joint angle chart, if drawn."""
    track_plot: Any = None
    """The tracking error chart, if drawn."""

    def __post_init__(self) -> None:
        self.playback = Playback(self.lock)
