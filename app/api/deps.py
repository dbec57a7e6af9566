"""Dependencies of the routes: the services, the current session, the token check."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request

from app.api.security import SAFE_METHODS
from app.config import Settings
from app.services.jobs import JobRunner
from app.services.store import Session, SessionStore
from app.services.vocab_service import VocabularyService

__all__ = ["SettingsDep", "StoreDep", "JobsDep", "VocabDep", "CurrentSessionDep",
           "require_token"]


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_store(request: Request) -> SessionStore:
    return request.app.state.store


def get_jobs(request: Request) -> JobRunner:
    return request.app.state.jobs


def get_vocab(request: Request) -> VocabularyService:
    return request.app.state.vocab


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[SessionStore, Depends(get_store)]
JobsDep = Annotated[JobRunner, Depends(get_jobs)]
VocabDep = Annotated[VocabularyService, Depends(get_vocab)]


def current_session(session_id: str, store: StoreDep) -> Session:
    return store.get(session_id)  # SessionNotFound becomes 404 in the error handler


CurrentSessionDep = Annotated[Session, Depends(current_session)]


def require_token(request: Request) -> None:
    """With a token configured, every API call needs ``Authorization: Bearer <token>``."""
    token = request.app.state.settings.token
    if not token:
        return
    got = request.headers.get("authorization", "")
    given = got[7:] if got.startswith("Bearer ") else ""
    if not given and request.method in SAFE_METHODS:
        # EventSource and plain links cannot set headers, so a read may carry ?token=; a
        # change may not (a URL leaks into logs and history, and a form could carry it).
        given = request.query_params.get("token", "")
    # Bytes: compare_digest refuses str with non-ASCII characters.
    if not given or not hmac.compare_digest(given.encode("utf-8", "surrogateescape"),
                                            token.encode("utf-8")):
        raise HTTPException(status_code=401, detail="missing or wrong token; send "
                            "'Authorization: Bearer <token>' (the token p2v serve was given).",
                            headers={"WWW-Authenticate": "Bearer"})
