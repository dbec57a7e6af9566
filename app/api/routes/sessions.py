"""Sessions: upload, list, show, delete, capture, derive, open in the viewer, the motion."""

from __future__ import annotations

import functools
import shutil
from pathlib import PurePath
from typing import Annotated, Any

import anyio
import anyio.to_thread
from fastapi import APIRouter, File, Form, Request, UploadFile
from fastapi.responses import FileResponse, RedirectResponse, Response

from app.api.deps import CurrentSessionDep, JobsDep, SettingsDep, StoreDep
from app.api.limits import too_large
from app.api.routes.downloads import download_name, send_file
from app.config import Settings
from app.errors import P2V_ERRORS
from app.schemas import CaptureRequest, DeriveRequest, JobCreated, SessionPublic
from app.services.store import (
    UNPACKED_PER_UPLOAD,
    Session,
    SessionNotFound,
    SessionStore,
    UploadRejected,
)
from app.services.tasks import capture_options
from core.params import CaptureParams, DeriveParams

__all__ = ["router", "VALIDATIONS"]

router = APIRouter(prefix="/api/sessions", tags=["sessions"])

CHUNK = 1 << 20
VALIDATIONS = 2
"""Uploads checked at once, each in a worker thread (the others wait without holding one):
reading an upload takes up to 32 bytes of memory per byte (see ``Settings.max_upload``)."""
_validations = anyio.CapacityLimiter(VALIDATIONS)


@functools.cache
def derive_needs() -> str:
    """What a derivation needs of a motion, from the learner's own limits."""
    from core.vocab.derive import MIN_SEGMENTS, VocabularyLearner

    learner = VocabularyLearner()
    return (f"A vocabulary needs at least {MIN_SEGMENTS} segments (movements of "
            f"{learner.min_len_s:g} to {learner.max_len_s:g} s each): a performance of no "
            f"less than {MIN_SEGMENTS * learner.min_len_s:g} s, and in practice several "
            "seconds in which each movement is performed more than once.")


def public(request: Request, s: Session) -> SessionPublic:
    """What the API shows of a session: its record, what its motion and vocabulary are,
    and links to what can be downloaded now."""
    store: SessionStore = request.app.state.store
    base = str(request.base_url).rstrip("/")
    # The job manager is the live record; the stored list can trail it by a write.
    manager = getattr(request.app.state, "jobs", None)
    jobs = (sorted(manager.jobs_of(s.id), key=lambda j: j.get("created") or 0)
            if manager is not None else s.jobs)
    api = f"/api/sessions/{s.id}"
    info = store.motion_info(s.id) or {}
    has_vocabulary = store.vocabulary_path(s.id).is_file()
    downloads: dict[str, str] = {}
    if info.get("skeleton"):
        downloads["motion"] = f"{api}/motion/download"
    primitives = behaviors = None
    if has_vocabulary:
        downloads.update(vocabulary=f"{api}/vocabulary/download/arrays",
                         vocabulary_json=f"{api}/vocabulary/download",
                         labels=f"{api}/vocabulary/download/labels")
        try:
            v = request.app.state.vocab.get(s.id)  # cached per file version
            primitives, behaviors = v.n_primitives, v.n_behaviors
        except P2V_ERRORS:
            pass  # a damaged vocabulary: its own routes say what is wrong
    last = jobs[-1] if jobs else None
    hint = derive_needs() if s.state == "failed" and last is not None and \
        last.get("kind") == "derive" else None
    return SessionPublic(id=s.id, name=s.name, created=s.created, inputs=s.inputs,
                         state=s.state, error=s.error, hint=hint,
                         viewer_url=f"{base}{api}/viewer",
                         has_vocabulary=has_vocabulary, has_motion=s.motion is not None,
                         has_capture=store.capture_record_path(s.id).is_file(), kind=s.kind,
                         frames=info.get("frames"), fps=info.get("fps"),
                         duration=info.get("duration"),
                         motions=list(info.get("motions") or []),
                         notes=list(info.get("notes") or []), primitives=primitives,
                         behaviors=behaviors,
                         synthesized=request.app.state.synthesis.count(s.id),
                         downloads=downloads,
                         jobs=[{k: j.get(k) for k in ("id", "kind", "state", "progress",
                                                      "message", "error")} for j in jobs])


MAX_FILE_NAME = 255
"""Longest upload file name in UTF-8 bytes (what file systems hold)."""


def _safe_name(name: str | None) -> str:
    base = PurePath((name or "").replace("\\", "/")).name
    shown = repr(name if name is None or len(name) <= 80 else name[:80] + "...")
    if not base or base.startswith(".") or base != (name or "").replace("\\", "/").split("/")[-1] \
            or any(ord(c) < 32 for c in base):
        raise UploadRejected(f"unusable file name {shown}; send plain names such as 86_01.amc.")
    if len(base.encode("utf-8", "surrogateescape")) > MAX_FILE_NAME:
        raise UploadRejected(f"the file name {shown} is longer than {MAX_FILE_NAME} bytes; "
                             "rename the file.")
    return base


@router.post("", status_code=201, response_model=SessionPublic)
async def create_session(request: Request, store: StoreDep, settings: SettingsDep,
                         files: Annotated[list[UploadFile], File()],
                         name: Annotated[str | None, Form()] = None) -> SessionPublic:
    """Upload one or more motion files (``.bvh``, ``.amc`` with its ``.asf``, ``.csv``,
    ``.npz``) or a capture session as one ``.zip``; they are read before the session is
    made, in a worker thread, so the server keeps answering meanwhile."""
    session = await anyio.to_thread.run_sync(_stage_and_create, store, settings, files, name,
                                             limiter=_validations)
    return public(request, session)


def _stage_and_create(store: SessionStore, settings: Settings, files: list[UploadFile],
                      name: str | None) -> Session:
    """In a worker thread: copy the uploads (spooled by the form parser) to a staging folder
    and make the session of them; nothing stays staged when they are refused."""
    staged = store.staging_dir()
    try:
        names: list[str] = []
        total = 0
        for up in files:
            fname = _safe_name(up.filename)
            up.file.seek(0)
            with open(staged / fname, "wb") as out:
                while chunk := up.file.read(CHUNK):
                    total += len(chunk)
                    if total > settings.max_upload:
                        raise UploadRejected(too_large(settings.max_upload), 413)
                    out.write(chunk)
            names.append(fname)
        return store.create(staged, names, name,
                            max_unpacked=UNPACKED_PER_UPLOAD * settings.max_upload)
    finally:
        shutil.rmtree(staged, ignore_errors=True)


@router.get("", response_model=list[SessionPublic])
def list_sessions(request: Request, store: StoreDep) -> list[SessionPublic]:
    """Every session, oldest first, as ``GET /api/sessions/{id}`` shows it."""
    out = []
    for s in store.list():
        try:
            out.append(public(request, s))
        except SessionNotFound:
            continue  # deleted while the list was made
    return out


@router.get("/{session_id}", response_model=SessionPublic)
def get_session(request: Request, session: CurrentSessionDep) -> SessionPublic:
    """One session: its state and jobs, its motion (frames, rate, duration), its vocabulary
    (primitives, behaviours) and ``downloads``. Not async: the first look at a captured
    motion reads it."""
    return public(request, session)


@router.delete("/{session_id}", status_code=204)
def delete_session(request: Request, session: CurrentSessionDep, store: StoreDep,
                   jobs: JobsDep) -> Response:
    if any(j["state"] in ("queued", "running") for j in jobs.jobs_of(session.id)):
        from app.services.jobs import JobConflict

        raise JobConflict(f"session {session.id} has a job running; wait for it to finish "
                          "before deleting.")
    store.delete(session.id)
    request.app.state.vocab.forget(session.id)
    return Response(status_code=204)


@router.post("/{session_id}/derive", status_code=202, response_model=JobCreated)
def derive(session: CurrentSessionDep, jobs: JobsDep,
           params: DeriveRequest | None = None) -> JobCreated:
    """Start deriving the vocabulary; poll ``/api/jobs/{job_id}`` or its ``/events``."""
    options: dict[str, Any] = (params or DeriveRequest()).model_dump()
    DeriveParams.from_options(options, door="http")  # refuse bad ones now: 422
    if session.kind == "capture" and session.motion is None:
        raise UploadRejected("this is a multi-camera capture session: capture its motion "
                             f"first (POST /api/sessions/{session.id}/capture); derivation "
                             "follows by itself.", 409)
    job = jobs.submit(session.id, "derive", options)
    return JobCreated(job_id=job["id"])


@router.post("/{session_id}/capture", status_code=202, response_model=JobCreated)
def capture(session: CurrentSessionDep, jobs: JobsDep,
            params: CaptureRequest | None = None) -> JobCreated:
    """Markerless capture of a multi-camera session (carving, skeletons, a common model,
    joint angles), then derivation of its vocabulary."""
    req = params or CaptureRequest()
    options: dict[str, Any] = req.model_dump()
    options["derive"] = (req.derive or DeriveRequest()).model_dump()
    # Refused now (422), with the command line's message, not later in the worker.
    CaptureParams.from_options(capture_options(options), door="http")
    DeriveParams.from_options(options["derive"], door="http")
    if session.kind != "capture":
        raise UploadRejected("capture needs a multi-camera session (a .zip of camera "
                             "folders, calibration.toml and session.toml); this session "
                             "holds motion files: derive it instead.", 409)
    job = jobs.submit(session.id, "capture", options)
    return JobCreated(job_id=job["id"])


@router.get("/{session_id}/viewer", response_class=RedirectResponse, status_code=307)
def open_viewer(request: Request, session: CurrentSessionDep) -> RedirectResponse:
    """Open the 3D viewer on this session."""
    viewer = getattr(request.app.state, "viewer", None)
    if viewer is None:
        raise UploadRejected("the viewer is not running in this server.", 409)
    viewer.prefer(session.id)
    # The viewer's port on the host name this request came to (a remote browser cannot
    # reach the server's own 127.0.0.1).
    return RedirectResponse(viewer.url_for(request.url.hostname or "127.0.0.1"),
                            status_code=307)



@router.get("/{session_id}/motion/download", response_class=FileResponse)
def download_motion(session: CurrentSessionDep, store: StoreDep) -> Response:
    """The session's motion as BVH, ``NAME.bvh``: the captured motion of a capture session,
    the uploaded ``.bvh`` as it was sent, or another upload (``.amc``, a ``.npz`` with a
    skeleton) written as BVH in metres. 409 before a capture, while one runs, and for a
    motion without a skeleton (a CSV of joint angles)."""
    return send_file(store.motion_bvh(session.id), download_name(session.name, ".bvh"),
                     "application/octet-stream")
