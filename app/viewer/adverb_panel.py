"""Adverbs in the viewer: one slider per principal axis of a primitive, re-synthesising
while a slider is dragged (one job queued at a time, the latest values winning)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from app.viewer.markup import text
from app.viewer.state import ClientState
from core.errors import CoreError
from core.vocab.vocabulary import Vocabulary

if TYPE_CHECKING:
    import viser

__all__ = ["AdverbHandles", "populate_adverb_tab", "fill_adverb_choices", "run_adverbs",
           "MAX_AXES", "SLIDER_RANGE"]

MAX_AXES = 3
"""Sliders offered (the forward models' ``max_dims``: a primitive has at most 3 axes)."""
SLIDER_RANGE = 2.5
"""Each slider runs from -SLIDER_RANGE to +SLIDER_RANGE standard deviations."""


@dataclass(frozen=True, eq=False)
class AdverbHandles:
    """The adverbs folder's controls."""

    folder: viser.GuiFolderHandle
    choice: viser.GuiDropdownHandle[str]
    sliders: tuple[viser.GuiSliderHandle[float], ...]
    """One per principal axis, MAX_AXES of them."""
    reset: viser.GuiButtonHandle
    info: viser.GuiMarkdownHandle


def populate_adverb_tab(state: ClientState,
                        act: Callable[[str, ClientState, dict[str, Any]], None]
                        ) -> AdverbHandles:
    gui = state.client.gui
    with gui.add_folder("Adverbs") as folder:
        choice = gui.add_dropdown("Primitive", options=["(derive first)"])
        sliders = tuple(gui.add_slider(f"Axis {i + 1} (sd)", min=-SLIDER_RANGE,
                                       max=SLIDER_RANGE, step=0.05, initial_value=0.0)
                        for i in range(MAX_AXES))
        g = AdverbHandles(folder=folder, choice=choice, sliders=sliders,
                          reset=gui.add_button("Centre (and synthesise)"),
                          info=gui.add_markdown(""))

    def changed(_: Any) -> None:
        # Throttled: while one job is queued, moving a slider only marks it; the job reads
        # the sliders when it runs, so a drag costs one synthesis at a time, never a backlog.
        with state.lock:
            if state.adverb_queued:
                return
            state.adverb_queued = True
        act("adverbs", state, {})

    def centre(_: Any) -> None:
        for s in sliders:
            s.value = 0.0
        changed(None)

    for s in sliders:
        s.on_update(changed)
    # Not on the dropdown's updates: filling its options (a new vocabulary) changes its
    # value too, and would start a synthesis in every tab; a slider or Centre runs it.
    g.reset.on_click(centre)
    state.update(adverbs=g)
    return g


def fill_adverb_choices(state: ClientState, vocab: Vocabulary) -> None:
    if state.adverbs is None:
        return
    dd = state.adverbs.choice
    options = [f"P{p.id} {p.name}" for p in vocab.primitives]
    if options and tuple(dd.options) != tuple(options):
        dd.options = options


def run_adverbs(viewer: Any, state: ClientState, args: dict[str, Any]) -> None:
    """The ``adverbs`` action (on the viewer's worker thread): synthesise at the sliders'
    coordinates and show it."""
    from app.viewer.program_panel import show_synthesis
    from core.vocab.adverbs import AdverbSpace, synthesize_at

    state.update(adverb_queued=False)
    g = state.adverbs
    assert g is not None, "populate_adverb_tab first"
    info = g.info
    choice = str(g.choice.value)
    if viewer.synthesis is None or state.session is None or not choice.startswith("P"):
        return
    try:
        p = int(choice[1:].split(maxsplit=1)[0])
        vocab, models = viewer.synthesis.models(state.session)
        space = AdverbSpace.from_models(models, p)
        sliders = g.sliders
        for i, s in enumerate(sliders):
            s.disabled = i >= space.n_axes
        u = [float(s.value) for s in sliders[: space.n_axes]]
        synth = synthesize_at(models, p, u)
    except (CoreError, ValueError) as e:
        info.content = f"**Not done:** {text(e)}"
        return
    at = ",".join(f"{x:g}" for x in u) or "-"
    where = show_synthesis(viewer, state, synth.values, vocab, f"P{p} at {at}", physics=False)
    main = [vocab.channels[space.main_channel(i)] for i in range(space.n_axes)]
    info.content = (f"P{p} at ({text(at)}) {where}: {len(synth.values)} frames. Axes move "
                    + (", ".join(f"{i + 1}: {text(c)}" for i, c in enumerate(main))
                       or "nothing (too few exemplars for axes)") + ".")
