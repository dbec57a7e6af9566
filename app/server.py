"""Run the API (uvicorn) and the viewer (Viser) in one process; the demo session."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from app.config import Settings
from app.errors import P2V_ERRORS, AppError

__all__ = ["serve", "ensure_demo", "DEMO_ID", "DEMO_FILES"]

DEMO_DIR = Path(__file__).resolve().parents[1] / "sessions" / "demo"
DEMO_FILES = ("86_01.amc", "86.asf")
DEMO_ID = "demo-86-01"


class ServeError(AppError):
    """The server cannot start as asked."""


def ensure_demo(store, jobs) -> str:
    """The demo session (CMU 86_01), made and derived on first start, then reused."""
    try:
        s = store.get(DEMO_ID)
    except P2V_ERRORS:
        staged = store.staging_dir()
        for f in DEMO_FILES:
            shutil.copyfile(DEMO_DIR / f, staged / f)
        s = store.create(staged, list(DEMO_FILES), "CMU 86_01 (demo)", sid=DEMO_ID)
    if not store.vocabulary_path(s.id).is_file() and not any(
            j["state"] in ("queued", "running") for j in jobs.jobs_of(s.id)):
        jobs.submit(s.id, "derive", {})
    return s.id


def serve(settings: Settings, *, demo: bool = False) -> int:
    import uvicorn

    from app.main import create_app
    from app.viewer import Viewer

    if settings.needs_token and not settings.token:
        raise ServeError(f"binding to {settings.host} exposes p2v beyond this machine; give "
                         "--token (or P2V_TOKEN) so every API call must carry it.")
    cluster = None
    if settings.cluster:
        from app.cluster import Cluster, parse_cluster

        spec = parse_cluster(settings.cluster)
        if spec.address is None:  # one local cluster for the server's life, not one a job
            cluster = Cluster(spec).start()
            settings = settings.model_copy(update={"cluster": cluster.address})
    viewer = Viewer(host=settings.host if settings.needs_token else "127.0.0.1",
                    port=settings.viewer_port, token=settings.token)
    app = create_app(settings, viewer=viewer)
    if demo:
        ensure_demo(app.state.store, app.state.jobs)
    config = uvicorn.Config(app, host=settings.host, port=settings.port, log_level="warning")
    server = uvicorn.Server(config)
    token = f"?token={settings.token}" if settings.token else ""
    base = settings.base_url()
    sys.stdout.write(f"p2v is running.\n  sessions page  {base}/{token}\n"
                     f"  viewer         {viewer.url}\n  API docs       {base}/docs\n")
    if demo:
        sys.stdout.write(f"  demo session   {base}/api/sessions/{DEMO_ID}/viewer{token}\n")
    if settings.cluster:
        sys.stdout.write(f"  jobs run on    {settings.cluster}\n")
    sys.stdout.write("Press Ctrl+C to stop.\n")
    sys.stdout.flush()
    try:
        server.run()
    finally:
        viewer.stop()
        if cluster is not None:
            cluster.close()
    return 0
