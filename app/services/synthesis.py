"""Synthesis for the API and the viewer: forward models cached per vocabulary version."""

from __future__ import annotations

import json
import os
import secrets
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from app.services.store import SYNTHESIZED, SessionNotFound
from app.services.vocab_service import VocabularyService
from core.errors import DataError
from core.io import atomic_write_text, save_motion
from core.params import SynthesisParams
from core.vocab.export import to_motion
from core.vocab.forward import ForwardModels, Synthesis
from core.vocab.usecases import synthesize
from core.vocab.vocabulary import Vocabulary

__all__ = ["SynthesisService", "MOTION_FORMATS"]

MOTION_FORMATS = (".bvh", ".csv")
"""What a saved synthesis is written as: BVH, or CSV for a vocabulary without a skeleton."""


class SynthesisService:
    """Builds forward models once per vocabulary and synthesises motions from them."""

    def __init__(self, vocab: VocabularyService) -> None:
        self.vocab = vocab
        self._lock = threading.Lock()
        self._models: dict[str, tuple[int, ForwardModels]] = {}

    def models(self, sid: str) -> tuple[Vocabulary, ForwardModels]:
        v = self.vocab.get(sid)
        with self._lock:
            hit = self._models.get(sid)
            if hit is not None and hit[0] == id(v):
                return v, hit[1]
        models = ForwardModels().fit(v)
        with self._lock:
            self._models[sid] = (id(v), models)
        return v, models

    def synthesize(self, sid: str, *, primitive: int | None = None,
                   behavior: int | None = None, start_frame: int | None = None,
                   frames: int | None = None, seed: int | None = None) -> tuple[Vocabulary,
                                                                                 Synthesis]:
        params = SynthesisParams.from_options({"frames": frames, "seed": seed})
        if (primitive is None) == (behavior is None):
            raise DataError("give exactly one of 'primitive' or 'behavior'.")
        v, models = self.models(sid)
        start = None
        if start_frame is not None:
            if not 0 <= start_frame < v.n_frames:
                raise DataError(f"start_frame must be 0 to {v.n_frames - 1}; got {start_frame}.")
            start = v.features[start_frame]
        if primitive is not None and not 0 <= primitive < v.n_primitives:
            raise DataError(f"no primitive {primitive}; primitives are 0 to "
                            f"{v.n_primitives - 1}.")
        if behavior is not None and not 0 <= behavior < v.n_behaviors:
            raise DataError(f"no behaviour {behavior}; behaviours are 0 to "
                            f"{v.n_behaviors - 1}.")
        assert isinstance(params, SynthesisParams)
        return v, synthesize(models, primitive=primitive, behavior=behavior, start=start,
                             params=params)

    def save(self, sid: str, v: Vocabulary, synth: Synthesis, *, primitive: int | None = None,
             behavior: int | None = None, seed: int | None = None
             ) -> tuple[str, dict[str, Any]]:
        """Write the synthesis in the session's ``synthesized/`` folder, as BVH (CSV for a
        vocabulary without a skeleton), with a ``.json`` beside it saying what it is.

        Returns:
            The file's name and the API's answer (channels, fps, values per frame, the
            primitive of each frame, whether the end region was reached).
        """
        label = v.primitive_names[primitive] if primitive is not None else \
            v.behavior_names[behavior]  # type: ignore[index]
        name = self.write(sid, v, synth.values,
                          f"P{primitive}" if primitive is not None else f"B{behavior}",
                          {"primitive": primitive, "behavior": behavior, "label": label,
                           "seed": seed, "reached_end": bool(synth.reached_end)})
        body = {"channels": list(v.channels), "fps": v.fps,
                "values": np.round(synth.values, 6).tolist(),
                "primitives": synth.primitives.tolist(), "reached_end": synth.reached_end}
        return name, body

    def write(self, sid: str, v: Vocabulary, values: npt.NDArray[np.float64], stem: str,
              note: dict[str, Any]) -> str:
        """Write (T, D) ``values`` of vocabulary ``v`` in the session's ``synthesized/``
        folder as ``STEM-XXXXXXXX.bvh`` (``.csv`` without a skeleton) with ``note`` (plus
        name, frames, fps, created) in a ``.json`` beside it; returns the file's name."""
        motion = to_motion(values, v)
        folder = self.folder(sid)
        folder.mkdir(exist_ok=True)
        suffix = ".bvh" if motion.skeleton is not None else ".csv"
        name = f"{stem}-{secrets.token_hex(4)}{suffix}"
        # The motion under a hidden name first: a listing never offers a half-written file.
        part = folder / f".{name}"
        try:
            save_motion(motion, part)
            os.replace(part, folder / name)
        finally:
            part.unlink(missing_ok=True)
        meta = {"name": name, **note, "frames": int(len(values)), "fps": float(v.fps),
                "created": time.time()}
        atomic_write_text(folder / f"{name}.json", json.dumps(meta) + "\n")
        return name

    def folder(self, sid: str) -> Path:
        return self.vocab.store.folder(sid) / SYNTHESIZED

    def count(self, sid: str) -> int:
        """How many syntheses :meth:`saved` lists, without reading their notes."""
        try:
            return sum(1 for p in self.folder(sid).iterdir() if not p.name.startswith(".")
                       and p.suffix.lower() in MOTION_FORMATS)
        except OSError:  # none yet, or the session was just deleted
            return 0

    def saved(self, sid: str) -> list[dict[str, Any]]:
        """The saved syntheses of a session, newest first: ``name``, ``created`` [s since
        the epoch], ``size`` [bytes], and, when its ``.json`` says (saves since it is
        written), ``primitive`` or ``behavior``, ``label``, ``frames``, ``fps``."""
        self.vocab.store.get(sid)
        out = []
        folder = self.folder(sid)
        try:
            paths = list(folder.iterdir())
        except OSError:  # none yet
            paths = []
        for path in paths:
            if path.name.startswith(".") or path.suffix.lower() not in MOTION_FORMATS:
                continue
            try:
                st = path.stat()
            except OSError:
                continue  # deleted meanwhile
            item: dict[str, Any] = {"name": path.name, "created": st.st_mtime,
                                    "size": st.st_size, "primitive": None, "behavior": None,
                                    "label": None, "frames": None, "fps": None}
            try:
                meta = json.loads((folder / f"{path.name}.json").read_text(encoding="utf-8"))
                item.update({k: meta[k] for k in ("primitive", "behavior", "label", "frames",
                                                  "fps", "created") if k in meta})
            except (OSError, ValueError, TypeError):
                pass  # an older save, or a damaged note: the file itself is still offered
            out.append(item)
        return sorted(out, key=lambda i: -float(i["created"] or 0))

    def path(self, sid: str, name: str) -> Path:
        """The file of the saved synthesis ``name``.

        Raises:
            SessionNotFound: 404 for a name that is not one of :meth:`saved`'s.
        """
        self.vocab.store.get(sid)
        path = self.folder(sid) / name
        if "/" in name or "\\" in name or name.startswith(".") or \
                Path(name).suffix.lower() not in MOTION_FORMATS or not path.is_file():
            raise SessionNotFound(f"no synthesized motion {name[:80]!r} in session {sid}; "
                                  f"GET /api/sessions/{sid}/synthesized lists them.")
        return path
