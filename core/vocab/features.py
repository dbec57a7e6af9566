"""The channels a vocabulary sees: joint angles, root tilt without heading, NaNs repaired."""

from __future__ import annotations

import fnmatch
import warnings
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from core.errors import DataError
from core.motion import Motion, continuous_angles, is_translation
from core.parallel import blocks
from core.skeleton import Skeleton

__all__ = ["vocabulary_features", "selected_channels", "repair_nans", "limb_centroids",
           "block_centroids", "find_limbs", "body_frame_positions", "up_axis",
           "gimbal_joints", "rotation_vector_joints", "distal_extents", "extent_weights",
           "TILT_ORDERS", "GIMBAL_MARGIN", "ROTATION_VECTOR_DOFS"]


TILT_ORDERS = {"x": "XYZ", "y": "YXZ", "z": "ZXY"}
"""Intrinsic Euler order of the root tilt per up axis: heading about the up axis first,
then pitch and roll about the two others (the lower-lettered one first)."""


GIMBAL_MARGIN = float(np.radians(15.0))
"""A joint whose Euler angles come this close to their singularity (the middle angle at
+-90 degrees for Tait-Bryan orders, 0 or 180 for proper Euler ones) is seen as a rotation
vector instead. Near the singularity two of its angles swing by radians while the joint
barely turns: a BVH knee bent 89 degrees in ZXY order turns 2.7 degrees in a frame in which
its z and y angles move 2.65 rad."""

ROTATION_VECTOR_DOFS = ("vx", "vy", "vz")
"""Channels ``<joint>.vx``, ``.vy``, ``.vz``: the joint's rotation (of its Euler channels)
as a rotation vector, radians."""


def gimbal_joints(motion: Motion, channels: Sequence[str] | None = None) -> list[str]:
    """Joints with three rotation channels (all among ``channels``, default all) whose
    Euler angles come within :data:`GIMBAL_MARGIN` of their singularity in some frame."""
    sk = motion.skeleton
    if sk is None:
        return []
    have = set(motion.channels if channels is None else channels)
    col = {c: i for i, c in enumerate(motion.channels)}
    out = []
    for j, (name, order) in enumerate(zip(sk.names, sk.rotation_orders, strict=True)):
        chans = [f"{name}.r{a.lower()}" for a in order]
        if j == 0 or len(order) != 3 or not all(c in have and c in col for c in chans):
            continue
        mid = motion.values[:, col[chans[1]]]
        off = np.abs(np.sin(mid)) if order[0].lower() == order[2].lower() else np.abs(np.cos(mid))
        if np.any(off < np.sin(GIMBAL_MARGIN)):
            out.append(name)
    return out


def rotation_vector_joints(channels: Sequence[str]) -> list[str]:
    """Joints a vocabulary's ``channels`` see as rotation vectors."""
    return [c[: -len(".vx")] for c in channels if c.endswith(".vx")]


def up_axis(motion: Motion, max_frames: int = 200) -> str:
    """The world's up axis, ``"x"``, ``"y"`` or ``"z"``, as the performer's body shows it.

    A person is taller than wide most of the time: the axis along which the joints spread
    most (median over frames of the extent of the forward-kinematics positions) is up. CMU
    ASF/AMC and most BVH files are y-up; captured motion (``core.capture``) is z-up.

    Args:
        motion: a motion with a skeleton; motions without one are taken as y-up.
        max_frames: at most this many evenly spaced frames are looked at.

    Returns:
        The axis letter.
    """
    sk = motion.skeleton
    if sk is None or sk.n_joints < 2 or motion.n_frames == 0:
        return "y"
    frames = np.unique(np.linspace(0, motion.n_frames - 1, min(max_frames, motion.n_frames)
                                   ).astype(np.int64))
    pos = sk.forward_kinematics(motion.values[frames], motion.channels)  # (F, J, 3)
    extent = np.nanmedian(np.nanmax(pos, axis=1) - np.nanmin(pos, axis=1), axis=0)
    if not np.all(np.isfinite(extent)):
        return "y"
    return "xyz"[int(np.argmax(extent))]


def _root_tilt(motion: Motion, up: str | None = None) -> npt.NDArray[np.float64] | None:
    """(T, 2) root pitch and roll with the heading (turn about world ``up``) removed, radians.

    ``up`` defaults to :func:`up_axis` of the motion.
    """
    sk = motion.skeleton
    if sk is None or not sk.rotation_orders[0]:
        return None
    rot, _ = sk.local_transforms(motion.values, motion.channels, joints=[0])
    r = Rotation.from_matrix(rot[:, 0])
    # Intrinsic, e.g. Y-X-Z for y-up: heading about the up axis first, then pitch and roll.
    ypr = r.as_euler(TILT_ORDERS[up or up_axis(motion)])
    ret: npt.NDArray[np.float64] | None = ypr[:, 1:]
    return ret


def _repair_nans(values: npt.NDArray[np.float64], channels: Sequence[str]
                 ) -> npt.NDArray[np.float64]:
    bad = ~np.isfinite(values)
    if not bad.any():
        return values
    full = [channels[int(c)] for c in np.flatnonzero(bad.all(axis=0))]
    if full:
        raise DataError(f"channels {full[:5]} hold no numbers at all (all NaN); leave them "
                        "out with the channel selection.")
    out = values.copy()
    t = np.arange(len(values))
    for c in np.flatnonzero(bad.any(axis=0)):
        ok = ~bad[:, c]
        out[~ok, c] = np.interp(t[~ok], t[ok], values[ok, c])
    cols = [channels[int(c)] for c in np.flatnonzero(bad.any(axis=0))]
    warnings.warn(f"{int(bad.sum())} NaN or infinite values in channels {cols[:5]} were "
                  "interpolated linearly.", stacklevel=3)
    return out


def repair_nans(motion: Motion) -> Motion:
    """The motion with NaN or infinite values interpolated over time (with a warning)."""
    fixed = _repair_nans(motion.values, motion.channels)
    if fixed is motion.values:
        return motion
    return Motion(fixed, motion.channels, motion.fps, motion.skeleton)


def _free_joint(motion: Motion) -> str | None:
    """Without a skeleton, the one joint with translation channels is taken as the root:
    its rotations hold the heading, which changes with where the performer faces and would
    outweigh every joint angle (a CSV of recombined clips scored 0.59 with it, 0.93
    without)."""
    joints = {c.rsplit(".", 1)[0] for c in motion.channels if is_translation(c)}
    return joints.pop() if len(joints) == 1 else None


def selected_channels(motion: Motion, channels: Sequence[str] | None = None
                      ) -> tuple[list[str], bool]:
    """The channels of ``motion`` that :func:`vocabulary_features` sees (of ``channels``,
    names or patterns; None: its default), and whether it sees the root's tilt too."""
    root = motion.skeleton.names[0] if motion.skeleton is not None else _free_joint(motion)
    if channels is None:
        return [c for c in motion.channels if not is_translation(c)
                and (root is None or not c.startswith(root + "."))], True
    names: list[str] = []
    for pat in channels:
        hits = [c for c in motion.channels if fnmatch.fnmatchcase(c, pat)]
        if not hits and pat not in ("root.pitch", "root.roll"):
            raise DataError(f"channel {pat!r} matches nothing. Available: "
                            f"{list(motion.channels)}")
        names.extend(h for h in hits if h not in names)
    return names, any(p in ("root.pitch", "root.roll") for p in channels)


def vocabulary_features(motion: Motion, channels: Sequence[str] | None = None, *,
                        up: str | None = None,
                        rotation_vectors: Sequence[str] | None = None) -> Motion:
    """The motion as the vocabulary sees it.

    Args:
        motion: any motion; angles radians, translations metres.
        channels: channel names or shell patterns (``"l*.r?"``); by default every angle
            channel but the root's, plus ``root.pitch`` and ``root.roll`` (root orientation
            without heading), so where the person walks and faces does not matter.
        up: the world's up axis (``"x"``, ``"y"``, ``"z"``) the heading turns about; None
            to find it with :func:`up_axis`.
        rotation_vectors: joints whose three Euler channels are replaced by
            ``<joint>.vx/vy/vz``, their rotation as a rotation vector; None for those near
            gimbal lock (:func:`gimbal_joints`). A motion compared with a vocabulary
            passes the vocabulary's (:func:`rotation_vector_joints`).

    Returns:
        A motion over the chosen channels (no skeleton), NaNs interpolated with a warning.
    """
    names, want_tilt = selected_channels(motion, channels)
    tilt = _root_tilt(motion, up) if want_tilt else None
    if not names and tilt is None:
        raise DataError("no channels selected for the vocabulary.")
    values = motion.select(names).values if names else np.zeros((motion.n_frames, 0))
    out_names = list(names)
    if tilt is not None:
        values = np.concatenate([values, tilt], axis=1)
        out_names += ["root.pitch", "root.roll"]
    values = np.array(_repair_nans(np.asarray(values, dtype=np.float64), out_names))
    joints = gimbal_joints(motion, names) if rotation_vectors is None else rotation_vectors
    if joints:
        values, out_names = _as_rotation_vectors(motion, values, out_names, joints)
    rot = [i for i, c in enumerate(out_names)
           if not is_translation(c) and c.rsplit(".", 1)[-1] not in ROTATION_VECTOR_DOFS]
    values[:, rot] = continuous_angles(values[:, rot])
    return Motion(values, tuple(out_names), motion.fps)


def _as_rotation_vectors(motion: Motion, values: npt.NDArray[np.float64],
                         names: list[str], joints: Sequence[str]
                         ) -> tuple[npt.NDArray[np.float64], list[str]]:
    """``values`` (T, D) over ``names`` with each joint's Euler channels replaced, where
    its first one stood, by its rotation vector."""
    sk = motion.skeleton
    if sk is None:
        raise DataError("rotation-vector channels need a skeleton; this motion has none.")
    columns = list(values.T)
    out_names = list(names)
    for joint in joints:
        order = sk.rotation_orders[sk.index(joint)]
        chans = [f"{joint}.r{a.lower()}" for a in order]
        missing = [c for c in chans if c not in out_names]
        if len(order) != 3 or missing:
            raise DataError(f"joint {joint!r} is seen as a rotation vector, which needs its "
                            f"three rotation channels; {missing or 'it has fewer'} missing.")
        idx = [out_names.index(c) for c in chans]
        vec = Rotation.from_euler(order, np.stack([columns[i] for i in idx], axis=1)
                                  ).as_rotvec()
        at = min(idx)
        for i in sorted(idx, reverse=True):
            del columns[i], out_names[i]
        columns[at:at] = list(vec.T)
        out_names[at:at] = [f"{joint}.{d}" for d in ROTATION_VECTOR_DOFS]
    return np.stack(columns, axis=1), out_names


def distal_extents(skeleton: Skeleton) -> npt.NDArray[np.float64]:
    """(J,) float64 length in [m] of the body beyond each joint: the summed bone lengths
    (offsets) of its descendants, end sites included."""
    length = np.linalg.norm(skeleton.offsets, axis=1)  # (J,) bone into each joint
    below = length.copy()
    for j in range(len(skeleton.names) - 1, 0, -1):  # parents come first
        if skeleton.parents[j] >= 0:
            below[skeleton.parents[j]] += below[j]
    ret: npt.NDArray[np.float64] = below - length
    return ret


def extent_weights(skeleton: Skeleton | None, channels: Sequence[str], share: float
                   ) -> npt.NDArray[np.float64]:
    """(D,) float64 weight of each channel: its joint's distal extent over ``share`` times
    the channels' median extent, capped at 1.

    A turn of a joint moves the body beyond it; a toe, a finger or the head carries little
    of the posture but much of a capture's glitches (CMU 86_01's right toe drifts by 80
    degrees halfway through the trial, and the walks before and after it looked like two
    behaviours). Channels of joints the skeleton does not name (a BVH rig's ``root.pitch``;
    an ASF root is called root, and its tilt turns the whole body), every channel without
    a skeleton, and every channel with ``share`` 0 weigh 1.

    Args:
        skeleton: the motion's joint tree, or None.
        channels: the D feature channels, ``<joint>.<dof>``.
        share: extents below this share of the median are weighed down in proportion.
    """
    out = np.ones(len(channels))
    if skeleton is None or share <= 0 or not len(channels):
        return out
    ext = dict(zip(skeleton.names, distal_extents(skeleton), strict=True))
    d = np.array([ext.get(c.rsplit(".", 1)[0], np.nan) for c in channels])
    if np.all(np.isnan(d)):
        return out
    ref = share * float(np.nanmedian(d))
    if ref <= 0:
        return out
    return np.where(np.isnan(d), 1.0, np.minimum(d, ref) / ref)


def find_limbs(source: Motion | Skeleton, min_reach: float = 0.15) -> list[list[int]]:
    """Limbs of a skeleton (or of a motion's): the subtrees hanging off its major branch
    points.

    A branch point is major when at least two of its child subtrees reach further than
    ``min_reach`` times the skeleton's height; a limb is a child subtree of a major branch
    point that holds no major branch point itself (legs, arms, head of a humanoid).

    Returns:
        Per limb, the joint indices of its subtree, the limb root first.
    """
    sk = source if isinstance(source, Skeleton) else source.skeleton
    if sk is None:
        raise DataError("limbs need a skeleton.")
    rest = sk.rest_positions()
    height = float(np.max(rest.max(axis=0) - rest.min(axis=0))) or 1.0
    n = sk.n_joints
    kids = [sk.children(j) for j in range(n)]
    subtree: list[list[int]] = [[] for _ in range(n)]
    for j in reversed(range(n)):
        subtree[j] = [j] + [x for k in kids[j] for x in subtree[k]]
    reach = [float(np.max(np.linalg.norm(rest[s] - rest[j], axis=1))) if len(s) > 1 else 0.0
             for j, s in enumerate(subtree)]
    major = [sum(reach[k] + np.linalg.norm(rest[k] - rest[j]) > min_reach * height
                 for k in kids[j]) >= 2 for j in range(n)]
    limbs = []
    for j in range(n):
        p = sk.parents[j]
        if p >= 0 and major[p] and not any(major[x] for x in subtree[j]) and len(subtree[j]) > 1:
            limbs.append(subtree[j])
    return limbs


FK_BLOCK = 2048
"""Frames whose joint transforms are held at once (about 12 MB for 31 joints): a motion's
limb centroids are found block by block (:func:`block_centroids`), on an executor a task
each."""


def body_frame_positions(motion: Motion) -> npt.NDArray[np.float64]:
    """(T, J, 3) joint positions in the root's frame (metres), so turning and travel vanish."""
    if motion.skeleton is None:
        raise DataError("joint positions need a skeleton; this motion has none.")
    out = np.empty((motion.n_frames, motion.skeleton.n_joints, 3))
    # In blocks of frames: the world rotations of every joint, (T, J, 3, 3), took 1 GB an
    # hour of 120 fps motion; frames do not depend on one another.
    for a in range(0, motion.n_frames, FK_BLOCK):
        pos, rot = motion.skeleton.forward_kinematics(motion.values[a:a + FK_BLOCK],
                                                      motion.channels,
                                                      return_rotations=True)
        rel = pos - pos[:, :1]
        out[a:a + FK_BLOCK] = np.einsum("tba,tjb->tja", rot[:, 0], rel)
    return out


def limb_centroids(motion: Motion, limbs: list[list[int]] | None = None
                   ) -> npt.NDArray[np.float64]:
    """(T, L, 3) centroid of each limb's joints relative to the limb's root, body frame, m;
    in blocks of :data:`FK_BLOCK` frames, each as :func:`block_centroids` finds it."""
    limbs = find_limbs(motion) if limbs is None else limbs
    if not limbs:
        raise DataError("the skeleton has no limbs to segment by; use method='zfunction'.")
    if motion.n_frames == 0:
        return np.zeros((0, len(limbs), 3))
    return np.concatenate([block_centroids(motion.frames(a, b), limbs)
                           for a, b in blocks(motion.n_frames, FK_BLOCK)], axis=0)


def block_centroids(motion: Motion, limbs: list[list[int]]) -> npt.NDArray[np.float64]:
    """(T, L, 3) limb centroids (:func:`limb_centroids`) of a block of frames (a task)."""
    p = body_frame_positions(motion)  # (T, J, 3)
    return np.stack([p[:, lb].mean(axis=1) - p[:, lb[0]] for lb in limbs], axis=1)
