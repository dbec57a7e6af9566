"""Errors of capture sessions."""

from __future__ import annotations

from core.errors import DataError, FormatError

__all__ = ["CaptureError", "CalibrationError", "EmptyVolumeError"]


class CaptureError(DataError):
    """A capture session cannot be used as given (input data, so HTTP 422)."""


class CalibrationError(FormatError):
    """A calibration file is missing keys or has values of the wrong shape."""


class EmptyVolumeError(CaptureError):
    """Carving left no voxel: the subject is outside the volume or the masks disagree."""
