"""IK retargeting: any skeleton's joint positions onto the humanoid, solved with mink.

Source joints are matched to humanoid bodies by name (CMU bone names, common BVH names such
as ``Hips``/``LeftUpLeg``/``LeftForeArm``, or an explicit mapping) and, for the joints left
between two matched ones (spines and necks with any number of links), by their fraction of
arc length along the chain. Each frame's targets are the source positions re-laid on the
humanoid's bone lengths (``targets="bones"``) or uniformly scaled (``targets="scaled"``);
the humanoid's configuration then minimises, warm-started from the previous frame,

.. math::
    \\sum_b w_b \\, \\lVert x_b(q) - x_b^* \\rVert^2
    + \\lambda \\, \\lVert q \\ominus q_0 \\rVert^2
    \\quad \\text{s.t. } q_{\\min} \\le q \\le q_{\\max}

by mink's differential IK (a few QP steps per frame, joint ranges as constraints).

References:
    K. Zakka, *mink: Python inverse kinematics based on MuJoCo* (2024),
    https://github.com/kevinzakka/mink.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from core._validation import Interval, Options, validate_params
from core.motion import Motion
from core.sim.errors import RetargetError
from core.sim.humanoid import R_MJ_ASF, ground_offset, root_joint
from core.sim.retarget import Retargeted, clip_to_ranges
from core.skeleton import Skeleton

__all__ = ["JointMatch", "match_joints", "retarget_ik", "normalize_name", "SIDED_ALIASES",
           "CENTRE_ALIASES", "is_captured_skeleton", "captured_mapping"]

SIDED_ALIASES: dict[str, tuple[str, ...]] = {
    "upleg": ("femur",), "upperleg": ("femur",), "thigh": ("femur",), "hip": ("femur",),
    "femur": ("femur",), "leg": ("tibia",), "lowerleg": ("tibia",), "knee": ("tibia",),
    "shin": ("tibia",), "calf": ("tibia",), "tibia": ("tibia",), "foot": ("foot",),
    "ankle": ("foot",), "toebase": ("toes",), "toe": ("toes",), "toes": ("toes",),
    "ball": ("toes",), "collar": ("clavicle",), "clavicle": ("clavicle",),
    "shoulder": ("humerus", "clavicle"), "arm": ("humerus",), "upperarm": ("humerus",),
    "humerus": ("humerus",), "forearm": ("radius",), "lowerarm": ("radius",),
    "elbow": ("radius",), "radius": ("radius",), "hand": ("hand",), "wrist": ("hand",),
}
"""Side-less source names (after :func:`normalize_name`, ``left``/``l`` prefix removed) and
the humanoid body suffixes they may be, most likely first (``shoulder`` is the humerus in
rigs that have a ``collar``, the clavicle in those that have an ``arm``)."""

CENTRE_ALIASES: dict[str, str] = {"hips": "root", "hip": "root", "pelvis": "root",
                                  "root": "root", "head": "head"}
"""Unsided source names and their humanoid body; spines and necks are matched by chain."""

_TORSO = ("root", "lfemur", "rfemur", "upperback", "thorax", "lowerneck", "upperneck", "head",
          "lhumerus", "rhumerus")


def normalize_name(name: str) -> str:
    """``"mixamorig:LeftUpLeg"`` -> ``"leftupleg"``: no namespace, lower case, letters and
    digits only."""
    base = re.split(r"[:|]", name)[-1]
    return re.sub(r"[^a-z0-9]", "", base.lower())


def _alias_candidates(name: str, bodies: set[str]) -> tuple[str, ...]:
    raw = re.split(r"[:|]", name)[-1]
    n = normalize_name(name)
    if n in bodies:
        return (n,)
    if n in CENTRE_ALIASES:
        return (CENTRE_ALIASES[n],)
    side, rest = None, n
    tokens = [t for t in re.split(r"[^a-zA-Z0-9]+", raw.lower()) if t]
    if n.startswith("left"):
        side, rest = "l", n[4:]
    elif n.startswith("right"):
        side, rest = "r", n[5:]
    elif n[:1] in ("l", "r") and n[1:] in SIDED_ALIASES:
        side, rest = n[0], n[1:]
    elif len(tokens) > 1 and tokens[-1] in ("l", "r", "left", "right"):
        side, rest = tokens[-1][0], "".join(tokens[:-1])
    rest = rest.rstrip("0123456789") if rest not in SIDED_ALIASES else rest
    if side is None or rest not in SIDED_ALIASES:
        return ()
    return tuple(side + s for s in SIDED_ALIASES[rest])


@dataclass(frozen=True)
class JointMatch:
    """Which source joint drives which humanoid body."""

    pairs: tuple[tuple[str, str], ...]
    """(source joint, humanoid body) pairs, in source order."""
    how: tuple[str, ...]
    """Per pair ``"mapping"``, ``"name"`` or ``"chain"``."""

    @property
    def source(self) -> tuple[str, ...]:
        return tuple(s for s, _ in self.pairs)

    @property
    def bodies(self) -> tuple[str, ...]:
        return tuple(b for _, b in self.pairs)


def _humanoid_tree(model: Any) -> tuple[list[str], list[int], npt.NDArray[np.float64]]:
    """Body names, parents and (nbody, 3) rest world positions of the model (world = 0)."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    names = [model.body(i).name for i in range(model.nbody)]
    return names, [int(p) for p in model.body_parentid], data.xpos.copy()


def _path(parents: list[int], a: int, d: int) -> list[int] | None:
    """Bodies strictly between ancestor ``a`` and descendant ``d``, top down; None when
    ``a`` is not an ancestor of ``d``."""
    out = []
    k = parents[d]
    while k != a:
        if k <= 0:
            return None
        out.append(k)
        k = parents[k]
    return out[::-1]


def match_joints(skeleton: Skeleton, model: Any,
                 mapping: Mapping[str, str] | None = None) -> JointMatch:
    """Match a skeleton's joints to humanoid bodies.

    An explicit ``mapping`` wins; then names (the humanoid's own body names, then
    :data:`CENTRE_ALIASES` and :data:`SIDED_ALIASES`); then each unmatched run of joints
    between two matched ones takes the free humanoid bodies between their two bodies, by
    nearest fraction of arc length at rest. Humanoid bodies that coincide with their parent
    (``lhipjoint``, ``lowerback`` of the CMU model) are never targets.

    Args:
        skeleton: the source joint tree.
        model: the humanoid ``mujoco.MjModel``.
        mapping: source joint name -> humanoid body name, for rigs the names do not cover.

    Raises:
        RetargetError: a mapping names a joint or body that does not exist, or fewer than
            four joints (with the root) could be matched.
    """
    names, parents, rest = _humanoid_tree(model)
    body_index = {n: i for i, n in enumerate(names)}
    coincident = {i for i in range(2, len(names))
                  if np.linalg.norm(rest[i] - rest[parents[i]]) < 1e-3}
    usable = {n for i, n in enumerate(names) if i > 0 and i not in coincident}
    matched: dict[int, tuple[str, str]] = {}  # source joint -> (body, how)
    taken: set[str] = set()
    for src, body in (mapping or {}).items():
        if src not in skeleton.names:
            raise RetargetError(f"Mapping names joint {src!r}, not in the skeleton. "
                                f"Available: {list(skeleton.names)}")
        if body not in body_index or body == names[0]:
            raise RetargetError(f"Mapping sends {src!r} to body {body!r}, not in the model. "
                                f"Available: {names[1:]}")
        if body in taken:
            raise RetargetError(f"Mapping sends two joints to body {body!r}.")
        matched[skeleton.index(src)] = (body, "mapping")
        taken.add(body)
    candidates = {j: _alias_candidates(n, usable | {names[1]})
                  for j, n in enumerate(skeleton.names) if j not in matched}
    # Unambiguous names first, so an ambiguous one ("shoulder") takes what is left.
    for j in sorted(candidates, key=lambda k: len(candidates[k]) != 1):
        for body in candidates[j]:
            if body in usable | {names[1]} and body not in taken:
                matched[j] = (body, "name")
                taken.add(body)
                break
    if 0 not in matched and names[1] not in taken:
        matched[0] = (names[1], "name")  # the source root drives the humanoid root
        taken.add(names[1])
    # Runs of unmatched joints between matched ones: by fraction of arc length.
    src_rest = skeleton.rest_positions()
    for d in range(skeleton.n_joints):
        if d not in matched:
            continue
        run = []
        a = skeleton.parents[d]
        while a >= 0 and a not in matched:
            run.append(a)
            a = skeleton.parents[a]
        if a < 0 or not run:
            continue
        run = run[::-1]
        hb_a, hb_d = body_index[matched[a][0]], body_index[matched[d][0]]
        between = _path(parents, hb_a, hb_d)
        if not between:
            continue
        free = [b for b in between if names[b] in usable and names[b] not in taken]
        if not free:
            continue

        def fractions(points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg)])
            ret: npt.NDArray[np.float64] = cum / max(cum[-1], 1e-9)
            return ret

        f_src = fractions(src_rest[[a, *run, d]])[1:-1]
        all_h = [hb_a, *between, hb_d]
        f_all = fractions(rest[all_h])[1:-1]
        f_h = np.array([f_all[between.index(b)] for b in free])
        cost = np.abs(f_src[:, None] - f_h[None, :])  # (run, free)
        for flat in np.argsort(cost, axis=None):
            i, k = np.unravel_index(flat, cost.shape)
            j, body = run[i], names[free[k]]
            if j in matched or body in taken or cost[i, k] > 0.2:
                continue
            matched[j] = (body, "chain")
            taken.add(body)
    order = sorted(matched)
    if len(order) < 4:
        raise RetargetError(
            f"Only {len(order)} joints of the skeleton could be matched to humanoid bodies "
            f"({[skeleton.names[j] for j in order]}); pass mapping={{source joint: body}}. "
            f"Skeleton joints: {list(skeleton.names)}; bodies: {sorted(usable)}")
    return JointMatch(tuple((skeleton.names[j], matched[j][0]) for j in order),
                      tuple(matched[j][1] for j in order))


_UP = {"y": R_MJ_ASF, "z": np.eye(3)}

_CONSTRAINTS: dict[str, list[Any]] = {
    "targets": [Options(("bones", "scaled"))],
    "up": [Options(("y", "z"))],
    "iterations": [Interval("int", 1, None)],
    "posture_cost": [Interval("real", 0, None)],
    "tolerance": [Interval("real", 0, None)],
}


_CAPTURED = re.compile(r"^(arm|leg)(\d+)_(?!base$).+$")
"""Joint names of a common model recovered by p2v capture (``leg1_hip``, ``arm2_end``);
``*_base`` joints sit at the limb's root with no offset and drive nothing."""


def is_captured_skeleton(skeleton: Skeleton) -> bool:
    """Whether ``skeleton`` is a p2v capture's common model (z up, chains ``armN``/``legN``)."""
    return len({n.split("_")[0] for n in skeleton.names if _CAPTURED.match(n)}) >= 4


def captured_mapping(motion: Motion) -> dict[str, str]:
    """Source joint -> humanoid body for a captured model's motion.

    Capture names its limbs ``arm1``/``arm2``, ``leg1``/``leg2`` without knowing left from
    right; the sides come from the motion: the feet point forward (ankle to toe end), and
    with z up, left is up x forward. Each limb's last joint and end go to the wrist/hand or
    ankle/toes, its first joint to the elbow or hip; joints between are matched by chain.
    """
    sk = motion.skeleton
    if sk is None:
        raise RetargetError("a captured model's mapping needs the motion's skeleton; it has none.")
    pos = motion.positions()  # (T, J, 3), z up
    chains: dict[str, list[str]] = {}
    for n in sk.names:
        m = _CAPTURED.match(n)
        if m:
            chains.setdefault(m.group(1) + m.group(2), []).append(n)
    idx = {n: i for i, n in enumerate(sk.names)}
    legs = [c for c in chains if c.startswith("leg")]
    fwd = np.zeros(3)
    for c in legs:
        end = [n for n in chains[c] if n.endswith("_end")]
        inner = [n for n in chains[c] if not n.endswith("_end")]
        if end and inner:
            fwd += (pos[:, idx[end[0]]] - pos[:, idx[inner[-1]]]).mean(axis=0)
    fwd[2] = 0.0
    if np.linalg.norm(fwd) < 1e-9:
        return {}
    left = np.cross([0.0, 0.0, 1.0], fwd / np.linalg.norm(fwd))
    out: dict[str, str] = {}
    for kind, bodies in (("arm", ("radius", "hand", "fingers")),
                         ("leg", ("femur", "foot", "toes"))):
        found = sorted(c for c in chains if c.startswith(kind))
        if len(found) != 2:
            continue
        side = [float(((pos[:, [idx[n] for n in chains[c]]] - pos[:, :1]) @ left).mean())
                for c in found]
        for c, s in zip(found, ("l", "r") if side[0] >= side[1] else ("r", "l"), strict=True):
            inner = [n for n in chains[c] if not n.endswith(("_end", "_shoulder"))]
            end = [n for n in chains[c] if n.endswith("_end")]
            for n in chains[c]:
                if n.endswith("_shoulder"):
                    out[n] = s + "humerus"
            if inner:
                out[inner[0]] = s + bodies[0]
            if len(inner) > 1:
                out[inner[-1]] = s + bodies[1]
            if end:
                out[end[0]] = s + bodies[2]
    # With a neck base (the arms' root) the neck above it is the upper neck.
    necks = {"neck_base": "lowerneck", "neck": "upperneck"} if "neck_base" in idx else \
        {"neck": "lowerneck"}
    for n, body in (*necks.items(), ("head_1", "head")):
        if n in idx:
            out[n] = body
    return out


def retarget_ik(model: Any, motion: Motion, *, mapping: Mapping[str, str] | None = None,
                targets: str = "bones", up: str | None = None, scale: float | None = None,
                iterations: int = 4, posture_cost: float = 0.02, tolerance: float = 1e-4,
                weights: Mapping[str, float] | None = None, ground: bool = True,
                solver: str = "daqp") -> Retargeted:
    """Retarget any skeleton's motion onto the humanoid by per-frame inverse kinematics.

    Args:
        model: the humanoid ``mujoco.MjModel`` (a free root joint).
        motion: a motion with a skeleton (BVH, ASF/AMC, a capture's common model); only its
            joint positions (forward kinematics) are used.
        mapping: source joint -> humanoid body, over the automatic matching.
        targets: ``"bones"`` keeps the source's bone directions on the humanoid's bone
            lengths; ``"scaled"`` scales the source's positions by one factor.
        up: the source's up axis (``"y"`` for BVH and ASF, ``"z"`` for z-up data); by
            default ``"z"`` for a p2v capture's model, else ``"y"``.
        scale: humanoid / source size; by default the ratio of the matched bones' summed
            lengths. Scales the root's path (and, with ``"scaled"``, every position).
        iterations: at most this many QP steps per frame.
        posture_cost: weight of the pull towards the model's rest pose, per radian (keeps
            twists and unmatched joints tame).
        tolerance: stop a frame's iterations once a step moves less than this [rad, m].
        weights: per humanoid body, a position weight (default 1; 0.5 on chain matches).
        ground: shift the root so the lowest point of the first frame touches z = 0.
        solver: the qpsolvers backend mink uses.

    Returns:
        The (T, nq) qpos, per frame the mean residual distance [m], and the bodies used.

    Raises:
        RetargetError: the motion has no skeleton, or too few joints match.
        ParameterError: an argument is out of range.
    """
    import mink

    captured = motion.skeleton is not None and is_captured_skeleton(motion.skeleton)
    if up is None:
        up = "z" if captured else "y"
    if captured:  # the capture's limbs get their sides from the motion; the user's map wins
        mapping = {**captured_mapping(motion), **(mapping or {})}
    validate_params("retarget_ik", _CONSTRAINTS, {
        "targets": targets, "up": up, "iterations": iterations,
        "posture_cost": posture_cost, "tolerance": tolerance})
    if motion.skeleton is None:
        raise RetargetError("IK retargeting needs joint positions, so a motion with a "
                            "skeleton (load it from BVH or ASF/AMC, or give a skeleton); "
                            f"this motion has only channels {list(motion.channels[:6])}...")
    free = root_joint(model)
    if free is None:
        raise RetargetError("The model has no free root joint to carry the motion's path.")
    sk = motion.skeleton
    match = match_joints(sk, model, mapping)
    names, parents, rest = _humanoid_tree(model)
    body_index = {n: i for i, n in enumerate(names)}
    src_idx = np.array([sk.index(s) for s in match.source])
    hb = np.array([body_index[b] for b in match.bodies])
    r_up = _UP[up]
    src = motion.positions()[:, src_idx] @ r_up.T  # (T, K, 3), z up, source metres
    src_rest = sk.rest_positions()[src_idx]  # (K, 3)

    # Tree over the matched joints: each one's nearest matched source ancestor.
    pos_in_match = {j: k for k, j in enumerate(src_idx)}
    up_link = np.full(len(src_idx), -1)
    for k, j in enumerate(src_idx):
        a = sk.parents[j]
        while a >= 0 and a not in pos_in_match:
            a = sk.parents[a]
        up_link[k] = pos_in_match.get(a, -1)
    links = [(up_link[k], k) for k in range(len(src_idx)) if up_link[k] >= 0]
    h_len = np.array([np.linalg.norm(rest[hb[k]] - rest[hb[a]]) for a, k in links])
    s_len = np.array([np.linalg.norm(src_rest[k] - src_rest[a]) for a, k in links])
    if scale is None:
        scale = float(h_len.sum() / max(s_len.sum(), 1e-9))
    if not (np.isfinite(scale) and scale > 0):
        raise RetargetError(f"scale must be a positive number; got {scale!r}.")

    if targets == "scaled":
        goal = scale * src
    else:
        goal = scale * src  # joints without a matched ancestor keep their scaled place
        for a, k in links:  # parents come first: links follow source order
            d = src[:, k] - src[:, a]
            n = np.linalg.norm(d, axis=1, keepdims=True)
            length = np.linalg.norm(rest[hb[k]] - rest[hb[a]])
            goal[:, k] = goal[:, a] + length * d / np.maximum(n, 1e-9)

    # Tasks: one position task per matched body, a posture regulariser, joint limits.
    w = {b: (0.5 if how == "chain" else 1.0) for b, how in zip(match.bodies, match.how,
                                                                strict=True)}
    unknown = sorted(set(weights or {}) - set(match.bodies))
    if unknown:
        raise RetargetError(f"weights name bodies without a target: {unknown}. Matched "
                            f"bodies: {list(match.bodies)}")
    w.update(weights or {})
    config = mink.Configuration(model)
    tasks = [mink.FrameTask(b, "body", position_cost=w[b], orientation_cost=0.0)
             for b in match.bodies]
    posture = mink.PostureTask(model, cost=posture_cost)
    posture.set_target(model.qpos0)
    limits = [mink.ConfigurationLimit(model)]
    dt = 1.0

    q = model.qpos0.copy()
    adr = int(model.jnt_qposadr[free])
    q[adr:adr + 7] = _initial_root(model, rest, names, match, goal[0], body_index)
    config.update(q)
    out = np.empty((motion.n_frames, model.nq))
    residual = np.empty(motion.n_frames)
    all_tasks = [*tasks, posture]
    for t in range(motion.n_frames):
        for task, p in zip(tasks, goal[t], strict=True):
            task.set_target(mink.SE3.from_translation(p))
        for _ in range(iterations):
            vel = mink.solve_ik(config, all_tasks, dt, solver, damping=1e-3, limits=limits)
            config.integrate_inplace(vel, dt)
            if np.max(np.abs(vel)) * dt < tolerance:
                break
        out[t] = config.q
        residual[t] = float(np.mean(np.linalg.norm(config.data.xpos[hb] - goal[t], axis=1)))
    out, jnames, counts = clip_to_ranges(model, out)
    if ground and len(out):
        out[:, adr + 2] -= ground_offset(model, out[0])
    return Retargeted(out, motion.fps, jnames, counts, residual, match.bodies)


def _initial_root(model: Any, rest: npt.NDArray[np.float64], names: list[str],
                  match: JointMatch, goal0: npt.NDArray[np.float64],
                  body_index: dict[str, int]) -> npt.NDArray[np.float64]:
    """Root position and quaternion (wxyz) that best lay the rest torso onto frame 0."""
    from scipy.spatial.transform import Rotation

    free = root_joint(model)
    adr = int(model.jnt_qposadr[free])
    q0 = model.qpos0[adr + 3:adr + 7]
    r0 = Rotation.from_quat(q0[[1, 2, 3, 0]])
    root_rest = rest[1]
    ks = [k for k, b in enumerate(match.bodies) if b in _TORSO]
    if len(ks) < 3:
        ks = list(range(len(match.bodies)))
    local = (rest[[body_index[match.bodies[k]] for k in ks]] - root_rest)  # world at rest
    root_k = [k for k, b in enumerate(match.bodies) if b == names[1]]
    centre = goal0[root_k[0]] if root_k else goal0[ks].mean(axis=0)
    target = goal0[ks] - centre
    rot, _ = Rotation.align_vectors(target, local)
    out = np.empty(7)
    out[:3] = centre
    quat = (rot * r0).as_quat()
    out[3:] = quat[[3, 0, 1, 2]]
    return out
