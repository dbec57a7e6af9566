"""A session's vocabulary: read, edit (merge, split, rename, undo, redo), download."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.responses import FileResponse

from app.api.deps import CurrentSessionDep, VocabDep
from app.schemas import MergeRequest, RenameRequest, SplitRequest
from app.services.vocab_service import vocabulary_public

router = APIRouter(prefix="/api/sessions/{session_id}/vocabulary", tags=["vocabulary"])


@router.get("")
def get_vocabulary(session: CurrentSessionDep, vocab: VocabDep) -> dict[str, Any]:
    """Primitives (id, name, segment ids), behaviours, transition matrix, segment table."""
    return vocabulary_public(vocab.get(session.id))


@router.post("/merge")
def merge(body: MergeRequest, session: CurrentSessionDep, vocab: VocabDep) -> dict[str, Any]:
    return vocabulary_public(vocab.edit(session.id, "merge", primitives=body.primitives))


@router.post("/split")
def split(body: SplitRequest, session: CurrentSessionDep, vocab: VocabDep) -> dict[str, Any]:
    """The given segments become a new primitive; without segments, split in two."""
    return vocabulary_public(vocab.edit(session.id, "split", primitive=body.primitive,
                                        segments=body.segments))


@router.post("/rename")
def rename(body: RenameRequest, session: CurrentSessionDep, vocab: VocabDep) -> dict[str, Any]:
    if (body.primitive is None) == (body.behavior is None):
        from core.errors import EditError

        raise EditError("name exactly one of 'primitive' or 'behavior' to rename.")
    if body.primitive is not None:
        return vocabulary_public(vocab.edit(session.id, "rename", primitive=body.primitive,
                                            name=body.name))
    return vocabulary_public(vocab.edit(session.id, "rename_behavior", behavior=body.behavior,
                                        name=body.name))


@router.post("/undo")
def undo(session: CurrentSessionDep, vocab: VocabDep) -> dict[str, Any]:
    return vocabulary_public(vocab.edit(session.id, "undo"))


@router.post("/redo")
def redo(session: CurrentSessionDep, vocab: VocabDep) -> dict[str, Any]:
    return vocabulary_public(vocab.edit(session.id, "redo"))


@router.get("/download", response_class=FileResponse)
def download(session: CurrentSessionDep, vocab: VocabDep) -> FileResponse:
    """The vocabulary JSON (``?arrays`` is at ``/download/arrays``)."""
    vocab.get(session.id)
    return FileResponse(vocab.path(session.id), media_type="application/json",
                        filename=f"{session.name}-vocabulary.json")


@router.get("/download/arrays", response_class=FileResponse)
def download_arrays(session: CurrentSessionDep, vocab: VocabDep) -> FileResponse:
    """The vocabulary's arrays (``.npz`` sidecar of the JSON)."""
    vocab.get(session.id)
    return FileResponse(vocab.path(session.id).with_suffix(".npz"),
                        media_type="application/octet-stream",
                        filename=f"{session.name}-vocabulary.npz")
