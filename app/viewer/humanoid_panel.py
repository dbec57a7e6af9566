"""The MuJoCo humanoid in the viewer: each geom a mesh under its body's frame.

The bridge reads a model once (meshes for its capsules, spheres, ellipsoids and boxes),
then each step moves one frame per body from ``xpos``/``xquat`` after ``mj_kinematics``:
the browser keeps the meshes and only poses travel.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.viewer.state import ClientState

if TYPE_CHECKING:
    import viser

__all__ = ["HumanoidGeometry", "HumanoidFigure", "HumanoidHandles", "populate_humanoid_tab",
           "SKIN", "SYNTH_COLOUR"]

SKIN = (214, 170, 140)
"""Colour of the humanoid's geoms."""
SYNTH_COLOUR = (150, 185, 230)
"""The synthesised humanoid's colour, apart from the exemplar's SKIN."""


@dataclass(frozen=True, eq=False)
class GeomMesh:
    body: int
    vertices: npt.NDArray[np.float32]
    """(V, 3) float32, the geom's own frame, metres."""
    faces: npt.NDArray[np.int32]
    """(F, 3) int32."""
    position: npt.NDArray[np.float64]
    """(3,) the geom in its body's frame, metres."""
    wxyz: npt.NDArray[np.float64]
    """(4,) the geom's orientation in its body's frame."""


class HumanoidGeometry:
    """A compiled MuJoCo model and a mesh for each of its visible body geoms.

    Args:
        model: ``mujoco.MjModel``.
    """

    def __init__(self, model: Any) -> None:
        import mujoco
        import trimesh

        self.model = model
        self._mujoco = mujoco
        self._data = mujoco.MjData(model)
        self._lock = threading.Lock()  # one MjData shared by the viewer's threads
        meshes = []
        for g in range(model.ngeom):
            body = int(model.geom_bodyid[g])
            kind = int(model.geom_type[g])
            size = model.geom_size[g]
            if body == 0 or model.geom_rgba[g, 3] == 0:
                continue  # the floor, invisible helpers
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                mesh = trimesh.creation.capsule(height=2 * size[1], radius=size[0],
                                                count=[10, 10])
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                mesh = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
            elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
                mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
                mesh.apply_scale(size[:3])
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                mesh = trimesh.creation.box(extents=2 * size[:3])
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                mesh = trimesh.creation.cylinder(radius=size[0], height=2 * size[1])
            else:
                continue
            meshes.append(GeomMesh(body, np.asarray(mesh.vertices, np.float32),
                                   np.asarray(mesh.faces, np.int32),
                                   model.geom_pos[g].copy(), model.geom_quat[g].copy()))
        self.meshes = tuple(meshes)
        self.bodies = tuple(sorted({m.body for m in meshes}))

    def poses(self, qpos: npt.ArrayLike) -> tuple[npt.NDArray[np.float64],
                                                  npt.NDArray[np.float64]]:
        """Body positions (B, 3) metres and orientations (B, 4) wxyz, world frame."""
        with self._lock:
            self._data.qpos[:] = qpos
            self._mujoco.mj_kinematics(self.model, self._data)
            idx = list(self.bodies)
            return self._data.xpos[idx].copy(), self._data.xquat[idx].copy()


class HumanoidFigure:
    """The humanoid drawn in one client's scene under ``name``, moved by ``show``.

    Args:
        scene: a viser ``SceneApi`` (a client's scene).
        geometry: the shared meshes.
        name: scene path of the figure.
        offset: (3,) where the figure's origin sits in the viewer, metres.
    """

    def __init__(self, scene: Any, geometry: HumanoidGeometry, name: str = "/humanoid",
                 offset: npt.ArrayLike = (0.0, 0.0, 0.0), colour: tuple[int, int, int] = SKIN
                 ) -> None:
        self.geometry = geometry
        self.name = name
        self.scene = scene
        self.offset = np.asarray(offset, dtype=np.float64)
        self.frames = {}
        for b in geometry.bodies:
            self.frames[b] = scene.add_frame(f"{name}/b{b}", show_axes=False)
        for i, m in enumerate(geometry.meshes):
            scene.add_mesh_simple(f"{name}/b{m.body}/g{i}", m.vertices, m.faces, color=colour,
                                  position=m.position, wxyz=m.wxyz)

    def show(self, qpos: npt.ArrayLike) -> None:
        """Pose every body from one (nq,) configuration."""
        pos, quat = self.geometry.poses(qpos)
        pos = pos + self.offset
        for k, b in enumerate(self.geometry.bodies):
            handle = self.frames[b]
            handle.position = pos[k]
            handle.wxyz = quat[k]

    def label(self, text: str) -> None:
        """Say what the figure is, in a label over where it stands (plain text)."""
        self.scene.add_label(f"{self.name}/label", text=text,
                             position=tuple(self.offset + np.array([0.0, 0.0, 2.05])))

    def remove(self) -> None:
        self.scene.remove_by_name(self.name)


@dataclass(frozen=True, eq=False)
class HumanoidHandles:
    """The humanoid folder's controls."""

    folder: viser.GuiFolderHandle
    on: viser.GuiCheckboxHandle
    """Play segments on the humanoid (else as a stick figure)."""
    preview: viser.GuiDropdownHandle[str]
    """"kinematic" or "physics"."""
    support: viser.GuiCheckboxHandle
    tracking: viser.GuiMarkdownHandle
    fps_info: viser.GuiMarkdownHandle


def populate_humanoid_tab(state: ClientState,
                          act: Callable[[str, ClientState, dict[str, Any]], None]
                          ) -> HumanoidHandles:
    """The humanoid's controls: show it, kinematic or physics preview, tracking error."""
    gui = state.client.gui
    with gui.add_folder("Humanoid") as folder:
        g = HumanoidHandles(
            folder=folder, on=gui.add_checkbox("Play on the humanoid", initial_value=True),
            preview=gui.add_dropdown("Preview", options=["kinematic", "physics"],
                                     initial_value="kinematic"),
            support=gui.add_checkbox("Root support (physics)", initial_value=True),
            tracking=gui.add_markdown(""), fps_info=gui.add_markdown(""))
    for handle in (g.on, g.preview, g.support):
        handle.on_update(lambda _: act("preview_mode", state, {}))
    state.update(humanoid=g)
    return g


def motion_qpos(model: Any, motion: Any) -> npt.NDArray[np.float64]:
    """(T, nq) a motion on the humanoid: CMU channels directly, any other skeleton by IK."""
    from core.sim import retarget

    return np.asarray(retarget(model, motion).qpos)


def segment_qpos(qpos: npt.NDArray[np.float64], start: int, stop: int
                 ) -> npt.NDArray[np.float64]:
    """(F, nq) frames [start, stop) with the root's ground position moved to the origin at
    the first frame, so the figure stays in view (the free joint's x, y come first)."""
    q = np.array(qpos[start:stop], dtype=np.float64)
    if len(q):
        q[:, :2] -= q[0, :2]
    return q
