"""A session's vocabulary: read, edit (merge, split, rename, undo, redo, the segmentation),
download."""

from __future__ import annotations

import json
from pathlib import PurePath
from typing import Any

from fastapi import APIRouter
from fastapi.responses import FileResponse, Response

from app.api.deps import CurrentSessionDep, VocabDep
from app.api.routes.downloads import download_name, send_file, send_text
from app.schemas import MergeRequest, RenameRequest, SegmentEditRequest, SplitRequest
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


SEGMENT_OPS = {"move": "move_boundary", "split": "split_segment", "join": "join_segments"}


@router.post("/segments/{op}")
def edit_segments(op: str, body: SegmentEditRequest, session: CurrentSessionDep,
                  vocab: VocabDep) -> dict[str, Any]:
    """Edit the segmentation and derive the vocabulary again (about a second a minute of
    motion; undo restores the vocabulary before): ``move`` the boundary between
    ``segment`` and the next to ``frame``, ``split`` ``segment`` at ``frame``, ``join``
    ``segment`` with the next."""
    from core.errors import EditError

    if op not in SEGMENT_OPS:
        raise EditError(f"no segment edit {op[:20]!r}; use one of {sorted(SEGMENT_OPS)}.")
    if op != "join" and body.frame is None:
        raise EditError(f"'{op}' needs a 'frame'.")
    args = {"segment": body.segment} if op == "join" else \
        {"segment": body.segment, "frame": body.frame}
    return vocabulary_public(vocab.resegment(session.id, SEGMENT_OPS[op], **args))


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
def download_labels(session: CurrentSessionDep, vocab: VocabDep,
                    file: str | None = None) -> Response:
    """``NAME-labels.csv``: ``frame,segment,primitive,behavior`` for every frame of the
    motion (segment -1 outside segments, primitive -1 for a segment no primitive holds),
    as ``p2v derive --labels-out`` writes. Of a session with several motions, ``?file=``
    one of them gives that motion's frames, counted from 0 (``FILE.labels.csv``, as
    ``--labels-out`` writes for a collection); without it, the collection's."""
    v = vocab.get(session.id)
    if file is None:
        return send_text(v.labels_csv(), download_name(session.name, "-labels.csv"),
                         "text/csv")
    text = v.labels_csv(v.file_index(file))  # EditError (422) names the files
    return send_text(text, download_name(PurePath(file).stem, ".labels.csv"), "text/csv")
