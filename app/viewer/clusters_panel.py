"""The primitives panel: session, colouring, the primitive list, and the edits."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from app.viewer.markup import text
from app.viewer.state import COLOUR_BY, ClientState
from core.vocab.vocabulary import Vocabulary

if TYPE_CHECKING:
    import viser

__all__ = ["ClustersHandles", "populate_clusters_tab", "fill_primitives", "update_sessions",
           "session_of"]

Action = Callable[..., None]


@dataclass(frozen=True, eq=False)
class ClustersHandles:
    """The primitives panel's controls."""

    session: viser.GuiDropdownHandle[str]
    color: viser.GuiDropdownHandle[str]
    flat: viser.GuiCheckboxHandle
    status: viser.GuiMarkdownHandle
    legend: viser.GuiMarkdownHandle
    selection: viser.GuiMarkdownHandle
    """Notes on the selection, and the viewer's errors."""
    name: viser.GuiTextHandle
    rename: viser.GuiButtonHandle
    merge: viser.GuiButtonHandle
    split_selected: viser.GuiButtonHandle
    split_auto: viser.GuiButtonHandle
    undo: viser.GuiButtonHandle
    redo: viser.GuiButtonHandle
    clear: viser.GuiButtonHandle
    play: viser.GuiCheckboxHandle
    folder: viser.GuiFolderHandle
    """Holds one checkbox per primitive (:func:`fill_primitives`)."""


def populate_clusters_tab(state: ClientState, sessions: list[tuple[str, str]],
                          act: Callable[[str, ClientState, dict[str, Any]], None]
                          ) -> ClustersHandles:
    """Build the fixed part of the panel; every control only queues an action."""
    gui = state.client.gui
    options = [f"{name} [{sid}]" for sid, name in sessions] or ["(no derived session)"]
    g = ClustersHandles(
        session=gui.add_dropdown("Session", options=options,
                                 initial_value=_option(sessions, state.session) or options[0]),
        # "motion": the file each segment came from (a vocabulary of several motions).
        color=gui.add_dropdown("Colour by", options=list(COLOUR_BY),
                               initial_value="primitive"),
        flat=gui.add_checkbox("Flat embedding (2D)", initial_value=False),
        status=gui.add_markdown("Loading…"),
        legend=gui.add_markdown(""),
        selection=gui.add_markdown("Click a point to play its segment."),
        name=gui.add_text("New name", initial_value=""),
        rename=gui.add_button("Rename ticked primitive"),
        merge=gui.add_button("Merge ticked primitives"),
        split_selected=gui.add_button("Split: selected points to a new primitive"),
        split_auto=gui.add_button("Split ticked primitive in two"),
        undo=gui.add_button("Undo"),
        redo=gui.add_button("Redo"),
        clear=gui.add_button("Clear selection"),
        play=gui.add_checkbox("Play", initial_value=True),
        folder=gui.add_folder("Primitives"))

    g.session.on_update(lambda _: act("select_session", state, {"value": g.session.value}))
    g.color.on_update(lambda _: act("color", state, {"value": g.color.value}))
    g.flat.on_update(lambda _: act("redraw", state, {}))
    g.rename.on_click(lambda _: act("rename", state, {"name": g.name.value}))
    g.merge.on_click(lambda _: act("merge", state, {}))
    g.split_selected.on_click(lambda _: act("split_selected", state, {}))
    g.split_auto.on_click(lambda _: act("split_auto", state, {}))
    g.undo.on_click(lambda _: act("undo", state, {}))
    g.redo.on_click(lambda _: act("redo", state, {}))
    g.clear.on_click(lambda _: act("clear", state, {}))
    state.update(clusters=g)
    return g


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
    if state.clusters is None:
        return
    dd = state.clusters.session
    options = [f"{name} [{sid}]" for sid, name in sessions] or ["(no derived session)"]
    if tuple(dd.options) != tuple(options):
        dd.options = options
    current = _option(sessions, state.session)
    if current and dd.value != current:
        dd.value = current


def fill_primitives(state: ClientState, vocab: Vocabulary,
                    act: Callable[[str, ClientState, dict[str, Any]], None]) -> None:
    """One checkbox per primitive, with its name and member count; ticks are remembered."""
    assert state.clusters is not None, "populate_clusters_tab first"
    with state.lock:
        old, state.primitive_boxes = state.primitive_boxes, ()
        state.checked &= set(range(vocab.n_primitives))
        checked = state.checked
    for _, box in old:
        box.remove()
    boxes = []
    with state.clusters.folder:
        for p in vocab.primitives:
            label = f"P{p.id} {p.name} ({len(p.segments)})"
            box = state.client.gui.add_checkbox(label, initial_value=p.id in checked)
            box.on_update(lambda _e, pid=p.id, b=box: act("tick", state,
                                                          {"primitive": pid, "value": b.value}))
            boxes.append((p.id, box))
    state.update(primitive_boxes=tuple(boxes))
    state.clusters.status.content = (
        f"**{vocab.n_segments}** segments · **{vocab.n_primitives}** primitives · "
        f"**{len(vocab.unassigned)}** unassigned (grey; select them and split them off to "
        f"make a primitive) · **{vocab.n_behaviors}** behaviours  \n"
        + "  \n".join(f"B{b.id} {text(b.name)}: " + " → ".join(f"P{x}" for x in b.primitives)
                      for b in vocab.behaviors))
