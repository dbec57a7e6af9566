"""Skill programs for the API and the viewer: performed with the synthesis service's forward
models, saved beside the session's other syntheses."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.services.synthesis import SynthesisService
from core.errors import DataError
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
    name = synthesis.write(sid, v, perf.values, "program",
                           {"primitive": None, "behavior": None,
                            "label": "; ".join(perf.labels), "program": program,
                            "reached_end": bool(perf.reached_end)})
    body = {"channels": list(v.channels), "fps": v.fps,
            "values": np.round(perf.values, 6).tolist(),
            "primitives": perf.primitives.tolist(), "steps": perf.steps.tolist(),
            "transition": perf.transition.tolist(), "switches": perf.switches.tolist(),
            "labels": list(perf.labels), "reached_end": perf.reached_end}
    return name, body
