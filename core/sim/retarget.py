"""Direct retargeting: CMU ASF/AMC angles onto the humanoid's same-named hinge joints.

The CMU humanoid's hinge ``<bone><dof>`` (``lfemurrx``) turns about the ASF bone's axis in
the ASF's dof order, so an AMC channel ``<bone>.<dof>`` is its joint angle as is. The root's
translation and orientation become the free joint's, turned from the ASF's y-up world into
MuJoCo's z-up one. Values outside a joint's range are clipped, and counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.motion import Motion
from core.sim.errors import RetargetError
from core.sim.humanoid import R_MJ_ASF, ground_offset, hinge_joints, root_joint

__all__ = ["Retargeted", "retarget_direct", "retarget", "is_cmu_motion", "joint_channel",
           "clip_to_ranges"]


@dataclass(frozen=True, eq=False)
class Retargeted:
    """A motion on the humanoid: its joint positions per frame and what had to give."""

    qpos: npt.NDArray[np.float64]
    """(T, nq) float64 MuJoCo ``qpos``: root position [m] and quaternion (wxyz), hinge
    angles [rad]."""
    fps: float
    """Frame rate in [Hz]."""
    joint_names: tuple[str, ...]
    """The J limited hinge joints :attr:`clipped` counts, in model order."""
    clipped: npt.NDArray[np.int64]
    """(J,) int64, per joint the number of frames its value was clipped to its range."""
    residual: npt.NDArray[np.float64] | None = None
    """(T,) float64, IK only: mean distance in [m] of the matched bodies from their targets."""
    bodies: tuple[str, ...] = ()
    """IK only: the humanoid bodies that had targets."""

    def __post_init__(self) -> None:
        qpos = np.array(self.qpos, dtype=np.float64)
        if qpos.ndim != 2:
            raise RetargetError(f"qpos must be (T, nq); got shape {qpos.shape}.")
        clipped = np.array(self.clipped, dtype=np.int64).reshape(-1)
        if clipped.shape != (len(self.joint_names),):
            raise RetargetError(f"clipped has {clipped.size} counts for "
                                f"{len(self.joint_names)} joints.")
        qpos.setflags(write=False)
        clipped.setflags(write=False)
        object.__setattr__(self, "qpos", qpos)
        object.__setattr__(self, "clipped", clipped)
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        object.__setattr__(self, "bodies", tuple(self.bodies))
        if self.residual is not None:
            res = np.array(self.residual, dtype=np.float64).reshape(-1)
            if res.shape != (qpos.shape[0],):
                raise RetargetError(f"residual must have one value per frame "
                                    f"({qpos.shape[0]}); got {res.shape}.")
            res.setflags(write=False)
            object.__setattr__(self, "residual", res)

    @property
    def n_frames(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def n_clipped(self) -> int:
        """How many (frame, joint) values were clipped to the joints' ranges."""
        return int(self.clipped.sum())


def joint_channel(joint_name: str) -> str:
    """The AMC channel of a humanoid hinge: ``"lfemurrx"`` -> ``"lfemur.rx"``."""
    return f"{joint_name[:-2]}.{joint_name[-2:]}"


def clip_to_ranges(model: Any, qpos: npt.ArrayLike
                   ) -> tuple[npt.NDArray[np.float64], tuple[str, ...], npt.NDArray[np.int64]]:
    """Clip hinge and slide values to the model's joint ranges.

    Args:
        model: a ``mujoco.MjModel``.
        qpos: (T, nq) joint positions.

    Returns:
        The clipped (T, nq) copy, the names of the J limited joints and (J,) int64 counts of
        frames clipped per joint.
    """
    q = np.array(qpos, dtype=np.float64)
    names, counts = [], []
    for j in hinge_joints(model):
        if not model.jnt_limited[j]:
            continue
        adr = int(model.jnt_qposadr[j])
        lo, hi = model.jnt_range[j]
        col = q[:, adr]
        counts.append(int(np.count_nonzero((col < lo - 1e-12) | (col > hi + 1e-12))))
        q[:, adr] = np.clip(col, lo, hi)
        names.append(model.joint(j).name)
    return q, tuple(names), np.asarray(counts, dtype=np.int64)


def retarget_direct(model: Any, motion: Motion, *, clip: bool = True, root_scale: float = 1.0,
                    ground: bool = True) -> Retargeted:
    """Drive the humanoid's joints with a CMU ASF/AMC motion's angles.

    Args:
        model: a ``mujoco.MjModel`` with CMU-named hinges (the default humanoid).
        motion: an ASF/AMC motion (``root.tx`` ... and ``<bone>.<dof>`` channels, radians).
        clip: clip angles to the joints' ranges (else they are kept, and still counted).
        root_scale: factor on the root translation, e.g. humanoid / performer leg length so
            the feet do not slide; 1 keeps the performer's metres.
        ground: shift the root so the lowest point of the first frame touches z = 0.

    Returns:
        The (T, nq) qpos and the clipping counts.

    Raises:
        RetargetError: the motion has no skeleton or root channels, or none of its channels
            drives a joint of the model.
    """
    mujoco_free = root_joint(model)
    if motion.skeleton is None or "root.tx" not in motion.channels:
        raise RetargetError("Direct retargeting needs a CMU ASF/AMC motion (a skeleton, "
                            "root.tx ... and <bone>.<dof> channels); this motion has "
                            f"channels {list(motion.channels[:6])}... Use retarget_ik for "
                            "other skeletons.")
    col = {c: i for i, c in enumerate(motion.channels)}
    qpos = np.tile(model.qpos0, (motion.n_frames, 1))  # (T, nq)
    matched = 0
    for j in hinge_joints(model):
        channel = joint_channel(model.joint(j).name)
        if channel in col:
            qpos[:, int(model.jnt_qposadr[j])] = motion.values[:, col[channel]]
            matched += 1
    if matched == 0:
        raise RetargetError("No channel of the motion drives a joint of the model: its hinges "
                            f"are named like {model.joint(hinge_joints(model)[0]).name!r} "
                            "(bone + dof), the motion's channels like "
                            f"{motion.channels[-1]!r}. Use retarget_ik instead.")
    if mujoco_free is not None:
        rot, trans = motion.skeleton.local_transforms(motion.values, motion.channels)
        adr = int(model.jnt_qposadr[mujoco_free])
        qpos[:, adr:adr + 3] = root_scale * trans[:, 0] @ R_MJ_ASF.T  # (T, 3)
        quat = Rotation.from_matrix(R_MJ_ASF @ rot[:, 0]).as_quat()  # (T, 4) xyzw
        qpos[:, adr + 3:adr + 7] = quat[:, [3, 0, 1, 2]]  # wxyz
    clipped_q, names, counts = clip_to_ranges(model, qpos)
    if clip:
        qpos = clipped_q
    if ground and mujoco_free is not None and motion.n_frames:
        qpos[:, int(model.jnt_qposadr[mujoco_free]) + 2] -= ground_offset(model, qpos[0])
    return Retargeted(qpos, motion.fps, names, counts)


def is_cmu_motion(model: Any, motion: Motion) -> bool:
    """Whether ``motion`` is CMU ASF/AMC data whose dofs drive ``model``'s hinges as they are.

    Names alone do not decide it: a BVH written from an ASF keeps the bone names but turns
    its rotations about identity rest axes, which the humanoid's ASF-axis hinges do not share.
    ASF skeletons carry their bones' rest axes, so most of them are not the identity.
    """
    sk = motion.skeleton
    if sk is None or "root.tx" not in motion.channels:
        return False
    hinges = {joint_channel(model.joint(j).name) for j in hinge_joints(model)}
    if sum(c in hinges for c in motion.channels) < max(1, len(hinges) // 2):
        return False
    tilted = [not np.allclose(a, np.eye(3)) for a in sk.axes[1:]]
    return bool(tilted) and bool(np.mean(tilted) > 0.5)


def retarget(model: Any, motion: Motion, **kwargs: Any) -> Retargeted:
    """A motion on the humanoid by the right path: CMU ASF/AMC angles directly
    (:func:`retarget_direct`), any other skeleton by inverse kinematics on its joint
    positions (:func:`core.sim.ik.retarget_ik`, with ``kwargs``)."""
    if is_cmu_motion(model, motion):
        return retarget_direct(model, motion)
    from core.sim.ik import retarget_ik  # ik builds on this module

    return retarget_ik(model, motion, **kwargs)
