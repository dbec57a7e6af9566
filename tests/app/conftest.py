"""App fixtures: a TestClient over a sessions folder in tmp_path, and uploads."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app

ROOT = Path(__file__).resolve().parents[2]
BASE = "http://127.0.0.1:8000"
"""Where test clients send requests: a host the server answers to (the Host check)."""
DEMO = ROOT / "sessions" / "demo"


def zip_folder(folder: Path) -> bytes:
    """A ``.zip`` of every file under ``folder``, named relative to it (a capture upload)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(folder))
    return buf.getvalue()


def upload_files(*names: str) -> list[tuple[str, tuple[str, bytes]]]:
    return [("files", (n, (DEMO / n).read_bytes())) for n in names]


@pytest.fixture
def settings(tmp_path) -> Settings:
    return Settings(sessions=tmp_path / "sessions")


@pytest.fixture
def client(settings):
    with TestClient(create_app(settings), base_url=BASE) as c:
        yield c


@pytest.fixture(scope="module")
def derived(tmp_path_factory):
    """A client whose store holds the demo clip, derived once for the module."""
    settings = Settings(sessions=tmp_path_factory.mktemp("derived") / "sessions")
    with TestClient(create_app(settings), base_url=BASE) as c:
        r = c.post("/api/sessions", files=upload_files("86_01.amc", "86.asf"),
                   data={"name": "walk"})
        sid = r.json()["id"]
        job = c.post(f"/api/sessions/{sid}/derive").json()["job_id"]
        c.app.state.jobs.wait(job)
        yield c, sid, settings
