"""A session's vocabulary: read, edit (merge, split, rename, undo, redo), download."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter
from fastapi.responses import FileResponse, Response

from app.api.deps import CurrentSessionDep, VocabDep
from app.api.routes.downloads import download_name, send_file, send_text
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
def download(session: CurrentSessionDep, vocab: VocabDep) -> Response:
    """The vocabulary's JSON document, ``NAME-vocabulary.json``. It names its arrays file
    ``NAME-vocabulary.npz`` (``/download/arrays``): the two saved side by side load, and
    that ``.npz`` alone holds the whole vocabulary."""
    vocab.get(session.id)
    doc = json.loads(vocab.path(session.id).read_text(encoding="utf-8"))
    doc["arrays"] = download_name(session.name, "-vocabulary.npz")
    return send_text(json.dumps(doc, indent=1) + "\n",
                     download_name(session.name, "-vocabulary.json"), "application/json")


@router.get("/download/arrays", response_class=FileResponse)
def download_arrays(session: CurrentSessionDep, vocab: VocabDep) -> Response:
    """The whole vocabulary as one file, ``NAME-vocabulary.npz``: its arrays and its JSON
    document. ``p2v synthesize``/``predict``/``classify`` and
    ``core.vocab.vocabulary.load_vocabulary`` read it alone."""
    vocab.get(session.id)
    return send_file(vocab.path(session.id).with_suffix(".npz"),
                     download_name(session.name, "-vocabulary.npz"),
                     "application/octet-stream")


@router.get("/download/labels", response_class=FileResponse)
def download_labels(session: CurrentSessionDep, vocab: VocabDep) -> Response:
    """``NAME-labels.csv``: ``frame,segment,primitive,behavior`` for every frame of the
    motion (segment -1 outside segments, primitive -1 for a segment no primitive holds),
    as ``p2v derive --labels-out`` writes."""
    table = vocab.get(session.id).frame_table()  # (T, 4) int64
    lines = ["frame,segment,primitive,behavior"]
    lines += [",".join(str(int(x)) for x in row) for row in table]
    return send_text("\n".join(lines) + "\n", download_name(session.name, "-labels.csv"),
                     "text/csv")
