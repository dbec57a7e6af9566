"""Synthetic multi-camera sessions with ground truth: the MuJoCo CMU humanoid performing
a CMU motion, filmed from a ring of cameras.

The humanoid's joints carry the CMU bones' names and dof (``lfemurrx``...), applied in the
ASF's order, so AMC angles drive it directly; its root turns the ASF's y-up world into
MuJoCo's z-up one. Frames, exact masks (segmentation rendering), a background plate,
``calibration.toml`` and ``ground_truth.npz`` are written in the session layout of
``docs/sessions.md``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.capture.cameras import Camera, write_calibration
from core.capture.errors import CaptureError
from core.io._text import atomic_write_text
from core.motion import Motion
from core.sim.errors import RetargetError
from core.sim.humanoid import HUMANOID_XML, R_MJ_ASF, load_spec, mujoco_module
from core.sim.retarget import retarget_direct

__all__ = ["HUMANOID_XML", "R_MJ_ASF", "ring_cameras", "humanoid_qpos", "make_session",
           "load_humanoid"]

_mujoco = mujoco_module


def ring_cameras(n: int, size: tuple[int, int], *, radius: tuple[float, float] = (2.5, 4.0),
                 height: float = 1.5, target: tuple[float, float, float] = (0.0, 0.0, 0.9),
                 fovy_deg: float = 45.0, seed: int = 0) -> list[Camera]:
    """``n`` cameras on a ring around ``target`` (z up), 2.5 to 4 m away, looking at it."""
    rng = np.random.default_rng(seed)
    w, h = size
    f = (h / 2) / np.tan(np.radians(fovy_deg) / 2)
    k = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    cams = []
    tgt = np.asarray(target, dtype=float)
    for i in range(n):
        ang = 2 * np.pi * i / n
        r = radius[0] + (radius[1] - radius[0]) * rng.random()
        pos = tgt + np.array([r * np.cos(ang), r * np.sin(ang), height - tgt[2]
                              + 0.3 * (rng.random() - 0.5)])
        fwd = tgt - pos
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        r_cam_world = np.stack([right, down, fwd])  # OpenCV: x right, y down, z forward
        rvec = Rotation.from_matrix(r_cam_world).as_rotvec()
        cams.append(Camera(f"cam{i + 1}", (w, h), k, np.zeros(5), rvec, -r_cam_world @ pos))
    return cams


def load_humanoid(cameras: list[Camera] = (), xml: str | os.PathLike[str] = HUMANOID_XML):
    """The MuJoCo model with a fixed camera for each of ``cameras``."""
    spec = load_spec(xml)
    for c in cameras:
        r = c.R_cam_world
        # MuJoCo cameras look down their -z with y up: columns right, up, back.
        r_world_mjcam = np.stack([r[0], -r[1], -r[2]], axis=1)
        q = Rotation.from_matrix(r_world_mjcam).as_quat()  # xyzw
        cam = spec.worldbody.add_camera()
        cam.name = c.name
        cam.pos = c.centre.tolist()
        cam.quat = [q[3], q[0], q[1], q[2]]  # wxyz
        cam.fovy = float(np.degrees(2 * np.arctan((c.size[1] / 2) / c.matrix[1, 1])))
    return spec.compile()


def humanoid_qpos(model, motion: Motion) -> npt.NDArray[np.float64]:
    """(T, nq) humanoid joint positions from an ASF/AMC motion (radians, metres).

    The direct retargeting of :func:`core.sim.retarget_direct`: angles clipped to the joint
    ranges, the first frame standing on the floor.
    """
    try:
        return retarget_direct(model, motion).qpos.copy()
    except RetargetError as err:
        raise CaptureError(str(err)) from err


def make_session(motion: Motion, out: str | os.PathLike[str], *, cameras: int = 8,
                 size: tuple[int, int] = (640, 480), frames: tuple[int, int] | None = None,
                 progress: Callable[[float, str], None] | None = None,
                 radius: tuple[float, float] = (2.5, 4.0), height: float = 1.5,
                 target: tuple[float, float, float] = (0.0, 0.0, 0.9),
                 fovy_deg: float = 45.0) -> Path:
    """Render a synthetic session of ``motion`` into the folder ``out`` (made new).

    ``radius``, ``height``, ``target`` and ``fovy_deg`` place the camera ring (see
    :func:`ring_cameras`); widen it for motions that travel beyond the default views.
    """
    import cv2

    mujoco = _mujoco()
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise CaptureError(f"{out} exists and is not empty; choose a new folder.")
    a, b = frames if frames is not None else (0, motion.n_frames)
    if not 0 <= a < b <= motion.n_frames:
        raise CaptureError(f"frames {a}:{b} are outside the motion (0:{motion.n_frames}).")
    motion = motion.frames(a, b)
    cams = ring_cameras(cameras, size, radius=radius, height=height, target=target,
                        fovy_deg=fovy_deg)
    model = load_humanoid(cams)
    data = mujoco.MjData(model)
    qpos = humanoid_qpos(model, motion)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / ".partial"
    tmp.mkdir()
    renderer = mujoco.Renderer(model, size[1], size[0])
    seg = mujoco.Renderer(model, size[1], size[0])
    seg.enable_segmentation_rendering()
    body_geoms = np.flatnonzero(model.geom_bodyid > 0)
    # The background plate: the humanoid moved far below the floor.
    data.qpos[:] = qpos[0]
    data.qpos[2] = -100.0
    mujoco.mj_forward(model, data)
    for c in cams:
        renderer.update_scene(data, camera=c.name)
        cv2.imwrite(str(tmp / f"{c.name}_background.png"), renderer.render()[:, :, ::-1])
        (tmp / c.name).mkdir()
        (tmp / f"{c.name}_masks").mkdir()
    joints = np.empty((motion.n_frames, model.nbody - 1, 3))
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for t in range(motion.n_frames):
        data.qpos[:] = qpos[t]
        mujoco.mj_forward(model, data)
        joints[t] = data.xpos[1:]
        reach = data.geom_xpos[body_geoms]
        pad = model.geom_rbound[body_geoms][:, None]
        lo = np.minimum(lo, (reach - pad).min(axis=0))
        hi = np.maximum(hi, (reach + pad).max(axis=0))
        for c in cams:
            renderer.update_scene(data, camera=c.name)
            cv2.imwrite(str(tmp / c.name / f"{t + 1:06d}.png"), renderer.render()[:, :, ::-1])
            seg.update_scene(data, camera=c.name)
            ids = seg.render()
            mask = (ids[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & np.isin(ids[:, :, 0],
                                                                            body_geoms)
            cv2.imwrite(str(tmp / f"{c.name}_masks" / f"{t + 1:06d}.png"),
                        mask.astype(np.uint8) * 255)
        if progress is not None:
            progress((t + 1) / motion.n_frames, f"frame {t + 1} of {motion.n_frames}")
    renderer.close()
    seg.close()
    write_calibration(cams, tmp / "calibration.toml")
    np.savez_compressed(tmp / "ground_truth.npz", joint_positions=joints,
                        joint_names=np.array([model.body(i).name for i in range(1, model.nbody)]),
                        qpos=qpos, fps=np.array(motion.fps), first_frame=np.array(a))
    # The capture volume: where the subject went, with a 10 cm margin (floor at 0).
    lo, hi = lo - 0.1, hi + 0.1
    lo[2] = max(lo[2], 0.0)
    bounds = "[[" + ", ".join(f"{x:.3f}" for x in lo) + "], [" + \
        ", ".join(f"{x:.3f}" for x in hi) + "]]"
    atomic_write_text(tmp / "session.toml", f"fps = {motion.fps:g}\nbounds = {bounds}\n"
                      f'notes = "synthetic: MuJoCo CMU humanoid, frames {a}:{b}"\n')
    for item in tmp.iterdir():
        os.replace(item, out / item.name)
    tmp.rmdir()
    return out
