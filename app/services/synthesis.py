"""Synthesis for the API and the viewer: forward models cached per vocabulary version."""

from __future__ import annotations

import secrets
import threading
from typing import Any

import numpy as np

from app.services.vocab_service import VocabularyService
from core.errors import DataError
from core.io import save_motion
from core.vocab.export import to_motion
from core.vocab.forward import ForwardModels, Synthesis
from core.vocab.vocabulary import Vocabulary

__all__ = ["SynthesisService"]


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
        if (primitive is None) == (behavior is None):
            raise DataError("give exactly one of 'primitive' or 'behavior'.")
        v, models = self.models(sid)
        start = None
        if start_frame is not None:
            if not 0 <= start_frame < v.n_frames:
                raise DataError(f"start_frame must be 0 to {v.n_frames - 1}; got {start_frame}.")
            start = v.features[start_frame]
        if primitive is not None:
            if not 0 <= primitive < v.n_primitives:
                raise DataError(f"no primitive {primitive}; primitives are 0 to "
                                f"{v.n_primitives - 1}.")
            return v, models.synthesize(primitive, start, frames)
        if not 0 <= behavior < v.n_behaviors:
            raise DataError(f"no behaviour {behavior}; behaviours are 0 to "
                            f"{v.n_behaviors - 1}.")
        return v, models.synthesize_behavior(behavior, start, frames, seed=seed,
                                             mode="likely" if seed is None else "sample")

    def save(self, sid: str, v: Vocabulary, synth: Synthesis) -> tuple[str, dict[str, Any]]:
        """Write the synthesis as BVH in the session's ``synthesized/`` folder."""
        motion = to_motion(synth.values, v)
        folder = self.vocab.store.folder(sid) / "synthesized"
        folder.mkdir(exist_ok=True)
        name = f"{secrets.token_hex(4)}.bvh"
        if motion.skeleton is not None:
            save_motion(motion, folder / name)
        else:
            name = name.replace(".bvh", ".csv")
            save_motion(motion, folder / name)
        body = {"channels": list(v.channels), "fps": v.fps,
                "values": np.round(synth.values, 6).tolist(),
                "primitives": synth.primitives.tolist(), "reached_end": synth.reached_end}
        return name, body
