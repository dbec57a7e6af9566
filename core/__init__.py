"""p2v's algorithms: motion data, file formats, vocabulary derivation. No web, no globals."""

from core.errors import CoreError as CoreError
from core.errors import DataError as DataError
from core.errors import FormatError as FormatError
from core.errors import NotFittedError as NotFittedError
from core.errors import ParameterError as ParameterError
from core.io import load_motion as load_motion
from core.io import save_motion as save_motion
from core.motion import Motion as Motion
from core.skeleton import Skeleton as Skeleton

__all__ = ["CoreError", "DataError", "FormatError", "NotFittedError", "ParameterError",
           "Motion", "Skeleton", "load_motion", "save_motion"]
