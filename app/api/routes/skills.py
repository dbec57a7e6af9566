"""Skill programs performed with a session's vocabulary."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from pydantic import BaseModel, ConfigDict, Field

from app.api.deps import CurrentSessionDep
from app.services.skills import MAX_PROGRAM, perform_program, save_performance

router = APIRouter(prefix="/api/sessions/{session_id}", tags=["skills"])


class PerformRequest(BaseModel):
    """The arguments of ``p2v perform``; ``start_frame`` is a frame of the session's motion."""

    model_config = ConfigDict(extra="forbid")
    program: str = Field(min_length=1, max_length=MAX_PROGRAM,
                         examples=["primitive A x3; P2(at=0.8,0); B1"])
    start_frame: int | None = Field(default=None, ge=0)
    max_transition: int | None = Field(default=None, ge=1, le=1_000_000)


@router.post("/perform")
def perform(body: PerformRequest, request: Request,
            session: CurrentSessionDep) -> dict[str, Any]:
    """Perform a skill program (steps by name or id, ``xN`` repeats, ``(at=...)`` adverbs),
    the steps joined by the flow fields. Saved with the session's syntheses: ``name`` and
    ``download``. A program that does not parse, names what the vocabulary lacks or has a
    step whose start cannot be reached answers 422, naming the column or the step."""
    service = request.app.state.synthesis
    v, perf = perform_program(service, session.id, body.program,
                              start_frame=body.start_frame, max_transition=body.max_transition)
    name, doc = save_performance(service, session.id, v, perf, body.program)
    doc["name"] = name
    doc["download"] = f"/api/sessions/{session.id}/synthesized/{name}"
    return doc
