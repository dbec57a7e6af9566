"""The spatio-temporal Isomap embedding as clickable points, and the transition graph."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from app.viewer.state import (
    EMBEDDING_CENTRE,
    EMBEDDING_SIZE,
    GRAPH_OFFSET,
    ClientState,
    label_colours,
    palette,
)
from core.vocab.vocabulary import Vocabulary

__all__ = ["embedding_positions", "draw_embedding", "draw_transition_graph"]


def embedding_positions(vocab: Vocabulary) -> npt.NDArray[np.float64]:
    """(S, 3) segment positions in the viewer: the first three embedding axes, fitted."""
    e = np.zeros((vocab.n_segments, 3))
    k = min(3, vocab.embedding.shape[1])
    e[:, :k] = vocab.embedding[:, :k]
    e -= e.mean(axis=0)
    span = float(np.abs(e).max()) or 1.0
    return EMBEDDING_CENTRE + e * (EMBEDDING_SIZE / 2 / span)


def _colours(vocab: Vocabulary, color_by: str) -> npt.NDArray[np.uint8]:
    labels = vocab.primitive_labels if color_by == "primitive" else vocab.behavior_labels
    return label_colours(labels, int(labels.max()) + 1)


def draw_embedding(state: ClientState, vocab: Vocabulary,
                   on_pick: Callable[[int], None]) -> None:
    """One small sphere per segment, coloured by primitive or behaviour; click to pick."""
    scene = state.client.scene
    pos = embedding_positions(vocab)
    colours = _colours(vocab, state.color_by)
    scene.remove_by_name("/embedding")
    scene.add_frame("/embedding", show_axes=False)
    for s in range(vocab.n_segments):
        chosen = s in state.selected
        handle = scene.add_icosphere(f"/embedding/s{s}", radius=0.045 if chosen else 0.03,
                                     color=tuple(int(c) for c in colours[s]),
                                     position=tuple(pos[s]), subdivisions=2)
        handle.on_click(lambda _event, s=s: on_pick(s))
    if state.selected:
        sel = np.array(sorted(state.selected))
        scene.add_point_cloud("/embedding/halo", points=pos[sel].astype(np.float32),
                              colors=(255, 255, 255), point_size=0.11, point_shape="circle")
    # The embedding as a path in time, faintly.
    seg = np.stack([pos[:-1], pos[1:]], axis=1)
    scene.add_line_segments("/embedding/path", points=seg.astype(np.float32),
                            colors=(150, 160, 180), thickness=0.004)


def draw_transition_graph(state: ClientState, vocab: Vocabulary) -> None:
    """Primitives on a circle; a line per transition, thicker the more likely."""
    scene = state.client.scene
    scene.remove_by_name("/graph")
    n = vocab.n_primitives
    if n == 0:
        return
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    nodes = GRAPH_OFFSET + 0.6 * np.stack([np.cos(ang), np.zeros(n), np.sin(ang)], axis=1)
    colours = palette(n)
    scene.add_frame("/graph", show_axes=False)
    for p in range(n):
        scene.add_icosphere(f"/graph/p{p}", radius=0.05, color=tuple(int(c) for c in colours[p]),
                            position=tuple(nodes[p]))
        scene.add_label(f"/graph/p{p}/label", text=vocab.primitive_names[p],
                        position=(0.0, 0.0, 0.08))
    tr = vocab.transitions
    for i, j in zip(*np.nonzero(tr > 0.05), strict=True):
        if i == j:
            continue
        scene.add_line_segments(f"/graph/e{i}_{j}", points=np.array([[nodes[i], nodes[j]]],
                                                                    dtype=np.float32),
                                colors=tuple(int(c) for c in colours[i]),
                                thickness=0.004 + 0.02 * float(tr[i, j]))
