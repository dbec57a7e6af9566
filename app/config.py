"""Settings of the p2v server, from arguments or ``P2V_*`` environment variables."""

from __future__ import annotations

from pathlib import Path

from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "LOOPBACK"]

LOOPBACK = ("127.0.0.1", "localhost", "::1")


class Settings(BaseSettings):
    """Where sessions live, what the server binds to, and its limits."""

    model_config = SettingsConfigDict(env_prefix="P2V_", frozen=True)

    sessions: Path = Path("sessions")
    host: str = "127.0.0.1"
    port: int = 8000
    viewer_port: int = 8080
    token: str | None = None
    workers: int = 1
    cluster: str | None = None
    """``local:N`` or a Dask scheduler's ``tcp://HOST:8786``: jobs run their frames and
    blocks there (:mod:`app.cluster`); None: in the job's own process."""
    max_upload: int = 128 * 1024**2
    """Largest upload in [bytes] (default 128 MB). Checking an upload reads it, which takes up
    to 32 bytes of memory per byte: the server's peak RSS over 48 MB uploads grew by 32x for a
    BVH (1.65 GB), 25x for a CSV, 6x for an AMC and 7x for an NPZ. So a default-sized upload
    takes about 4 GB and two checked at once (``app.api.routes.sessions.VALIDATIONS``) 8 GB,
    leaving a 24 GB machine room for a derivation beside them. A ``.zip`` or ``.npz`` may
    unpack to 8 times this (``app.services.store.UNPACKED_PER_UPLOAD``)."""
    public_url: str | None = None
    """Base URL the browser reaches the API at (default http://host:port)."""

    @property
    def needs_token(self) -> bool:
        return self.host not in LOOPBACK

    def base_url(self) -> str:
        return self.public_url or f"http://{self.host}:{self.port}"
