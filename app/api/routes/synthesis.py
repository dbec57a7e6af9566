"""Synthesis from a session's vocabulary."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel, ConfigDict, Field

from app.api.deps import CurrentSessionDep
from app.services.store import SessionNotFound

router = APIRouter(prefix="/api/sessions/{session_id}", tags=["synthesis"])


class SynthesizeRequest(BaseModel):
    """The options of ``p2v synthesize``; ``start_frame`` is a frame of the session's motion."""

    model_config = ConfigDict(extra="forbid")
    primitive: int | None = None
    behavior: int | None = None
    start_frame: int | None = Field(default=None, ge=0)
    frames: int | None = Field(default=None, ge=1, le=1_000_000)
    seed: int | None = Field(default=None, ge=0, lt=2**63)


@router.post("/synthesize")
def synthesize(body: SynthesizeRequest, request: Request,
               session: CurrentSessionDep) -> dict[str, Any]:
    """A synthesised motion (values over the vocabulary's channels) and its BVH download."""
    service = request.app.state.synthesis
    v, synth = service.synthesize(session.id, **body.model_dump())
    name, doc = service.save(session.id, v, synth)
    doc["download"] = f"/api/sessions/{session.id}/synthesized/{name}"
    return doc


@router.get("/synthesized/{name}", response_class=FileResponse)
def download(name: str, request: Request, session: CurrentSessionDep) -> FileResponse:
    folder = request.app.state.store.folder(session.id) / "synthesized"
    path = folder / name
    if "/" in name or name.startswith(".") or not path.is_file():
        raise SessionNotFound(f"no synthesized motion {name!r} in session {session.id}.")
    return FileResponse(path, filename=f"{session.name}-{name}")
