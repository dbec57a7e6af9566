"""Skill programs in the viewer: type one, run it, see it on the synthesis humanoid."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from app.viewer.humanoid_panel import motion_qpos, segment_qpos
from app.viewer.markup import text
from app.viewer.state import FIGURE_OFFSET, ClientState, StickFigure
from app.viewer.synthesis_panel import SYNTH_SHIFT, synthesised_figure
from core.errors import CoreError
from core.vocab.export import to_motion
from core.vocab.vocabulary import Vocabulary

if TYPE_CHECKING:
    import viser

__all__ = ["ProgramHandles", "populate_program_tab", "run_program", "show_synthesis", "EXAMPLE"]

EXAMPLE = "P0 x2; P1"
"""The program the text box starts with."""


@dataclass(frozen=True, eq=False)
class ProgramHandles:
    """The skill program folder's controls."""

    folder: viser.GuiFolderHandle
    text: viser.GuiTextHandle
    run: viser.GuiButtonHandle
    info: viser.GuiMarkdownHandle


def populate_program_tab(state: ClientState,
                         act: Callable[[str, ClientState, dict[str, Any]], None]
                         ) -> ProgramHandles:
    gui = state.client.gui
    with gui.add_folder("Skill program") as folder:
        g = ProgramHandles(
            folder=folder,
            text=gui.add_text(
                "Program", initial_value=EXAMPLE, multiline=True,
                hint="Steps by name or id (P3, B1), ';' between them, 'x3' repeats, "
                     "'(at=0.8,0)' a primitive's adverbs"),
            run=gui.add_button("Run the program"), info=gui.add_markdown(""))
    g.run.on_click(lambda _: act("perform", state, {"program": g.text.value}))
    state.update(program=g)
    return g


def show_synthesis(viewer: Any, state: ClientState, values: np.ndarray, vocab: Vocabulary,
                   label: str, *, physics: bool = True) -> str:
    """Play ``values`` (F, d) on the synthesis humanoid (or as the stick figure beside the
    exemplar), for the Synthesize button and the skill panels; what was shown, for the
    panel's note. Runs on
    the viewer's worker thread. ``physics``: follow the preview's physics setting (off for
    re-synthesis while a slider is dragged)."""
    if viewer._humanoid_on(state):
        try:
            q = motion_qpos(viewer.geometry().model, to_motion(values, vocab))
        except CoreError:
            q = None
        if q is not None:
            state.playback.update(synth_figure=None)
            # A new figure each time: removing "/synth" leaves the old figure's handles
            # dead, and reusing them failed every second synthesis in a tab.
            viewer._hide_humanoid(state, "synth")
            state.client.scene.remove_by_name("/synth")
            q = segment_qpos(q, 0, len(q))
            if physics:
                q = viewer._preview(state, q, vocab.fps)
            state.playback.update(synth_frame=0)
            viewer._show_humanoid(state, "synth", q, FIGURE_OFFSET + SYNTH_SHIFT, vocab.fps,
                                  label=label)
            return "on the humanoid"
    viewer._hide_humanoid(state, "synth")
    fig = synthesised_figure(values, vocab)
    if fig is None:
        return "not shown: this vocabulary has no skeleton"
    state.playback.update(synth_figure=StickFigure(*fig), synth_frame=0)
    return "as the stick figure"


def run_program(viewer: Any, state: ClientState, args: dict[str, Any]) -> None:
    """The ``perform`` action (on the viewer's worker thread): perform and show."""
    from app.services.skills import perform_program

    assert state.program is not None, "populate_program_tab first"
    info = state.program.info
    if viewer.synthesis is None or state.session is None:
        return
    program = str(args.get("program", ""))
    info.content = "performing…"
    try:
        v, perf = perform_program(viewer.synthesis, state.session, program)
    except CoreError as e:
        info.content = f"**Not done:** {text(e)}"
        return
    where = show_synthesis(viewer, state, perf.values, v, "program")
    moving = int(perf.transition.sum())
    info.content = (f"Performed {text('; '.join(perf.labels))} {where}: {len(perf.values)} "
                    f"frames ({len(perf.values) / v.fps:.1f} s), {len(perf.switches)} "
                    f"hand-overs ({moving} frames of transition), end regions "
                    + ("reached" if perf.reached_end else "not all reached"))
