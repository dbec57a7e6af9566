"""Offscreen rendering of humanoid trajectories: MP4 videos, GIFs and PNG frame strips.

Frames come from ``mujoco.Renderer`` on an EGL context (``MUJOCO_GL=egl``, the default set
here); when EGL cannot make a context, OSMesa is tried. Without a named camera a tracking
camera follows the root body. Files are written under a temporary name and moved into place
with ``os.replace``, so a reader never sees half a video.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from core.sim.errors import RenderError
from core.sim.humanoid import mujoco_module

__all__ = ["render_frames", "render_mp4", "render_gif", "render_strip", "tracking_camera"]


def tracking_camera(model: Any, *, body: str | int | None = None, distance: float = 3.5,
                    azimuth: float = 135.0, elevation: float = -15.0) -> Any:
    """A ``mujoco.MjvCamera`` following ``body`` (the root body by default).

    Args:
        model: the ``mujoco.MjModel``.
        body: body name or id to follow.
        distance: from the body in [m].
        azimuth: around the vertical in [deg].
        elevation: above the horizontal in [deg] (negative looks down).
    """
    mujoco = mujoco_module()
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    if body is None:
        body_id = 1 if model.nbody > 1 else 0
    elif isinstance(body, str):
        body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        if body_id < 0:
            raise RenderError(f"Body {body!r} not in the model. Available: "
                              f"{[model.body(i).name for i in range(model.nbody)]}")
    else:
        body_id = int(body)
    cam.trackbodyid = body_id
    cam.distance = distance
    cam.azimuth = azimuth
    cam.elevation = elevation
    return cam


def _renderer(model: Any, width: int, height: int) -> tuple[Any, Any]:
    """A ``mujoco.Renderer`` of ``width`` x ``height`` (a model copy with a big enough
    offscreen buffer), trying OSMesa when the configured backend fails."""
    mujoco = mujoco_module()
    if model.vis.global_.offwidth < width or model.vis.global_.offheight < height:
        model = copy.deepcopy(model)
        model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
        model.vis.global_.offheight = max(height, model.vis.global_.offheight)
    try:
        return mujoco.Renderer(model, height, width), model
    except Exception as first:  # no EGL device, missing libraries...
        backend = os.environ.get("MUJOCO_GL", "")
        try:
            from mujoco.osmesa import GLContext
            from mujoco.rendering.classic import gl_context

            gl_context.GLContext = GLContext
            return mujoco.Renderer(model, height, width), model
        except Exception as second:
            raise RenderError(
                f"No offscreen OpenGL context: MUJOCO_GL={backend!r} failed ({first}) and "
                f"OSMesa failed ({second}). Install EGL (libegl1) or OSMesa (libosmesa6) and "
                "set MUJOCO_GL before mujoco is imported.") from second


def _camera(model: Any, camera: str | Any | None) -> Any:
    mujoco = mujoco_module()
    if camera is None:
        return tracking_camera(model)
    if isinstance(camera, str):
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise RenderError(f"Camera {camera!r} not in the model. Available: "
                              f"{[model.camera(i).name for i in range(model.ncam)]} "
                              "(or None for a tracking camera).")
    return camera


def _check(model: Any, qpos: npt.ArrayLike, size: tuple[int, int]
           ) -> tuple[npt.NDArray[np.float64], int, int]:
    q = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    if q.ndim != 2 or q.shape[1] != model.nq or len(q) == 0:
        raise RenderError(f"qpos must have shape (T, {model.nq}) with T >= 1; got "
                          f"{np.shape(qpos)}.")
    w, h = (int(v) for v in size)
    if w < 16 or h < 16:
        raise RenderError(f"size must be (width, height) of at least 16 pixels; got {size}.")
    return q, w, h


def render_frames(model: Any, qpos: npt.ArrayLike, *, size: tuple[int, int] = (640, 480),
                  camera: str | Any | None = None, effects: bool = False
                  ) -> Iterator[npt.NDArray[np.uint8]]:
    """Render each configuration.

    Args:
        model: the ``mujoco.MjModel``.
        qpos: (T, nq) joint positions.
        size: (width, height) in pixels.
        camera: a camera name in the model, a ``mujoco.MjvCamera``, or None to follow the
            root (:func:`tracking_camera`).
        effects: shadows and the floor's reflection (about 4 times slower on software GL).

    Yields:
        (H, W, 3) uint8 RGB images, one per frame.
    """
    mujoco = mujoco_module()
    q, w, h = _check(model, qpos, size)
    cam = _camera(model, camera)
    renderer, model = _renderer(model, w, h)
    data = mujoco.MjData(model)
    try:
        for t in range(len(q)):
            data.qpos[:] = q[t]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            if not effects:
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            yield renderer.render()
    finally:
        renderer.close()


def _temp_beside(path: Path) -> Path:
    return path.with_name(f".{path.stem}.partial{path.suffix}")


def render_mp4(model: Any, qpos: npt.ArrayLike, fps: float, path: str | os.PathLike[str],
               size: tuple[int, int] = (640, 480), camera: str | Any | None = None, *,
               effects: bool = False) -> Path:
    """Write an MP4 (``mp4v``) video of a trajectory.

    Args:
        model: the ``mujoco.MjModel``.
        qpos: (T, nq) joint positions, one per video frame.
        fps: video frame rate in [Hz].
        path: the ``.mp4`` file to write (its folder is made).
        size: (width, height) in pixels.
        camera: a camera name, a ``mujoco.MjvCamera``, or None to follow the root.
        effects: shadows and reflections (slower).

    Returns:
        The path written.
    """
    import cv2

    if not (np.isfinite(fps) and fps > 0):
        raise RenderError(f"fps must be a positive number; got {fps!r}.")
    q, w, h = _check(model, qpos, size)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]  # not in the stubs
    writer = cv2.VideoWriter(str(tmp), fourcc, float(fps), (w, h))
    if not writer.isOpened():
        raise RenderError(f"OpenCV could not open a video writer for {str(path)!r} "
                          "(mp4v); is the folder writable?")
    try:
        for rgb in render_frames(model, q, size=(w, h), camera=camera,
                                 effects=effects):
            writer.write(np.ascontiguousarray(rgb[:, :, ::-1]))  # RGB -> BGR
        writer.release()
        os.replace(tmp, path)
    except BaseException:
        writer.release()
        tmp.unlink(missing_ok=True)
        raise
    return path


def _pillow() -> Any:
    try:
        from PIL import Image
    except ImportError as err:
        raise RenderError("GIF and PNG output need Pillow: pip install pillow.") from err
    return Image


def render_gif(model: Any, qpos: npt.ArrayLike, fps: float, path: str | os.PathLike[str],
               size: tuple[int, int] = (320, 240), camera: str | Any | None = None,
               step: int = 1, *, effects: bool = False) -> Path:
    """Write a looping GIF of every ``step``-th frame (played at ``fps / step``).

    Args:
        model: the ``mujoco.MjModel``.
        qpos: (T, nq) joint positions.
        fps: frame rate of ``qpos`` in [Hz].
        path: the ``.gif`` file.
        size: (width, height) in pixels.
        camera: a camera name, a ``mujoco.MjvCamera``, or None to follow the root.
        step: keep one frame in ``step``.
        effects: shadows and reflections (slower).
    """
    image = _pillow()
    if not (np.isfinite(fps) and fps > 0) or int(step) < 1:
        raise RenderError(f"fps must be positive and step at least 1; got {fps!r}, {step!r}.")
    q, _, _ = _check(model, qpos, size)
    frames = [image.fromarray(rgb) for rgb in render_frames(model, q[::int(step)], size=size,
                                                            camera=camera, effects=effects)]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    duration = max(20, round(1000 * int(step) / fps))  # [ms]; browsers floor at 20 ms
    frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                   duration=duration, loop=0)
    os.replace(tmp, path)
    return path


def render_strip(model: Any, qpos: npt.ArrayLike, path: str | os.PathLike[str], *,
                 n: int = 6, size: tuple[int, int] = (240, 320),
                 camera: str | Any | None = None, effects: bool = False) -> Path:
    """Write a PNG strip of ``n`` evenly spaced frames side by side.

    Args:
        model: the ``mujoco.MjModel``.
        qpos: (T, nq) joint positions.
        path: the ``.png`` file.
        n: how many frames (at most T).
        size: (width, height) of each frame in pixels.
        camera: a camera name, a ``mujoco.MjvCamera``, or None to follow the root.
        effects: shadows and reflections (slower).
    """
    image = _pillow()
    q, w, h = _check(model, qpos, size)
    if int(n) < 1:
        raise RenderError(f"n must be at least 1; got {n!r}.")
    pick = np.unique(np.linspace(0, len(q) - 1, min(int(n), len(q))).round().astype(int))
    tiles = list(render_frames(model, q[pick], size=(w, h), camera=camera, effects=effects))
    strip = np.concatenate(tiles, axis=1)  # (H, n W, 3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    image.fromarray(strip).save(tmp, format="PNG")
    os.replace(tmp, path)
    return path
