"""Synthesis from a session's vocabulary, and the motions synthesised so far."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, Response
from pydantic import Field

from app.api.deps import CurrentSessionDep
from app.api.routes.downloads import download_name, send_file
from app.parameters import request_model
from app.schemas import SynthesizedPublic
from core.params import SynthesisParams

router = APIRouter(prefix="/api/sessions/{session_id}", tags=["synthesis"])


SynthesizeRequest = request_model(
    SynthesisParams, "SynthesizeRequest",
    "The options of ``p2v synthesize`` (:class:`core.params.SynthesisParams`); give "
    "``primitive`` or ``behavior``; ``start_frame`` is a frame of the session's motion.",
    primitive=(int | None, None), behavior=(int | None, None),
    start_frame=(int | None, Field(default=None, ge=0)))


def _link(session_id: str, name: str) -> str:
    return f"/api/sessions/{session_id}/synthesized/{name}"


@router.post("/synthesize")
def synthesize(body: SynthesizeRequest, request: Request,
               session: CurrentSessionDep) -> dict[str, Any]:
    """A synthesised motion (values over the vocabulary's channels), saved in the session:
    ``name`` and ``download`` (BVH; CSV for a vocabulary without a skeleton)."""
    service = request.app.state.synthesis
    options = body.model_dump()
    v, synth = service.synthesize(session.id, **options)
    name, doc = service.save(session.id, v, synth, primitive=options["primitive"],
                             behavior=options["behavior"], seed=options["seed"])
    doc["name"] = name
    doc["download"] = _link(session.id, name)
    return doc


@router.get("/synthesized", response_model=list[SynthesizedPublic])
def list_synthesized(request: Request, session: CurrentSessionDep) -> list[SynthesizedPublic]:
    """The motions synthesised from this session's vocabulary, newest first, each with what
    it is (primitive or behaviour, and its name then) and its download."""
    return [SynthesizedPublic(**item, download=_link(session.id, item["name"]))
            for item in request.app.state.synthesis.saved(session.id)]


@router.get("/synthesized/{name}", response_class=FileResponse)
def download(name: str, request: Request, session: CurrentSessionDep) -> Response:
    """A synthesised motion, as ``NAME-<file>`` (BVH, or CSV without a skeleton)."""
    path = request.app.state.synthesis.path(session.id, name)
    media = "text/csv" if path.suffix.lower() == ".csv" else "application/octet-stream"
    return send_file(path, download_name(session.name, f"-{path.name}"), media)
