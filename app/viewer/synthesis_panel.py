"""Synthesis in the viewer: pick a primitive or behaviour, play it beside an exemplar."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from app.viewer.playback_panel import bones, figure_frames
from app.viewer.state import ClientState
from core.vocab.export import to_motion
from core.vocab.vocabulary import Vocabulary

if TYPE_CHECKING:
    import viser

__all__ = ["SynthesisHandles", "populate_synthesis_tab", "fill_synthesis_choices",
           "synthesised_figure", "SYNTH_SHIFT"]

SYNTH_SHIFT = np.array([0.9, 0.0, 0.0])
"""The synthesised figure stands this far from the exemplar (metres)."""


@dataclass(frozen=True, eq=False)
class SynthesisHandles:
    """The synthesis folder's controls."""

    folder: viser.GuiFolderHandle
    choice: viser.GuiDropdownHandle[str]
    go: viser.GuiButtonHandle
    clear: viser.GuiButtonHandle
    info: viser.GuiMarkdownHandle


def populate_synthesis_tab(state: ClientState,
                           act: Callable[[str, ClientState, dict[str, Any]], None]
                           ) -> SynthesisHandles:
    gui = state.client.gui
    with gui.add_folder("Synthesis") as folder:
        g = SynthesisHandles(
            folder=folder, choice=gui.add_dropdown("Skill", options=["(derive first)"]),
            go=gui.add_button("Synthesize (from the selected segment)"),
            clear=gui.add_button("Clear the synthesis"), info=gui.add_markdown(""))
    g.go.on_click(lambda _: act("synthesize", state, {"choice": g.choice.value}))
    g.clear.on_click(lambda _: act("clear_synthesis", state, {}))
    state.update(synthesis=g)
    return g


def fill_synthesis_choices(state: ClientState, vocab: Vocabulary) -> None:
    if state.synthesis is None:
        return
    dd = state.synthesis.choice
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
