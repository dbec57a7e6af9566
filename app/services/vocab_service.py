"""Vocabulary reads and edits shared by the HTTP API and the viewer, one lock per session."""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.services.store import SessionStore
from core.errors import CoreError
from core.vocab.vocabulary import Vocabulary, load_vocabulary

__all__ = ["VocabularyService", "NoVocabulary", "vocabulary_public"]

Listener = Callable[[str, Vocabulary], None]


class NoVocabulary(CoreError):
    """The session has not been derived yet."""


def vocabulary_public(v: Vocabulary) -> dict[str, Any]:
    """The JSON the API returns: primitives, unassigned segments, behaviours, transitions,
    segment table."""
    doc = v.to_dict()
    return {k: doc[k] for k in ("primitives", "unassigned", "behaviors", "transitions",
                                "segments",
                                "channels", "fps", "frames", "history", "redo", "meta_levels")}


class VocabularyService:
    """Loads, caches, edits and saves each session's vocabulary; tells listeners of changes."""

    def __init__(self, store: SessionStore) -> None:
        self.store = store
        # Re-entrant: an edit reads the vocabulary under the same lock it writes under.
        self._locks: dict[str, threading.RLock] = {}
        self._cache: dict[str, tuple[float, Vocabulary]] = {}
        self._guard = threading.Lock()
        self._listeners: list[Listener] = []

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
        with self._lock(sid):
            mtime = path.stat().st_mtime
            hit = self._cache.get(sid)
            if hit is not None and hit[0] == mtime:
                return hit[1]
            vocab = load_vocabulary(path)
            self._cache[sid] = (mtime, vocab)
            return vocab

    def edit(self, sid: str, op: str, **kwargs: Any) -> Vocabulary:
        """Apply ``merge``, ``split``, ``rename``, ``rename_behavior``, ``undo`` or ``redo``."""
        if self.store.get(sid).state == "deriving":
            from app.services.jobs import JobConflict

            raise JobConflict("a derivation of this session is running; edit when it is done.")
        # Read, apply and save under one lock: reading first would let two concurrent edits
        # start from the same vocabulary and the second save drop the first edit.
        with self._lock(sid):
            current = self.get(sid)
            new = getattr(current, op)(**kwargs)
            new.save(self.path(sid))
            self._cache[sid] = (self.path(sid).stat().st_mtime, new)
        self.notify(sid, new)
        return new

    def notify(self, sid: str, vocab: Vocabulary | None = None) -> None:
        if vocab is None:
            try:
                vocab = self.get(sid)
            except CoreError:
                return
        for fn in list(self._listeners):
            try:
                fn(sid, vocab)
            except Exception:  # one broken listener must not break the edit
                pass

    def forget(self, sid: str) -> None:
        with self._guard:
            self._cache.pop(sid, None)
