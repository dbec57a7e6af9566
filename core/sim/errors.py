"""Errors of the humanoid simulation: retargeting, physics preview and rendering."""

from __future__ import annotations

from core.errors import CoreError

__all__ = ["SimError", "RetargetError", "RenderError"]


class SimError(CoreError):
    """The humanoid cannot perform a motion as given."""


class RetargetError(SimError, ValueError):
    """A motion cannot be mapped onto the humanoid (no skeleton, no matching joints...)."""


class RenderError(SimError, RuntimeError):
    """No offscreen OpenGL context could be made, or a video could not be written."""
