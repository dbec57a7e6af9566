"""The Viser 3D viewer of sessions: embedding, clusters, playback."""

from app.viewer.viewer import Viewer as Viewer

__all__ = ["Viewer"]
