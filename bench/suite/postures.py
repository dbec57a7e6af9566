"""Postures people perform in front of a capture rig, as CMU subject-86 motions with truth.

Each posture is a few seconds (90 frames at 30 fps by default) of the CMU skeleton: bending
to the floor, arms against the torso or crossed over the chest, kneeling on one knee and on
both, sitting on the floor, lying on the back and on the side, a tuck jump, a spin on the
spot. They are built with the exercise machinery of :mod:`bench.suite.exercises` (offsets
in degrees from its neutral standing posture, its two-link leg IK, its grounding of the
feet) and share its angle conventions: +x is the performer's left, +y up, +z forward.

Every frame is placed on the floor (y = 0) by forward kinematics: postures standing on their
feet with :func:`bench.suite.exercises._grounded` (the lowest foot point on the floor, the
planted foot not sliding), postures on the floor with the lowest point of the body, each
bone counted as a capsule of the CMU humanoid's radius (:data:`RADII`). A jump's root flies
a ballistic arc between take-off and landing. Joint angles stay inside the humanoid's joint
ranges, so the direct retargeting of the renderer keeps them as they are.

Run ``python bench/suite/postures.py`` for the posture checks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from bench.suite.exercises import (
    _LIBRARY,
    _asf,
    _grounded,
    _leg,
    _leg_lengths,
    _matrix,
    _neutral_values,
    _Pose,
    _smooth,
)
from core.motion import Motion, is_translation

__all__ = ["POSTURES", "GROUPS", "Posture", "make_posture", "lowest_point", "RADII"]

Array = npt.NDArray[np.float64]

RADII = {"root": 0.09, "hipjoint": 0.06, "femur": 0.06, "tibia": 0.045, "foot": 0.02,
         "toes": 0.02, "lowerback": 0.065, "upperback": 0.06, "thorax": 0.08,
         "lowerneck": 0.06, "upperneck": 0.05, "head": 0.085, "clavicle": 0.06,
         "humerus": 0.035, "radius": 0.03, "wrist": 0.03, "hand": 0.02, "fingers": 0.01,
         "thumb": 0.012}
"""Radius in [m] of the capsule around each bone (the segment from its joint to its
child's), after the geoms of the CMU humanoid (``humanoid_CMU.xml``), side dropped."""
_ANKLE = 0.06
"""Height in [m] of the ankle above the floor when the foot stands flat (the heel)."""
_G = 9.81
"""Gravity in [m/s^2]."""


def _hold(s: Array, a: float, b: float, c: float = 2.0, d: float = 3.0) -> Array:
    """(N,) 0 before ``a``, a smooth ramp to 1 at ``b``, 1 until ``c``, back to 0 at ``d``."""
    return _smooth((s - a) / (b - a)) * (1 - _smooth((s - c) / (d - c)))


def _amount(fn: Callable[[Array], _Pose], w: Array | float) -> _Pose:
    """An exercise's offsets at ``w`` (0..1) of its full amplitude: the phase where its
    bump ``0.5 - 0.5 cos(2 pi u)`` is ``w``."""
    return fn(np.arccos(1 - 2 * np.clip(w, 0.0, 1.0)) / (2 * np.pi))


def _arms(p: _Pose, sd: str, rx: Array | float, ry: Array | float, rz: Array | float,
          elbow: Array | float, w: Array | float = 1.0) -> _Pose:
    """``w`` times an arm pose (humerus rx, ry, rz and elbow offsets [deg], left-handed
    values mirrored for the right side)."""
    k = 1.0 if sd == "l" else -1.0
    p.add(f"{sd}humerus.rx", rx * w).add(f"{sd}humerus.ry", k * ry * w)
    return p.add(f"{sd}humerus.rz", k * rz * w).add(f"{sd}radius.rx", elbow * w)


# -- the postures: normalised time s in [0, 1] over the trial -> offsets [deg], [m] ----------
def _toe_touch(s: Array) -> _Pose:
    """Stand, fold at the hips until the fingertips reach the toes, hold, come up."""
    w = _hold(s, 0.05, 0.4, 0.7, 0.98)
    p = _amount(_LIBRARY["toe_touch"].fn, w)
    p.both("humerus.rx", -13 * w)  # inside the humanoid's shoulder range (90 deg); the
    # knees bend more and the arms come in, so the fingertips still reach the feet
    return p.both("tibia.rx", 40 * w).both("femur.rx", -15 * w).both("humerus.rz", 11 * w)


_SIDES = {"l": (-10.9, 43.7, -9.3, -9.1), "r": (-15.2, 50.0, -15.9, -9.0)}
"""Arm offsets (humerus rx, ry, rz, elbow [deg]; right side as if left) pressing the upper
arm and forearm against the flank, fitted by forward kinematics."""
_CROSSED = {"l": (30.3, -83.9, 11.0, 69.9), "r": (41.2, -70.9, 0.6, 76.9)}
"""Arms folded across the chest, left forearm under the right one, each hand at the other
elbow (fitted by forward kinematics inside the humanoid's joint ranges)."""


def _arms_at_sides(s: Array) -> _Pose:
    """Arms pressed against the torso; the forearms come up to the belly and go back down,
    the weight shifts from foot to foot, the head turns."""
    p = _Pose()
    up = _hold(s, 0.3, 0.5, 0.75, 0.95)
    for sd in "lr":
        _arms(p, sd, *_SIDES[sd])
        # forearms forward, elbows at the sides (the humerus turned back, so the elbow
        # bends forwards, not outwards)
        _arms(p, sd, 20.0, -_SIDES[sd][1], 0.0, 80.0, up)
    sway = np.sin(2 * np.pi * s)
    p.both("femur.rz", 4 * sway).add("root.rz", -3 * sway)
    return p.add("upperneck.ry", 25 * np.sin(2 * np.pi * 1.5 * s))


def _arms_crossed(s: Array) -> _Pose:
    """From arms hanging, fold them over the chest, hold (breathing, looking around), drop."""
    p = _Pose()
    w = _hold(s, 0.05, 0.3, 0.8, 0.98)
    for sd in "lr":
        _arms(p, sd, *_CROSSED[sd], w=w)
    p.add("upperneck.ry", 20 * np.sin(2 * np.pi * s) * w).add("lowerback.ry", 8 * np.sin(
        2 * np.pi * s))
    return p.add("lowerback.rx", 4 * w)


def _kneel_one(s: Array) -> _Pose:
    """Stand, go down on the right knee (left foot flat in front, right toes tucked), hold,
    stand up again."""
    a, b = _leg_lengths()
    w = _hold(s, 0.05, 0.35, 0.7, 0.98)
    drop = a + 0.048  # left ankle below the hip joint [m], fitted by forward kinematics so
    # that the left heel and the right knee both touch the floor
    p = _leg(_Pose(), "l", 0.0, 0.42 * w, a + b - w * (a + b - drop))
    p.add("rfemur.rx", 5 * w).add("rtibia.rx", 97 * w).add("rfoot.rx", -3 * w)
    p.add("rtoes.rx", -86 * w)  # toes tucked under, the tip on the floor (fitted by FK)
    p.add("lhumerus.rx", 30 * w).add("lradius.rx", 60 * w)  # left forearm on the left knee
    return p.add("lowerback.rx", 10 * w)


def _kneel_both(s: Array) -> _Pose:
    """On both knees, upright; sit back on the heels and rise again, arms reaching forward."""
    back = _hold(s, 0.1, 0.4, 0.6, 0.9)  # 1: on the heels
    theta = 65 * back  # left thigh from vertical, knee ahead of the hip [deg]
    sk = _asf().skeleton  # subject 86's right thigh is 4 cm longer: it leans further
    left, right = (float(np.linalg.norm(sk.offsets[sk.index(f"{sd}tibia")])) for sd in "lr")
    theta_r = np.degrees(np.arccos(left * np.cos(np.radians(theta)) / right))
    p = _Pose().add("lfemur.rx", -theta).add("ltibia.rx", 90 + theta)
    p.add("rfemur.rx", -theta_r).add("rtibia.rx", 90 + theta_r).both("foot.rx", 85.0)
    p.add("lowerback.rx", 15 * back)  # lean forward a little over the heels
    reach = _hold(s, 0.2, 0.45, 0.55, 0.8)
    return p.both("humerus.rx", 90 * reach).both("radius.rx", -12 * reach)


def _sit_floor(s: Array) -> _Pose:
    """Sitting on the floor, legs straight forward; reach forward along the legs twice (the
    humanoid's shoulder stops at 90 degrees, so the hands get to the knees)."""
    o = 0.5 - 0.5 * np.cos(2 * np.pi * 2 * s)  # two reaches
    pelvis = -8 + 30 * o  # pitch forward [deg]
    p = _Pose().add("root.rx", pelvis).both("femur.rx", -(90 + pelvis))
    p.both("femur.rz", 6.0).both("foot.rx", -10.0)
    p.add("lowerback.rx", 15 * o).add("upperback.rx", 10 * o).add("thorax.rx", 5 * o)
    return p.both("humerus.rx", 30 + 85 * o).both("radius.rx", -10.0)


def _lie_back(s: Array) -> _Pose:
    """Lying on the back, arms by the sides; raise the left leg, then the right, then both
    arms overhead (shoulder flexion to the range's end)."""
    p = _Pose().add("root.rx", -90.0).add("lowerneck.rx", 8.0)
    left, right = _hold(s, 0.05, 0.2, 0.3, 0.45), _hold(s, 0.4, 0.55, 0.65, 0.8)
    p.add("lfemur.rx", -65 * left).add("rfemur.rx", -65 * right)
    arms = _hold(s, 0.55, 0.75, 0.9, 1.0)
    return p.both("humerus.rx", 115 * arms).both("radius.rx", -12 * arms)


def _lie_side(s: Array) -> _Pose:
    """Lying on the right side, the right arm stretched beyond the head on the floor; lift the
    top (left) leg three times, the left hand on the hip."""
    p = _Pose().add("root.rz", 90.0).add("lowerback.rz", -10.0).add("upperback.rz", -5.0)
    # (the spine bends so that the hip, not only the shoulder and the arm, rests on the floor)
    p.add("rhumerus.rz", 165.0).add("rradius.rx", -12.0).add("upperneck.rz", -10.0)
    p.add("rfemur.rx", -15.0).add("rtibia.rx", 25.0)  # the lower leg a little bent
    lift = 0.5 - 0.5 * np.cos(2 * np.pi * 3 * np.clip((s - 0.05) / 0.9, 0, 1))
    p.add("lfemur.rz", 40 * lift)
    return p.add("lhumerus.rx", -20.0).add("lhumerus.rz", 12.0).add("lradius.rx", 70.0)


_JUMP = (0.35, 0.5, 0.95, 1.3, 1.5)
"""One tuck jump [s]: crouch by 0.35, take-off at 0.5, landing at 0.95, back up by 1.3,
standing until 1.5."""


def _jump_phase(t: Array) -> tuple[Array, Array, Array]:
    """Crouch, tuck (0..1) and the flight's lift above take-off [m] at times ``t`` [s]."""
    u = np.mod(t, _JUMP[-1])
    c0, up, land, rise, _ = _JUMP
    crouch = np.where(u < up, _hold(u, 0.0, c0, c0 + 0.02, up), 0.0)
    crouch += np.where(u >= land, _hold(u, land - 0.01, land + 0.12, land + 0.15, rise), 0.0)
    flight = (u > up) & (u < land)
    tuck = np.where(flight, np.sin(np.pi * np.clip((u - up) / (land - up), 0, 1)) ** 2, 0.0)
    lift = np.where(flight, 0.5 * _G * (u - up) * (land - u), 0.0)
    return crouch, tuck, lift


def _jump_tuck(s: Array, seconds: float) -> _Pose:
    """Two tuck jumps: crouch, push off the toes, knees to the chest in the air, land soft."""
    crouch, tuck, _ = _jump_phase(s * seconds)
    p = _amount(_LIBRARY["squats"].fn, 0.45 * crouch)
    p.both("femur.rx", -85 * tuck).both("tibia.rx", 110 * tuck).both("foot.rx", 20 * tuck)
    p.add("lowerback.rx", 10 * tuck)
    return p.both("humerus.rx", 70 * tuck - 40 * crouch).both("radius.rx", 40 * tuck)


def _spin(s: Array) -> _Pose:
    """A full turn on the spot, arms out sideways, small steps."""
    p = _Pose().both("humerus.rz", -70.0).both("humerus.rx", 28.0).both("radius.rx", -10.0)
    step = np.sin(2 * np.pi * 3 * s)
    lift_l, lift_r = np.clip(step, 0, None), np.clip(-step, 0, None)
    p.add("lfemur.rx", -25 * lift_l).add("ltibia.rx", 40 * lift_l).add("lfoot.rx", 10 * lift_l)
    p.add("rfemur.rx", -25 * lift_r).add("rtibia.rx", 40 * lift_r).add("rfoot.rx", 10 * lift_r)
    return p.add("heading", 360 * _smooth((s - 0.03) / 0.94))


@dataclass(frozen=True)
class Posture:
    """A posture trial: what it is and how it is placed on the floor."""

    group: str
    """The posture group the suite reports it in: ``bend`` (to the floor), ``arms`` (on the
    body), ``kneel``, ``sit`` (on the floor), ``lie``, ``jump``, ``spin``."""
    description: str
    fn: Callable[..., _Pose]
    """Normalised time (N,) in [0, 1] -> offsets from neutral ([deg], root.ty [m]; a
    ``heading`` entry [deg] turns the whole body about the vertical)."""
    ground: str = "feet"
    """``"feet"``: the feet carry the body; ``"body"``: the lowest point of any bone."""
    jump: bool = False


POSTURES: dict[str, Posture] = {
    "toe_touch": Posture("bend", "toe touch, hands at the feet", _toe_touch),
    "arms_at_sides": Posture("arms", "arms pressed against the torso",
                             _arms_at_sides),
    "arms_crossed": Posture("arms", "arms crossed over the chest", _arms_crossed),
    "kneel_one": Posture("kneel", "down on one knee and up", _kneel_one, "body"),
    "kneel_both": Posture("kneel", "on both knees, sitting back on the heels",
                          _kneel_both, "body"),
    "sit_floor": Posture("sit", "legs forward, reaching for the toes",
                         _sit_floor, "body"),
    "lie_back": Posture("lie", "on the back, leg and arm raises", _lie_back, "body"),
    "lie_side": Posture("lie", "on the side, top-leg lifts", _lie_side, "body"),
    "jump_tuck": Posture("jump", "two tuck jumps", _jump_tuck, jump=True),
    "spin": Posture("spin", "a 360-degree turn on the spot", _spin),
}
"""The posture trials by name."""
GROUPS: tuple[str, ...] = tuple(dict.fromkeys(p.group for p in POSTURES.values()))
"""The posture groups in report order."""


def lowest_point(positions: Array, names: tuple[str, ...], parents: tuple[int, ...]
                 ) -> Array:
    """(T,) lowest height [m] of the body: every bone a capsule of its :data:`RADII` radius,
    a flat foot's heel :data:`_ANKLE` below the ankle.

    Args:
        positions: (T, J, 3) float64 joint positions [m], y up.
        names, parents: the skeleton's joints.
    """
    low = np.full(len(positions), np.inf)
    for j, parent in enumerate(parents):
        if parent < 0:
            continue
        bone = names[parent]
        key = bone[1:] if bone[0] in "lr" and bone[1:] in RADII else bone
        low = np.minimum(low, np.minimum(positions[:, parent, 1], positions[:, j, 1])
                         - RADII.get(key, 0.03))
    index = {n: j for j, n in enumerate(names)}
    for sd in "lr":  # the pelvis: a capsule across the hips
        hip = 0.6 * positions[:, index[f"{sd}femur"]] + 0.4 * positions[:, index["root"]]
        low = np.minimum(low, hip[:, 1] - RADII["root"])
        low = np.minimum(low, positions[:, index[f"{sd}foot"], 1] - _ANKLE)
    return low


def make_posture(name: str, *, fps: float = 30.0, n_frames: int = 90, seed: int = 0,
                 noise: float = 0.01) -> Motion:
    """The posture trial ``name`` as a CMU-skeleton motion, the same for the same arguments.

    Args:
        name: One of :data:`POSTURES`.
        fps: Frame rate in [Hz].
        n_frames: Length in frames (at least 2).
        seed: Seed of the heading and of the noise.
        noise: Standard deviation in [rad] of the (lightly time-correlated) noise on every
            angle, added before the posture is placed on the floor.

    Returns:
        The motion: radians and metres, the CMU subject-86 skeleton, y up.
    """
    if name not in POSTURES:
        raise ValueError(f"unknown posture {name!r}; choose from {list(POSTURES)}")
    if n_frames < 2:
        raise ValueError(f"n_frames must be at least 2; got {n_frames}")
    post = POSTURES[name]
    rng = np.random.default_rng(seed)
    sk = _asf().skeleton
    channels = sk.channel_names()
    col = {c: i for i, c in enumerate(channels)}
    s = np.arange(n_frames) / (n_frames - 1)  # (T,) normalised time
    seconds = (n_frames - 1) / fps
    pose = post.fn(s, seconds) if post.jump else post.fn(s)
    heading = np.deg2rad(np.broadcast_to(pose.pop("heading", 0.0), (n_frames,)))  # (T,) [rad]
    lift = np.broadcast_to(pose.pop("root.ty", 0.0), (n_frames,)).copy()  # (T,) [m]
    values = _matrix(pose, n_frames, col, len(channels)) + _neutral_values(channels)
    angles = np.array([not is_translation(c) for c in channels])  # (D,) bool
    jitter = gaussian_filter1d(rng.standard_normal((n_frames, int(angles.sum()))),
                               2.0 * fps / 120, axis=0)  # (T, A) ~2 frames correlated
    values[:, angles] += noise * jitter / jitter.std(axis=0)
    if post.ground == "feet":
        height, shift = _grounded(values, channels, fps)
    else:
        height = -lowest_point(sk.forward_kinematics(values, channels), sk.names, sk.parents)
        shift = np.zeros((n_frames, 2))
    if post.jump:  # the root flies from take-off to landing, its height a parabola
        _, _, fly = _jump_phase(s * seconds)
        flying = fly > 0
        idx = np.arange(n_frames)
        height[flying] = np.interp(idx[flying], idx[~flying], height[~flying]) + fly[flying]
    values[:, col["root.ty"]] = height + lift

    # The room: a random heading (plus the posture's own turn) about the root.
    turn = Rotation.from_euler("y", rng.uniform(-np.pi, np.pi) + heading[:, None])
    rx, ry, rz = (col[f"root.r{a}"] for a in "xyz")
    body = Rotation.from_euler("xyz", values[:, [rx, ry, rz]])
    values[:, [rx, ry, rz]] = np.unwrap((turn * body).as_euler("xyz"), axis=0)
    moved = turn.apply(np.stack([shift[:, 0], np.zeros(n_frames), shift[:, 1]], axis=1))
    values[:, col["root.tx"]] = moved[:, 0]
    values[:, col["root.tz"]] = moved[:, 2]
    return Motion(values, channels, fps, sk)


def _check() -> None:
    """Posture checks by forward kinematics."""
    sk = _asf().skeleton

    def pos(name: str) -> Array:
        return make_posture(name).positions()

    def j(p: Array, joint: str) -> Array:
        return p[:, sk.index(joint)]

    y = 1
    rows = []
    for name in POSTURES:
        p = pos(name)
        low = lowest_point(p, sk.names, sk.parents)
        rows.append((name, float(low.min()), float(low.max()),
                     float(np.ptp(j(p, "root")[:, y])), float(j(p, "head_end")[:, y].min())))
    print("posture      lowest point min/max [m]   root height range [m]   lowest head [m]")
    for r in rows:
        print(f"  {r[0]:14s} {r[1]:+.3f} / {r[2]:+.3f}   {r[3]:.3f}   {r[4]:.3f}")
    tt = pos("toe_touch")
    print("toe touch: fingertips to toes at the fold [m]:",
          round(float(min(np.linalg.norm(j(tt, f"{sd}fingers_end") - j(tt, f"{sd}toes"),
                                         axis=1).min() for sd in "lr")), 3))
    jt = pos("jump_tuck")
    print("jump: root rise [m]:", round(float(j(jt, "root")[:, y].max() - j(jt, "root")[0, y]),
                                          3), " lowest toe in flight [m]:",
          round(float(j(jt, "ltoes_end")[:, y].max()), 3))
    sp = make_posture("spin")
    print("spin: heading turn [deg]:", round(float(np.degrees(np.ptp(sp.values[:, sp.index(
        "root.ry")]))), 1))


if __name__ == "__main__":
    _check()
