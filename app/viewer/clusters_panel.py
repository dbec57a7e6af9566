"""The primitives panel: session, colouring, the primitive list, and the edits."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from app.viewer.markup import text
from app.viewer.state import COLOUR_BY, ClientState
from core.vocab.vocabulary import Vocabulary

__all__ = ["populate_clusters_tab", "fill_primitives"]

Action = Callable[..., None]


def populate_clusters_tab(state: ClientState, sessions: list[tuple[str, str]],
                          act: Callable[[str, ClientState, dict[str, Any]], None]) -> None:
    """Build the fixed part of the panel; every control only queues an action."""
    gui = state.client.gui
    g = state.gui
    options = [f"{name} [{sid}]" for sid, name in sessions] or ["(no derived session)"]
    g["session"] = gui.add_dropdown("Session", options=options,
                                    initial_value=_option(sessions, state.session) or options[0])
    # "motion": the file each segment came from (a vocabulary of several motions).
    g["color"] = gui.add_dropdown("Colour by", options=list(COLOUR_BY),
                                  initial_value="primitive")
    g["flat"] = gui.add_checkbox("Flat embedding (2D)", initial_value=False)
    g["status"] = gui.add_markdown("Loading…")
    g["legend"] = gui.add_markdown("")
    g["selection"] = gui.add_markdown("Click a point to play its segment.")
    g["name"] = gui.add_text("New name", initial_value="")
    g["rename"] = gui.add_button("Rename ticked primitive")
    g["merge"] = gui.add_button("Merge ticked primitives")
    g["split_sel"] = gui.add_button("Split: selected points to a new primitive")
    g["split_auto"] = gui.add_button("Split ticked primitive in two")
    g["undo"] = gui.add_button("Undo")
    g["redo"] = gui.add_button("Redo")
    g["clear"] = gui.add_button("Clear selection")
    g["play"] = gui.add_checkbox("Play", initial_value=True)
    g["folder"] = gui.add_folder("Primitives")

    g["session"].on_update(lambda _: act("select_session", state,
                                         {"value": g["session"].value}))
    g["color"].on_update(lambda _: act("color", state, {"value": g["color"].value}))
    g["flat"].on_update(lambda _: act("redraw", state, {}))
    g["rename"].on_click(lambda _: act("rename", state, {"name": g["name"].value}))
    g["merge"].on_click(lambda _: act("merge", state, {}))
    g["split_sel"].on_click(lambda _: act("split_selected", state, {}))
    g["split_auto"].on_click(lambda _: act("split_auto", state, {}))
    g["undo"].on_click(lambda _: act("undo", state, {}))
    g["redo"].on_click(lambda _: act("redo", state, {}))
    g["clear"].on_click(lambda _: act("clear", state, {}))


def _option(sessions: list[tuple[str, str]], sid: str | None) -> str | None:
    for s, name in sessions:
        if s == sid:
            return f"{name} [{s}]"
    return None


def session_of(option: str) -> str | None:
    """The session id inside a dropdown option ``name [id]``."""
    if option.endswith("]") and "[" in option:
        return option[option.rindex("[") + 1:-1]
    return None


def update_sessions(state: ClientState, sessions: list[tuple[str, str]]) -> None:
    dd = state.gui.get("session")
    if dd is None:
        return
    options = [f"{name} [{sid}]" for sid, name in sessions] or ["(no derived session)"]
    if tuple(dd.options) != tuple(options):
        dd.options = options
    current = _option(sessions, state.session)
    if current and dd.value != current:
        dd.value = current


def fill_primitives(state: ClientState, vocab: Vocabulary,
                    act: Callable[[str, ClientState, dict[str, Any]], None]) -> None:
    """One checkbox per primitive, with its name and member count; ticks are remembered."""
    folder = state.gui["folder"]
    for box in state.primitive_boxes.values():
        box.remove()
    state.primitive_boxes.clear()
    state.checked &= set(range(vocab.n_primitives))
    with folder:
        for p in vocab.primitives:
            label = f"P{p.id} {p.name} ({len(p.segments)})"
            box = state.client.gui.add_checkbox(label, initial_value=p.id in state.checked)
            box.on_update(lambda _e, pid=p.id, b=box: act("tick", state,
                                                          {"primitive": pid, "value": b.value}))
            state.primitive_boxes[p.id] = box
    state.gui["status"].content = (
        f"**{vocab.n_segments}** segments · **{vocab.n_primitives}** primitives · "
        f"**{len(vocab.unassigned)}** unassigned (grey; select them and split them off to "
        f"make a primitive) · **{vocab.n_behaviors}** behaviours  \n"
        + "  \n".join(f"B{b.id} {text(b.name)}: " + " → ".join(f"P{x}" for x in b.primitives)
                      for b in vocab.behaviors))
