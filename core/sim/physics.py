r"""Physics preview: the humanoid tracking a reference trajectory with PD control.

Each actuated hinge gets the joint torque

.. math::
    \tau = \operatorname{clip}\big(k_p (q^* - q) + k_d (\dot q^* - \dot q)
            + k_s (q^* - q_s) + b(q, \dot q),\; \pm g\big)

with :math:`g` the motor's gear (the model's torque limit, ``ctrlrange`` +-1 times gear),
:math:`k_p = g \cdot` ``kp_per_gear`` (strong joints get proportionally stiff gains),
:math:`k_d = 2 \zeta \sqrt{k_p M_{jj}}` (``damping_ratio`` :math:`\zeta`, :math:`M_{jj}`
the joint's rest inertia), the joint's passive spring :math:`k_s` cancelled at the reference
and gravity/Coriolis compensation :math:`b` = ``qfrc_bias``.

To integrate the stiff derivative term stably at the model's timestep, the motors of a copy
of the model are switched to position servos (affine bias ``-kp q - kd qdot``, force limited
to the motors' range) and the ``implicitfast`` integrator treats their velocity term
implicitly; the reference, its velocity and the feed-forward terms go in through ``ctrl``.

With ``support=True`` a "hand of god" drags the root towards the reference root pose: a
spring on the free joint (``qfrc_applied``: force at the root origin in the world frame,
torque in the root frame) with an implicit damper (the free joint's ``dof_damping``),
critically damped at ``support_hz``. Without it the humanoid is on its own and
:attr:`Tracking.fall_time` says when it fell: the first frame its head is lower than
``fall_ratio`` times the reference's head height.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core._validation import Interval, validate_params
from core.sim.errors import SimError
from core.sim.humanoid import body_positions, mujoco_module, root_joint

__all__ = ["Tracking", "track"]


@dataclass(frozen=True, eq=False)
class Tracking:
    """A simulated performance of a reference trajectory."""

    qpos: npt.NDArray[np.float64]
    """(T, nq) float64 simulated ``qpos`` at each reference frame (metres, radians, wxyz)."""
    joint_names: tuple[str, ...]
    """The J actuated hinge joints :attr:`rms` covers."""
    rms: npt.NDArray[np.float64]
    """(J,) float64 RMS over frames of ``q - q_ref`` per joint, in [rad]."""
    root_error: npt.NDArray[np.float64]
    """(T,) float64 distance of the root from the reference root, in [m]."""
    fps: float
    """Frame rate of :attr:`qpos` in [Hz]."""
    supported: bool
    """Whether the root was held towards the reference."""
    fall_time: float | None
    """Time in [s] at which the humanoid fell, or None if it did not."""

    def __post_init__(self) -> None:
        qpos = np.array(self.qpos, dtype=np.float64)
        rms = np.array(self.rms, dtype=np.float64).reshape(-1)
        root = np.array(self.root_error, dtype=np.float64).reshape(-1)
        if rms.shape != (len(self.joint_names),):
            raise SimError(f"rms has {rms.size} values for {len(self.joint_names)} joints.")
        if qpos.ndim != 2 or root.shape != (qpos.shape[0],):
            raise SimError(f"qpos must be (T, nq) and root_error (T,); got {qpos.shape} "
                           f"and {root.shape}.")
        for a in (qpos, rms, root):
            a.setflags(write=False)
        object.__setattr__(self, "qpos", qpos)
        object.__setattr__(self, "rms", rms)
        object.__setattr__(self, "root_error", root)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        object.__setattr__(self, "fps", float(self.fps))

    @property
    def rms_total(self) -> float:
        """RMS in [rad] over every actuated joint and frame."""
        return float(np.sqrt(np.mean(self.rms ** 2))) if self.rms.size else 0.0

    def worst(self, k: int = 5) -> list[tuple[str, float]]:
        """The ``k`` joints with the largest RMS error, (name, rad), largest first."""
        order = np.argsort(self.rms)[::-1][:k]
        return [(self.joint_names[i], float(self.rms[i])) for i in order]


_CONSTRAINTS: dict[str, list[Any]] = {
    "fps": [Interval("real", 0, None, open_low=True)],
    "kp_per_gear": [Interval("real", 0, None, open_low=True)],
    "damping_ratio": [Interval("real", 0, None)],
    "support_hz": [Interval("real", 0, None, open_low=True)],
    "fall_ratio": [Interval("real", 0, 1)],
    "substeps": [Interval("int", 1, None), None],
}


def _actuated_hinges(model: Any) -> tuple[list[int], list[int], npt.NDArray[np.float64]]:
    """(joint ids, actuator ids, gears) of motors that drive one hinge or slide joint."""
    joints, acts, gears = [], [], []
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != 0:  # mjTRN_JOINT
            continue
        j = int(model.actuator_trnid[a, 0])
        if int(model.jnt_type[j]) in (2, 3):
            joints.append(j)
            acts.append(a)
            gears.append(float(model.actuator_gear[a, 0]))
    return joints, acts, np.asarray(gears)


def track(model: Any, qpos_ref: npt.ArrayLike, fps: float, *, support: bool = True,
          kp_per_gear: float = 20.0, damping_ratio: float = 1.0, support_hz: float = 4.0,
          fall_ratio: float = 0.6, gravity_compensation: bool = True,
          substeps: int | None = None) -> Tracking:
    """Simulate the humanoid tracking ``qpos_ref`` through its (servo-switched) motors.

    Args:
        model: the humanoid ``mujoco.MjModel`` (motor actuators on its hinges); not modified.
        qpos_ref: (T, nq) reference joint positions, e.g. ``retarget_direct(...).qpos``.
        fps: reference frame rate in [Hz].
        support: hold the root towards the reference root pose ("hand of god").
        kp_per_gear: PD stiffness per unit of actuator gear, in [1/rad] (``kp = gear * this``
            in [N m / rad]).
        damping_ratio: damping ratio of each joint's PD loop at its rest inertia.
        support_hz: natural frequency in [Hz] of the root support spring.
        fall_ratio: fallen when the head is lower than this fraction of the reference head.
        gravity_compensation: add ``qfrc_bias`` on the actuated joints.
        substeps: physics steps per frame; by default the model timestep's nearest
            (the timestep is then set to exactly ``1 / (fps * substeps)``).

    Returns:
        The simulated trajectory, per-joint RMS tracking errors and the time of a fall.

    Raises:
        SimError: ``qpos_ref`` does not match the model, or the model has no free root.
        ParameterError: an argument is out of range.
    """
    mujoco = mujoco_module()
    validate_params("track", _CONSTRAINTS, {
        "fps": fps, "kp_per_gear": kp_per_gear, "damping_ratio": damping_ratio,
        "support_hz": support_hz, "fall_ratio": fall_ratio, "substeps": substeps})
    ref = np.asarray(qpos_ref, dtype=np.float64)
    if ref.ndim != 2 or ref.shape[1] != model.nq or len(ref) < 2:
        raise SimError(f"qpos_ref must have shape (T, {model.nq}) with T >= 2; got "
                       f"{ref.shape}.")
    if not np.all(np.isfinite(ref)):
        raise SimError("qpos_ref has NaN or infinite values.")
    free = root_joint(model)
    if free is None:
        raise SimError("track needs a model with a free root joint.")
    if substeps is None:
        substeps = max(1, round(1.0 / (fps * model.opt.timestep)))
    model = copy.deepcopy(model)
    model.opt.timestep = 1.0 / (fps * substeps)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    n_frames = len(ref)
    padr, vadr = int(model.jnt_qposadr[free]), int(model.jnt_dofadr[free])
    root_body = int(model.jnt_bodyid[free])
    names = [model.body(i).name for i in range(model.nbody)]
    head = names.index("head") if "head" in names else root_body

    joints, acts, gears = _actuated_hinges(model)
    if not joints:
        raise SimError("The model has no motor on a hinge joint to track with.")
    qadr = model.jnt_qposadr[joints]
    dadr = model.jnt_dofadr[joints]
    kp = kp_per_gear * gears
    kd = 2 * damping_ratio * np.sqrt(kp * model.dof_M0[dadr])
    ks = model.jnt_stiffness[joints]
    spring = model.qpos_spring[qadr]
    for act, g, p, d in zip(acts, gears, kp, kd, strict=True):
        limited = bool(model.actuator_ctrllimited[act])
        rng = model.actuator_ctrlrange[act].copy()
        model.actuator_gaintype[act] = mujoco.mjtGain.mjGAIN_FIXED
        model.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_gainprm[act, :3] = [p / g ** 2, 0, 0]
        model.actuator_biasprm[act, :3] = [0, -p / g ** 2, -d / g ** 2]
        model.actuator_ctrllimited[act] = 0
        model.actuator_forcelimited[act] = int(limited)
        if limited:
            model.actuator_forcerange[act] = rng

    mass = float(model.dof_M0[vadr])
    inertia = float(np.mean(model.dof_M0[vadr + 3:vadr + 6]))
    omega = 2 * np.pi * support_hz
    k_lin, k_rot = mass * omega ** 2, inertia * omega ** 2
    if support:
        model.dof_damping[vadr:vadr + 3] = 2 * mass * omega
        model.dof_damping[vadr + 3:vadr + 6] = 2 * inertia * omega
    d_lin, d_rot = model.dof_damping[vadr], model.dof_damping[vadr + 3]
    data = mujoco.MjData(model)

    # Reference velocities, per frame (nv); the last repeats.
    vel = np.empty((n_frames, model.nv))
    for t in range(n_frames - 1):
        mujoco.mj_differentiatePos(model, vel[t], 1.0 / fps, ref[t], ref[t + 1])
    vel[-1] = vel[-2]
    ref_head = body_positions(model, ref, [names[head]])[:, 0, 2]  # (T,)

    data.qpos[:] = ref[0]
    data.qvel[:] = vel[0]
    mujoco.mj_forward(model, data)
    out = np.empty((n_frames, model.nq))
    out[0] = data.qpos
    fall_time = None
    for t in range(n_frames - 1):
        for s in range(substeps):
            a = (s + 1) / substeps
            q_star = (1 - a) * ref[t, qadr] + a * ref[t + 1, qadr]
            ff = kd * vel[t, dadr] + ks * (q_star - spring)
            if gravity_compensation:
                ff = ff + data.qfrc_bias[dadr]
            data.ctrl[acts] = gears * (q_star + ff / kp)
            if support:
                p_star = (1 - a) * ref[t, padr:padr + 3] + a * ref[t + 1, padr:padr + 3]
                r_star = _nlerp(ref[t, padr + 3:padr + 7], ref[t + 1, padr + 3:padr + 7], a)
                r_now = Rotation.from_quat(data.qpos[padr + 3:padr + 7][[1, 2, 3, 0]])
                err_rot = (r_now.inv() * r_star).as_rotvec()  # in the root frame
                w_star = (r_now.inv() * r_star).apply(vel[t, vadr + 3:vadr + 6])
                data.qfrc_applied[vadr:vadr + 3] = \
                    k_lin * (p_star - data.qpos[padr:padr + 3]) + d_lin * vel[t, vadr:vadr + 3]
                data.qfrc_applied[vadr + 3:vadr + 6] = k_rot * err_rot + d_rot * w_star
            mujoco.mj_step(model, data)
        out[t + 1] = data.qpos
        if fall_time is None and data.xpos[head, 2] < fall_ratio * ref_head[t + 1]:
            fall_time = (t + 1) / fps
    err = out[:, qadr] - ref[:, qadr]  # (T, J)
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    root_err = np.linalg.norm(out[:, padr:padr + 3] - ref[:, padr:padr + 3], axis=1)
    return Tracking(out, tuple(model.joint(j).name for j in joints), rms, root_err, fps,
                    support, fall_time)


def _nlerp(q0: npt.NDArray[np.float64], q1: npt.NDArray[np.float64], a: float) -> Rotation:
    """Normalised linear interpolation of two wxyz quaternions, as a scipy Rotation."""
    if np.dot(q0, q1) < 0:
        q1 = -q1
    q = (1 - a) * q0 + a * q1
    q = q / np.linalg.norm(q)
    return Rotation.from_quat(q[[1, 2, 3, 0]])
