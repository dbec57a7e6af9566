"""Curves: chosen joint angles over the whole motion with the segment boundaries marked, and
the physics preview's tracking error over the segment it tracked (uPlot charts)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.viewer.state import ClientState
from core.motion import Motion
from core.vocab.vocabulary import Vocabulary

if TYPE_CHECKING:
    import viser

__all__ = ["CurvesHandles", "populate_curves_tab", "draw_curves", "draw_tracking",
           "angle_choices", "NONE"]

NONE = "(none)"
COLOURS = ("#1f77b4", "#d62728")
"""The two angles' line colours."""
HEIGHT = 170
"""Chart height in pixels."""


def angle_choices(motion: Motion) -> list[str]:
    """The motion's rotation channels, joints by how far they move (the first is a useful
    default), then the root's (its heading winds up over a walk and says little)."""
    mask = motion.rotation_mask()
    names = [c for c, m in zip(motion.channels, mask, strict=True) if m]
    spread = np.ptp(motion.values[:, mask], axis=0) if names else np.zeros(0)
    root = motion.skeleton.names[0] + "." if motion.skeleton is not None else "root."
    order = sorted(range(len(names)), key=lambda i: (names[i].startswith(root), -spread[i]))
    return [names[i] for i in order]


@dataclass(frozen=True, eq=False)
class CurvesHandles:
    """The curves folder's controls (its charts, redrawn, are ``ClientState.curve_plot``
    and ``track_plot``)."""

    folder: viser.GuiFolderHandle
    angle_a: viser.GuiDropdownHandle[str]
    angle_b: viser.GuiDropdownHandle[str]


def populate_curves_tab(state: ClientState,
                        act: Callable[[str, ClientState, dict[str, Any]], None]
                        ) -> CurvesHandles:
    gui = state.client.gui
    with gui.add_folder("Curves", expand_by_default=False) as folder:
        g = CurvesHandles(folder=folder, angle_a=gui.add_dropdown("Angle", options=[NONE]),
                          angle_b=gui.add_dropdown("and", options=[NONE]))
    for dd in (g.angle_a, g.angle_b):
        dd.on_update(lambda e: e.client is not None and act("curves", state, {}))
    state.update(curves=g)
    return g


def _boundary_marks(vocab: Vocabulary, top: float) -> npt.NDArray[np.float64]:
    """(T,) NaN except ``top`` at each segment's first frame (drawn as points)."""
    out = np.full(vocab.n_frames, np.nan)
    starts = np.asarray(vocab.bounds, dtype=np.int64)[:, 0]
    out[starts[(starts >= 0) & (starts < vocab.n_frames)]] = top
    return out


def draw_curves(state: ClientState, vocab: Vocabulary, motion: Motion) -> None:
    """(Re)draw the angle chart for the chosen channels (degrees against seconds)."""
    g = state.curves
    if g is None:
        return
    choices = angle_choices(motion)
    options = [NONE] + choices
    for dd, default in ((g.angle_a, choices[0] if choices else NONE), (g.angle_b, NONE)):
        if tuple(dd.options) != tuple(options):
            dd.options = options
            dd.value = default
    picked = [v for v in (g.angle_a.value, g.angle_b.value) if v != NONE]
    with state.lock:
        old, state.curve_plot = state.curve_plot, None
    if old is not None:
        old.remove()
    if not picked:
        return
    n = min(motion.n_frames, vocab.n_frames)
    t = np.arange(n) / motion.fps
    ys = [np.degrees(motion.values[:n, motion.index(c)]) for c in picked]
    top = float(max(np.nanmax(y) for y in ys)) if n else 0.0
    series = [{"label": "time [s]"}] + [
        {"label": f"{c} [deg]", "stroke": COLOURS[i], "width": 1.2}
        for i, c in enumerate(picked)] + [
        {"label": "segment starts", "stroke": "#444", "width": 0,
         "points": {"show": True, "size": 5, "fill": "#444"}}]
    with g.folder:
        plot = state.client.gui.add_uplot(
            data=(t, *ys, _boundary_marks(vocab, top)[:n]), series=tuple(series),
            title="joint angles [deg] over time [s]", height=HEIGHT, aspect=2.0,
            scales={"x": {"time": False}})
    state.update(curve_plot=plot)


def draw_tracking(state: ClientState, err: npt.NDArray[np.float64] | None, fps: float
                  ) -> None:
    """The physics preview's per-frame joint RMS tracking error, or none."""
    with state.lock:
        old, state.track_plot = state.track_plot, None
    if old is not None:
        old.remove()
    if err is None or len(err) < 2 or state.curves is None:
        return
    t = np.arange(len(err)) / fps
    with state.curves.folder:
        plot = state.client.gui.add_uplot(
            data=(t, np.degrees(np.asarray(err, dtype=np.float64))),
            series=({"label": "time in segment [s]"},
                    {"label": "tracking error, joint RMS [deg]", "stroke": "#2ca02c",
                     "width": 1.2}),
            title="physics tracking error [deg] over the segment [s]", height=HEIGHT,
            aspect=2.0, scales={"x": {"time": False}})
    state.update(track_plot=plot)
