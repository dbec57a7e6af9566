"""Liveness."""

from __future__ import annotations

from fastapi import APIRouter, Request

from app.api.deps import StoreDep
from app.schemas import Health

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health", response_model=Health)
def health(request: Request, store: StoreDep) -> Health:
    viewer = getattr(request.app.state, "viewer", None)
    return Health(version=request.app.version, sessions=len(store.list()),
                  viewer=viewer.url if viewer is not None else None)
