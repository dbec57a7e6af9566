"""The behaviour vocabulary: primitives, behaviours, transitions, segment table, and edits.

A :class:`Vocabulary` is immutable; every edit returns a new one whose history can undo it.
Edits relabel primitives (merge, split), rename, or change the segmentation (move a boundary,
split or join segments), which derives the vocabulary again from the edited bounds.
Saved as JSON (schema ``p2v.vocabulary`` version 1) with the arrays in a sidecar ``.npz``.
The sidecar also holds the JSON document and both carry one revision id, so a save torn
by a crash between the two renames still reads back whole (the sidecar is written first and
wins when the revisions differ), and the ``.npz`` alone is a complete vocabulary.
"""

from __future__ import annotations

import io
import itertools
import json
import os
import re
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy.cluster.vq import kmeans2

from core.errors import EditError, FormatError
from core.io._text import atomic_write_bytes, atomic_write_text
from core.io.npz import read_arrays, skeleton_arrays, skeleton_from_arrays
from core.skeleton import Skeleton
from core.vocab import segment as _segments
from core.vocab.behaviors import derive_behaviors, primitive_sequence
from core.vocab.features import extent_weights
from core.vocab.primitives import transition_matrix
from core.vocab.segment import min_segment_frames
from core.vocab.sources import (
    SourceFile,
    check_files,
    file_starts,
    frame_files,
    segment_breaks,
    segment_files,
)
from core.vocab.windows import WindowClassifier

if TYPE_CHECKING:
    from core.motion import Motion

__all__ = ["Vocabulary", "Primitive", "Behavior", "Edit", "SCHEMA", "SCHEMA_VERSION",
           "SEGMENT_EDITS", "load_vocabulary", "labels_csv", "default_names", "is_default_name"]

SCHEMA = "p2v.vocabulary"
SCHEMA_VERSION = 1
DOCUMENT = "document"
"""The sidecar's member holding the JSON document, (N,) uint8 UTF-8."""
SEGMENT_EDITS = ("move_boundary", "split_segment", "join_segments", "resegment")
"""The edits that change the segmentation and derive the vocabulary again (need the motion)."""

# Default names are stable labels, "primitive A", "primitive B", ..., "behaviour A", ...: given
# once (at derivation, or to the primitive a split makes) and kept through every merge, split
# and undo, as an annotation tool keeps a track's label. Ids are positions that renumber from
# 0 after a merge, so a name holding a number soon disagrees with the id shown beside it
# ("P2 primitive 3"); a letter cannot be read as an id, is short to say ("C is the kick"), and
# is never handed out twice in one vocabulary's history, so "primitive D" always means the
# movement that was first called that, not another that took its place.
_DEFAULT_NAME = re.compile(r"(primitive|behaviour|behavior) (?:([A-Z]{1,4})|[0-9]{1,9})")


def _letters(i: int) -> str:
    """0 -> "A", 25 -> "Z", 26 -> "AA", ... (spreadsheet columns)."""
    out = ""
    i += 1
    while i > 0:
        i, r = divmod(i - 1, 26)
        out = chr(ord("A") + r) + out
    return out


def _default_index(name: str, kind: str) -> int | None:
    """The position of default name ``"<kind> <letters>"`` in the sequence, else None."""
    m = _DEFAULT_NAME.fullmatch(name) if isinstance(name, str) else None
    if m is None or m.group(1) != kind or m.group(2) is None:
        return None
    i = 0
    for ch in m.group(2):
        i = 26 * i + ord(ch) - ord("A") + 1
    return i - 1


def default_names(kind: str, n: int, start: int = 0) -> tuple[str, ...]:
    """``n`` default names of ``kind`` (``"primitive"`` or ``"behaviour"``) from the
    ``start``-th: ``default_names("primitive", 3)`` is primitive A, B and C."""
    return tuple(f"{kind} {_letters(i)}" for i in range(start, start + n))


def is_default_name(name: str) -> bool:
    """Whether ``name`` is one p2v gave (``"primitive C"``; also an older vocabulary's
    ``"primitive 2"`` or ``"behavior 1"``), not one a person chose."""
    return isinstance(name, str) and _DEFAULT_NAME.fullmatch(name) is not None


def _carry_names(old: npt.NDArray[np.int64], new: npt.NDArray[np.int64],
                 old_names: Sequence[str], n_new: int, fresh: Iterator[str]
                 ) -> tuple[str, ...]:
    """Names of ``n_new`` new labels: each takes the name of the old label it shares most
    items with (one to one, largest overlaps first), the rest the ``fresh`` names in turn.

    Args:
        old: (N,) int old label per item (segment or frame), -1 for none.
        new: (N,) int new label of the same items, -1 for none.
    """
    out: list[str | None] = [None] * n_new
    if old_names and n_new:
        ok = (old >= 0) & (new >= 0)
        overlap = np.zeros((n_new, len(old_names)), dtype=np.int64)
        np.add.at(overlap, (new[ok], old[ok]), 1)
        taken: set[int] = set()
        for flat in np.argsort(-overlap, axis=None, kind="stable"):
            i, j = divmod(int(flat), len(old_names))
            if overlap[i, j] == 0:
                break
            if out[i] is None and j not in taken:
                out[i] = old_names[j]
                taken.add(j)
    return tuple(x if x is not None else next(fresh) for x in out)


@dataclass(frozen=True)
class Primitive:
    """A primitive feature group."""

    id: int
    name: str
    segments: tuple[int, ...]


@dataclass(frozen=True)
class Behavior:
    """A meta-level behaviour: a sequence of primitives performed over a stretch of time."""

    id: int
    name: str
    primitives: tuple[int, ...]
    segments: tuple[int, ...]


@dataclass(frozen=True)
class Edit:
    """The state an edit replaced, so it can be undone."""

    description: str
    primitive_labels: tuple[int, ...]
    primitive_names: tuple[str, ...]
    behavior_names: tuple[str, ...]
    behaviors: tuple[int, int] | None = None
    """(before, after) number of behaviours when the edit changed it, else None."""
    bounds: tuple[tuple[int, int], ...] | None = None
    """(S, 2) [start, end) frames of the segments the edit replaced when it changed the
    segmentation (undo derives the vocabulary again from them); None when it kept them."""

    @property
    def resegmented(self) -> bool:
        return self.bounds is not None

    def public(self) -> dict[str, Any]:
        """The history entry the JSON document shows."""
        return {"description": self.description,
                "behavior_counts": None if self.behaviors is None else list(self.behaviors),
                "resegmented": self.resegmented}


def _ro(a: npt.ArrayLike, dtype: Any) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Vocabulary:
    """A derived vocabulary and its edit history."""

    fps: float
    """Frame rate of the source motion in [Hz]."""
    n_frames: int
    """Frames of the source motion."""
    channels: tuple[str, ...]
    """The d channels the vocabulary sees (radians)."""
    bounds: npt.NDArray[np.int64]
    """(S, 2) int64 [start, stop) input frames of each segment."""
    exemplars: npt.NDArray[np.float64]
    """(S, n, d) float64 time-normalised segments, radians."""
    embedding: npt.NDArray[np.float64]
    """(S, k) float64 spatio-temporal Isomap embedding of the segments."""
    features: npt.NDArray[np.float64]
    """(T, d) float64 the vocabulary's channels per input frame, radians."""
    primitive_labels: npt.NDArray[np.int64]
    """(S,) int64 primitive of each segment."""
    primitive_names: tuple[str, ...]
    behavior_labels: npt.NDArray[np.int64]
    """(S,) int64 behaviour of each segment."""
    frame_behaviors: npt.NDArray[np.int64]
    """(T,) int64 behaviour of each frame (boundaries refined to the frame), -1 outside."""
    behavior_embedding: npt.NDArray[np.float64]
    """(S, k) float64 meta-level embedding of the segments."""
    behavior_names: tuple[str, ...]
    levels: tuple[npt.NDArray[np.int64], ...] = ()
    """Segment labels at the meta levels above behaviours."""
    params: Mapping[str, Any] = field(default_factory=dict)
    """The derivation parameters, so edits recompute behaviours the same way."""
    source: Mapping[str, Any] = field(default_factory=dict)
    """Where the motion came from (file name, frames, fps)."""
    history: tuple[Edit, ...] = ()
    redo_stack: tuple[Edit, ...] = ()
    skeleton: Skeleton | None = None
    """The source motion's skeleton, so synthesised motion can be written as BVH."""
    root_position: tuple[float, float, float] | None = None
    """Median root position of the source motion in [m] (where synthesis stands)."""
    files: tuple[SourceFile, ...] = ()
    """The motion files of a collection, one after another in the frames (every frame
    index above is one of their concatenation, :mod:`core.vocab.sources`); empty for a
    vocabulary of one motion (:attr:`sources` names it)."""

    def __post_init__(self) -> None:
        for name, dtype in (("bounds", np.int64), ("exemplars", np.float64),
                            ("embedding", np.float64), ("features", np.float64),
                            ("primitive_labels", np.int64), ("behavior_labels", np.int64),
                            ("frame_behaviors", np.int64), ("behavior_embedding", np.float64)):
            object.__setattr__(self, name, _ro(getattr(self, name), dtype))
        object.__setattr__(self, "levels", tuple(_ro(x, np.int64) for x in self.levels))
        object.__setattr__(self, "files", check_files(self.files, self.n_frames))
        s = len(self.bounds)
        if not (len(self.exemplars) == len(self.embedding) == len(self.primitive_labels)
                == len(self.behavior_labels) == s):
            raise FormatError(f"vocabulary arrays disagree on the number of segments ({s})")
        if len(self.primitive_names) != self.n_primitives:
            raise FormatError(f"{len(self.primitive_names)} primitive names for "
                              f"{self.n_primitives} primitives")
        if len(self.behavior_names) != self.n_behaviors:
            raise FormatError(f"{len(self.behavior_names)} behaviour names for "
                              f"{self.n_behaviors} behaviours")

    # -- views -----------------------------------------------------------------------------
    @property
    def n_segments(self) -> int:
        return int(len(self.bounds))

    @property
    def sources(self) -> tuple[SourceFile, ...]:
        """The motion files the vocabulary was derived from: :attr:`files`, or the one
        motion (named by ``source["file"]``) spanning every frame."""
        if self.files:
            return self.files
        name = str(self.source.get("file", "motion"))
        return (SourceFile(name, 0, max(self.n_frames, 1),
                           float(self.source.get("fps", self.fps))),)

    @property
    def segment_file(self) -> npt.NDArray[np.int64]:
        """(S,) int64 index in :attr:`sources` of the file each segment came from."""
        return segment_files(self.bounds, file_starts(self.files))

    @property
    def breaks(self) -> npt.NDArray[np.bool_]:
        """(S,) bool, True where segment i + 1 is not the one performed after segment i
        (another file of a collection, and after the last segment)."""
        return segment_breaks(self.bounds, file_starts(self.files))

    def file_index(self, file: int | str) -> int:
        """The index in :attr:`sources` of a file given by index or by name."""
        names = [f.name for f in self.sources]
        if isinstance(file, str) and file in names:
            return names.index(file)
        if isinstance(file, (int, np.integer)) and not isinstance(file, bool) and \
                0 <= int(file) < len(names):
            return int(file)
        raise EditError(f"no file {file!r} in this vocabulary; its files are "
                        f"{list(enumerate(names))}.")

    @property
    def n_primitives(self) -> int:
        return int(self.primitive_labels.max()) + 1 if self.n_segments else 0

    @property
    def unassigned(self) -> tuple[int, ...]:
        """Segments that fit no primitive (primitive label -1)."""
        return tuple(int(x) for x in np.flatnonzero(self.primitive_labels < 0))

    @property
    def n_behaviors(self) -> int:
        return int(self.behavior_labels.max()) + 1 if self.n_segments else 0

    @property
    def primitives(self) -> list[Primitive]:
        return [Primitive(p, self.primitive_names[p],
                          tuple(int(s) for s in np.flatnonzero(self.primitive_labels == p)))
                for p in range(self.n_primitives)]

    @property
    def behaviors(self) -> list[Behavior]:
        return [Behavior(b, self.behavior_names[b],
                         tuple(primitive_sequence(self.primitive_labels, self.behavior_labels, b,
                                                  self.breaks if self.files else None)),
                         tuple(int(s) for s in np.flatnonzero(self.behavior_labels == b)))
                for b in range(self.n_behaviors)]

    @property
    def transitions(self) -> npt.NDArray[np.float64]:
        """(P, P) float64 probability that primitive j follows primitive i."""
        # Counted within each file: a collection's files were not performed in a row.
        return transition_matrix(self.primitive_labels, self.n_primitives,
                                 self.breaks if self.files else None)

    def classify_behaviors(self, values: npt.ArrayLike, fps: float | None = None
                           ) -> npt.NDArray[np.int64] | None:
        """(T,) behaviour of each frame of a new motion over this vocabulary's channels, by
        the nearest behaviour's windowed statistics (:class:`~core.vocab.windows.
        WindowClassifier`); None for a vocabulary whose behaviours come from the meta level
        (their frames are then classified through their primitives)."""
        if self.params.get("behaviors", "meta") != "windows":
            return None
        clf = WindowClassifier(width_s=float(self.params.get("window_s", 1.0)),
                               min_run_s=float(self.params.get("min_run_s", 2.0)))
        # A vocabulary saved before the weights were introduced found its behaviours unweighted.
        weights = extent_weights(self.skeleton, self.channels,
                                 float(self.params.get("extent_weight", 0.0)))
        clf.fit(self.features, self.frame_behaviors, fps=self.fps, weights=weights,
                starts=file_starts(self.files) if self.files else None)
        return clf.predict(values, fps=self.fps if fps is None else fps)

    def frame_table(self, file: int | str | None = None) -> npt.NDArray[np.int64]:
        """(T, 4) int64 rows ``frame, segment, primitive, behavior`` (-1 outside segments).

        With ``file`` (an index in :attr:`sources` or a name), that file's rows only, its
        frames numbered from 0 in the file (segment ids stay the vocabulary's)."""
        seg = np.full(self.n_frames, -1, dtype=np.int64)
        for s, (a, b) in enumerate(self.bounds):
            seg[a:b] = s
        prim = np.where(seg >= 0, self.primitive_labels[np.maximum(seg, 0)], -1)
        table = np.stack([np.arange(self.n_frames), seg, prim, self.frame_behaviors], axis=1)
        if file is None:
            return table
        f = self.sources[self.file_index(file)]
        part = table[f.start:f.stop].copy()
        part[:, 0] -= f.start
        return part

    def labels_csv(self, file: int | str | None = None) -> str:
        """The labels CSV of :meth:`frame_table` (:func:`labels_csv`)."""
        return labels_csv(self.frame_table(file))

    def segment_table(self) -> list[dict[str, Any]]:
        """A row per segment: id, [start, end) frames, primitive, behaviour; for a
        collection also its file (index in :attr:`sources`, and name) and its [start, end)
        frames in that file."""
        rows: list[dict[str, Any]] = [
            {"id": s, "start": int(a), "end": int(b),
             "primitive": int(self.primitive_labels[s]),
             "behavior": int(self.behavior_labels[s])}
            for s, (a, b) in enumerate(self.bounds)]
        if self.files:
            for row, f in zip(rows, self.segment_file.tolist(), strict=True):
                src = self.files[f]
                row.update(file=f, file_name=src.name, file_start=row["start"] - src.start,
                           file_end=row["end"] - src.start)
        return rows

    def file_frames(self) -> npt.NDArray[np.int64]:
        """(T,) int64 index in :attr:`sources` of the file of every frame."""
        return frame_files(file_starts(self.files), self.n_frames)

    # -- edits -----------------------------------------------------------------------------
    @property
    def behavior_change(self) -> tuple[int, int] | None:
        """(before, after) number of behaviours when the last edit changed it, else None;
        after an undo the undone edit's change is ``redo_stack[-1].behaviors``."""
        return self.history[-1].behaviors if self.history else None

    @property
    def min_segment_frames(self) -> int:
        """The fewest frames an edited segment may have (the derivation's ``min_len_s``)."""
        return min_segment_frames(float(self.params.get("min_len_s", 0.2)), self.fps)

    def needs_motion(self, op: str) -> bool:
        """Whether edit ``op`` (a method name) derives the vocabulary again and so needs the
        source motion: the segment edits, and ``undo``/``redo`` of one."""
        if op == "undo":
            return bool(self.history) and self.history[-1].bounds is not None
        if op == "redo":
            return bool(self.redo_stack) and self.redo_stack[-1].bounds is not None
        return op in SEGMENT_EDITS

    def _snapshot(self, description: str, *, behaviors: tuple[int, int] | None = None,
                  bounds: bool = False) -> Edit:
        return Edit(description, tuple(int(x) for x in self.primitive_labels),
                    self.primitive_names, self.behavior_names, behaviors=behaviors,
                    bounds=tuple((int(a), int(b)) for a, b in self.bounds) if bounds else None)

    def _names_seen(self, kind: str) -> list[str]:
        """Every name of ``kind`` this vocabulary has, had, or can get back by redo."""
        states = (*self.history, *self.redo_stack)
        if kind == "primitive":
            return [*self.primitive_names, *(n for e in states for n in e.primitive_names)]
        return [*self.behavior_names, *(n for e in states for n in e.behavior_names)]

    def _fresh(self, kind: str) -> Iterator[str]:
        """Default names of ``kind`` never used in this vocabulary's history, in order."""
        seen = [_default_index(n, kind) for n in self._names_seen(kind)]
        start = max((i for i in seen if i is not None), default=-1) + 1
        return (f"{kind} {_letters(i)}" for i in itertools.count(start))

    def _record(self, new: Vocabulary, description: str, *, bounds: bool = False
                ) -> Vocabulary:
        """``new`` with this vocabulary's history plus the edit that made it; a change of the
        number of behaviours (or, re-segmenting, of primitives) is said in its description
        and kept in :attr:`Edit.behaviors`."""
        change = (self.n_behaviors, new.n_behaviors) if \
            new.n_behaviors != self.n_behaviors else None
        said = []
        if bounds and new.n_primitives != self.n_primitives:
            said.append(f"primitives {self.n_primitives} -> {new.n_primitives}")
        if change is not None:
            said.append(f"behaviours {change[0]} -> {change[1]}")
        if said:
            description += f" ({', '.join(said)})"
        entry = self._snapshot(description, behaviors=change, bounds=bounds)
        return replace(new, history=self.history + (entry,), redo_stack=())

    def _check_primitive(self, pid: Any, *, unassigned: bool = False) -> int:
        low = -1 if unassigned else 0
        if isinstance(pid, bool) or not isinstance(pid, (int, np.integer)) or \
                not low <= int(pid) < self.n_primitives:
            extra = " (-1: the unassigned segments)" if unassigned else ""
            raise EditError(f"no primitive {pid!r}; primitives are {low} to "
                            f"{self.n_primitives - 1}{extra}.")
        return int(pid)

    def _relabel(self, labels: npt.ArrayLike, names: Sequence[str], description: str,
                 *, record: bool = True) -> Vocabulary:
        """A new vocabulary with these primitive labels; behaviours recomputed."""
        labels = np.asarray(labels, dtype=np.int64)
        p = self.params
        if p.get("behaviors", "meta") == "windows":
            # Behaviours come from the motion's windows, not from the primitives: an edit of
            # primitives leaves them as they are.
            new = replace(self, primitive_labels=labels, primitive_names=tuple(names))
        else:
            res = derive_behaviors(labels, self.embedding, self.bounds, self.features,
                                   self.fps, c_ctn=p["c_ctn"], c_atn=p["c_atn"],
                                   c_offset=p["c_offset"], n_components=p["n_components"],
                                   min_run_s=p["min_run_s"], refine_s=p["refine_s"],
                                   # Vocabularies from before entry_s refined without it.
                                   entry_s=p.get("entry_s", 0.0),
                                   starts=file_starts(self.files) if self.files else None)
            # Behaviours that survive (most segments shared) keep their names.
            names_b = _carry_names(self.behavior_labels, res.segment_labels,
                                   self.behavior_names, int(res.segment_labels.max()) + 1,
                                   self._fresh("behaviour"))
            new = replace(self, primitive_labels=labels, primitive_names=tuple(names),
                          behavior_labels=res.segment_labels, frame_behaviors=res.frame_labels,
                          behavior_embedding=res.embedding, behavior_names=names_b,
                          levels=res.levels)
        return self._record(new, description) if record else new

    def merge(self, primitives: Sequence[int]) -> Vocabulary:
        """Merge primitives into the one with the smallest id (ids renumbered from 0).

        The merged primitive keeps the first one's name, or, when any of them was named by
        hand, those names joined with " + " (default names are dropped: "step + kick").
        """
        ids = sorted({self._check_primitive(p) for p in primitives})
        if len(ids) < 2:
            raise EditError("merge needs at least two different primitives; got "
                            f"{list(primitives)}.")
        lab = self.primitive_labels.copy()
        lab[np.isin(lab, ids)] = ids[0]
        keep = [p for p in range(self.n_primitives) if p not in ids[1:]]
        remap = {old: new for new, old in enumerate(keep)}
        remap[-1] = -1
        lab = np.array([remap[int(x)] for x in lab], dtype=np.int64)
        names = [self.primitive_names[p] for p in keep]
        merged = [self.primitive_names[p] for p in ids]
        given = list(dict.fromkeys(n for n in merged if not is_default_name(n)))
        names[remap[ids[0]]] = " + ".join(given) if given else merged[0]
        return self._relabel(lab, names, "merge " + " + ".join(f"P{p}" for p in ids))

    def split(self, primitive: int, segments: Sequence[int] | None = None,
              *, seed: int = 0) -> Vocabulary:
        """Split a primitive: the given segments become a new primitive (the last id), named
        with the next default name never used in this vocabulary.

        Without ``segments``, split in two by 2-means on the segments' embedding.
        ``primitive`` -1 takes the given unassigned segments (all of them may be taken)
        into a new primitive.
        """
        pid = self._check_primitive(primitive, unassigned=True)
        members = np.flatnonzero(self.primitive_labels == pid)
        if segments is None:
            if len(members) < 2:
                raise EditError(f"primitive {pid} has {len(members)} segment; a split needs "
                                "at least two.")
            _, part = kmeans2(self.embedding[members], 2, minit="++", seed=seed)
            if part.min() == part.max():
                part = (np.arange(len(members)) >= len(members) // 2).astype(int)
            chosen = members[part == 1]
        else:
            wanted = sorted({int(s) for s in segments})
            if wanted and not 0 <= wanted[0] <= wanted[-1] < self.n_segments:
                raise EditError(f"segments are 0 to {self.n_segments - 1}; got "
                                f"{[s for s in wanted if not 0 <= s < self.n_segments][:5]}.")
            chosen = np.asarray(wanted, dtype=np.int64)
            outside = sorted(set(chosen.tolist()) - set(members.tolist()))
            if outside:
                raise EditError(f"segments {outside[:10]} are not in primitive {pid}; its "
                                f"segments are {members.tolist()[:20]}.")
            if len(chosen) == 0 or (len(chosen) == len(members) and pid >= 0):
                raise EditError(f"a split needs some but not all of primitive {pid}'s "
                                f"{len(members)} segments; got {len(chosen)}.")
        lab = self.primitive_labels.copy()
        new_id = self.n_primitives
        lab[chosen] = new_id
        name = next(self._fresh("primitive"))
        what = f"{len(chosen)} unassigned segments" if pid < 0 else \
            f"P{pid}: {len(chosen)} segments"
        return self._relabel(lab, [*self.primitive_names, name],
                             f"split {what} -> P{new_id} '{name}'")

    def rename(self, primitive: int, name: str) -> Vocabulary:
        """Give a primitive a new name."""
        pid = self._check_primitive(primitive)
        name = str(name).strip()
        if not name:
            raise EditError("a name cannot be empty.")
        names = list(self.primitive_names)
        names[pid] = name
        return replace(self, primitive_names=tuple(names),
                       history=self.history + (self._snapshot(f"rename primitive {pid}"),),
                       redo_stack=())

    def rename_behavior(self, behavior: int, name: str) -> Vocabulary:
        """Give a behaviour a new name."""
        if isinstance(behavior, bool) or not isinstance(behavior, (int, np.integer)) or \
                not 0 <= behavior < self.n_behaviors:
            raise EditError(f"no behaviour {behavior!r}; behaviours are 0 to "
                            f"{self.n_behaviors - 1}.")
        name = str(name).strip()
        if not name:
            raise EditError("a name cannot be empty.")
        names = list(self.behavior_names)
        names[int(behavior)] = name
        return replace(self, behavior_names=tuple(names),
                       history=self.history + (self._snapshot(f"rename behaviour {behavior}"),),
                       redo_stack=())

    # -- edits of the segmentation -----------------------------------------------------------
    def move_boundary(self, segment: int, frame: int, *, motion: Motion) -> Vocabulary:
        """Move the boundary between segments ``segment`` and ``segment + 1`` to ``frame``
        and derive the vocabulary again (:meth:`resegment`)."""
        b = _segments.move_boundary(self.bounds, segment, frame, min_len=self.min_segment_frames)
        old = int(self.bounds[segment, 1])  # segment was checked above
        return self.resegment(b, motion=motion, description=(
            f"move the boundary between segments {segment} and {int(segment) + 1} from "
            f"frame {old} to {frame}"))

    def split_segment(self, segment: int, frame: int, *, motion: Motion) -> Vocabulary:
        """Cut segment ``segment`` in two at ``frame`` and derive the vocabulary again."""
        b = _segments.split_segment(self.bounds, segment, frame,
                                    min_len=self.min_segment_frames)
        return self.resegment(b, motion=motion,
                              description=f"split segment {segment} at frame {frame}")

    def join_segments(self, segment: int, *, motion: Motion) -> Vocabulary:
        """Make segments ``segment`` and ``segment + 1`` one and derive the vocabulary
        again."""
        b = _segments.join_segments(self.bounds, segment)
        return self.resegment(b, motion=motion,
                              description=f"join segments {segment} and {int(segment) + 1}")

    def resegment(self, bounds: npt.ArrayLike, *, motion: Motion,
                  description: str | None = None) -> Vocabulary:
        """The vocabulary derived again from ``motion`` (its source) with the same
        parameters, from these (S, 2) [start, end) segment bounds instead of a segmentation.

        Everything is derived again (exemplars, embedding, primitives, behaviours); a new
        primitive or behaviour keeps the name of the old one it shares most frames with
        (one to one), the others get default names never used before.

        Undo: the history entry keeps the replaced bounds (:attr:`Edit.bounds`) with the
        labels and names, and :meth:`undo` derives again from them. Derivation is
        deterministic (the same bounds and parameters give the same arrays, bit for bit),
        so this restores the earlier vocabulary exactly while the file stays small and
        whole on its own (no snapshot files to keep beside it); the price is one
        derivation per undo or redo (about 1 s on CMU 86_01's 4579 frames).
        """
        if np.shape(bounds) == self.bounds.shape and np.array_equal(bounds, self.bounds):
            raise EditError("these are the vocabulary's segment bounds already; nothing to "
                            "derive again.")
        fresh = self._rederive(bounds, motion, "re-segmenting")
        prim = _carry_names(self.frame_table()[:, 2], fresh.frame_table()[:, 2],
                            self.primitive_names, fresh.n_primitives, self._fresh("primitive"))
        beh = _carry_names(self.frame_behaviors, fresh.frame_behaviors, self.behavior_names,
                           fresh.n_behaviors, self._fresh("behaviour"))
        fresh = replace(fresh, primitive_names=prim, behavior_names=beh)
        if description is None:
            description = f"re-segment ({self.n_segments} -> {fresh.n_segments} segments)"
        return self._record(fresh, description, bounds=True)

    def _rederive(self, bounds: npt.ArrayLike, motion: Motion | None, what: str
                  ) -> Vocabulary:
        """A vocabulary (no history) derived from ``motion`` with this one's parameters
        and the given segment bounds."""
        from core.vocab.derive import learner_from_params  # derive imports this module

        file = self.source.get("file", "its source motion")
        if motion is None:
            raise EditError(f"{what} derives the vocabulary again and needs the motion it "
                            f"was derived from ({file}); pass motion=...")
        if motion.n_frames != self.n_frames or not np.isclose(motion.fps, self.fps):
            raise EditError(f"this motion has {motion.n_frames} frames at {motion.fps:g} Hz; "
                            f"the vocabulary was derived from {self.n_frames} frames at "
                            f"{self.fps:g} Hz ({file}). Give that motion.")
        fresh = learner_from_params(self.params).fit(
            motion, bounds=bounds, source=dict(self.source), files=self.files).vocabulary_
        if fresh.channels != self.channels or not np.allclose(fresh.features, self.features,
                                                               rtol=0, atol=1e-6):
            raise EditError("this motion's channels differ from those the vocabulary was "
                            f"derived from; give the motion of {file}.")
        return fresh

    def _restore(self, edit: Edit, motion: Motion | None) -> Vocabulary:
        base = self
        if edit.bounds is not None:
            base = self._rederive(np.array(edit.bounds, dtype=np.int64).reshape(-1, 2),
                                  motion, f"undoing or redoing '{edit.description}'")
        v = base._relabel(edit.primitive_labels, edit.primitive_names, edit.description,
                          record=False)
        names = edit.behavior_names if len(edit.behavior_names) == v.n_behaviors else \
            v.behavior_names
        return replace(v, behavior_names=tuple(names))

    def undo(self, *, motion: Motion | None = None) -> Vocabulary:
        """The vocabulary before the last edit; undoing an edit of the segmentation derives
        the vocabulary again from the earlier bounds, from ``motion``
        (:meth:`needs_motion`)."""
        if not self.history:
            raise EditError("nothing to undo.")
        last = self.history[-1]
        restored = self._restore(last, motion)
        entry = self._snapshot(last.description, behaviors=last.behaviors,
                               bounds=last.bounds is not None)
        return replace(restored, history=self.history[:-1],
                       redo_stack=self.redo_stack + (entry,))

    def redo(self, *, motion: Motion | None = None) -> Vocabulary:
        """Apply again the last undone edit (``motion`` as for :meth:`undo`)."""
        if not self.redo_stack:
            raise EditError("nothing to redo.")
        nxt = self.redo_stack[-1]
        restored = self._restore(nxt, motion)
        entry = self._snapshot(nxt.description, behaviors=nxt.behaviors,
                               bounds=nxt.bounds is not None)
        return replace(restored, history=self.history + (entry,),
                       redo_stack=self.redo_stack[:-1])

    # -- files -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON document (without arrays)."""
        return {
            "schema": SCHEMA, "version": SCHEMA_VERSION,
            "source": dict(self.source), "fps": self.fps, "frames": self.n_frames,
            "files": [f.to_dict() for f in self.files],
            "channels": list(self.channels), "parameters": dict(self.params),
            "primitives": [{"id": p.id, "name": p.name, "segments": list(p.segments),
                            "count": len(p.segments)} for p in self.primitives],
            "unassigned": list(self.unassigned),
            "behaviors": [{"id": b.id, "name": b.name, "primitives": list(b.primitives),
                           "segments": list(b.segments)} for b in self.behaviors],
            "transitions": np.round(self.transitions, 6).tolist(),
            "segments": self.segment_table(),
            "meta_levels": [lv.tolist() for lv in self.levels],
            "history": [e.public() for e in self.history],
            "redo": [e.public() for e in self.redo_stack],
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``path`` (JSON) and its arrays beside it (same name, ``.npz``).

        Each file is written to a temporary name and renamed; the ``.npz`` goes first and
        holds the JSON document too, so a crash at any step leaves the old or the new
        vocabulary readable, never a mixture. A path ending in ``.npz`` writes that file
        alone.
        """
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        side = p.with_suffix(".npz")
        arrays = {"bounds": self.bounds, "exemplars": self.exemplars,
                  "embedding": self.embedding, "features": self.features,
                  "primitive_labels": self.primitive_labels,
                  "behavior_labels": self.behavior_labels,
                  "frame_behaviors": self.frame_behaviors,
                  "behavior_embedding": self.behavior_embedding}
        for i, lv in enumerate(self.levels):
            arrays[f"level_{i}"] = lv
        if self.skeleton is not None:
            arrays.update(skeleton_arrays(self.skeleton))
        for kind, stack in (("history", self.history), ("redo", self.redo_stack)):
            for i, e in enumerate(stack):
                arrays[f"{kind}_{i}_labels"] = np.asarray(e.primitive_labels, dtype=np.int64)
                if e.bounds is not None:
                    arrays[f"{kind}_{i}_bounds"] = np.asarray(e.bounds, dtype=np.int64
                                                              ).reshape(-1, 2)
        doc = self.to_dict()
        doc["arrays"] = side.name
        doc["revision"] = uuid.uuid4().hex
        doc["root_position"] = None if self.root_position is None else list(self.root_position)
        doc["history"] = [{**e.public(), "primitive_names": list(e.primitive_names),
                           "behavior_names": list(e.behavior_names)} for e in self.history]
        doc["redo"] = [{**e.public(), "primitive_names": list(e.primitive_names),
                        "behavior_names": list(e.behavior_names)} for e in self.redo_stack]
        text = json.dumps(doc, indent=1) + "\n"
        arrays[DOCUMENT] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
        atomic_write_bytes(side, _npz_bytes(arrays))
        if p.suffix.lower() != ".npz":
            atomic_write_text(p, text)
        return p


def _npz_bytes(arrays: Mapping[str, npt.NDArray[Any]]) -> bytes:
    """The ``.npz`` of ``arrays``, stored without compression: every edit saves, and the
    float arrays that make most of it deflate by only ~10% at several times the cost."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub: allow_pickle
    return buf.getvalue()


def labels_csv(table: npt.ArrayLike) -> str:
    """The labels CSV (``p2v derive --labels-out``, the page's download) of a (T, 4) frame
    table: the header ``frame,segment,primitive,behavior`` and a row per frame."""
    lines = ["frame,segment,primitive,behavior"]
    lines += [",".join(str(int(v)) for v in row) for row in np.asarray(table)]
    return "\n".join(lines) + "\n"


def _xyz(values: Any) -> tuple[float, float, float]:
    """A saved (3,) position as a tuple of floats."""
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def load_vocabulary(path: str | os.PathLike[str]) -> Vocabulary:
    """Read a vocabulary written by :meth:`Vocabulary.save`: its JSON, or its ``.npz`` alone.

    When the JSON and its sidecar disagree on the revision (a save interrupted between its
    two renames), the sidecar's own copy of the document is used: it belongs to its arrays.
    """
    p = Path(path)
    if not p.is_file():
        raise FormatError("file not found", path=p)
    if p.suffix.lower() == ".npz":
        side, doc = p, None
    else:
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise FormatError(f"not a JSON vocabulary ({e})", path=p) from None
        if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
            raise FormatError(f"not a p2v vocabulary (expected \"schema\": \"{SCHEMA}\")",
                              path=p)
        side = p.parent / Path(str(doc.get("arrays", p.with_suffix(".npz").name))).name
        if not side.is_file():
            raise FormatError(f"its arrays file {side.name} is missing; keep it beside the "
                              "JSON", path=p)
    try:
        arr = read_arrays(side)
    except FormatError as e:
        raise FormatError(f"its arrays file {side.name}: {e.message}", path=p) from None
    own = arr.pop(DOCUMENT, None)
    if own is not None:
        try:
            own = json.loads(own.tobytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise FormatError(f"the document inside {side.name} is damaged ({e})",
                              path=p) from None
        if doc is None or not isinstance(own, dict) or \
                own.get("revision") != doc.get("revision"):
            doc = own
    if doc is None:
        raise FormatError("this .npz holds no vocabulary document; open the vocabulary's "
                          ".json", path=p)
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise FormatError(f"not a p2v vocabulary (expected \"schema\": \"{SCHEMA}\")", path=p)
    if doc.get("version") != SCHEMA_VERSION:
        raise FormatError(f"vocabulary version {doc.get('version')!r}; this p2v reads version "
                          f"{SCHEMA_VERSION}", path=p)
    try:
        levels = tuple(arr[f"level_{i}"] for i in range(len(doc.get("meta_levels", []))))

        def edits(kind: str) -> tuple[Edit, ...]:
            return tuple(Edit(e["description"], tuple(arr[f"{kind}_{i}_labels"].tolist()),
                              tuple(e["primitive_names"]), tuple(e["behavior_names"]),
                              behaviors=_counts(e.get("behavior_counts")),
                              bounds=_edit_bounds(arr.get(f"{kind}_{i}_bounds")))
                         for i, e in enumerate(doc.get(kind, [])))

        return Vocabulary(
            fps=float(doc["fps"]), n_frames=int(doc["frames"]), channels=tuple(doc["channels"]),
            bounds=arr["bounds"], exemplars=arr["exemplars"], embedding=arr["embedding"],
            features=arr["features"], primitive_labels=arr["primitive_labels"],
            primitive_names=tuple(x["name"] for x in doc["primitives"]),
            behavior_labels=arr["behavior_labels"], frame_behaviors=arr["frame_behaviors"],
            behavior_embedding=arr["behavior_embedding"],
            behavior_names=tuple(x["name"] for x in doc["behaviors"]), levels=levels,
            params=doc.get("parameters", {}), source=doc.get("source", {}),
            history=edits("history"), redo_stack=edits("redo"),
            skeleton=skeleton_from_arrays(arr),
            root_position=None if doc.get("root_position") is None
            else _xyz(doc["root_position"]),
            # A vocabulary saved before collections is of one motion.
            files=tuple(SourceFile.from_dict(f) for f in doc.get("files") or ()))
    except FormatError as e:
        raise FormatError(e.message, path=p) from None
    except (KeyError, ValueError, TypeError, OSError) as e:
        raise FormatError(f"inconsistent vocabulary ({type(e).__name__}: {e})", path=p) from None


def _counts(value: Any) -> tuple[int, int] | None:
    """A history entry's ``behavior_counts``: null or two whole numbers."""
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2 or \
            not all(isinstance(x, int) and not isinstance(x, bool) for x in value):
        raise ValueError(f"behavior_counts must be null or two whole numbers; got {value!r}")
    return int(value[0]), int(value[1])


def _edit_bounds(value: npt.NDArray[Any] | None) -> tuple[tuple[int, int], ...] | None:
    """A history entry's replaced segment bounds, (S, 2) integers, or None."""
    if value is None:
        return None
    if value.ndim != 2 or value.shape[1] != 2 or value.dtype.kind not in "iu":
        raise ValueError(f"an edit's segment bounds must be (S, 2) integers; got shape "
                         f"{value.shape}, dtype {value.dtype}")
    return tuple((int(a), int(b)) for a, b in value)
