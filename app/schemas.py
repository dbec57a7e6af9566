"""Pydantic models of the HTTP boundary (the core keeps its own dataclasses)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from app.parameters import request_model
from core.params import CaptureParams, DeriveParams

__all__ = ["SessionPublic", "JobPublic", "DeriveRequest", "CaptureRequest", "MergeRequest",
           "SplitRequest",
           "SegmentEditRequest",
           "RenameRequest", "JobCreated", "Health", "SynthesizedPublic"]


class Health(BaseModel):
    status: Literal["ok"] = "ok"
    version: str
    sessions: int
    viewer: str | None


class SessionPublic(BaseModel):
    id: str
    name: str
    created: float
    """When the session was made [s since the epoch]."""
    inputs: list[str]
    state: str
    error: str | None = None
    hint: str | None = None
    """After a failed derivation: what a derivation needs (how long a performance must be)."""
    viewer_url: str | None = None
    has_vocabulary: bool = False
    has_motion: bool = False
    """The session has a motion to derive from (uploaded, or captured)."""
    has_capture: bool = False
    """A capture record (volumes, skeleton curves, fitted models) for the viewer."""
    kind: str = "motion"
    frames: int | None = None
    """Frames of the motion; None before a capture."""
    fps: float | None = None
    """Frame rate of the motion [frames/s]."""
    duration: float | None = None
    """Length of the motion [s]."""
    motions: list[dict[str, Any]] = []
    """Of a session with several motions (a collection, one vocabulary): each one's
    ``name``, ``frames``, ``fps``, ``duration`` [s] and ``start``, its first frame in the
    collection (whose rate is the first motion's); ``frames`` and ``duration`` above are
    then the collection's. Empty for one motion."""
    notes: list[str] = []
    """What was done to make a session's motions one (channels left out, rates changed)."""
    primitives: int | None = None
    """Primitives of the vocabulary; None before derivation."""
    behaviors: int | None = None
    synthesized: int = 0
    """Motions synthesised so far (``GET .../synthesized`` lists them)."""
    downloads: dict[str, str] = {}
    """Links to what can be downloaded now: ``vocabulary`` (one ``.npz`` the CLI reads),
    ``vocabulary_json``, ``labels`` (CSV) and ``motion`` (BVH)."""
    jobs: list[dict[str, Any]] = []


class SynthesizedPublic(BaseModel):
    """A saved synthesis; what it is comes from its note (None for older saves)."""

    name: str
    download: str
    created: float
    """[s since the epoch]"""
    size: int
    """[bytes]"""
    primitive: int | None = None
    behavior: int | None = None
    label: str | None = None
    """The primitive's or behaviour's name when it was synthesised."""
    frames: int | None = None
    fps: float | None = None


class JobPublic(BaseModel):
    id: str
    session: str
    kind: str
    state: Literal["queued", "running", "done", "failed"]
    progress: float = Field(ge=0, le=1)
    message: str | None = None
    error: str | None = None
    result: dict[str, Any] | None = None


class JobCreated(BaseModel):
    job_id: str


DeriveRequest = request_model(
    DeriveParams, "DeriveRequest",
    "The optional parameters of ``p2v derive`` (:class:`core.params.DeriveParams`: the same "
    "names, defaults and checks); omitted ones take the defaults.")

CaptureRequest = request_model(
    CaptureParams, "CaptureRequest",
    "The options of ``p2v capture`` (:class:`core.params.CaptureParams`); derivation with "
    "``derive`` follows a successful capture.",
    frames=(tuple[int, int] | None, Field(
        default=None, description="[first, stop) frames of the session; all by default")),
    derive=(DeriveRequest | None, None))


class MergeRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    primitives: list[int] = Field(min_length=2)


class SplitRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    primitive: int
    segments: list[int] | None = None


class SegmentEditRequest(BaseModel):
    """A segmentation edit: ``segment`` (for ``move``, the boundary between it and the next)
    and ``frame`` (for ``move`` and ``split``; a frame of the session's motion)."""

    model_config = ConfigDict(extra="forbid")
    segment: int = Field(ge=0)
    frame: int | None = Field(default=None, ge=0)


class RenameRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    primitive: int | None = None
    behavior: int | None = None
    name: str = Field(min_length=1, max_length=200)
