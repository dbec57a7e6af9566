"""Calibrated cameras: intrinsics, distortion, extrinsics; calibration files; the volume
every camera sees.

``calibration.toml`` follows the layout of anipose, FreeMoCap and Pose2Sim: a ``[cam_N]``
table per camera with ``name``, ``size`` = [width, height], ``matrix`` (3x3), ``distortions``
(OpenCV's k1 k2 p1 p2 k3), ``rotation`` (Rodrigues vector) and ``translation`` (world to
camera). p2v adds an optional top-level ``unit`` ("m" by default, or "mm", "cm").
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np
import numpy.typing as npt

from core.capture._files import MAX_PIXELS, read_text
from core.capture.errors import CalibrationError
from core.io._text import atomic_write_text

__all__ = ["Camera", "read_calibration", "write_calibration", "common_bounds", "UNIT_SCALE"]

UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001}


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera with OpenCV distortion. World units are metres."""

    name: str
    size: tuple[int, int]
    """(width, height) in pixels."""
    matrix: npt.NDArray[np.float64]
    """(3, 3) intrinsics K, pixels."""
    distortions: npt.NDArray[np.float64]
    """(5,) k1 k2 p1 p2 k3."""
    rotation: npt.NDArray[np.float64]
    """(3,) Rodrigues vector of R_cam_world."""
    translation: npt.NDArray[np.float64]
    """(3,) t_cam_world in metres: x_cam = R x_world + t."""

    def __post_init__(self) -> None:
        for field, shape in (("matrix", (3, 3)), ("distortions", (5,)), ("rotation", (3,)),
                             ("translation", (3,))):
            arr = np.array(getattr(self, field), dtype=np.float64)
            if field == "distortions" and arr.shape in ((4,), (8,), (0,)):
                arr = np.pad(arr, (0, max(0, 5 - len(arr))))[:5]
            if arr.shape != shape:
                raise CalibrationError(f"camera {self.name!r}: {field} must have shape {shape}; "
                                       f"got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise CalibrationError(f"camera {self.name!r}: {field} has a value that is not "
                                       "finite (inf or nan); every value must be a number")
            arr.setflags(write=False)
            object.__setattr__(self, field, arr)
        # Projection divides by K's rows and back-projection inverts K: a singular K (a zero
        # focal length, a zero last row) would spread nan through carving.
        if not np.linalg.cond(self.matrix) < 1e12:
            raise CalibrationError(f"camera {self.name!r}: matrix is not invertible; expected "
                                   "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy non-zero")
        w, h = (int(x) for x in self.size)
        if w <= 0 or h <= 0:
            raise CalibrationError(f"camera {self.name!r}: size must be positive; got "
                                   f"{self.size}")
        object.__setattr__(self, "size", (w, h))

    @property
    def R_cam_world(self) -> npt.NDArray[np.float64]:  # noqa: N802 - the house convention
        return cast(npt.NDArray[np.float64], cv2.Rodrigues(self.rotation)[0])

    @property
    def centre(self) -> npt.NDArray[np.float64]:
        """(3,) camera centre in the world, metres."""
        out: npt.NDArray[np.float64] = -self.R_cam_world.T @ self.translation
        return out

    def depth(self, points: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(N,) z of world points in the camera frame, metres (positive in front)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out: npt.NDArray[np.float64] = p @ self.R_cam_world[2] + self.translation[2]
        return out

    def project(self, points: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(N, 2) pixel coordinates (x right, y down) of (N, 3) world points."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not np.any(self.distortions):
            cam = p @ self.R_cam_world.T + self.translation
            uvw = cam @ self.matrix.T
            with np.errstate(divide="ignore", invalid="ignore"):
                return uvw[:, :2] / uvw[:, 2:3]
        uv, _ = cv2.projectPoints(p, self.rotation, self.translation, self.matrix,
                                  self.distortions)
        return cast(npt.NDArray[np.float64], uv).reshape(-1, 2)

    def pixel_index(self, points: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """(N,) flat pixel index ``y * width + x`` of each point, -1 outside the image or
        behind the camera."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        uv = np.floor(self.project(p) + 0.0)
        w, h = self.size
        with np.errstate(invalid="ignore"):
            ok = (self.depth(p) > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & \
                (uv[:, 1] >= 0) & (uv[:, 1] < h)
        idx = np.full(len(p), -1, dtype=np.int64)
        idx[ok] = uv[ok, 1].astype(np.int64) * w + uv[ok, 0].astype(np.int64)
        return idx


def _get(table: dict[str, Any], key: str, cam: str, path: str | os.PathLike[str]) -> Any:
    if key not in table:
        raise CalibrationError(f"[{cam}] has no {key!r}; each camera needs name, size, matrix, "
                               "distortions, rotation and translation", path=path)
    return table[key]


def read_calibration(path: str | os.PathLike[str], *, shown: str | None = None
                     ) -> list[Camera]:
    """Cameras of a ``calibration.toml``, translations converted to metres.

    Args:
        path: the file.
        shown: how messages name the file (a session names it relative to its folder, so
            that no server path reaches an uploader); the path as given by default.

    Raises:
        CalibrationError: the file is missing, not UTF-8 TOML, or a camera's table lacks a
            key or has a value of the wrong shape, not finite, or an image above
            :data:`~core.capture._files.MAX_PIXELS`.
    """
    p = Path(path)
    where = os.fspath(p) if shown is None else shown
    if not p.is_file():
        raise CalibrationError("file not found", path=where)
    try:
        doc = tomllib.loads(read_text(p, where, CalibrationError))
    except tomllib.TOMLDecodeError as e:
        raise CalibrationError(f"not valid TOML ({e})", path=where) from None
    unit = str(doc.get("unit", "m"))
    if unit not in UNIT_SCALE:
        raise CalibrationError(f"unit {unit!r}: expected one of {sorted(UNIT_SCALE)}",
                               path=where)
    tables = [(k, v) for k, v in doc.items() if isinstance(v, dict) and k.startswith("cam")]
    if not tables:
        raise CalibrationError("no [cam_N] tables", path=where)
    cams = []
    for key, t in tables:
        try:
            cam = Camera(
                name=str(_get(t, "name", key, where)), size=tuple(_get(t, "size", key, where)),
                matrix=_get(t, "matrix", key, where),
                distortions=_get(t, "distortions", key, where),
                rotation=_get(t, "rotation", key, where),
                translation=np.asarray(_get(t, "translation", key, where), dtype=float)
                * UNIT_SCALE[unit])
        except CalibrationError as e:
            raise CalibrationError(f"[{key}] {e.message}", path=where) from None
        # OverflowError: TOML's inf as a size.
        except (TypeError, ValueError, OverflowError) as e:
            raise CalibrationError(f"[{key}] has a value of the wrong kind ({e})", path=where) \
                from None
        if cam.size[0] * cam.size[1] > MAX_PIXELS:
            raise CalibrationError(f"[{key}] size {list(cam.size)} is more than "
                                   f"{MAX_PIXELS // 1_000_000} megapixels, the most p2v reads",
                                   path=where)
        cams.append(cam)
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise CalibrationError(f"camera names repeat: {names}", path=where)
    return cams


def _fmt(values: Iterable[float]) -> str:
    return "[" + ", ".join(f"{float(v):.10g}" for v in values) + "]"


def write_calibration(cameras: list[Camera], path: str | os.PathLike[str]) -> None:
    """Write ``calibration.toml`` (metres)."""
    lines = ['unit = "m"', ""]
    for i, c in enumerate(cameras):
        lines += [f"[cam_{i}]", f'name = "{c.name}"', f"size = [{c.size[0]}, {c.size[1]}]",
                  "matrix = [" + ", ".join(_fmt(r) for r in c.matrix) + "]",
                  f"distortions = {_fmt(c.distortions)}", f"rotation = {_fmt(c.rotation)}",
                  f"translation = {_fmt(c.translation)}", ""]
    atomic_write_text(path, "\n".join(lines))


def common_bounds(cameras: list[Camera], samples: int = 48, share: float = 1.0
                  ) -> npt.NDArray[np.float64]:
    """(2, 3) box of the points at least ``share`` of the cameras see (min, max), metres.

    Searched in the box spanned by the camera centres and the points they look at.
    """
    centres = np.array([c.centre for c in cameras])
    look = np.array([c.centre + c.R_cam_world[2] * np.linalg.norm(c.centre - centres.mean(0))
                     for c in cameras])
    pts = np.concatenate([centres, look])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    # A flat ring of cameras spans no height: widen the search box so the views' overlap
    # is not cut at the ring's plane (the Middlebury dino reaches 2 cm below it).
    grow = 0.25 * float(np.max(hi - lo))
    lo, hi = lo - grow, hi + grow
    axes = [np.linspace(a, b, samples) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    views = np.zeros(len(grid), dtype=np.int64)
    for c in cameras:
        views += c.pixel_index(grid) >= 0
    seen = views >= max(1, int(np.ceil(share * len(cameras) - 1e-9)))
    if not seen.any():
        raise CalibrationError(f"no point is seen by {share:.0%} of the cameras; check the "
                               "extrinsics")
    return np.stack([grid[seen].min(axis=0), grid[seen].max(axis=0)])
