"""The timeline: the whole motion as two bars, primitives above behaviours, with the playhead,
a frame slider to seek and scrub, transport controls and keyboard shortcuts.

Unassigned frames are striped grey; thin dark ticks mark segment boundaries. The bars are
drawn here as an RGBA image (sent as PNG, so the colours arrive exactly) because viser
has no timeline widget; the slider under them carries the boundaries as marks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.viewer.state import UNASSIGNED_COLOUR, ClientState, label_colours
from core.vocab.vocabulary import Vocabulary

if TYPE_CHECKING:
    import viser

__all__ = ["frame_colours", "frame_segments", "timeline_image", "timeline_bars",
           "with_playhead", "TimelineHandles", "populate_timeline_tab",
           "update_timeline", "segment_edit_at", "TRANSPORT", "SPEEDS", "WIDTH"]

WIDTH = 640
"""Width of the bars in pixels."""
ROW = 16
"""Height of one bar in pixels."""
GAP = 4
STRIPE = (205, 205, 205)
"""The lighter stripe of unassigned frames (the darker one is UNASSIGNED_COLOUR)."""
TRANSPORT = ("|◀", "◀", "play/pause", "▶", "▶|")
"""Previous segment, one frame back, play or pause, one frame on, next segment."""
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")


def frame_segments(vocab: Vocabulary) -> npt.NDArray[np.int64]:
    """(T,) int64 the segment each frame lies in, -1 outside every segment."""
    return vocab.frame_table()[:, 1]


def frame_colours(vocab: Vocabulary) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
    """(T, 3) uint8 colour of each frame's primitive and (T, 3) of its behaviour, in the
    colours of the embedding (grey: unassigned, or outside every segment). The labels are
    those of the labels CSV (``Vocabulary.frame_table``)."""
    table = vocab.frame_table()
    return (label_colours(table[:, 2], vocab.n_primitives),
            label_colours(table[:, 3], vocab.n_behaviors))


def timeline_bars(vocab: Vocabulary, width: int = WIDTH) -> npt.NDArray[np.uint8]:
    """(2 ROW + GAP, width, 4) uint8 RGBA: the primitive bar over the behaviour bar, each
    column the colour of the frame at its centre, without the playhead (they change only
    with the vocabulary; the playhead moves 8 times a second)."""
    prim, beh = frame_colours(vocab)
    t = vocab.n_frames
    cols = np.minimum(((np.arange(width) + 0.5) * t / width).astype(np.int64), t - 1)
    img = np.zeros((2 * ROW + GAP, width, 4), dtype=np.uint8)
    img[..., 3] = 255
    for top, colours in ((0, prim), (ROW + GAP, beh)):
        row = colours[cols].copy()
        grey = np.all(row == UNASSIGNED_COLOUR, axis=1) & ((np.arange(width) // 3) % 2 == 1)
        row[grey] = STRIPE  # stripes: unassigned reads as "nothing here", not as a colour
        img[top:top + ROW, :, :3] = row[None]
    img[ROW:ROW + GAP, :, :3] = 255
    seg = frame_segments(vocab)[cols]
    edge = np.flatnonzero(np.diff(seg) != 0) + 1
    img[:ROW, edge, :3] = 40  # segment boundaries, on the primitive bar
    return img


def with_playhead(bars: npt.NDArray[np.uint8], frame: int | None, n_frames: int
                  ) -> npt.NDArray[np.uint8]:
    """A copy of ``bars`` with the playhead at ``frame`` of ``n_frames`` (None: none)."""
    img = bars.copy()
    if frame is not None:
        width = img.shape[1]
        x = int(np.clip((frame + 0.5) * width / n_frames, 0, width - 1))
        img[:, max(x - 1, 0):x + 2, :3] = 255
        img[:, x, :3] = 0
    return img


def timeline_image(vocab: Vocabulary, frame: int | None, width: int = WIDTH
                   ) -> npt.NDArray[np.uint8]:
    """The bars (:func:`timeline_bars`) with the playhead at ``frame`` (None: none)."""
    return with_playhead(timeline_bars(vocab, width), frame, vocab.n_frames)


@dataclass(frozen=True, eq=False)
class TimelineHandles:
    """The timeline's controls (the frame slider, remade with each vocabulary, is
    ``ClientState.timeline_slider``)."""

    folder: viser.GuiFolderHandle
    image: viser.GuiImageHandle
    """The bars with the playhead."""
    transport: viser.GuiButtonGroupHandle
    speed: viser.GuiDropdownHandle[str]
    loop: viser.GuiCheckboxHandle
    info: viser.GuiMarkdownHandle
    move: viser.GuiButtonHandle
    split: viser.GuiButtonHandle
    join: viser.GuiButtonHandle
    commands: tuple[viser.CommandHandle, ...]
    """The keyboard shortcuts (space, arrows, page up and down)."""
    act: Callable[[str, ClientState, dict[str, Any]], None]
    """What the slider queues its seeks with (it is remade, and wired again, later)."""


def populate_timeline_tab(state: ClientState,
                          act: Callable[[str, ClientState, dict[str, Any]], None]
                          ) -> TimelineHandles:
    """The timeline folder and its shortcuts; every control only queues an action."""
    gui = state.client.gui
    with gui.add_folder("Timeline") as folder:
        image = gui.add_image(np.zeros((2 * ROW + GAP, WIDTH, 4), np.uint8),
                              label="primitives / behaviours", format="png")
        slider = _new_slider(state, act, 1, (), 0, None)
        transport = gui.add_button_group("Play", options=list(TRANSPORT))
        speed = gui.add_dropdown("Speed", options=list(SPEEDS), initial_value="1x")
        loop = gui.add_checkbox("Loop the segment", initial_value=True)
        info = gui.add_markdown("")
        # Segmentation edits at the playhead; each derives the vocabulary again (about a
        # second for a minute of motion) and Undo takes it back.
        move = gui.add_button("Move the nearest boundary to the playhead")
        split = gui.add_button("Split the segment at the playhead")
        join = gui.add_button("Join the segment with the next")
    transport.on_click(lambda _: act("transport", state, {"key": transport.value}))
    speed.on_update(lambda _: act("speed", state, {"value": speed.value}))
    loop.on_update(lambda _: act("loop", state, {"value": bool(loop.value)}))
    for button, op in ((move, "move_boundary"), (split, "split_segment"),
                       (join, "join_segments")):
        button.on_click(lambda _e, op=op: act("segment_edit", state, {"op": op}))
    commands = []
    for label, key, hotkey in (("Play / pause", "play/pause", "space"),
                               ("One frame back", "◀", "arrowleft"),
                               ("One frame on", "▶", "arrowright"),
                               ("Previous segment", "|◀", "pageup"),
                               ("Next segment", "▶|", "pagedown")):
        cmd = gui.add_command(label, hotkey=hotkey)
        cmd.on_trigger(lambda _e, key=key: act("transport", state, {"key": key}))
        commands.append(cmd)
    handles = TimelineHandles(folder=folder, image=image, transport=transport, speed=speed,
                              loop=loop, info=info, move=move, split=split, join=join,
                              commands=tuple(commands), act=act)
    state.update(timeline=handles, timeline_slider=slider)
    return handles


def _new_slider(state: ClientState, act: Callable[[str, ClientState, dict[str, Any]], None],
                n_frames: int, marks: tuple[float, ...], value: int, order: float | None
                ) -> Any:
    """A frame slider that seeks when a person moves it (inside the timeline's folder)."""
    new = state.client.gui.add_slider(
        "Frame", min=0, max=max(1, n_frames - 1), step=1, initial_value=value,
        marks=marks or None, order=order)
    # Updates the server makes itself (the playhead moving) come without a client.
    new.on_update(lambda e: e.client is not None and act(
        "seek_global", state, {"frame": int(new.value)}))
    return new


def _frame_slider(state: ClientState, n_frames: int, marks: tuple[float, ...],
                  value: int) -> None:
    """Remake the frame slider: viser cannot change a slider's marks in place."""
    tl = state.timeline
    assert tl is not None, "populate_timeline_tab first"
    old = state.timeline_slider
    with tl.folder:
        new = _new_slider(state, tl.act, n_frames, marks, value,
                          None if old is None else old.order)
    state.update(timeline_slider=new)
    if old is not None:
        old.remove()


def update_timeline(state: ClientState, vocab: Vocabulary, frame: int,
                    marks: bool = False) -> None:
    """Draw the bars with the playhead at ``frame`` and move the slider there; with
    ``marks``, also (re)build the slider's range and boundary marks (a new vocabulary)."""
    tl = state.timeline
    if tl is None:
        return
    if marks:
        starts = np.asarray(vocab.bounds, dtype=np.int64)[1:, 0]
        # Marks cost a DOM node each; past ~150 the slider is a bar of ticks anyway.
        _frame_slider(state, vocab.n_frames,
                      tuple(float(x) for x in starts[:: max(1, len(starts) // 150)]), frame)
    cached = state.timeline_bars
    if cached is None or cached[0] is not vocab:  # a new vocabulary: new bars
        cached = (vocab, timeline_bars(vocab), frame_segments(vocab))
        state.update(timeline_bars=cached)
    tl.image.image = with_playhead(cached[1], frame, vocab.n_frames)
    state.timeline_slider.value = int(frame)
    seg = int(cached[2][min(frame, vocab.n_frames - 1)])
    where = f"segment {seg}" if seg >= 0 else "between segments"
    if vocab.files:  # a collection: the file the playhead is in, and its frame there
        starts = [x.start for x in vocab.files]
        f = vocab.files[int(np.searchsorted(starts, frame, side="right")) - 1]
        where += f", {f.name} frame {frame - f.start} of {f.n_frames}"
    tl.info.content = (f"frame {frame} of {vocab.n_frames} "
                       f"({frame / vocab.fps:.2f} s of {vocab.n_frames / vocab.fps:.1f} s), "
                       f"{where}")


def segment_edit_at(vocab: Vocabulary, op: str, frame: int) -> dict[str, int]:
    """The arguments of segmentation edit ``op`` at the playhead ``frame``: the boundary
    nearest it (``move_boundary``), the segment holding it (``split_segment``,
    ``join_segments``)."""
    bounds = np.asarray(vocab.bounds, dtype=np.int64)
    if op == "move_boundary":
        # Boundary i lies between segments i and i + 1, at the start of i + 1.
        i = int(np.argmin(np.abs(bounds[1:, 0] - frame))) if len(bounds) > 1 else 0
        return {"segment": i, "frame": int(frame)}
    s = int(np.clip(np.searchsorted(bounds[:, 0], frame, side="right") - 1, 0,
                    len(bounds) - 1))
    return {"segment": s, "frame": int(frame)} if op == "split_segment" else {"segment": s}
