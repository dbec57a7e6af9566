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
    max_upload: int = 2 * 1024**3
    """Largest upload in [bytes]."""
    public_url: str | None = None
    """Base URL the browser reaches the API at (default http://host:port)."""

    @property
    def needs_token(self) -> bool:
        return self.host not in LOOPBACK

    def base_url(self) -> str:
        return self.public_url or f"http://{self.host}:{self.port}"
