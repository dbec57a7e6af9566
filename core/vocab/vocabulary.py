"""The behaviour vocabulary: primitives, behaviours, transitions, segment table, and edits.

A :class:`Vocabulary` is immutable; every edit returns a new one whose history can undo it.
Saved as JSON (schema ``p2v.vocabulary`` version 1) with the arrays in a sidecar ``.npz``.
The sidecar also holds the JSON document and both carry one revision id, so a save torn
by a crash between the two renames still reads back whole (the sidecar is written first and
wins when the revisions differ), and the ``.npz`` alone is a complete vocabulary.
"""

from __future__ import annotations

import io
import json
import os
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.cluster.vq import kmeans2

from core.errors import EditError, FormatError
from core.io._text import atomic_write_bytes, atomic_write_text
from core.io.npz import read_arrays, skeleton_arrays, skeleton_from_arrays
from core.skeleton import Skeleton
from core.vocab.behaviors import derive_behaviors, primitive_sequence
from core.vocab.features import extent_weights
from core.vocab.primitives import transition_matrix
from core.vocab.windows import WindowClassifier

__all__ = ["Vocabulary", "Primitive", "Behavior", "Edit", "SCHEMA", "SCHEMA_VERSION",
           "load_vocabulary"]

SCHEMA = "p2v.vocabulary"
SCHEMA_VERSION = 1
DOCUMENT = "document"
"""The sidecar's member holding the JSON document, (N,) uint8 UTF-8."""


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

    def __post_init__(self) -> None:
        for name, dtype in (("bounds", np.int64), ("exemplars", np.float64),
                            ("embedding", np.float64), ("features", np.float64),
                            ("primitive_labels", np.int64), ("behavior_labels", np.int64),
                            ("frame_behaviors", np.int64), ("behavior_embedding", np.float64)):
            object.__setattr__(self, name, _ro(getattr(self, name), dtype))
        object.__setattr__(self, "levels", tuple(_ro(x, np.int64) for x in self.levels))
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
                         tuple(primitive_sequence(self.primitive_labels, self.behavior_labels, b)),
                         tuple(int(s) for s in np.flatnonzero(self.behavior_labels == b)))
                for b in range(self.n_behaviors)]

    @property
    def transitions(self) -> npt.NDArray[np.float64]:
        """(P, P) float64 probability that primitive j follows primitive i."""
        return transition_matrix(self.primitive_labels, self.n_primitives)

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
        clf.fit(self.features, self.frame_behaviors, fps=self.fps, weights=weights)
        return clf.predict(values, fps=self.fps if fps is None else fps)

    def frame_table(self) -> npt.NDArray[np.int64]:
        """(T, 4) int64 rows ``frame, segment, primitive, behavior`` (-1 outside segments)."""
        seg = np.full(self.n_frames, -1, dtype=np.int64)
        for s, (a, b) in enumerate(self.bounds):
            seg[a:b] = s
        prim = np.where(seg >= 0, self.primitive_labels[np.maximum(seg, 0)], -1)
        return np.stack([np.arange(self.n_frames), seg, prim, self.frame_behaviors], axis=1)

    def segment_table(self) -> list[dict[str, int]]:
        return [{"id": s, "start": int(a), "end": int(b),
                 "primitive": int(self.primitive_labels[s]),
                 "behavior": int(self.behavior_labels[s])}
                for s, (a, b) in enumerate(self.bounds)]

    # -- edits -----------------------------------------------------------------------------
    def _snapshot(self, description: str) -> Edit:
        return Edit(description, tuple(int(x) for x in self.primitive_labels),
                    self.primitive_names, self.behavior_names)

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
            history = self.history + (self._snapshot(description),) if record else \
                self.history
            return replace(self, primitive_labels=labels, primitive_names=tuple(names),
                           history=history, redo_stack=() if record else self.redo_stack)
        res = derive_behaviors(labels, self.embedding, self.bounds, self.features, self.fps,
                               c_ctn=p["c_ctn"], c_atn=p["c_atn"], c_offset=p["c_offset"],
                               n_components=p["n_components"], min_run_s=p["min_run_s"],
                               refine_s=p["refine_s"])
        # Keep the names of behaviours that survive (most segments shared).
        old = self.behavior_labels
        names_b = []
        used: set[int] = set()
        for b in range(int(res.segment_labels.max()) + 1):
            overlap = np.bincount(old[res.segment_labels == b], minlength=self.n_behaviors)
            best = int(np.argmax(overlap))
            if overlap[best] > 0 and best not in used:
                used.add(best)
                names_b.append(self.behavior_names[best])
            else:
                names_b.append(f"behavior {b}")
        history = self.history + (self._snapshot(description),) if record else self.history
        return replace(self, primitive_labels=labels, primitive_names=tuple(names),
                       behavior_labels=res.segment_labels, frame_behaviors=res.frame_labels,
                       behavior_embedding=res.embedding, behavior_names=tuple(names_b),
                       levels=res.levels, history=history,
                       redo_stack=() if record else self.redo_stack)

    def merge(self, primitives: Sequence[int]) -> Vocabulary:
        """Merge primitives into the one with the smallest id (ids renumbered from 0)."""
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
        return self._relabel(lab, names, f"merge primitives {ids}")

    def split(self, primitive: int, segments: Sequence[int] | None = None,
              *, seed: int = 0) -> Vocabulary:
        """Split a primitive: the given segments become a new primitive (the last id).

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
        lab[chosen] = self.n_primitives
        names = list(self.primitive_names) + [f"primitive {self.n_primitives}"]
        what = "the unassigned segments" if pid < 0 else f"primitive {pid}"
        return self._relabel(lab, names, f"split {what} ({len(chosen)} segments)")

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
        if not isinstance(behavior, (int, np.integer)) or not 0 <= behavior < self.n_behaviors:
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

    def _restore(self, edit: Edit) -> Vocabulary:
        v = self._relabel(edit.primitive_labels, edit.primitive_names, edit.description,
                          record=False)
        names = edit.behavior_names if len(edit.behavior_names) == v.n_behaviors else \
            v.behavior_names
        return replace(v, behavior_names=tuple(names))

    def undo(self) -> Vocabulary:
        """The vocabulary before the last edit."""
        if not self.history:
            raise EditError("nothing to undo.")
        last = self.history[-1]
        restored = self._restore(last)
        return replace(restored, history=self.history[:-1],
                       redo_stack=self.redo_stack + (self._snapshot(last.description),))

    def redo(self) -> Vocabulary:
        """Apply again the last undone edit."""
        if not self.redo_stack:
            raise EditError("nothing to redo.")
        nxt = self.redo_stack[-1]
        restored = self._restore(nxt)
        return replace(restored, history=self.history + (self._snapshot(nxt.description),),
                       redo_stack=self.redo_stack[:-1])

    # -- files -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON document (without arrays)."""
        return {
            "schema": SCHEMA, "version": SCHEMA_VERSION,
            "source": dict(self.source), "fps": self.fps, "frames": self.n_frames,
            "channels": list(self.channels), "parameters": dict(self.params),
            "primitives": [{"id": p.id, "name": p.name, "segments": list(p.segments),
                            "count": len(p.segments)} for p in self.primitives],
            "unassigned": list(self.unassigned),
            "behaviors": [{"id": b.id, "name": b.name, "primitives": list(b.primitives),
                           "segments": list(b.segments)} for b in self.behaviors],
            "transitions": np.round(self.transitions, 6).tolist(),
            "segments": self.segment_table(),
            "meta_levels": [lv.tolist() for lv in self.levels],
            "history": [{"description": e.description} for e in self.history],
            "redo": [{"description": e.description} for e in self.redo_stack],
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
        doc = self.to_dict()
        doc["arrays"] = side.name
        doc["revision"] = uuid.uuid4().hex
        doc["root_position"] = None if self.root_position is None else list(self.root_position)
        doc["history"] = [{"description": e.description, "primitive_names":
                           list(e.primitive_names), "behavior_names": list(e.behavior_names)}
                          for e in self.history]
        doc["redo"] = [{"description": e.description, "primitive_names":
                        list(e.primitive_names), "behavior_names": list(e.behavior_names)}
                       for e in self.redo_stack]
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
    np.savez(buf, **arrays)
    return buf.getvalue()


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
                              tuple(e["primitive_names"]), tuple(e["behavior_names"]))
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
            else tuple(float(x) for x in doc["root_position"]))
    except FormatError as e:
        raise FormatError(e.message, path=p) from None
    except (KeyError, ValueError, TypeError, OSError) as e:
        raise FormatError(f"inconsistent vocabulary ({type(e).__name__}: {e})", path=p) from None
