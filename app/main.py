"""The FastAPI application: routers, error mapping, static page."""

from __future__ import annotations

import os
from contextlib import asynccontextmanager
from pathlib import Path
from urllib.parse import quote

from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from app.api.deps import require_token
from app.api.routes import health, jobs, sessions, skills, synthesis, vocabulary
from app.api.security import HostOriginGuard
from app.config import Settings
from app.errors import AppError
from app.services.jobs import JobConflict, JobNotFound, JobRunner
from app.services.store import SessionNotFound, SessionStore, UploadRejected
from app.services.synthesis import SynthesisService
from app.services.vocab_service import NoVocabulary, VocabularyService
from core.errors import CoreError, DataError, EditError, FormatError, ParameterError

__all__ = ["create_app", "STATIC", "status_of"]

STATIC = Path(__file__).resolve().parents[1] / "static"
VERSION = "0.1.0"
SWAGGER_UI = "/static/vendor/swagger-ui"
"""Where /docs loads Swagger UI from: shipped in static/, as FastAPI's default CDN is out of
reach on a machine without internet and /docs would be blank."""


def status_of(error: CoreError | AppError) -> int:
    """The HTTP status of a core or service error."""
    if isinstance(error, UploadRejected):
        return error.status
    if isinstance(error, (SessionNotFound, JobNotFound)):
        return 404
    if isinstance(error, (JobConflict, NoVocabulary)):
        return 409
    if isinstance(error, (EditError, ParameterError, FormatError, DataError)):
        return 422
    return 400


def create_app(settings: Settings | None = None, *, viewer=None) -> FastAPI:
    """Build the app over ``settings.sessions``; ``viewer`` is an optional running Viewer."""
    settings = settings or Settings()
    store = SessionStore(settings.sessions)
    store.mark_interrupted_jobs()
    vocab = VocabularyService(store)

    def finished(sid: str, job: dict) -> None:
        vocab.forget(sid)
        vocab.notify(sid)

    runner = JobRunner(store, settings.workers, on_finish=finished, cluster=settings.cluster)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        runner.stop()

    # With a token the API's description is behind it too (routes added below). /docs is
    # always ours, to load Swagger UI from this server.
    open_docs = not settings.token
    app = FastAPI(title="p2v", version=VERSION, lifespan=lifespan, docs_url=None,
                  redoc_url="/redoc" if open_docs else None,
                  openapi_url="/openapi.json" if open_docs else None,
                  description="Performance to vocabulary: sessions, derivation jobs and "
                              "vocabulary refinement.")
    app.state.settings = settings
    app.state.store = store
    app.state.jobs = runner
    app.state.vocab = vocab
    app.state.synthesis = SynthesisService(vocab)
    app.state.viewer = viewer
    if viewer is not None:
        viewer.attach(store, vocab, app.state.synthesis)

    root = str(Path(settings.sessions).resolve())

    @app.exception_handler(AppError)
    @app.exception_handler(CoreError)
    async def core_error(request: Request, exc: CoreError | AppError) -> JSONResponse:
        # Files are named relative to the sessions folder: a client has no business knowing
        # where the server keeps them.
        detail = str(exc).replace(root + os.sep, "").replace(root, "sessions")
        return JSONResponse({"detail": detail}, status_code=status_of(exc))

    @app.exception_handler(RequestValidationError)
    async def bad_request(request: Request, exc: RequestValidationError) -> JSONResponse:
        parts = []
        for err in exc.errors():
            where = ".".join(str(x) for x in err.get("loc", ()) if x != "body")
            parts.append(f"{where}: {err.get('msg')}" if where else str(err.get("msg")))
        return JSONResponse({"detail": "; ".join(parts) or "invalid request"}, status_code=422)

    # Bodies are counted as they stream in: 413 once past --max-upload, chunked or not.
    from app.api.limits import BodyLimit

    app.add_middleware(BodyLimit, limit=settings.max_upload)

    guard = [Depends(require_token)]
    for r in (health.router, sessions.router, jobs.router, vocabulary.router, synthesis.router):
        app.include_router(r, dependencies=guard)
    app.include_router(skills.router, dependencies=guard)  # POST .../perform

    if not open_docs:
        @app.get("/openapi.json", include_in_schema=False, dependencies=guard)
        def openapi() -> JSONResponse:
            return JSONResponse(app.openapi())

    @app.get("/docs", include_in_schema=False, dependencies=[] if open_docs else guard)
    def docs(request: Request):
        from fastapi.openapi.docs import get_swagger_ui_html

        token = request.query_params.get("token", "")
        return get_swagger_ui_html(
            openapi_url=f"/openapi.json?token={quote(token)}" if token else "/openapi.json",
            title="p2v API", swagger_js_url=f"{SWAGGER_UI}/swagger-ui-bundle.js",
            swagger_css_url=f"{SWAGGER_UI}/swagger-ui.css",
            swagger_favicon_url=f"{SWAGGER_UI}/favicon-32x32.png",
            # No badge from the online validator: nothing on the page leaves this server.
            swagger_ui_parameters={"validatorUrl": None})

    # Outermost: a request for another host or a cross-site change is refused before
    # anything else reads it.
    app.add_middleware(HostOriginGuard, settings=settings)

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC / "index.html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    return app
