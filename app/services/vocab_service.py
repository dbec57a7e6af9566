"""Vocabulary reads and edits shared by the HTTP API and the viewer, one lock per session."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.errors import P2V_ERRORS, AppError
from app.services.store import SessionStore
from core.errors import EditError
from core.motion import Motion
from core.vocab.vocabulary import SEGMENT_EDITS, Vocabulary, load_vocabulary

__all__ = ["VocabularyService", "NoVocabulary", "vocabulary_public", "EDITS", "SEGMENT_EDITS"]

EDITS = ("merge", "split", "rename", "rename_behavior", "undo", "redo")
"""The edits of labels and names (:meth:`VocabularyService.edit`)."""

Listener = Callable[[str, Vocabulary], None]


class NoVocabulary(AppError):
    """The session has not been derived yet."""


def vocabulary_public(v: Vocabulary) -> dict[str, Any]:
    """The JSON the API returns: primitives, unassigned segments, behaviours, transitions,
    segment table, history (each entry with ``behavior_counts``, [before, after] when the
    edit changed the number of behaviours, and ``resegmented``)."""
    doc = v.to_dict()
    out = {k: doc[k] for k in ("primitives", "unassigned", "behaviors", "transitions",
                               "segments", "files",
                               "channels", "fps", "frames", "history", "redo", "meta_levels")}
    # The shortest segment an edit of the segmentation may leave, in frames.
    out["min_segment_frames"] = v.min_segment_frames
    return out


class VocabularyService:
    """Loads, caches, edits and saves each session's vocabulary; tells listeners of changes."""

    def __init__(self, store: SessionStore) -> None:
        self.store = store
        # Re-entrant: an edit reads the vocabulary under the same lock it writes under.
        self._locks: dict[str, threading.RLock] = {}
        self._cache: dict[str, tuple[float, Vocabulary]] = {}
        self._guard = threading.Lock()
        self._listeners: list[Listener] = []
        # The motion of each session, read once for edits that derive again (~0.6 s to
        # parse 86_01), keyed by the file's path, size and mtime so a new upload is re-read.
        self._motions: dict[str, tuple[tuple[str, int, int], Motion]] = {}

    def subscribe(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def _lock(self, sid: str) -> threading.RLock:
        with self._guard:
            return self._locks.setdefault(sid, threading.RLock())

    def path(self, sid: str) -> Path:
        return self.store.vocabulary_path(sid)

    def get(self, sid: str) -> Vocabulary:
        self.store.get(sid)
        path = self.path(sid)
        if not path.is_file():
            raise NoVocabulary(f"session {sid} has no vocabulary yet; POST "
                               f"/api/sessions/{sid}/derive first.")
        # Not under the session's edit lock: a read must not wait for an edit that derives
        # the vocabulary again (seconds); it gets the saved one. Saves are atomic, so a read
        # racing a save loads the old or the new file whole.
        mtime = path.stat().st_mtime
        with self._guard:
            hit = self._cache.get(sid)
        if hit is not None and hit[0] == mtime:
            return hit[1]
        vocab = load_vocabulary(path)
        with self._guard:
            self._cache[sid] = (mtime, vocab)
        return vocab

    def edit(self, sid: str, op: str, **kwargs: Any) -> Vocabulary:
        """Apply ``merge``, ``split``, ``rename``, ``rename_behavior``, ``undo`` or ``redo``.

        Undoing or redoing an edit of the segmentation derives the vocabulary again (from
        the session's motion, as :meth:`resegment` does).
        """
        if op not in EDITS:
            raise EditError(f"no edit {op!r}; edits are {list(EDITS)}, and the edits of "
                            f"the segmentation {list(SEGMENT_EDITS)} go through resegment.")
        return self._apply(sid, op, kwargs)

    def resegment(self, sid: str, op: str, **kwargs: Any) -> Vocabulary:
        """Edit the segmentation and derive the vocabulary again from the new bounds.

        ``op`` is ``move_boundary`` (``segment``, ``frame``: the boundary between segment
        and segment + 1 moves to frame), ``split_segment`` (``segment``, ``frame``),
        ``join_segments`` (``segment``, with the next) or ``resegment`` (``bounds``, (S, 2)
        [start, end) frames). Runs under the session's lock like :meth:`edit` (about 1 s
        for CMU 86_01, and the motion's parse once) and saves atomically; ``undo`` through
        :meth:`edit` restores the vocabulary before it exactly.
        """
        if op not in SEGMENT_EDITS:
            raise EditError(f"no segmentation edit {op!r}; they are {list(SEGMENT_EDITS)}.")
        return self._apply(sid, op, kwargs)

    def _apply(self, sid: str, op: str, kwargs: dict[str, Any]) -> Vocabulary:
        if self.store.get(sid).state == "deriving":
            from app.services.jobs import JobConflict

            raise JobConflict("a derivation of this session is running; edit when it is done.")
        # Read, apply and save under one lock: reading first would let two concurrent edits
        # start from the same vocabulary and the second save drop the first edit.
        with self._lock(sid):
            current = self.get(sid)
            if current.needs_motion(op):
                kwargs = {**kwargs, "motion": self.motion(sid)}
            new = getattr(current, op)(**kwargs)
            new.save(self.path(sid))
            mtime = self.path(sid).stat().st_mtime
            with self._guard:
                self._cache[sid] = (mtime, new)
        self.notify(sid, new)
        return new

    def motion(self, sid: str) -> Motion:
        """The session's motion (cached while its file is unchanged); the viewer and the
        segmentation edits share it, so a motion is parsed once."""
        s = self.store.get(sid)
        if s.motion is None:
            raise EditError(f"session {sid} has no motion file yet (a capture session gets "
                            "one when its capture has run).")
        # Of a collection: its files one after another (what its vocabulary's frames count).
        stats = [self.store.input_path(sid, f).stat() for f in s.motion_files]
        key = (",".join(s.motion_files), sum(st.st_size for st in stats),
               max(st.st_mtime_ns for st in stats))
        with self._guard:
            hit = self._motions.get(sid)
        if hit is not None and hit[0] == key:
            return hit[1]
        motion = self.store.load_motion(sid)
        with self._guard:
            self._motions[sid] = (key, motion)
        return motion

    def notify(self, sid: str, vocab: Vocabulary | None = None) -> None:
        if vocab is None:
            try:
                vocab = self.get(sid)
            except P2V_ERRORS:
                return
        for fn in list(self._listeners):
            try:
                fn(sid, vocab)
            except Exception:  # one broken listener must not break the edit
                pass

    def forget(self, sid: str) -> None:
        with self._guard:
            self._cache.pop(sid, None)
            self._motions.pop(sid, None)
