"""Comparing humanoid poses with a skeleton's joint positions, or with other humanoid poses.

The humanoid and a performer differ in proportions, so a skeleton's forward kinematics is
compared after fitting them (``fit``):

* ``"bones"``: every bone of the skeleton gets the length of the humanoid's same-named
  bone (parent body origin to body origin) and keeps its direction; the residual is what the
  joint angles, the rest directions and clipping to joint ranges leave.
* ``"scale"``: one least-squares scale on the root-relative positions.
* ``"humanoid"``: every bone takes the humanoid's rest offset vector; what is left is due
  to the angle mapping and clipping alone (zero for an exact mapping of unclipped angles).
* ``"none"``: the skeleton as it is.

Positions are compared relative to the root (body ``root`` / joint ``root``), in the
MuJoCo world frame (z up), in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from core.motion import Motion
from core.sim.errors import RetargetError
from core.sim.humanoid import R_MJ_ASF, body_positions, mujoco_module
from core.skeleton import Skeleton

__all__ = ["PositionError", "compare_to_skeleton", "compare_poses", "refit_skeleton"]

FITS = ("bones", "scale", "humanoid", "none")


@dataclass(frozen=True, eq=False)
class PositionError:
    """Root-relative distances between humanoid bodies and reference positions."""

    bodies: tuple[str, ...]
    """The B humanoid bodies compared (the root itself excluded)."""
    errors: npt.NDArray[np.float64]
    """(T, B) float64 distances in [m]."""
    scale: float = 1.0
    """The global scale applied to the reference (``fit="scale"``), else 1."""

    def __post_init__(self) -> None:
        err = np.array(self.errors, dtype=np.float64)
        if err.ndim != 2 or err.shape[1] != len(self.bodies):
            raise RetargetError(f"errors must be (T, {len(self.bodies)}); got {err.shape}.")
        err.setflags(write=False)
        object.__setattr__(self, "errors", err)
        object.__setattr__(self, "bodies", tuple(self.bodies))

    @property
    def mean(self) -> float:
        """Mean distance in [m] over frames and bodies."""
        return float(self.errors.mean()) if self.errors.size else 0.0

    @property
    def max(self) -> float:
        """Largest distance in [m]."""
        return float(self.errors.max()) if self.errors.size else 0.0

    def per_body(self) -> dict[str, float]:
        """Mean distance in [m] of each body over the frames."""
        return {b: float(e) for b, e in zip(self.bodies, self.errors.mean(axis=0),
                                            strict=True)}


def _shared(model: Any, skeleton: Skeleton) -> list[str]:
    mujoco = mujoco_module()
    return [n for n in skeleton.names
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) > 0]


def refit_skeleton(model: Any, skeleton: Skeleton, fit: str = "bones") -> Skeleton:
    """A copy of an ASF skeleton with the humanoid's bone lengths (``"bones"``) or rest
    offset vectors (``"humanoid"``) wherever a joint and its parent name humanoid bodies."""
    if fit not in ("bones", "humanoid"):
        raise RetargetError(f"refit_skeleton fit must be 'bones' or 'humanoid'; got {fit!r}.")
    mujoco = mujoco_module()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    r_root = data.xmat[1].reshape(3, 3)  # the rest root frame = the ASF world at rest
    shared = set(_shared(model, skeleton))
    offsets = skeleton.offsets.copy()
    for j, name in enumerate(skeleton.names):
        p = skeleton.parents[j]
        if p < 0 or name not in shared or skeleton.names[p] not in shared:
            continue
        vec = data.xpos[model.body(name).id] - data.xpos[model.body(skeleton.names[p]).id]
        if fit == "humanoid":
            offsets[j] = r_root.T @ vec
        elif np.linalg.norm(offsets[j]) > 1e-9:
            offsets[j] *= np.linalg.norm(vec) / np.linalg.norm(offsets[j])
    return Skeleton(skeleton.names, skeleton.parents, offsets, skeleton.channels,
                    skeleton.rotation_orders, skeleton.axes)


def compare_to_skeleton(model: Any, qpos: npt.ArrayLike, motion: Motion, *,
                        fit: str = "bones", up: npt.ArrayLike = R_MJ_ASF) -> PositionError:
    """Humanoid bodies of ``qpos`` against the same-named joints of ``motion``'s skeleton.

    Args:
        model: the humanoid ``mujoco.MjModel``.
        qpos: (T, nq) humanoid joint positions, one per motion frame.
        motion: a motion whose skeleton names joints like the humanoid's bodies (CMU ASF).
        fit: how proportions are reconciled: one of ``"bones"``, ``"scale"``,
            ``"humanoid"``, ``"none"`` (see the module docstring).
        up: (3, 3) rotation from the skeleton's world into MuJoCo's (y-up to z-up).

    Returns:
        The (T, B) root-relative distances.
    """
    if fit not in FITS:
        raise RetargetError(f"fit must be one of {list(FITS)}; got {fit!r}.")
    if motion.skeleton is None:
        raise RetargetError("compare_to_skeleton needs a motion with a skeleton.")
    q = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    if q.shape[0] != motion.n_frames:
        raise RetargetError(f"qpos has {q.shape[0]} frames, the motion {motion.n_frames}.")
    sk = motion.skeleton
    names = _shared(model, sk)
    if "root" not in names or len(names) < 2:
        raise RetargetError("The skeleton must name its root 'root' and share joint names "
                            f"with the humanoid's bodies; it has {list(sk.names[:8])}...")
    names.remove("root")
    if fit in ("bones", "humanoid"):
        sk = refit_skeleton(model, sk, fit)
    ref = sk.forward_kinematics(motion.values, motion.channels) @ np.asarray(up).T  # (T,J,3)
    idx = [sk.index(n) for n in names]
    ref_rel = ref[:, idx] - ref[:, [sk.index("root")]]  # (T, B, 3)
    pos = body_positions(model, q, ["root", *names])
    hum_rel = pos[:, 1:] - pos[:, :1]  # (T, B, 3)
    scale = 1.0
    if fit == "scale":
        scale = float(np.sum(hum_rel * ref_rel) / max(np.sum(ref_rel * ref_rel), 1e-12))
    err = np.linalg.norm(hum_rel - scale * ref_rel, axis=-1)
    return PositionError(tuple(names), err, scale)


def compare_poses(model: Any, qpos_a: npt.ArrayLike, qpos_b: npt.ArrayLike,
                  bodies: Sequence[str] | None = None) -> PositionError:
    """Root-relative body distances between two (T, nq) humanoid trajectories.

    Args:
        model: the humanoid ``mujoco.MjModel``.
        qpos_a: (T, nq) joint positions.
        qpos_b: (T, nq) joint positions.
        bodies: the bodies to compare; every body but the world and root by default.
    """
    a = np.atleast_2d(np.asarray(qpos_a, dtype=np.float64))
    b = np.atleast_2d(np.asarray(qpos_b, dtype=np.float64))
    if a.shape != b.shape:
        raise RetargetError(f"The two trajectories differ in shape: {a.shape} vs {b.shape}.")
    root = model.body(1).name
    names = [model.body(i).name for i in range(2, model.nbody)] if bodies is None else \
        [n for n in bodies if n != root]
    pa = body_positions(model, a, [root, *names])
    pb = body_positions(model, b, [root, *names])
    err = np.linalg.norm((pa[:, 1:] - pa[:, :1]) - (pb[:, 1:] - pb[:, :1]), axis=-1)
    return PositionError(tuple(names), err)
