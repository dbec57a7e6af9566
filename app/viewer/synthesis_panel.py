"""Synthesis in the viewer: pick a primitive or behaviour, play it beside an exemplar."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from app.viewer.playback_panel import bones, figure_frames
from app.viewer.state import ClientState
from core.vocab.export import to_motion
from core.vocab.vocabulary import Vocabulary

__all__ = ["populate_synthesis_tab", "fill_synthesis_choices", "synthesised_figure",
           "SYNTH_SHIFT"]

SYNTH_SHIFT = np.array([0.9, 0.0, 0.0])
"""The synthesised figure stands this far from the exemplar (metres)."""


def populate_synthesis_tab(state: ClientState,
                           act: Callable[[str, ClientState, dict[str, Any]], None]) -> None:
    gui = state.client.gui
    with gui.add_folder("Synthesis"):
        state.gui["synth_choice"] = gui.add_dropdown("Skill", options=["(derive first)"])
        state.gui["synth_go"] = gui.add_button("Synthesize (from the selected segment)")
        state.gui["synth_clear"] = gui.add_button("Clear the synthesis")
        state.gui["synth_info"] = gui.add_markdown("")
    state.gui["synth_go"].on_click(
        lambda _: act("synthesize", state, {"choice": state.gui["synth_choice"].value}))
    state.gui["synth_clear"].on_click(lambda _: act("clear_synthesis", state, {}))


def fill_synthesis_choices(state: ClientState, vocab: Vocabulary) -> None:
    dd = state.gui.get("synth_choice")
    if dd is None:
        return
    options = [f"P{p.id} {p.name}" for p in vocab.primitives] + \
        [f"B{b.id} {b.name}" for b in vocab.behaviors]
    if tuple(dd.options) != tuple(options):
        dd.options = options


def synthesised_figure(values: np.ndarray, vocab: Vocabulary
                       ) -> tuple[np.ndarray, np.ndarray] | None:
    """Frames (F, J, 3) in the viewer and the bone list, or None without a skeleton."""
    motion = to_motion(values, vocab)
    if motion.skeleton is None:
        return None
    frames = figure_frames(motion.positions(), 0, motion.n_frames) + SYNTH_SHIFT
    return frames, bones(motion)
