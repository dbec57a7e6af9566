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

__all__ = ["embedding_positions", "draw_embedding", "draw_transition_graph", "point_radius",
           "legend"]


def embedding_positions(vocab: Vocabulary, flat: bool = False) -> npt.NDArray[np.float64]:
    """(S, 3) segment positions in the viewer: the first three embedding axes, fitted; with
    ``flat``, the first two only, in the plane facing the default camera (a 2D view)."""
    e = np.zeros((vocab.n_segments, 3))
    k = min(3, vocab.embedding.shape[1])
    e[:, :k] = vocab.embedding[:, :k]
    if flat:
        e[:, 1] = 0.0  # the viewer's y is the camera's depth
    e -= e.mean(axis=0)
    span = float(np.abs(e).max()) or 1.0
    return EMBEDDING_CENTRE + e * (EMBEDDING_SIZE / 2 / span)


def _colours(vocab: Vocabulary, color_by: str) -> npt.NDArray[np.uint8]:
    if color_by == "motion":  # the file each segment came from
        return label_colours(vocab.segment_file, len(vocab.sources))
    labels = vocab.primitive_labels if color_by == "primitive" else vocab.behavior_labels
    return label_colours(labels, int(labels.max()) + 1)


def point_radius(n_segments: int) -> float:
    """Sphere radius [viewer metres] that reads at 50 to 500 segments: smaller as they get
    more (by the square root, as the points share the cube's area), within limits."""
    return float(np.clip(0.035 * np.sqrt(50.0 / max(n_segments, 1)), 0.012, 0.035))


def draw_embedding(state: ClientState, vocab: Vocabulary,
                   on_pick: Callable[[int, bool], None], flat: bool = False) -> None:
    """One small sphere per segment, coloured by primitive or behaviour. A click picks that
    segment alone; with a modifier key held (shift, ctrl, cmd) it adds or removes it."""
    scene = state.client.scene
    selected = state.selected  # a frozenset: read once, it stays as it was
    pos = embedding_positions(vocab, flat)
    colours = _colours(vocab, state.color_by)
    r = point_radius(vocab.n_segments)
    scene.remove_by_name("/embedding")
    scene.add_frame("/embedding", show_axes=False)
    for s in range(vocab.n_segments):
        chosen = s in selected
        handle = scene.add_icosphere(f"/embedding/s{s}", radius=1.6 * r if chosen else r,
                                     color=tuple(int(c) for c in colours[s]),
                                     position=tuple(pos[s]),
                                     subdivisions=2 if vocab.n_segments <= 150 else 1)
        handle.on_click(lambda event, s=s: on_pick(s, event.modifier is not None))
    if selected:
        # A dark ring around a white halo: marked on light and dark points alike.
        sel = np.array(sorted(selected))
        scene.add_point_cloud("/embedding/ring", points=pos[sel].astype(np.float32),
                              colors=(30, 30, 30), point_size=5.2 * r, point_shape="circle")
        scene.add_point_cloud("/embedding/halo", points=pos[sel].astype(np.float32),
                              colors=(255, 255, 255), point_size=4.4 * r, point_shape="circle")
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


def legend(vocab: Vocabulary, color_by: str) -> str:
    """Markdown: a colour swatch and the name of every primitive (or behaviour), as the
    points and the timeline show them, and grey for unassigned segments."""
    from app.viewer.markup import text

    if color_by == "motion":
        per_file = np.bincount(vocab.segment_file, minlength=len(vocab.sources))
        names, counts, tag = tuple(f.name for f in vocab.sources), \
            [int(c) for c in per_file], "M"
    elif color_by == "primitive":
        names, counts, tag = vocab.primitive_names, [len(p.segments) for p in vocab.primitives], \
            "P"
    else:
        names, counts, tag = vocab.behavior_names, [len(b.segments) for b in vocab.behaviors], \
            "B"
    colours = palette(len(names))

    def swatch(c) -> str:
        return f'<span style="color: rgb({int(c[0])}, {int(c[1])}, {int(c[2])})">■</span>'

    rows = [f"{swatch(colours[i])} {tag}{i} {text(n)} ({counts[i]})"
            for i, n in enumerate(names)]
    if color_by == "primitive" and len(vocab.unassigned):
        rows.append(f"{swatch((150, 150, 150))} unassigned ({len(vocab.unassigned)})")
    return "  \n".join(rows)
