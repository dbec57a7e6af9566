"""Markerless capture: cameras, silhouettes, voxel carving."""

from core.capture.cameras import Camera as Camera
from core.capture.cameras import read_calibration as read_calibration
from core.capture.cameras import write_calibration as write_calibration
from core.capture.carve import Carver as Carver
from core.capture.carve import Volume as Volume
from core.capture.carve import VoxelGrid as VoxelGrid
from core.capture.errors import CalibrationError as CalibrationError
from core.capture.errors import CaptureError as CaptureError
from core.capture.errors import EmptyVolumeError as EmptyVolumeError
from core.capture.nss import NonlinearSphericalShells as NonlinearSphericalShells
from core.capture.nss import SkeletonCurve as SkeletonCurve

__all__ = ["Camera", "read_calibration", "write_calibration", "Carver", "Volume", "VoxelGrid",
           "CalibrationError", "CaptureError", "EmptyVolumeError", "NonlinearSphericalShells",
           "SkeletonCurve"]
