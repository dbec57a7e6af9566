"""The MuJoCo CMU humanoid: loading it, naming its joints and running its kinematics.

The default model is dm_control's ``humanoid_CMU.xml``. Its bodies carry the CMU ASF bone
names (``lfemur``, ``ltibia``...) and a body's origin sits at the *start* of the bone of the
same name, where the ASF skeleton of :mod:`core.io.asf` puts that joint too. Its hinge
joints are named bone + dof (``lfemurrx``) and its root body turns the ASF's y-up world into
MuJoCo's z-up one (:data:`R_MJ_ASF`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.sim.errors import SimError

__all__ = ["HUMANOID_XML", "R_MJ_ASF", "mujoco_module", "load_spec", "load_humanoid",
           "hinge_joints", "body_ids", "body_positions", "root_joint", "ground_offset"]

HUMANOID_XML = Path(__file__).resolve().parents[1] / "assets" / "dm_control" / "humanoid_CMU.xml"
"""The dm_control CMU humanoid (MJCF), 56 actuated hinges and a free root joint."""

R_MJ_ASF = Rotation.from_euler("x", 90, degrees=True).as_matrix()
"""(3, 3) float64 rotation ``R_mujoco_asf``: the ASF's y-up world into MuJoCo's z-up world."""


def mujoco_module() -> Any:
    """The ``mujoco`` module, imported with ``MUJOCO_GL=egl`` unless the caller chose another."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


def load_spec(xml: str | os.PathLike[str] = HUMANOID_XML) -> Any:
    """An editable ``mujoco.MjSpec`` of an MJCF file (the CMU humanoid by default)."""
    mujoco = mujoco_module()
    path = Path(xml)
    if not path.is_file():
        raise SimError(f"MJCF file {str(path)!r} not found; give the path of a MuJoCo XML "
                       f"model or use the default {HUMANOID_XML.name}.")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise SimError(f"MuJoCo could not load {str(path)!r}: {err}") from err


def load_humanoid(xml: str | os.PathLike[str] = HUMANOID_XML) -> Any:
    """The compiled ``mujoco.MjModel`` of an MJCF file (the CMU humanoid by default)."""
    return load_spec(xml).compile()


def root_joint(model: Any) -> int | None:
    """Index of the model's first free joint, or None when it is fixed to the world."""
    free = np.flatnonzero(model.jnt_type == 0)  # mjJNT_FREE
    return int(free[0]) if free.size else None


def hinge_joints(model: Any) -> list[int]:
    """Indices of the model's hinge and slide joints (one qpos each), in model order."""
    return [j for j in range(model.njnt) if int(model.jnt_type[j]) in (2, 3)]


def body_ids(model: Any, names: list[str] | tuple[str, ...]) -> npt.NDArray[np.int64]:
    """(B,) int64 body ids of ``names``; the error lists the bodies the model has."""
    mujoco = mujoco_module()
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names]
    missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
    if missing:
        have = [model.body(i).name for i in range(1, model.nbody)]
        raise SimError(f"Bodies {missing} not in the model. Available: {have}")
    return np.asarray(ids, dtype=np.int64)


def body_positions(model: Any, qpos: npt.ArrayLike,
                   bodies: list[str] | tuple[str, ...] | None = None
                   ) -> npt.NDArray[np.float64]:
    """World positions of body origins for each configuration, by forward kinematics.

    Args:
        model: a ``mujoco.MjModel``.
        qpos: (T, nq) or (nq,) joint positions (radians, metres; root quaternion wxyz).
        bodies: body names; every body but the world when None.

    Returns:
        (T, B, 3) float64 ``xpos`` in the MuJoCo world frame (z up), metres.
    """
    mujoco = mujoco_module()
    q = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise SimError(f"qpos must have shape (T, {model.nq}); got {np.shape(qpos)}.")
    ids = np.arange(1, model.nbody) if bodies is None else body_ids(model, bodies)
    data = mujoco.MjData(model)
    out = np.empty((len(q), len(ids), 3))
    for t in range(len(q)):
        data.qpos[:] = q[t]
        mujoco.mj_kinematics(model, data)
        out[t] = data.xpos[ids]
    return out


def ground_offset(model: Any, qpos: npt.ArrayLike, clearance: float = 0.0) -> float:
    """Height in [m] to subtract from the root so the lowest geom surface of ``qpos`` sits
    ``clearance`` above the floor (z = 0).

    Each geom counts with its bounding sphere, so the pose is placed conservatively.
    """
    mujoco = mujoco_module()
    data = mujoco.MjData(model)
    data.qpos[:] = np.asarray(qpos, dtype=np.float64)
    mujoco.mj_kinematics(model, data)
    geoms = np.flatnonzero(model.geom_bodyid > 0)
    if not geoms.size:
        return 0.0
    lowest = _lowest_point(model, data, geoms)
    return float(lowest - clearance)


def _lowest_point(model: Any, data: Any, geoms: npt.NDArray[np.int64]) -> float:
    """Lowest z of the geoms' surfaces: exact for spheres and capsules, the bounding
    sphere for the others."""
    low = np.inf
    for g in geoms:
        kind = int(model.geom_type[g])
        size = model.geom_size[g]
        centre = data.geom_xpos[g]
        if kind == 2:  # sphere
            z = centre[2] - size[0]
        elif kind == 3:  # capsule: the lower end of its axis, less the radius
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
            z = centre[2] - abs(axis[2]) * size[1] - size[0]
        else:
            z = centre[2] - model.geom_rbound[g]
        low = min(low, float(z))
    return low
