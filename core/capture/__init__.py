"""Markerless capture: cameras, silhouettes, voxel carving, skeleton curves, kinematic
models and model-free motion capture."""

from core.capture.align import AlignedChains as AlignedChains
from core.capture.align import align_frames as align_frames
from core.capture.cameras import Camera as Camera
from core.capture.cameras import read_calibration as read_calibration
from core.capture.cameras import write_calibration as write_calibration
from core.capture.carve import Carver as Carver
from core.capture.carve import Volume as Volume
from core.capture.carve import VoxelGrid as VoxelGrid
from core.capture.carve import hull_bounds as hull_bounds
from core.capture.errors import CalibrationError as CalibrationError
from core.capture.errors import CaptureError as CaptureError
from core.capture.errors import EmptyVolumeError as EmptyVolumeError
from core.capture.kinematic import CHAINS as CHAINS
from core.capture.kinematic import FrameKinematics as FrameKinematics
from core.capture.kinematic import FrameModel as FrameModel
from core.capture.model import CommonModel as CommonModel
from core.capture.model import CommonModeller as CommonModeller
from core.capture.nss import NonlinearSphericalShells as NonlinearSphericalShells
from core.capture.nss import SkeletonCurve as SkeletonCurve
from core.capture.pipeline import CaptureResult as CaptureResult
from core.capture.pipeline import capture as capture
from core.capture.pipeline import session_bounds as session_bounds
from core.capture.reapply import reapply as reapply
from core.capture.silhouettes import CameraCheck as CameraCheck
from core.capture.silhouettes import check_silhouettes as check_silhouettes
from core.capture.silhouettes import plate_mask as plate_mask

__all__ = ["Camera", "read_calibration", "write_calibration", "Carver", "Volume", "VoxelGrid",
           "CalibrationError", "CaptureError", "EmptyVolumeError", "NonlinearSphericalShells",
           "SkeletonCurve", "CHAINS", "FrameKinematics", "FrameModel", "AlignedChains",
           "align_frames", "CommonModel", "CommonModeller", "reapply", "CaptureResult",
           "capture", "hull_bounds", "session_bounds", "CameraCheck", "check_silhouettes",
           "plate_mask"]
