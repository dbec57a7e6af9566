"""Synthetic multi-camera sessions with ground truth: the MuJoCo CMU humanoid performing
a CMU motion, filmed from a ring of cameras.

The humanoid's joints carry the CMU bones' names and dof (``lfemurrx``...), applied in the
ASF's order, so AMC angles drive it directly; its root turns the ASF's y-up world into
MuJoCo's z-up one. Frames, exact masks (segmentation rendering), a background plate,
``calibration.toml`` and ``ground_truth.npz`` are written in the session layout of
``docs/sessions.md``. :class:`SessionOptions` changes the subject (size, thickness, missing
bodies, a held stick) and adds the nuisances a silhouette stage must survive (shadows from a
fixed light, sensor noise, JPEG, a slow light drift), or leaves the masks out.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, cast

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

__all__ = ["HUMANOID_XML", "R_MJ_ASF", "LIGHTS", "SessionOptions", "ring_cameras",
           "humanoid_qpos", "make_session", "load_humanoid", "subject_spec"]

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


LIGHTS = ("fixed", "tracking", "shadowless")
"""The lights of :class:`SessionOptions`."""

FIXED_LIGHT_POS = (2.0, -1.5, 6.0)
"""Where the fixed light hangs, world frame [m]: off the vertical, so the subject casts a
shadow beside its feet (a nuisance the silhouette stage must reject)."""

STICK_LENGTH = 0.6
"""End-to-end length of the held stick [m]."""
STICK_RADIUS = 0.015
"""Radius of the held stick [m]."""


@dataclass(frozen=True)
class SessionOptions:
    """The subject and the nuisances of a synthetic session (see :func:`make_session`)."""

    light: str = "fixed"
    """'fixed': a spot light hung over the volume at :data:`FIXED_LIGHT_POS`, so the plate
    matches the frames except for the subject, its shadow and its reflection; 'tracking':
    the model's own light, which follows the subject (the whole floor's brightness changes
    between plate and frames); 'shadowless': the fixed light casting no shadow (a
    baseline)."""
    scale: float = 1.0
    """Size of the subject (0.8 to 1.2): body offsets and geom sizes; the walk scales too."""
    thickness: float = 1.0
    """Factor on the limbs' radii (0.5 to 2), for thinner or thicker subjects."""
    remove: tuple[str, ...] = ()
    """Bodies removed with their subtrees (``lradius``: the left forearm and hand)."""
    holding: str | None = None
    """Body that holds a stick (:data:`STICK_LENGTH`, :data:`STICK_RADIUS`), e.g. ``rhand``."""
    masks: bool = True
    """Write the exact masks (``camN_masks/``); False leaves frames and plates only."""
    noise: float = 0.0
    """Gaussian sensor noise per channel [grey levels, 0..255], drawn independently on every
    frame and on the plates."""
    jpeg: int | None = None
    """JPEG quality (1..100) of the frames, None for PNG."""
    drift: float = 0.0
    """Global light drift: the frames' gain is ``1 + drift sin(2 pi t / T)`` (0 to 0.5)."""
    seed: int = 0
    """Seed of the sensor noise."""
    antialias: bool = False
    """Multisample the frames and plates (the model's 4 samples a pixel: smooth edges, in
    about twice the time); False (the default) renders them aliased, each pixel the surface
    at its centre, as the masks are. Silhouettes from the frames are as good either way
    (``bench/silhouettes.py``). The masks do not change."""

    def __post_init__(self) -> None:
        remove = (self.remove,) if isinstance(self.remove, str) else tuple(self.remove)
        object.__setattr__(self, "remove", remove)
        if self.light not in LIGHTS:
            raise CaptureError(f"light must be one of {list(LIGHTS)}; got {self.light!r}.")
        for name, value, lo, hi in (("scale", self.scale, 0.8, 1.2),
                                    ("thickness", self.thickness, 0.5, 2.0),
                                    ("noise", self.noise, 0.0, 50.0),
                                    ("drift", self.drift, 0.0, 0.5)):
            if not lo <= float(value) <= hi:
                raise CaptureError(f"{name} must be in [{lo:g}, {hi:g}]; got {value!r}.")
        if self.jpeg is not None and not 1 <= int(self.jpeg) <= 100:
            raise CaptureError(f"jpeg quality must be in [1, 100] (or None for PNG frames); "
                               f"got {self.jpeg!r}.")
        if self.holding is not None and self.holding in self.remove:
            raise CaptureError(f"the body holding the stick, {self.holding!r}, is removed; "
                               "hold it with another body.")

    def describe(self) -> str:
        """The options that differ from the defaults, for ``session.toml`` notes."""
        default = SessionOptions()
        parts = [f"{f.name}={getattr(self, f.name)!r}" for f in fields(self)
                 if getattr(self, f.name) != getattr(default, f.name)]
        return ", ".join(parts) if parts else "defaults"

    def toml(self) -> str:
        """A ``[synthetic]`` TOML table of every option (None written as "none")."""
        lines = ["[synthetic]"]
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                text = '"none"'
            elif isinstance(v, bool):
                text = str(v).lower()
            elif isinstance(v, str):
                text = f'"{v}"'
            elif isinstance(v, tuple):
                text = "[" + ", ".join(f'"{x}"' for x in v) + "]"
            else:
                text = f"{v:g}" if isinstance(v, float) else str(v)
            lines.append(f"{f.name} = {text}")
        return "\n".join(lines) + "\n"


def _subtree(body: Any) -> list[Any]:
    out = [body]
    for child in body.bodies:
        out += _subtree(child)
    return out


def subject_spec(options: SessionOptions | None = None,
                 xml: str | os.PathLike[str] = HUMANOID_XML, *, stick: bool = True) -> Any:
    """An editable ``mujoco.MjSpec`` of the humanoid as ``options`` change it.

    Args:
        options: the light, size, thickness, removed bodies and held stick; defaults when None.
        xml: the MJCF model.
        stick: add the held stick (False gives the same joints without it, for grounding).

    Raises:
        CaptureError: a removed or holding body that the humanoid does not have (the message
            lists those it has).
    """
    mujoco = _mujoco()
    opt = options or SessionOptions()
    spec = load_spec(xml)
    names = [b.name for b in spec.bodies if b.name not in ("world", "")]
    asked = [*opt.remove, *([opt.holding] if opt.holding else [])]
    bad = [n for n in asked if n not in names]
    if bad:
        raise CaptureError(f"bodies {bad} are not bodies of the humanoid. Available: {names}")
    if "root" in opt.remove:
        raise CaptureError("the root body cannot be removed (it is the whole humanoid); "
                           f"remove one of its descendants: {names[1:]}")
    if opt.light in ("fixed", "shadowless"):
        for light in spec.lights:
            # A light that follows the subject relights the whole floor as the subject moves;
            # fixed, the plate differs from the frames only where the subject is.
            light.mode = mujoco.mjtCamLight.mjCAMLIGHT_FIXED
            light.pos = list(FIXED_LIGHT_POS)
            d = -np.asarray(FIXED_LIGHT_POS)
            light.dir = (d / np.linalg.norm(d)).tolist()
            light.cutoff = 60.0
            light.exponent = 2.0
            light.castshadow = opt.light == "fixed"
    for name in opt.remove:
        if name in [b.name for b in spec.bodies]:  # not already gone with a removed parent
            spec.delete(spec.body(name))
    left = [b.name for b in spec.bodies]
    if opt.holding and opt.holding not in left:
        raise CaptureError(f"the body holding the stick, {opt.holding!r}, went with the removed "
                           f"bodies {list(opt.remove)}; hold it with one of {left[1:]}")
    s, k = float(opt.scale), float(opt.thickness)
    if s != 1.0 or k != 1.0:
        for body in _subtree(spec.body("root")):
            body.pos = (np.asarray(body.pos) * s).tolist()
            for j in body.joints:
                j.pos = (np.asarray(j.pos) * s).tolist()
            for site in body.sites:
                site.pos = (np.asarray(site.pos) * s).tolist()
                site.size = (np.asarray(site.size) * s).tolist()
            for g in body.geoms:
                g.pos = (np.asarray(g.pos) * s).tolist()
                if np.isfinite(g.fromto[0]):
                    g.fromto = (np.asarray(g.fromto) * s).tolist()
                size = np.asarray(g.size, dtype=float) * s
                if g.type in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER,
                              mujoco.mjtGeom.mjGEOM_SPHERE):
                    size[0] *= k  # the radius; a capsule's half-length stays the bone's
                elif g.type == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
                    size[np.argsort(size)[:2]] *= k  # across the long axis
                else:
                    size *= k
                g.size = size.tolist()
    if stick and opt.holding:
        g = spec.body(opt.holding).add_geom()
        g.name = "stick"
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.size = [STICK_RADIUS, STICK_LENGTH / 2 - STICK_RADIUS, 0.0]
        # Across the palm (the hand's local x; its bone runs along -y), gripped at its middle.
        g.pos = [0.0, -0.06 * s, 0.0]
        g.quat = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]  # capsule z onto the hand's x
        g.rgba = [0.45, 0.3, 0.15, 1.0]
        g.contype = g.conaffinity = 0
        g.mass = 0.2
    return spec


def load_humanoid(cameras: Sequence[Camera] = (), xml: str | os.PathLike[str] = HUMANOID_XML,
                  options: SessionOptions | None = None, *, stick: bool = True) -> Any:
    """The MuJoCo model (:func:`subject_spec`) with a fixed camera for each of ``cameras``."""
    spec = subject_spec(options, xml, stick=stick)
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


def humanoid_qpos(model: Any, motion: Motion, root_scale: float = 1.0) -> npt.NDArray[np.float64]:
    """(T, nq) humanoid joint positions from an ASF/AMC motion (radians, metres).

    The direct retargeting of :func:`core.sim.retarget_direct`: angles clipped to the joint
    ranges, the root's path times ``root_scale`` (a scaled subject's steps), the first frame
    standing on the floor.
    """
    try:
        return retarget_direct(model, motion, root_scale=root_scale).qpos.copy()
    except RetargetError as err:
        raise CaptureError(str(err)) from err


def _sensor(image: npt.NDArray[np.uint8], gain: float, noise: float,
            rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    """(H, W, 3) uint8: ``image`` times ``gain`` plus Gaussian noise of ``noise`` grey
    levels, clipped to 0..255 as a sensor saturates."""
    if gain == 1.0 and noise == 0.0:
        return image
    out = image.astype(np.float32) * gain
    if noise > 0:
        out += rng.normal(0.0, noise, image.shape).astype(np.float32)
    clipped: npt.NDArray[np.uint8] = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    return clipped


_CUBE = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=np.float64)
"""(8, 3) corners of the unit cube."""

WINDOW_MARGIN = 4
"""Pixels added around a rendered window: antialiasing and the shadow map's filtering reach
about one pixel past the geometry they come from."""


def _geom_corners(model: Any, data: Any, geoms: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """(G * 8, 3) corners of each geom's world-aligned bounding box [m]: a capsule's or a
    cylinder's from its axis and radius, any other geom's from its bounding sphere."""
    pos = data.geom_xpos[geoms]  # (G, 3)
    ext = np.repeat(model.geom_rbound[geoms][:, None], 3, axis=1)  # (G, 3) half extents
    size = model.geom_size[geoms]
    long = np.isin(model.geom_type[geoms], (3, 5))  # mjGEOM_CAPSULE, mjGEOM_CYLINDER
    if long.any():
        axis = data.geom_xmat[geoms[long]].reshape(-1, 3, 3)[:, :, 2]  # (L, 3) local z
        ext[long] = np.abs(axis) * size[long, 1:2] + size[long, 0:1]
    lo = pos - ext
    corners: npt.NDArray[np.float64] = (lo[:, None, :] + 2 * ext[:, None, :] * _CUBE[None]
                                        ).reshape(-1, 3)
    return corners


def _window(camera: Camera, points: npt.NDArray[np.float64]
            ) -> tuple[int, int, int, int] | None:
    """The pixel window ``(x0, y0, x1, y1)`` (x1, y1 exclusive) that holds the images of
    ``points`` (N, 3) [m] with :data:`WINDOW_MARGIN`, clipped to the image (empty when they
    all fall outside it); None when a point lies behind the camera (render it all)."""
    w, h = camera.size
    if not len(points):
        return (0, 0, 0, 0)
    cam = points @ camera.R_cam_world.T + camera.translation  # (N, 3)
    if cam[:, 2].min() < 0.05:
        return None
    uv = cam[:, :2] / cam[:, 2:3] * np.diag(camera.matrix)[:2] + camera.matrix[:2, 2]
    x0, y0 = np.floor(uv.min(axis=0)).astype(int) - WINDOW_MARGIN
    x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + WINDOW_MARGIN
    x0, x1 = int(np.clip(x0, 0, w)), int(np.clip(x1, 0, w))
    y0, y1 = int(np.clip(y0, 0, h)), int(np.clip(y1, 0, h))
    return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else (0, 0, 0, 0)


def _changed_points(corners: npt.NDArray[np.float64], shadow_light: tuple[float, ...] | None
                    ) -> npt.NDArray[np.float64] | None:
    """(N, 3) points [m] whose images bound every pixel the subject changes on a plate lit
    by a light that does not move: its boxes' ``corners``, their mirror images in the
    reflecting floor (z = 0) and, from ``shadow_light``, their shadows on it (the shadow of
    a box from a point light is the hull of its corners' shadows). None when a corner is
    not below the light (its shadow has no bound)."""
    mirrored = corners * np.array([1.0, 1.0, -1.0])
    if shadow_light is None:
        return np.concatenate([corners, mirrored])
    light = np.asarray(shadow_light, dtype=np.float64)
    drop = light[2] - corners[:, 2]  # (N,)
    if drop.min() <= 1e-6:
        return None
    shadows = light + (corners - light) * (light[2] / drop)[:, None]  # on z = 0
    return np.concatenate([corners, mirrored, shadows])


class _Renderer:
    """An offscreen MuJoCo renderer kept for all of a session's images (its GL context,
    render context and scenes are made once: making them takes about half a second). It
    renders a model camera's whole view or a window of it (an off-centre frustum with the
    same pixels), in colour or as the subject's mask (segmentation: flat colours, no
    lights, shadows, reflections or antialiasing)."""

    def __init__(self, model: Any) -> None:
        mujoco = _mujoco()
        self._mujoco = mujoco
        self._model = model
        self.width = int(model.vis.global_.offwidth)
        self.height = int(model.vis.global_.offheight)
        self._gl = mujoco.GLContext(self.width, self.height)
        self._gl.make_current()
        self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        self._flat_con = self._con
        if model.vis.quality.offsamples:
            # Segmentation draws without multisampling anyway; its own single-sample
            # buffer saves resolving four samples a pixel to read it.
            flat = copy.copy(model)
            flat.vis.quality.offsamples = 0
            self._flat_con = mujoco.MjrContext(flat, mujoco.mjtFontScale.mjFONTSCALE_150)
        maxgeom = 2 * model.ngeom + 100
        self._scene = mujoco.MjvScene(model, maxgeom=maxgeom)
        self._seg = mujoco.MjvScene(model, maxgeom=maxgeom)
        self._seg.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._seg.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._floor = frozenset(
            int(g) for g in np.flatnonzero(model.geom_bodyid == 0)
            if model.geom_type[g] == int(mujoco.mjtGeom.mjGEOM_PLANE)
            and abs(model.geom_pos[g][2]) < 1e-9 and model.geom_quat[g][0] == 1.0)
        self._above = False  # the camera in use is above the floor

    def use(self, camera: str) -> None:
        """Render from the model camera named ``camera`` from now on."""
        mujoco = self._mujoco
        self._camera.fixedcamid = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_CAMERA,
                                                    camera)
        if self._camera.fixedcamid < 0:
            raise CaptureError(f"camera {camera!r} is not in the model.")
        self._above = bool(self._model.cam_pos[self._camera.fixedcamid][2] > 0.0)

    @property
    def floor(self) -> frozenset[int]:
        """Model ids of the floor geoms (static planes at z = 0, facing up)."""
        return self._floor

    def _draw(self, scene: Any, data: Any, size: tuple[int, int],
              window: tuple[int, int, int, int] | None,
              hide: frozenset[int] = frozenset(),
              read: tuple[int, int, int, int] | None = None) -> npt.NDArray[np.uint8]:
        """(h, w, 3) uint8 pixels (top row first) of ``window`` (x0, y0, x1, y1) of the
        camera's ``size`` (W, H) image, or of all of it when None; in segmentation, the
        model geoms ``hide`` are left out. ``read``: only this part (x0, y0, x1, y1) of the
        whole view (``window`` None) is read back, the same pixels as in the whole."""
        mujoco = self._mujoco
        self._gl.make_current()
        mujoco.mjv_updateScene(self._model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, scene)
        geom_type = int(mujoco.mjtObj.mjOBJ_GEOM)
        if hide:
            for i in range(scene.ngeom):
                g = scene.geoms[i]
                if g.objtype == geom_type and g.objid in hide:
                    g.segid = -1  # segmentation draws only geoms with a segid
        elif scene is self._scene and self._above and self._floor:
            # Seen from above, the floor shadows nothing that can be seen (only what is
            # below it), so it need not be drawn into the shadow map (the whole map: the
            # most costly part of a window's render). MuJoCo leaves decoration out of it.
            decor = int(mujoco.mjtCatBit.mjCAT_DECOR)
            for i in range(scene.ngeom):
                g = scene.geoms[i]
                if g.objtype == geom_type and g.objid in self._floor:
                    g.category = decor
        w, h = size
        x0, y0, x1, y1 = window if window is not None else (0, 0, w, h)
        if window is not None and (x0, y0, x1, y1) != (0, 0, w, h):
            # The same projection, cut down to the window: a pixel of the window is the
            # pixel of the whole image it covers.
            for cam in scene.camera:
                top, bottom, centre = cam.frustum_top, cam.frustum_bottom, cam.frustum_center
                pixel = (top - bottom) / h
                left = centre - 0.5 * w * pixel
                cam.frustum_top = top - y0 * pixel
                cam.frustum_bottom = top - y1 * pixel
                cam.frustum_center = left + 0.5 * (x0 + x1) * pixel
                cam.frustum_width = 0.5 * (x1 - x0) * pixel  # MuJoCo's half width
        con = self._flat_con if scene is self._seg else self._con
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
        rect = mujoco.MjrRect(0, 0, x1 - x0, y1 - y0)
        mujoco.mjr_render(rect, scene, con)
        if read is not None and window is None:
            # OpenGL's rows count from the bottom.
            rx0, ry0, rx1, ry1 = read
            rect = mujoco.MjrRect(rx0, h - ry1, rx1 - rx0, ry1 - ry0)
        out = np.empty((rect.height, rect.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(out, None, rect, con)
        return out[::-1]

    def colour(self, data: Any, size: tuple[int, int],
               window: tuple[int, int, int, int] | None = None) -> npt.NDArray[np.uint8]:
        """(h, w, 3) uint8 RGB of the view or of ``window`` of it."""
        return self._draw(self._scene, data, size, window)

    def mask(self, data: Any, size: tuple[int, int], geoms: npt.NDArray[np.int64],
             window: tuple[int, int, int, int] | None = None,
             hide: frozenset[int] = frozenset(),
             read: tuple[int, int, int, int] | None = None) -> npt.NDArray[np.bool_]:
        """(h, w) bool: the pixels of the view (or of ``window``) where one of ``geoms``
        (model geom ids) is the nearest surface; ``hide``: other geoms that cannot be in
        front of them, left out to save their drawing; ``read``: only that part (x0, y0,
        x1, y1) of the whole view is read back and returned."""
        rgb = self._draw(self._seg, data, size, window, hide, read)
        scene = self._seg
        if scene.ngeom < 255:  # segid + 1 fits the red channel; the others are 0
            seg: npt.NDArray[np.integer[Any]] = rgb[:, :, 0]
        else:
            ids = rgb.astype(np.int32)
            seg = ids[:, :, 0] | ids[:, :, 1] << 8 | ids[:, :, 2] << 16  # segid + 1; 0: none
        lut = np.zeros(scene.ngeom + 2, dtype=bool)
        wanted = set(int(g) for g in geoms)
        geom_type = int(self._mujoco.mjtObj.mjOBJ_GEOM)
        for i in range(scene.ngeom):
            g = scene.geoms[i]
            if g.segid >= 0 and g.objtype == geom_type and g.objid in wanted:
                lut[g.segid + 1] = True
        return lut.take(seg, mode="clip")

    def close(self) -> None:
        self._gl.make_current()
        if self._flat_con is not self._con:
            self._flat_con.free()
        self._con.free()
        self._gl.free()


def _imwrite(path: Path, image: npt.NDArray[np.uint8], params: list[int]) -> None:
    import cv2

    if not cv2.imwrite(str(path), image, params):
        raise CaptureError(f"could not write {path}; is the disk full or the folder gone?")


class _Writer:
    """Encodes and writes a camera's images on one thread, in order, while the next ones
    render (OpenCV lets go of the GIL while it encodes); at most ``pending`` images wait.
    A failed write raises on a later :meth:`put` or on :meth:`close`."""

    def __init__(self, pending: int = 4) -> None:
        from collections import deque
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(1, thread_name_prefix="make-session-writer")
        self._futures: deque[Future[Any]] = deque()
        self._pending = pending

    def put(self, path: Path, image: npt.NDArray[np.uint8], params: Sequence[int] = ()
            ) -> None:
        """Write ``image`` (H, W, 3) BGR or (H, W) uint8, not changed afterwards, to ``path``."""
        while len(self._futures) >= self._pending:
            self._futures.popleft().result()
        self._futures.append(self._pool.submit(_imwrite, path, image, list(params)))

    def close(self) -> None:
        """Wait for every write; raise the first that failed."""
        try:
            while self._futures:
                self._futures.popleft().result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)


@dataclass(frozen=True)
class _CameraJob:
    """What one camera renders of a session (see :func:`_render_camera`)."""

    camera: Camera
    qpos: npt.NDArray[np.float64]
    """(T, nq) humanoid joint positions of the frames."""
    plate_qpos: npt.NDArray[np.float64]
    """(nq,) joint positions of the background plate (the humanoid below the floor)."""
    geoms: npt.NDArray[np.int64]
    """(G,) model ids of the subject's geoms."""
    folder: Path
    """The session folder being written."""
    options: SessionOptions
    seed: np.random.SeedSequence
    """Seed of this camera's sensor noise."""


def _render_camera(renderer: _Renderer, model: Any, job: _CameraJob,
                   report: Callable[[int], None] | None = None) -> None:
    """Render one camera's plate, frames and masks into ``job.folder`` with ``renderer``
    (made for ``model``); ``report(t)`` after frame ``t``.

    A light that does not move ('fixed', 'shadowless') leaves the plate unchanged except
    where the subject, its shadow and its mirror image in the floor are: only that window
    is rendered and set into the plate (the same pixels as a whole render, within a grey
    level where a window's projection rounds differently). 'tracking' relights the whole
    floor, so those frames render whole. The masks are segmentation renders of the view,
    read back only where the subject's boxes project. Images are encoded and written on a
    thread (:class:`_Writer`) while the next ones render.
    """
    mujoco = _mujoco()
    size = job.camera.size
    data = mujoco.MjData(model)
    rng = np.random.default_rng(job.seed)
    renderer.use(job.camera.name)
    data.qpos[:] = job.plate_qpos
    mujoco.mj_forward(model, data)
    clean = renderer.colour(data, size)  # (H, W, 3) the plate without sensor noise
    plate = _sensor(clean, 1.0, job.options.noise, rng)
    writer = _Writer()
    try:
        writer.put(job.folder / f"{job.camera.name}_background.png", plate[:, :, ::-1])
        _render_frames(renderer, model, data, job, clean, rng, writer, report)
    finally:
        writer.close()


def _render_frames(renderer: _Renderer, model: Any, data: Any, job: _CameraJob,
                   clean: npt.NDArray[np.uint8], rng: np.random.Generator, writer: _Writer,
                   report: Callable[[int], None] | None) -> None:
    """The frames and masks of :func:`_render_camera`, onto the plate ``clean`` (H, W, 3)."""
    import cv2

    mujoco = _mujoco()
    opt, cam = job.options, job.camera
    size = cam.size
    suffix = ".png" if opt.jpeg is None else ".jpg"
    params = [] if opt.jpeg is None else [int(cv2.IMWRITE_JPEG_QUALITY), int(opt.jpeg)]
    shadow_light = FIXED_LIGHT_POS if opt.light == "fixed" else None
    floor = renderer.floor
    above = bool(cam.centre[2] > 0.0)
    n = len(job.qpos)
    for t in range(n):
        data.qpos[:] = job.qpos[t]
        mujoco.mj_forward(model, data)
        corners = _geom_corners(model, data, job.geoms)
        window = None
        if opt.light != "tracking":
            points = _changed_points(corners, shadow_light)
            window = None if points is None else _window(cam, points)
        if window is None:
            frame = renderer.colour(data, size)
        else:
            frame = clean.copy()
            x0, y0, x1, y1 = window
            if x1 > x0:
                frame[y0:y1, x0:x1] = renderer.colour(data, size, window)
        gain = 1.0 + opt.drift * np.sin(2 * np.pi * t / n)
        img = _sensor(frame, gain, opt.noise, rng)
        writer.put(job.folder / cam.name / f"{t + 1:06d}{suffix}", img[:, :, ::-1], params)
        if opt.masks:
            mask = np.zeros((size[1], size[0]), dtype=np.uint8)
            # The whole view (a window's projection rounds differently at a few edge
            # pixels); the floor (z = 0) hides only what is below it: left out when nothing
            # is, it costs nothing to draw.
            hide = floor if above and corners[:, 2].min() >= 0.0 else frozenset()
            sub = _window(cam, corners)
            if sub is None:  # a corner behind the camera: read it all
                mask[renderer.mask(data, size, job.geoms, hide=hide)] = 255
            elif sub[2] > sub[0]:  # else the subject is out of view
                # Rendered whole, read back only where the subject's boxes project.
                x0, y0, x1, y1 = sub
                mask[y0:y1, x0:x1][renderer.mask(data, size, job.geoms, hide=hide,
                                                 read=sub)] = 255
            writer.put(job.folder / f"{cam.name}_masks" / f"{t + 1:06d}.png", mask)
        if report is not None:
            report(t)


IMAGES_PER_PROCESS = 80
"""With ``jobs=-1``, a render process for each this many images, up to one per core: a
worker costs about 2 s to start (Python, MuJoCo, the model, a GL context) while this
process renders, the time of about 40 images."""

FLOOR_HALF_SIZE = 30.0
"""Half the side [m] of the floor as rendered (the model's is 100): its triangles are the
most of a frame's and are drawn three times. Within it the same grid and texture, so the
same pixels; beyond it, a band of sky some 20 pixels high under the horizon of a 640x480
view (2.5% of its pixels) where the floor ran on from 30 to 100 m."""

BODY_SLICES = 18
"""Slices around a sphere, capsule or cylinder as rendered (the model's 28): an 18-gon is
within 1.5% of its circle's radius, a seventh of a pixel on a 10-pixel limb. Fewer triangles
to draw, in each of a frame's four passes (reflection, lit, shadow map, shadowed). (16
kept the masks' IoU but moved the tiny test session's capture, 160 x 120 images, past its
bound: tests/core/capture/test_pipeline.py.)"""
BODY_STACKS = 10
"""Stacks along a sphere or a capsule's caps as rendered (the model's 16). The masks of
86_01 600:624 from 8 cameras keep an IoU of 0.99 at least with the model's 28 x 16
(``bench/make_session.py``); 8 stacks took the least to 0.989."""

SHADOW_MARGIN_DEG = 1.0
"""Margin [deg] around the subject when the shadow map is fitted to it (:func:`_fit_shadow`)."""
SHADOW_DENSITY = 0.5
"""Texels a radian of the fitted shadow map, as a fraction of the model's (2048 over
72 deg): a texel about 9 mm on the floor under the light, two camera pixels of a
640 x 480 view at 3 m. Shadow edges move by a texel (0.14% of the frames' pixels of
86_01 differ from 1.0, 0.1% by more than 8 grey levels); the masks do not change. Every
frame clears and draws the whole map, the most of a window's cost: 1.0 keeps the model's
sharpness, for a twelfth more time a frame."""

def _session_model(cameras: list[Camera], options: SessionOptions) -> Any:
    """The model a session renders: the subject of ``options`` and a model camera for each
    of ``cameras``, its offscreen buffer as large as their images, its round geoms in
    :data:`BODY_SLICES` x :data:`BODY_STACKS`, its floor :data:`FLOOR_HALF_SIZE` and,
    without ``options.antialias``, one sample a pixel."""
    model = load_humanoid(cameras, options=options)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth),
                                     *(int(c.size[0]) for c in cameras))
    model.vis.global_.offheight = max(int(model.vis.global_.offheight),
                                      *(int(c.size[1]) for c in cameras))
    model.vis.quality.numslices = BODY_SLICES
    model.vis.quality.numstacks = BODY_STACKS
    for g in np.flatnonzero((model.geom_type == int(_mujoco().mjtGeom.mjGEOM_PLANE))
                            & (model.geom_bodyid == 0)):
        sx, sy, spacing = model.geom_size[g]
        if sx != sy or sx <= FLOOR_HALF_SIZE:
            continue
        # MuJoCo draws a plane as a grid centred on it, its lines mjMAXPLANEGRID - 2 = 198
        # half-sizes apart at most: keep the line spacing, so the vertices (and the lit
        # colours between them) stay where they were; the checker texture starts at a
        # corner, so the side shrinks by whole 2 m periods.
        model.geom_size[g][2] = max(spacing, sx / 198)
        model.geom_size[g][:2] = sx - 2 * np.floor((sx - FLOOR_HALF_SIZE) / 2)
    if not options.antialias:
        model.vis.quality.offsamples = 0
    return model


def _fit_shadow(model: Any, options: SessionOptions, lo: npt.NDArray[np.float64],
                hi: npt.NDArray[np.float64]) -> None:
    """Narrow the fixed light's shadow map to the subject and shrink it as much, at
    :data:`SHADOW_DENSITY` of the model's texels a radian: fewer texels to clear and draw
    into for every frame.

    MuJoCo maps a spot light's shadow over a square frustum of half-angle ``cutoff x
    shadowscale`` (36 deg for this light). Only the subject casts shadows onto what the
    cameras see of it (the floor is left out of the map, see :meth:`_Renderer._draw`), and a
    point outside the frustum is lit, as it is when nothing lies between it and the light;
    so a frustum that holds the subject's box over the whole motion (``lo``, ``hi`` (3,)
    [m], world frame), with :data:`SHADOW_MARGIN_DEG`, casts the same shadows. Unchanged
    for the other lights, or when the subject fills the frustum anyway."""
    if options.light != "fixed" or not model.nlight:
        return
    light = np.asarray(FIXED_LIGHT_POS, dtype=np.float64)
    axis = -light / np.linalg.norm(light)
    corners = lo + (hi - lo) * _CUBE  # (8, 3) [m]
    rays = corners - light
    cos = np.clip(rays @ axis / np.linalg.norm(rays, axis=1), -1.0, 1.0)
    need = float(np.degrees(np.arccos(cos.min()))) + SHADOW_MARGIN_DEG  # half-angle [deg]
    cutoff = float(model.light_cutoff[0])
    half = cutoff * float(model.vis.map.shadowscale)
    if not 0.0 < need < half or half >= 80.0:  # MuJoCo caps the frustum at 160 deg
        return
    size = int(model.vis.quality.shadowsize)
    # SHADOW_DENSITY of the model's texels per unit of tan(angle) across the map.
    new = int(np.ceil(size * SHADOW_DENSITY * np.tan(np.radians(need))
                      / np.tan(np.radians(half)) / 8) * 8)
    model.vis.map.shadowscale = need / cutoff
    model.vis.quality.shadowsize = max(new, 64)


_WORKER: dict[str, Any] = {}
"""A render worker's model, progress queue and renderer (see :func:`_worker_init`)."""


def _worker_init(cameras: list[Camera], options: SessionOptions,
                 reach: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]],
                 queue: Any) -> None:
    # The model is built again here (a fifth of a second) rather than sent (12 MB).
    model = _session_model(cameras, options)
    _fit_shadow(model, options, *reach)
    _WORKER.update(model=model, queue=queue, renderer=None)


def _worker_render(job: _CameraJob) -> None:
    if _WORKER["renderer"] is None:  # one renderer per worker, for every camera it renders
        _WORKER["renderer"] = _Renderer(_WORKER["model"])
    queue = _WORKER["queue"]
    _render_camera(_WORKER["renderer"], _WORKER["model"], job, lambda t: queue.put(1))


def _render_cameras(model: Any, cameras: list[Camera], options: SessionOptions,
                    reach: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]],
                    jobs: list[_CameraJob], processes: int, done: Callable[[int], None]) -> None:
    """Run every job in this process and ``processes - 1`` worker processes (a camera at a
    time each, one renderer each; a worker makes ``model`` again from ``cameras``,
    ``options`` and the subject's ``reach``, see :func:`_fit_shadow`); ``done(k)`` after
    each k images.

    The workers take the jobs from the front of the list, this process from the back
    (those no worker has started), so this process renders too instead of waiting, and
    one process fewer is started.
    """
    renderer: _Renderer | None
    if processes <= 1 or len(jobs) <= 1:
        renderer = _Renderer(model)
        try:
            for job in jobs:
                _render_camera(renderer, model, job, lambda t: done(1))
        finally:
            renderer.close()
        return
    import multiprocessing
    import queue as queues
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    def drain() -> None:
        while True:
            try:
                done(progress.get_nowait())
            except queues.Empty:
                return

    def check(finished: Iterable[Future[Any]]) -> None:
        for f in finished:
            pending.discard(f)
            error = None if f.cancelled() else f.exception()
            if error is None:
                continue
            for other in pending:
                other.cancel()
            if isinstance(error, BrokenProcessPool):
                raise CaptureError(
                    "a render process ended before its camera was done (out of memory? "
                    "or started from a script whose top-level code is not under "
                    "`if __name__ == '__main__':`, which a new process runs again); "
                    "guard the script, or render in this process with jobs=1."
                ) from error
            raise error

    def here(t: int) -> None:  # after each frame this process renders
        done(1)
        drain()
        check([f for f in pending if f.done()])

    # spawn: a forked child would inherit this process's GL state.
    ctx = multiprocessing.get_context("spawn")
    progress = ctx.Queue()
    with ProcessPoolExecutor(processes - 1, mp_context=ctx, initializer=_worker_init,
                             initargs=(cameras, options, reach, progress)) as pool:
        futures = [pool.submit(_worker_render, job) for job in jobs]
        pending = set(futures)
        renderer = None
        try:
            for job, future in zip(reversed(jobs), reversed(futures), strict=True):
                if not future.cancel():  # a worker has it (and all before it)
                    break
                pending.discard(future)
                if renderer is None:
                    renderer = _Renderer(model)
                _render_camera(renderer, model, job, here)
        finally:
            if renderer is not None:
                renderer.close()
        while pending:
            try:
                done(progress.get(timeout=0.2))
            except queues.Empty:
                pass
            check([f for f in pending if f.done()])
        drain()


def make_session(motion: Motion, out: str | os.PathLike[str], *, cameras: int = 8,
                 size: tuple[int, int] = (640, 480), frames: tuple[int, int] | None = None,
                 progress: Callable[[float, str], None] | None = None,
                 radius: tuple[float, float] = (2.5, 4.0), height: float = 1.5,
                 target: tuple[float, float, float] = (0.0, 0.0, 0.9),
                 fovy_deg: float = 45.0, light: str = "fixed", scale: float = 1.0,
                 thickness: float = 1.0, remove: tuple[str, ...] | list[str] = (),
                 holding: str | None = None, masks: bool = True, noise: float = 0.0,
                 jpeg: int | None = None, drift: float = 0.0, seed: int = 0,
                 antialias: bool = False, jobs: int = 1) -> Path:
    """Render a synthetic session of ``motion`` into the folder ``out`` (made new).

    ``radius``, ``height``, ``target`` and ``fovy_deg`` place the camera ring (see
    :func:`ring_cameras`); widen it for motions that travel beyond the default views. The
    other keywords are the fields of :class:`SessionOptions`: the subject (``scale``,
    ``thickness``, ``remove``, ``holding``), the nuisances (``light``, ``noise``,
    ``jpeg``, ``drift``) and ``antialias``, recorded in ``session.toml`` (``notes`` and a
    ``[synthetic]`` table). ``ground_truth.npz`` lists only the bodies the subject has;
    with ``holding`` it adds ``stick_ends`` (T, 2, 3) [m], the held stick's two ends (not
    a joint).

    ``jobs`` processes render cameras at once, this one among them (-1: one per core, but
    no more than one for each :data:`IMAGES_PER_PROCESS` images), each with one renderer
    for all its images; with a light that does not move, a frame renders only the window
    the subject changes (see :func:`_render_camera`). Each camera draws its sensor noise
    from its own stream of ``seed``, so the files do not depend on ``jobs``.
    ``progress(fraction, message)`` says what is being done.

    Raises:
        CaptureError: ``out`` is not empty, ``frames`` are outside the motion, or an option
            is invalid (the message says which and what it takes).
    """
    opt = SessionOptions(light=light, scale=scale, thickness=thickness,
                         remove=cast(tuple[str, ...], remove),  # a tuple after __post_init__
                         holding=holding, masks=masks, noise=noise, jpeg=jpeg, drift=drift,
                         seed=seed, antialias=antialias)
    if not isinstance(jobs, int) or not (jobs >= 1 or jobs == -1):
        raise CaptureError(f"jobs must be a positive number of processes or -1 (one per "
                           f"core); got {jobs!r}.")
    report = progress or (lambda f, m: None)
    mujoco = _mujoco()
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise CaptureError(f"{out} exists and is not empty; choose a new folder.")
    a, b = frames if frames is not None else (0, motion.n_frames)
    if not 0 <= a < b <= motion.n_frames:
        raise CaptureError(f"frames {a}:{b} are outside the motion (0:{motion.n_frames}).")
    motion = motion.frames(a, b)
    n = motion.n_frames
    report(0.0, f"building the humanoid and {cameras} cameras")
    cams = ring_cameras(cameras, size, radius=radius, height=height, target=target,
                        fovy_deg=fovy_deg)
    model = _session_model(cams, opt)
    report(0.0, f"retargeting {n} frames")
    # Grounded without the stick, so a stick held low does not lift the subject; without
    # one, the session's model is that subject (its cameras and floor do not move a joint),
    # and a second compile (a fifth of a second) is saved.
    subject = load_humanoid(options=opt, stick=False) if opt.holding else model
    qpos = humanoid_qpos(subject, motion, root_scale=opt.scale)
    data = mujoco.MjData(model)
    body_geoms = np.flatnonzero(model.geom_bodyid > 0)
    stick = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "stick")
    joints = np.empty((n, model.nbody - 1, 3))  # (T, B, 3) [m]
    stick_ends = np.empty((n, 2, 3))  # (T, 2, 3) [m]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for t in range(n):
        data.qpos[:] = qpos[t]
        mujoco.mj_forward(model, data)
        joints[t] = data.xpos[1:]
        if stick >= 0:
            axis = data.geom_xmat[stick].reshape(3, 3)[:, 2] * (STICK_LENGTH / 2)
            stick_ends[t] = data.geom_xpos[stick] - axis, data.geom_xpos[stick] + axis
        reach = data.geom_xpos[body_geoms]
        pad = model.geom_rbound[body_geoms][:, None]
        lo = np.minimum(lo, (reach - pad).min(axis=0))
        hi = np.maximum(hi, (reach + pad).max(axis=0))
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / ".partial"
    tmp.mkdir()
    for c in cams:
        (tmp / c.name).mkdir()
        if opt.masks:
            (tmp / f"{c.name}_masks").mkdir()
    # The background plate: the humanoid moved far below the floor (its own sensor noise,
    # but no drift: the plate is the reference the drift is measured against).
    plate_qpos = qpos[0].copy()
    plate_qpos[2] = -100.0
    seeds = np.random.SeedSequence(opt.seed).spawn(len(cams))
    work = [_CameraJob(c, qpos, plate_qpos, body_geoms, tmp, opt, s)
            for c, s in zip(cams, seeds, strict=True)]
    total, count = n * len(cams), [0]
    if jobs == -1:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
            (os.cpu_count() or 1)
        jobs = min(cores, max(1, total // IMAGES_PER_PROCESS))
    processes = min(len(cams), jobs)
    what = f"{len(cams)} cameras x {n} frames" + (f" in {processes} processes"
                                                  if processes > 1 else "")

    def done(k: int) -> None:
        count[0] += k
        report(count[0] / total, f"rendering {what}: {count[0]} of {total} images")

    report(0.0, f"rendering {what}")
    _fit_shadow(model, opt, lo, hi)
    _render_cameras(model, cams, opt, (lo, hi), work, processes, done)
    report(1.0, "writing calibration and ground truth")
    write_calibration(cams, tmp / "calibration.toml")
    extra = {"stick_ends": stick_ends} if stick >= 0 else {}
    np.savez_compressed(tmp / "ground_truth.npz", joint_positions=joints,
                        joint_names=np.array([model.body(i).name for i in range(1, model.nbody)]),
                        qpos=qpos, fps=np.array(motion.fps), first_frame=np.array(a),
                        **extra)  # type: ignore[arg-type]  # numpy's stub: allow_pickle
    # The capture volume: where the subject went, with a 10 cm margin (floor at 0).
    lo, hi = lo - 0.1, hi + 0.1
    lo[2] = max(lo[2], 0.0)
    bounds = "[[" + ", ".join(f"{x:.3f}" for x in lo) + "], [" + \
        ", ".join(f"{x:.3f}" for x in hi) + "]]"
    atomic_write_text(tmp / "session.toml", f"fps = {motion.fps:g}\nbounds = {bounds}\n"
                      f'notes = "synthetic: MuJoCo CMU humanoid, frames {a}:{b}; '
                      f'{opt.describe().replace(chr(34), chr(39))}"\n\n{opt.toml()}')
    for item in tmp.iterdir():
        os.replace(item, out / item.name)
    tmp.rmdir()
    return out
