"""Skill programs for the API and the viewer: performed with the synthesis service's forward
models, saved beside the session's other syntheses."""

from __future__ import annotations

import json
import os
import secrets
import time
from typing import Any

import numpy as np

from app.services.synthesis import SynthesisService
from core.errors import DataError
from core.io import save_motion
from core.io._text import atomic_write_text
from core.vocab.export import to_motion
from core.vocab.program import Performance, parse_program, perform, resolve_program
from core.vocab.vocabulary import Vocabulary

__all__ = ["perform_program", "save_performance", "MAX_PROGRAM"]

MAX_PROGRAM = 10_000
"""Longest program text, in characters."""


def perform_program(synthesis: SynthesisService, sid: str, program: str, *,
                    start_frame: int | None = None, max_transition: int | None = None
                    ) -> tuple[Vocabulary, Performance]:
    """Perform ``program`` with the session's vocabulary (the grammar is checked first, so
    a syntax error costs no model fitting)."""
    if len(program) > MAX_PROGRAM:
        raise DataError(f"a program has at most {MAX_PROGRAM} characters; got {len(program)}.")
    parsed = parse_program(program)
    v, models = synthesis.models(sid)
    steps = resolve_program(parsed, v)
    start = None
    if start_frame is not None:
        if not 0 <= start_frame < v.n_frames:
            raise DataError(f"start_frame must be 0 to {v.n_frames - 1}; got {start_frame}.")
        start = v.features[start_frame]
    return v, perform(steps, models, start, max_transition=max_transition)


def save_performance(synthesis: SynthesisService, sid: str, v: Vocabulary,
                     perf: Performance, program: str) -> tuple[str, dict[str, Any]]:
    """Write the performance in the session's ``synthesized/`` folder (BVH, or CSV without a
    skeleton) with a note beside it, as :meth:`SynthesisService.save` does; its label is the
    program.

    Returns:
        The file's name and the API's answer.
    """
    motion = to_motion(perf.values, v)
    folder = synthesis.folder(sid)
    folder.mkdir(exist_ok=True)
    suffix = ".bvh" if motion.skeleton is not None else ".csv"
    name = f"program-{secrets.token_hex(4)}{suffix}"
    part = folder / f".{name}"
    try:
        save_motion(motion, part)
        os.replace(part, folder / name)
    finally:
        part.unlink(missing_ok=True)
    label = "; ".join(perf.labels)
    meta = {"name": name, "primitive": None, "behavior": None, "label": label,
            "program": program, "frames": int(len(perf.values)), "fps": float(v.fps),
            "reached_end": bool(perf.reached_end), "created": time.time()}
    atomic_write_text(folder / f"{name}.json", json.dumps(meta) + "\n")
    body = {"channels": list(v.channels), "fps": v.fps,
            "values": np.round(perf.values, 6).tolist(),
            "primitives": perf.primitives.tolist(), "steps": perf.steps.tolist(),
            "transition": perf.transition.tolist(), "switches": perf.switches.tolist(),
            "labels": list(perf.labels), "reached_end": perf.reached_end}
    return name, body
