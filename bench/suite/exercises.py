"""Procedural exercise routines on the CMU subject-86 skeleton, with per-frame ground truth.

Each exercise is a periodic function of phase (0..1 per cycle) giving joint-angle offsets
from a neutral standing posture; a routine strings 4-8 bouts of them together with smooth
blends (and sometimes a short rest in neutral), varies speed and amplitude, adds noise and a
slow drift of the root, and keeps the feet on the floor. Every exercise is one behaviour, so
a routine is a benchmark for unsupervised behaviour segmentation whose answer is known.

Angle conventions of the CMU skeleton (found with forward kinematics; +x is the performer's
left, +y up, +z forward), written for the left side, the right side mirrored (``ry``, ``rz``
negated): hip flexion is ``femur.rx`` < 0, hip abduction ``lfemur.rz`` > 0, knee flexion
``tibia.rx`` > 0, plantar flexion ``foot.rx`` > 0, shoulder forward raise ``humerus.rx`` > 0,
abduction ``lhumerus.rz`` < 0 (78 deg hangs, 0 is horizontal), elbow flexion ``radius.rx``
> 0, trunk flexion ``lowerback.rx`` > 0, bend to the left ``lowerback.rz`` < 0, turn to the
left ``lowerback.ry`` > 0; ``root.rx`` > 0 pitches the whole body forward.

Run ``python bench/suite/exercises.py`` for posture checks and a few routines.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from core.evaluate.score import TrialLabels
from core.io import AsfSkeleton, read_asf
from core.motion import Motion, is_translation
from core.skeleton import Skeleton

__all__ = ["EXERCISES", "Routine", "make_routine", "to_trial_labels", "ASF_PATH"]

ASF_PATH = Path(__file__).resolve().parents[2] / "sessions" / "demo" / "86.asf"
"""The CMU subject-86 skeleton the routines are built on."""

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
_SIGN = {"rx": 1.0, "ry": -1.0, "rz": -1.0, "tx": -1.0, "ty": 1.0, "tz": 1.0}
"""Sign a dof takes under the left-right mirror (x -> -x)."""
_FEET = {"l": ("lfoot", "ltoes", "ltoes_end"), "r": ("rfoot", "rtoes", "rtoes_end")}
_CLEARANCE = (0.06, 0.03, 0.02)
"""Height in [m] above the floor of the ankle, toe joint and toe tip when each touches."""
_SIDED = {"hipjoint", "femur", "tibia", "foot", "toes", "clavicle", "humerus", "radius",
          "wrist", "hand", "fingers", "thumb"}
"""Bones with a left (``l``) and a right (``r``) copy."""


class _Pose(dict):
    """Channel -> offset from neutral: (N,) arrays or scalars, [deg] for angles, [m] else."""

    def add(self, channel: str, value: Array | float) -> _Pose:
        self[channel] = self.get(channel, 0.0) + value
        return self

    def both(self, joint_dof: str, value: Array | float) -> _Pose:
        """``value`` on the left joint, its mirror image on the right one."""
        self.add("l" + joint_dof, value)
        return self.add("r" + joint_dof, _SIGN[joint_dof[-2:]] * value)


def _mirror(pose: _Pose) -> _Pose:
    out = _Pose()
    for c, v in pose.items():
        joint, dof = c.rsplit(".", 1)
        if joint[0] in "lr" and joint[1:] in _SIDED:
            joint = {"l": "r", "r": "l"}[joint[0]] + joint[1:]
        out.add(f"{joint}.{dof}", _SIGN[dof] * v)
    return out


def _bump(u: Array) -> Array:
    """0 at phase 0 and 1, 1 at 0.5, smooth."""
    return 0.5 - 0.5 * np.cos(2 * np.pi * u)


def _cs(u: Array) -> tuple[Array, Array]:
    return np.cos(2 * np.pi * u), np.sin(2 * np.pi * u)


def _hands_on_hips(p: _Pose, side: str = "lr", w: Array | float = 1.0) -> _Pose:
    for sd in side:  # fitted with forward kinematics: elbows out, wrists on the iliac crests
        k = 1.0 if sd == "l" else -1.0
        p.add(f"{sd}humerus.rx", -45 * w).add(f"{sd}humerus.ry", -57 * k * w)
        p.add(f"{sd}humerus.rz", 40 * k * w).add(f"{sd}radius.rx", 65 * w)
    return p


def _smooth(x: Array) -> Array:
    """0 below 0, 1 above 1, between them a ramp with zero slope and curvature at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


@lru_cache(maxsize=1)
def _leg_lengths() -> tuple[float, float]:
    """Thigh and shank of the left leg [m]; mirrored reps use them for both legs."""
    sk = _asf().skeleton
    return tuple(float(np.linalg.norm(sk.offsets[sk.index(j)])) for j in ("ltibia", "lfoot"))


def _leg(p: _Pose, side: str, out: Array | float, fwd: Array | float, down: Array | float,
         toe: Array | float = 0.0) -> _Pose:
    """Two-link inverse kinematics of one leg, knee forward, foot flat (plus ``toe`` [deg]).

    Args:
        side: ``"l"`` or ``"r"``.
        out, fwd, down: Ankle from the hip joint [m]: outwards, forwards, downwards, with
            the pelvis level.
    """
    a, b = _leg_lengths()
    frontal = np.hypot(out, down)
    d = np.clip(np.hypot(fwd, frontal), 1e-6, a + b)
    knee = np.pi - np.arccos(np.clip((a * a + b * b - d * d) / (2 * a * b), -1.0, 1.0))
    thigh = np.arctan2(fwd, frontal) + np.arccos(np.clip((a * a + d * d - b * b) / (2 * a * d),
                                                         -1.0, 1.0))
    k = 1.0 if side == "l" else -1.0
    p.add(f"{side}femur.rz", k * np.degrees(np.arctan2(out, down)))
    p.add(f"{side}femur.rx", -np.degrees(thigh)).add(f"{side}tibia.rx", np.degrees(knee))
    return p.add(f"{side}foot.rx", np.degrees(thigh - knee) + toe)


# -- the exercises: phase u in [0, 1) -> offsets; alternating ones give the left rep ---------
def _jumping_jacks(u: Array) -> _Pose:
    o, land = _bump(u), np.cos(2 * np.pi * u) ** 2  # open at 0.5; landings at 0 and 0.5
    p = _Pose().both("humerus.rz", -145 * o).both("humerus.rx", 51 * o)  # overhead, sideways
    p.both("femur.rz", 14 * o).both("radius.rx", -10 * o)
    p.both("femur.rx", -12 * land).both("tibia.rx", 22 * land).both("foot.rx", -10 * land)
    return p.add("root.ty", 0.07 * np.sin(2 * np.pi * u) ** 2)  # flight between landings


def _arm_circles(u: Array) -> _Pose:
    c, s = _cs(u)  # arms held out sideways, drawing circles of about 25 deg
    return _Pose().both("humerus.rz", -78 + 25 * c).both("humerus.rx", 28 + 25 * s).both(
        "radius.rx", -12.0)


def _squats(u: Array) -> _Pose:
    o = _bump(u)
    pelvis, thigh, shank = 25 * o, 85 * o, 30 * o  # world angles from vertical, forward
    p = _Pose().add("root.rx", pelvis).both("femur.rx", -(thigh + pelvis))
    p.both("tibia.rx", thigh + shank).both("foot.rx", -shank)  # feet stay flat
    return p.both("humerus.rx", 100 * o).both("radius.rx", -12 * o)  # arms out for balance


def _toe_touch(u: Array) -> _Pose:
    o = _bump(u)  # fold at the hips and the spine, knees soft
    p = _Pose().add("root.rx", 75 * o).add("lowerback.rx", 30 * o).add("upperback.rx", 20 * o)
    p.add("thorax.rx", 20 * o).add("lowerneck.rx", 10 * o).both("femur.rx", -90 * o)
    p.both("tibia.rx", 15 * o)  # shins vertical, the hips behind the heels
    return p.both("humerus.rx", 129 * o).both("radius.rx", -12 * o)


def _toe_touch_one_hand(u: Array) -> _Pose:
    o = _bump(u)  # right hand to left foot, left arm up
    tilt = np.radians(70 * o)  # the pelvis pitch turns the hip's abduction axis
    p = _Pose().both("femur.rz", 12 * np.cos(tilt)).both("femur.ry", 12 * np.sin(tilt))
    p.add("root.rx", 70 * o).add("lowerback.rx", 30 * o)
    p.add("upperback.rx", 20 * o).add("thorax.rx", 15 * o).both("femur.rx", -85 * o)
    p.both("tibia.rx", 15 * o)
    p.add("lowerback.ry", 15 * o).add("upperback.ry", 12 * o).add("thorax.ry", 12 * o)
    p.add("rhumerus.rx", 94 * o).add("rhumerus.rz", 86 * o).add("rradius.rx", -12 * o)
    return p.add("lhumerus.rz", -90 * o).add("lhumerus.rx", 20 * o).add("lradius.rx", -12 * o)


def _trunk_twists(u: Array) -> _Pose:
    s = _cs(u)[1]  # elbows out at shoulder height, forearms forward
    p = _Pose().both("humerus.rz", -75.0).both("humerus.rx", 28.0).both("radius.rx", 75.0)
    for bone in ("lowerback", "upperback", "thorax"):
        p.add(f"{bone}.ry", 15 * s)
    return p.add("lowerneck.ry", 8 * s)


def _side_bends(u: Array) -> _Pose:
    s = _cs(u)[1]
    p = _hands_on_hips(_Pose())
    return p.add("lowerback.rz", 15 * s).add("upperback.rz", 12 * s).add("thorax.rz", 12 * s)


def _knee_raises(u: Array) -> _Pose:
    o = _bump(u)  # the left foot goes straight up off the floor, then forward under the knee
    up = 0.41 * (1 - (1 - o) ** 2)  # [m]
    p = _leg(_Pose(), "l", 0.0, 0.45 * o**2, sum(_leg_lengths()) - up, toe=15 * o)
    return p.both("radius.rx", 75.0).add("rhumerus.rx", 35 * o).add("lhumerus.rx", -20 * o)


def _jogging(u: Array) -> _Pose:
    o = _bump(u)  # left stride; lowest at mid-stance, in the air when the feet swap
    p = _Pose().both("radius.rx", 80.0).both("tibia.rx", 10.0).both("femur.rx", -5.0)
    p.add("lfemur.rx", -55 * o).add("ltibia.rx", 90 * o).add("lfoot.rx", 20 * o)
    p.add("rtibia.rx", 12 * o).add("rfemur.rx", -8 * o).add("rfoot.rx", -6 * o)
    p.add("lhumerus.rx", -25 * o).add("rhumerus.rx", 35 * o)
    return p.add("root.ty", 0.04 * (1 - o))


def _boxing(u: Array) -> _Pose:
    o = _bump(np.clip(u, 0.0, 1.0) ** 0.7)  # left jab: out fast, back slower
    p = _Pose().both("humerus.rx", 60.0).both("humerus.rz", -25.0).both("radius.rx", 110.0)
    p.both("tibia.rx", 15.0).both("femur.rx", -10.0).both("foot.rx", -5.0)  # guard, knees soft
    p.add("lhumerus.rx", 25 * o).add("lhumerus.rz", 20 * o).add("lradius.rx", -105 * o)
    return p.add("lowerback.ry", -10 * o).add("thorax.ry", -15 * o)


def _side_reaches(u: Array) -> _Pose:
    o = _bump(u)  # wide stance; shift onto the bending left leg, reach out and up to the left
    wide, shift = 0.28, 0.16 * o  # ankle outwards of its hip [m]
    down = np.sqrt((0.985 * sum(_leg_lengths())) ** 2 - (wide + shift) ** 2)  # right leg straight
    p = _leg(_leg(_Pose(), "l", wide - shift, 0.0, down), "r", wide + shift, 0.0, down)
    p.add("lhumerus.rz", -100 * o).add("lhumerus.rx", 35 * o).add("lradius.rx", -12 * o)
    p.add("lowerback.rz", -12 * o).add("thorax.rz", -8 * o)
    return _hands_on_hips(p, "r", o)


def _lunges(u: Array) -> _Pose:
    u = np.asarray(u, dtype=float)  # left foot steps forward, both knees bend, step back
    out, back = np.clip(u / 0.25, 0, 1), np.clip((1 - u) / 0.25, 0, 1)
    step = _smooth(out) * _smooth(back)
    lift = 0.1 * (np.sin(np.pi * out) + np.sin(np.pi * back))  # the front foot in the air
    dip = 0.32 * _bump(np.clip((u - 0.25) / 0.5, 0, 1))  # [m]
    front, rear = 0.42 * step, -0.36 * step  # ankles from the hips, forwards [m]
    reach = 0.985 * sum(_leg_lengths())
    down = np.sqrt(reach**2 - np.maximum(front, -rear) ** 2) - dip
    p = _leg(_Pose(), "l", 0.0, front, down - lift)
    p = _leg(p, "r", 0.0, rear, down - 0.07 * step, toe=40 * step)  # back heel up, on the ball
    return _hands_on_hips(p.add("rtoes.rx", -40 * step))


def _arm_raises(u: Array) -> _Pose:
    o = _bump(u)  # both arms forward and up overhead
    return _Pose().both("humerus.rx", 165 * o).both("radius.rx", -12 * o).add(
        "lowerback.rx", -6 * o)


def _hip_circles(u: Array) -> _Pose:
    c, s = _cs(u)
    roll, pitch, sway, surge = 10 * c, 10 * s, 6 * c, 6 * s  # [deg]
    p = _hands_on_hips(_Pose()).add("root.rz", roll).add("root.rx", pitch)
    p.add("lowerback.rz", -1.3 * roll).add("lowerback.rx", -1.3 * pitch)  # chest stays level
    for side in "lr":  # legs lean against the pelvis so the hips, not the feet, go round
        p.add(f"{side}femur.rz", sway - roll).add(f"{side}femur.rx", -pitch - surge)
        p.add(f"{side}foot.rx", surge)
    return p


@dataclass(frozen=True)
class _Exercise:
    """An exercise: its offsets over one cycle and its tempo."""

    fn: Callable[[Array], _Pose]
    """Phase (N,) in [0, 1) -> offsets; for an alternating exercise, the left rep."""
    period: tuple[float, float]
    """Range of one cycle's duration in [s]; an alternating cycle is a left and a right rep."""
    alternating: bool = False

    def __call__(self, phase: Array) -> _Pose:
        """Offsets at phase (N,) [cycles], any real value."""
        u = np.mod(phase, 1.0)
        if not self.alternating:
            return self.fn(u)
        left = u < 0.5
        half = np.mod(2 * u, 1.0)
        a, b = self.fn(half), _mirror(self.fn(half))
        return _Pose({c: np.where(left, a.get(c, 0.0), b.get(c, 0.0)) for c in {*a, *b}})


_LIBRARY = {
    "jumping_jacks": _Exercise(_jumping_jacks, (0.9, 1.4)),
    "arm_circles": _Exercise(_arm_circles, (0.5, 1.0)),
    "squats": _Exercise(_squats, (1.4, 2.0)),
    "toe_touch": _Exercise(_toe_touch, (1.5, 2.0)),
    "toe_touch_one_hand": _Exercise(_toe_touch_one_hand, (2.2, 3.0), True),
    "trunk_twists": _Exercise(_trunk_twists, (1.2, 2.0)),
    "side_bends": _Exercise(_side_bends, (2.0, 3.0)),
    "knee_raises": _Exercise(_knee_raises, (1.2, 2.0), True),
    "jogging": _Exercise(_jogging, (0.55, 0.8), True),
    "boxing": _Exercise(_boxing, (0.6, 1.1), True),
    "side_reaches": _Exercise(_side_reaches, (2.0, 3.0), True),
    "lunges": _Exercise(_lunges, (2.4, 3.0), True),
    "arm_raises": _Exercise(_arm_raises, (1.4, 2.0)),
    "hip_circles": _Exercise(_hip_circles, (1.4, 2.0)),
}
EXERCISES: tuple[str, ...] = tuple(_LIBRARY)
"""Names of the exercises :func:`make_routine` draws from."""

_NEUTRAL = _Pose().both("femur.rz", -20.0).both("humerus.rz", 78.0).both("humerus.rx", -28.0)
_NEUTRAL.both("radius.rx", 15.0).both("fingers.rx", 7.0)
"""Standing, legs straight under the hips, arms hanging by the sides [deg]."""


@lru_cache(maxsize=1)
def _asf() -> AsfSkeleton:
    return read_asf(ASF_PATH)


@dataclass(frozen=True, eq=False)
class Routine:
    """An exercise routine and its truth."""

    motion: Motion
    """The CMU skeleton's channels (radians, metres), ``fps`` frames per second."""
    frame_labels: IntArray
    """(T,) int64 index into ``names`` per frame."""
    names: tuple[str, ...]
    """Exercise names in order of first appearance."""
    transitions: IntArray
    """(B, 2) int64 inclusive [first, last] frames of each blend (and rest) between bouts."""
    boundaries: IntArray
    """(B,) int64 first frame of each new exercise, the middle of its transition."""
    bouts: tuple[str, ...]
    """The exercise of every bout, in order (names may repeat)."""


def _matrix(pose: _Pose, n: int, col: dict[str, int], n_channels: int) -> Array:
    """(n, D) float64 offsets, radians and metres, from a pose in degrees and metres."""
    out = np.zeros((n, n_channels))
    for c, v in pose.items():
        out[:, col[c]] = v if is_translation(c) else np.deg2rad(v)
    return out


def _slow(rng: np.random.Generator, t: Array, period: tuple[float, float], n: int = 3) -> Array:
    """(T,) float64 smooth random signal of unit peak bound, periods in ``period`` [s]."""
    f = 1.0 / rng.uniform(*period, n)
    w = rng.dirichlet(np.ones(n))
    return (w[:, None] * np.sin(2 * np.pi * f[:, None] * t + rng.uniform(0, 2 * np.pi, (n, 1)))
            ).sum(axis=0)


@lru_cache(maxsize=1)
def _legs() -> Skeleton:
    """The root and the legs of the CMU skeleton alone: a third of the joints to move."""
    sk = _asf().skeleton
    keep = [j for j, n in enumerate(sk.names) if n == "root" or any(
        n.startswith(s + b) for s in "lr" for b in ("hipjoint", "femur", "tibia", "foot", "toes"))]
    new = {j: k for k, j in enumerate(keep)}
    return Skeleton(tuple(sk.names[j] for j in keep), tuple(new.get(sk.parents[j], -1)
                                                          for j in keep),
                    sk.offsets[keep], tuple(sk.channels[j] for j in keep),
                    tuple(sk.rotation_orders[j] for j in keep), sk.axes[keep])


def _grounded(values: Array, channels: tuple[str, ...], fps: float) -> tuple[Array, Array]:
    """Root translation keeping the feet on the floor and the planted foot from sliding.

    Args:
        values: (T, D) float64 poses, radians, the root at the origin.
        channels: The D channel names.
        fps: Frame rate in [Hz].

    Returns:
        (T,) float64 root height [m] putting the lowest foot point on y = 0, and (T, 2) float64
        horizontal (x, z) root shift [m] cancelling the ankles' motion, each ankle weighted by
        how near the floor it is (a planted foot stays, a lifted one swings). The shift is
        high-passed so that what the poses get wrong does not add up to a walk.
    """
    sk = _legs()
    pos = sk.forward_kinematics(values, channels)  # (T, J, 3) float64 [m]
    idx = {s: [sk.index(j) for j in js] for s, js in _FEET.items()}
    low = {s: (pos[:, i, 1] - np.array(_CLEARANCE)).min(axis=1) for s, i in idx.items()}
    floor = np.minimum(low["l"], low["r"])  # (T,) float64 [m]
    step = np.zeros((len(values), 2))  # (T, 2) float64 weighted ankle motion [m / frame]
    total = np.zeros(len(values))  # (T,) float64 sum of the weights
    for s, i in idx.items():
        w = np.exp(-(low[s] - floor) / 0.02)
        step += w[:, None] * np.gradient(pos[:, i[0]][:, [0, 2]], axis=0)
        total += w
    shift = -np.cumsum(step / total[:, None], axis=0)  # (T, 2) float64 [m]
    shift -= gaussian_filter1d(shift, 3.0 * fps, axis=0, mode="nearest")
    return -floor, shift


@lru_cache(maxsize=4)
def _neutral_values(channels: tuple[str, ...]) -> Array:
    """(D,) float64 neutral posture, radians (root at the origin)."""
    col = {c: i for i, c in enumerate(channels)}
    out = _matrix(_NEUTRAL, 1, col, len(channels))[0]
    out.setflags(write=False)  # cached: shared by every call
    return out


def make_routine(seed: int, *, n_exercises: int | None = None, fps: float = 120.0,
                 noise: float | None = None, library: Sequence[str] | None = None,
                 repeat_prob: float = 0.3, bout_s: tuple[float, float] = (3.0, 15.0)
                 ) -> Routine:
    """A random exercise routine, the same for the same arguments.

    Args:
        seed: Seed of ``numpy.random.default_rng``.
        n_exercises: Number of bouts; by default 4-8.
        fps: Frame rate in [Hz].
        noise: Standard deviation in [rad] of the noise on every angle; by default drawn in
            0.01-0.03 (lightly correlated over time).
        library: Exercises to draw from, by default :data:`EXERCISES`.
        repeat_prob: Chance that a bout repeats an earlier exercise (never the last one).
        bout_s: Shortest and longest bout in [s].

    Returns:
        The routine: bouts of 3-15 s, each a whole number of cycles of a per-exercise period
        (0.55-0.8 s for jogging up to 2-3 s for side bends and the slow alternating ones,
        whose cycle is a left and a right rep), amplitude 0.7-1.3, speed +-10 %; transitions
        of 0.3-1.0 s, a quarter of them with 0.3-1.0 s of rest in neutral as well.
    """
    rng = np.random.default_rng(seed)
    pool = list(EXERCISES if library is None else library)
    unknown = sorted(set(pool) - set(EXERCISES))
    if unknown or not pool:
        raise ValueError(f"unknown exercises {unknown}; choose from {list(EXERCISES)}")
    count = int(rng.integers(4, 9)) if n_exercises is None else int(n_exercises)
    if count < 1 or (count > 1 and len(set(pool)) < 2):
        raise ValueError("need n_exercises >= 1, and two exercises to alternate between")
    bouts: list[str] = []
    for _ in range(count):
        old = [x for x in dict.fromkeys(bouts) if x != (bouts[-1] if bouts else None)]
        new = [x for x in dict.fromkeys(pool) if x not in bouts]
        options = old if old and (rng.random() < repeat_prob or not new) else new
        options = options or [x for x in dict.fromkeys(pool) if x != bouts[-1]]
        bouts.append(str(options[int(rng.integers(len(options)))]))

    asf = _asf()
    sk, channels = asf.skeleton, asf.skeleton.channel_names()
    col = {c: i for i, c in enumerate(channels)}
    # Layout, frames: core of bout k is [start[k], stop[k]); the transition after it has a
    # fade-out of `out[k]` frames, a rest and a fade-in of `inn[k]` frames of the next bout.
    reps, amps, start, stop, out, inn = [], [], [], [], [], []
    t = 0
    for k, name in enumerate(bouts):
        lo, hi = _LIBRARY[name].period
        period = rng.uniform(lo, hi)
        fewest = max(1, int(np.ceil(bout_s[0] / period)))
        n_rep = int(rng.integers(fewest, max(fewest, int(bout_s[1] // period)) + 1))
        reps.append(n_rep)
        amps.append(rng.uniform(0.7, 1.3))
        start.append(t)
        t += round(n_rep * period * fps)
        stop.append(t)
        if k < count - 1:
            blend = round(rng.uniform(0.3, 1.0) * fps)
            rest = round(rng.uniform(0.3, 1.0) * fps) if rng.random() < 0.25 else 0
            out.append(blend // 2 if rest else blend)
            inn.append(blend - blend // 2 if rest else blend)
            t += blend + rest  # without a rest the two ramps overlap
    n_frames = t
    offsets = np.zeros((n_frames, len(channels)))  # (T, D) from neutral, radians and metres
    for k, name in enumerate(bouts):
        pre = inn[k - 1] if k > 0 else 0
        post = out[k] if k < count - 1 else 0
        frames = np.arange(start[k] - pre, stop[k] + post)
        n_core = stop[k] - start[k]
        speed = 1 + 0.1 * _slow(rng, np.arange(n_core) / fps, (3.0, 10.0))  # (n_core,) [-]
        phase = np.concatenate([[0.0], np.cumsum(speed)[:-1]]) * reps[k] / speed.sum()
        # (N,) float64 [cycles] over the bout and its ramps: whole cycles in the core.
        rate = reps[k] / n_core  # [cycles / frame], the mean, carried into the blends
        phase = np.concatenate([np.arange(-pre, 0) * rate, phase,
                                reps[k] + np.arange(post) * rate])
        weight = np.concatenate([_smooth((np.arange(pre) + .5) / max(pre, 1)), np.ones(n_core),
                                 1 - _smooth((np.arange(post) + .5) / max(post, 1))])  # (N,)
        pose = _LIBRARY[name](phase)
        offsets[frames] += weight[:, None] * amps[k] * _matrix(pose, len(frames), col,
                                                               len(channels))
    lift = offsets[:, col["root.ty"]].copy()  # (T,) float64 jumps and bounces [m]
    offsets[:, col["root.ty"]] = 0.0
    values = offsets + _neutral_values(channels)  # (T, D) float64 poses, radians and metres
    height, shift = _grounded(values, channels, fps)
    values[:, col["root.ty"]] = height + lift

    # The room: a heading that wanders slowly, the spot drifting a few centimetres.
    seconds = np.arange(n_frames) / fps  # (T,) float64 [s]
    heading = rng.uniform(-0.5, 0.5) + 0.25 * _slow(rng, seconds, (20.0, 60.0))  # (T,) [rad]
    drift = 0.1 * np.stack([_slow(rng, seconds, (15.0, 40.0)) for _ in range(2)], axis=1)
    # drift: (T, 2) float64 x, z [m]; the heading turns the body's own shift with it.
    turn = Rotation.from_euler("y", heading[:, None])
    rx, ry, rz = (col[f"root.r{a}"] for a in "xyz")
    body = Rotation.from_euler("xyz", values[:, [rx, ry, rz]])
    values[:, [rx, ry, rz]] = np.unwrap((turn * body).as_euler("xyz"), axis=0)
    moved = turn.apply(np.stack([shift[:, 0], np.zeros(n_frames), shift[:, 1]], axis=1))
    values[:, col["root.tx"]] = moved[:, 0] + drift[:, 0]
    values[:, col["root.tz"]] = moved[:, 2] + drift[:, 1]

    sigma = rng.uniform(0.01, 0.03) if noise is None else float(noise)
    angles = np.array([not is_translation(c) for c in channels])  # (D,) bool
    jitter = gaussian_filter1d(rng.standard_normal((n_frames, int(angles.sum()))),
                               2.0 * fps / 120, axis=0)  # (T, A) float64, ~2 frames correlated
    values[:, angles] += sigma * jitter / jitter.std(axis=0)

    names = tuple(dict.fromkeys(bouts))
    windows = np.array([[stop[k], start[k + 1] - 1] for k in range(count - 1)],
                       dtype=np.int64).reshape(-1, 2)
    boundaries = windows[:, 0] + (windows[:, 1] + 1 - windows[:, 0]) // 2
    frame_labels = np.repeat(np.array([names.index(b) for b in bouts], dtype=np.int64),
                             np.diff(np.concatenate([[0], boundaries, [n_frames]])))
    return Routine(Motion(values, channels, fps, sk), frame_labels, names, windows,
                   boundaries, tuple(bouts))


def to_trial_labels(r: Routine, name: str) -> TrialLabels:
    """The routine's truth as the scorer's labels of a trial called ``name``."""
    in_transition = np.zeros(r.motion.n_frames, dtype=bool)
    for first, last in r.transitions:
        in_transition[first:last + 1] = True
    return TrialLabels(name, r.motion.n_frames, r.names, r.frame_labels.copy(),
                       r.boundaries.copy(), r.transitions.copy(), in_transition)


def _check() -> None:
    """Posture checks by forward kinematics, then routines of seeds 0-9 and an AMC round trip."""
    import tempfile
    import time

    from core.evaluate.score import score_trial
    from core.io import load_motion, write_amc

    sk, ch = _asf().skeleton, _asf().skeleton.channel_names()
    col, ty, n = {c: i for i, c in enumerate(ch)}, ch.index("root.ty"), 240

    def posed(name: str) -> Array:
        """(n, J, 3) float64 joint positions [m] over one cycle, placed as in a routine."""
        v = _matrix(_LIBRARY[name](np.arange(n) / n), n, col, len(ch))
        lift, v[:, ty] = v[:, ty].copy(), 0.0
        v += _neutral_values(ch)
        height, shift = _grounded(v, ch, n / 1.5)
        v[:, ty] = height + lift
        pos = sk.forward_kinematics(v, ch)
        pos[:, :, [0, 2]] += shift[:, None]
        return pos

    def at(pos: Array, joint: str, u: float, axis: int | None = None) -> Array:
        x = pos[int(round(u * n)) % n, sk.index(joint)]
        return x if axis is None else x[axis]

    def gap(pos: Array, a: str, b: str, u: float) -> float:
        return float(np.linalg.norm(at(pos, a, u) - at(pos, b, u)))

    y, z = 1, 2
    checks = [  # exercise, what, value [m or deg], passes
        ("jumping_jacks", "open: wrist above head", lambda p: at(p, "lwrist", .5, y)
         - at(p, "head_end", .5, y), lambda v: v > .1),
        ("jumping_jacks", "open: ankles apart", lambda p: gap(p, "lfoot", "rfoot", .5),
         lambda v: v > .45),
        ("jumping_jacks", "root up in flight", lambda p: at(p, "root", .25, y)
         - at(p, "root", 0, y), lambda v: v > .03),
        ("arm_circles", "wrist at shoulder height", lambda p: max(abs(at(
            p, "lwrist", u, y) - at(p, "lhumerus", u, y)) for u in np.arange(8) / 8),
         lambda v: v < .25),
        ("squats", "root drops", lambda p: at(p, "root", 0, y) - at(p, "root", .5, y),
         lambda v: v > .3),
        ("squats", "knee ahead of ankle", lambda p: at(p, "ltibia", .5, z)
         - at(p, "lfoot", .5, z), lambda v: v > .15),
        ("toe_touch", "fingertips to toes", lambda p: max(gap(p, f"{s}fingers_end", f"{s}toes",
                                                              .5) for s in "lr"),
         lambda v: v < .25),
        ("toe_touch_one_hand", "fingertips to the other foot", lambda p: max(gap(
            p, "rfingers_end", "lfoot", .25), gap(p, "lfingers_end", "rfoot", .75)),
         lambda v: v < .25),
        ("toe_touch_one_hand", "other wrist above head", lambda p: at(p, "lwrist", .25, y)
         - at(p, "head_end", .25, y), lambda v: v > 0),
        ("trunk_twists", "shoulder line turns [deg]", lambda p: np.ptp([np.degrees(np.arctan2(
            *(at(p, "lhumerus", u) - at(p, "rhumerus", u))[[2, 0]])) for u in (.25, .75)]),
         lambda v: v > 60),
        ("side_bends", "head sways", lambda p: at(p, "head_end", .75, 0)
         - at(p, "head_end", .25, 0), lambda v: v > .4),
        ("knee_raises", "knee up to the hip", lambda p: at(p, "ltibia", .25, y)
         - at(p, "lfemur", .25, y), lambda v: v > -.1),
        ("knee_raises", "knee forward", lambda p: at(p, "ltibia", .25, z)
         - at(p, "root", .25, z), lambda v: v > .35),
        ("jogging", "foot lift", lambda p: at(p, "lfoot", .25, y), lambda v: v > .2),
        ("boxing", "jab reach", lambda p: at(p, "lwrist", .2, z) - at(p, "lwrist", 0, z),
         lambda v: v > .2),
        ("side_reaches", "hand out sideways", lambda p: at(p, "lfingers_end", .25, 0)
         - at(p, "root", .25, 0), lambda v: v > .7),
        ("lunges", "rear knee height", lambda p: at(p, "rtibia", .25, y), lambda v: v < .15),
        ("lunges", "stride", lambda p: gap(p, "lfoot", "rfoot", .25), lambda v: v > .6),
        ("arm_raises", "wrist above head", lambda p: at(p, "lwrist", .5, y)
         - at(p, "head_end", .5, y), lambda v: v > .15),
    ]
    print("posture checks, metres (y up, +x the performer's left, +z forward):")
    poses = {name: posed(name) for name in EXERCISES}
    for name, what, value, passes in checks:
        v = float(value(poses[name]))
        print(f"  {'ok  ' if passes(v) else 'FAIL'} {name}: {what}: {v:.3f}")
    print("  per cycle: planted-foot slide [m], lowest foot point [m], root range [m]:")
    for name, pos in poses.items():
        low = [(pos[:, [sk.index(j) for j in _FEET[s]], 1] - _CLEARANCE).min(axis=1)
               for s in "lr"]
        slide = max(np.linalg.norm(np.diff(pos[:, sk.index(f"{s}foot")][:, [0, 2]], axis=0),
                                   axis=1)[(lo[1:] < .01) & (lo[:-1] < .01)].sum()
                    for s, lo in zip("lr", low, strict=True))
        print(f"    {name:20s} {slide:.3f}  {np.minimum(*low).min():+.3f}  "
              f"{np.ptp(pos[:, 0], axis=0).round(2)}")
    feats = {k: np.concatenate([(m := _matrix(_LIBRARY[k](np.arange(n) / n), n, col, len(ch)))
                                .mean(axis=0), m.std(axis=0)]) for k in EXERCISES}
    d, a, b = min((np.linalg.norm(feats[a] - feats[b]), a, b) for a in EXERCISES
                  for b in EXERCISES if a < b)
    print(f"closest pair in joint space (angles' mean and std): {a} / {b}, {d:.2f} rad")

    print("routines:")
    for seed in range(10):
        t0 = time.perf_counter()
        r = make_routine(seed)
        dt = time.perf_counter() - t0
        lab = to_trial_labels(r, f"seed{seed}")
        good = (all(x != w for x, w in zip(r.bouts, r.bouts[1:], strict=False))
                and np.all((r.transitions[:, 0] <= r.boundaries)
                           & (r.boundaries <= r.transitions[:, 1]))
                and score_trial(lab.frame_labels, lab, r.motion.fps)["accuracy"] == 1.0)
        print(f"  seed {seed}: {r.motion.duration:5.1f} s in {dt * 1e3:3.0f} ms, labels "
              f"{'ok' if good else 'FAIL'}: {' > '.join(r.bouts)}")
    same = np.array_equal(make_routine(3).motion.values, make_routine(3).motion.values)
    print(f"  same seed, same routine: {same}")
    r = make_routine(5)
    with tempfile.TemporaryDirectory() as tmp:
        write_amc(r.motion, Path(tmp) / "r.amc", _asf())
        back = load_motion(Path(tmp) / "r.amc", asf=ASF_PATH)
    rot, diff = r.motion.rotation_mask(), back.values - r.motion.values
    err_a, err_t = np.abs(np.angle(np.exp(1j * diff[:, rot]))).max(), np.abs(diff[:, ~rot]).max()
    good = err_a < 1e-6 and err_t < 1e-6 and back.channels == r.motion.channels
    print(f"AMC round trip, {back.n_frames} frames: max error {err_a:.1e} rad, {err_t:.1e} m "
          f"({'ok' if good else 'FAIL'})")


if __name__ == "__main__":
    _check()
