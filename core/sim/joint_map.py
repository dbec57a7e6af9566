"""Joint trajectories onto any MuJoCo model by a name map, as ``qpos`` at a chosen rate.

A map says, for each hinge (or slide) joint of the model, which channel of the motion
drives it and how: ``qpos_j = scale * value_c + offset`` [rad], clipped to the joint's
range when it has one. The CMU humanoid's hinges are named after the ASF bones and dofs, so
its map is by name (``lfemurrx`` <- ``lfemur.rx``); the gymnasium humanoid's 17 hinges get
a built-in map from the CMU skeleton's channels (:data:`GYMNASIUM_MAP`); any other model is
matched by name (a joint named like a channel, with or without the dot) unless a map is
given. The free root joint keeps the model's default position and orientation: a
vocabulary has no heading and no root translation.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from core.sim.errors import SimError
from core.sim.humanoid import HUMANOID_XML, hinge_joints, load_humanoid

__all__ = ["JointMap", "ROBOTS", "GYMNASIUM_XML", "GYMNASIUM_MAP", "parse_map", "joint_map",
           "resample", "to_qpos", "robot_model", "qpos_names"]

GYMNASIUM_XML = Path(__file__).resolve().parents[1] / "assets" / "gymnasium" / "humanoid.xml"
"""Farama Gymnasium's 17-hinge MuJoCo humanoid (MIT)."""
ROBOTS = {"cmu": HUMANOID_XML, "gymnasium": GYMNASIUM_XML}
"""The models known by name."""

GYMNASIUM_MAP: dict[str, tuple[str, float]] = {
    "abdomen_z": ("lowerback.ry", 1.0), "abdomen_y": ("lowerback.rx", 1.0),
    "abdomen_x": ("lowerback.rz", 1.0),
    "right_hip_x": ("rfemur.rz", 1.0), "right_hip_z": ("rfemur.ry", 1.0),
    "right_hip_y": ("rfemur.rx", 1.0), "right_knee": ("rtibia.rx", -1.0),
    "left_hip_x": ("lfemur.rz", -1.0), "left_hip_z": ("lfemur.ry", -1.0),
    "left_hip_y": ("lfemur.rx", 1.0), "left_knee": ("ltibia.rx", -1.0),
    "right_shoulder1": ("rhumerus.rx", 1.0), "right_shoulder2": ("rhumerus.rz", 1.0),
    "right_elbow": ("rradius.rx", -1.0),
    "left_shoulder1": ("lhumerus.rx", 1.0), "left_shoulder2": ("lhumerus.rz", -1.0),
    "left_elbow": ("lradius.rx", -1.0),
}
"""Gymnasium hinge -> (CMU channel, sign). Flexion of hips (about y, forward negative, as
CMU's femur rx), knees and elbows (their axes point the other way: sign -1) follows the
axes; the abduction, rotation and shoulder signs are a mirror-consistent guess (the
gymnasium shoulders turn about oblique axes no CMU dof matches): check them on your robot
and override with a map."""


@dataclass(frozen=True)
class JointMap:
    """Which channel drives which joint of a model."""

    joints: tuple[str, ...]
    """Names of the J driven joints."""
    channels: tuple[str, ...]
    """The channel driving each joint."""
    scales: tuple[float, ...]
    offsets: tuple[float, ...]
    """[rad] added after scaling."""

    def __post_init__(self) -> None:
        n = len(self.joints)
        if not len(self.channels) == len(self.scales) == len(self.offsets) == n:
            raise SimError(f"a joint map needs a channel, scale and offset for each of its "
                           f"{n} joints.")

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """``{joint: {"channel", "scale", "offset"}}`` (for a manifest)."""
        return {j: {"channel": c, "scale": s, "offset": o}
                for j, c, s, o in zip(self.joints, self.channels, self.scales, self.offsets,
                                      strict=True)}


def parse_map(items: Sequence[str]) -> dict[str, tuple[str, float, float]]:
    """``["right_knee=-rtibia.rx", "abdomen_y=0.5*lowerback.rx+0.1"]`` ->
    ``{joint: (channel, scale, offset)}``."""
    out: dict[str, tuple[str, float, float]] = {}
    for item in items:
        joint, sep, rhs = (x.strip() for x in str(item).partition("="))
        if not sep or not joint or not rhs:
            raise SimError(f"a map entry is JOINT=CHANNEL, JOINT=-CHANNEL or "
                           f"JOINT=SCALE*CHANNEL+OFFSET (radians); got {item!r}.")
        scale, offset = 1.0, 0.0
        try:
            for sign in ("+", "-"):
                head, s2, tail = rhs.rpartition(sign)
                if s2 and head and not head.endswith(("*", "e", "E")) and \
                        _is_number(tail):
                    offset = float(s2 + tail)
                    rhs = head
                    break
            if "*" in rhs:
                num, _, rhs = rhs.partition("*")
                scale = float(num)
            elif rhs.startswith("-"):
                scale, rhs = -1.0, rhs[1:]
        except ValueError:
            raise SimError(f"a map entry's scale and offset are numbers; got {item!r}.") \
                from None
        if not rhs:
            raise SimError(f"a map entry names a channel; got {item!r}.")
        out[joint] = (rhs, scale, offset)
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def robot_model(robot: str | os.PathLike[str]) -> tuple[str, Any]:
    """``(name, MjModel)`` of a robot: ``cmu``, ``gymnasium`` or the path of an MJCF."""
    key = str(robot)
    if key in ROBOTS:
        return key, load_humanoid(ROBOTS[key])
    path = Path(key)
    if not path.suffix.lower() == ".xml":
        raise SimError(f"a robot is one of {sorted(ROBOTS)} or an MJCF file (.xml); got "
                       f"{key!r}.")
    return path.stem, load_humanoid(path)


def joint_map(model: Any, channels: Sequence[str],
              given: Mapping[str, tuple[str, float, float]] | None = None,
              robot: str | None = None) -> JointMap:
    """The map of ``model``'s joints to ``channels``: ``given`` entries (which must name
    the model's joints and the channels), then the built-in ones of ``robot``
    (``"gymnasium"``), then by name."""
    names = [model.joint(j).name for j in hinge_joints(model)]
    chans = set(channels)
    given = dict(given or {})
    bad = [j for j in given if j not in names]
    if bad:
        raise SimError(f"joints {bad} are not hinge or slide joints of the model. "
                       f"Available: {names}")
    missing = sorted({c for c, _, _ in given.values() if c not in chans})
    if missing:
        raise SimError(f"channels {missing} are not the vocabulary's. Available: "
                       f"{sorted(chans)}")
    plain = {c.replace(".", ""): c for c in channels}
    rows = []
    for j in names:
        if j in given:
            rows.append((j, *given[j]))
        elif robot == "gymnasium" and j in GYMNASIUM_MAP and GYMNASIUM_MAP[j][0] in chans:
            c, s = GYMNASIUM_MAP[j]
            rows.append((j, c, s, 0.0))
        elif j in chans:
            rows.append((j, j, 1.0, 0.0))
        elif j in plain:
            rows.append((j, plain[j], 1.0, 0.0))
    if not rows:
        raise SimError(f"no joint of the model matches a channel by name ({names[:6]}... vs "
                       f"{list(channels)[:6]}...): give a map, JOINT=CHANNEL.")
    return JointMap(tuple(r[0] for r in rows), tuple(r[1] for r in rows),
                    tuple(float(r[2]) for r in rows), tuple(float(r[3]) for r in rows))


def resample(values: npt.ArrayLike, fps: float, rate: float
             ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``values`` (F, d) at ``fps`` [Hz] to ``rate`` [Hz], linearly: times (T,) [s] from 0
    to the last frame, and values (T, d)."""
    v = np.atleast_2d(np.asarray(values, dtype=np.float64))
    if not rate > 0 or not np.isfinite(rate):
        raise SimError(f"a rate is a positive number of Hz; got {rate}.")
    end = (len(v) - 1) / fps
    t = np.arange(0.0, end + 0.5 / rate, 1.0 / rate)
    t = t[t <= end + 1e-9]
    src = np.arange(len(v)) / fps
    return t, np.stack([np.interp(t, src, v[:, i]) for i in range(v.shape[1])], axis=1)


def to_qpos(model: Any, values: npt.ArrayLike, channels: Sequence[str], jmap: JointMap,
            fps: float, rate: float) -> tuple[npt.NDArray[np.float64],
                                             npt.NDArray[np.float64], int]:
    """``qpos`` of ``model`` following ``values`` (F, d) [rad] over ``channels`` at ``rate``.

    Returns:
        times (T,) [s], qpos (T, nq) (the root as in the model's default pose, hinges in
        [rad]) and how many (frame, joint) values were clipped to the joints' ranges.
    """
    t, v = resample(values, fps, rate)  # (T,), (T, d)
    col = {c: i for i, c in enumerate(channels)}
    qpos = np.tile(np.asarray(model.qpos0, dtype=np.float64), (len(t), 1))  # (T, nq)
    clipped = 0
    for j, c, s, o in zip(jmap.joints, jmap.channels, jmap.scales, jmap.offsets, strict=True):
        jid = model.joint(j).id
        q = s * v[:, col[c]] + o
        if bool(model.jnt_limited[jid]):
            lo, hi = model.jnt_range[jid]
            clipped += int(np.sum((q < lo) | (q > hi)))
            q = np.clip(q, lo, hi)
        qpos[:, int(model.jnt_qposadr[jid])] = q
    return t, qpos, clipped


def qpos_names(model: Any) -> tuple[str, ...]:
    """(nq,) a name per ``qpos`` entry: ``root.x .. root.qz`` for a free joint (position
    [m], quaternion wxyz), ``<joint>.qw ..`` for a ball joint, the joint's name otherwise."""
    out: list[str] = []
    for j in range(model.njnt):
        name = model.joint(j).name or f"joint{j}"
        kind = int(model.jnt_type[j])
        if kind == 0:
            out += [f"{name}.{a}" for a in ("x", "y", "z", "qw", "qx", "qy", "qz")]
        elif kind == 1:
            out += [f"{name}.{a}" for a in ("qw", "qx", "qy", "qz")]
        else:
            out.append(name)
    return tuple(out)
