"""Jobs: state, and a server-sent event stream of progress."""

from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter
from fastapi.responses import StreamingResponse

from app.api.deps import JobsDep
from app.schemas import JobPublic

router = APIRouter(prefix="/api/jobs", tags=["jobs"])

FIELDS = ("id", "session", "kind", "state", "progress", "message", "error", "result")


def _public(job: dict) -> dict:
    return {k: job.get(k) for k in FIELDS}


@router.get("/{job_id}", response_model=JobPublic)
async def get_job(job_id: str, jobs: JobsDep) -> dict:
    return _public(jobs.get(job_id))


@router.get("/{job_id}/events", response_class=StreamingResponse)
async def job_events(job_id: str, jobs: JobsDep) -> StreamingResponse:
    """``text/event-stream``: one ``data:`` line of the job's fields at every change."""
    jobs.get(job_id)  # 404 before the stream starts

    async def stream():
        last = None
        while True:
            job = _public(jobs.get(job_id))
            if job != last:
                yield f"data: {json.dumps(job)}\n\n"
                last = job
            if job["state"] in ("done", "failed"):
                return
            await asyncio.sleep(0.1)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache"})
