"""Reapplication: the common model fitted to every frame, as joint angles of a skeleton.

Each joint's world position comes from its chain (``CommonModel.positions``), low-pass
filtered over time (:data:`SMOOTH_S`). The skeleton's
bones have their median length over the frames and point, at rest, the mean way they point
in the root's frame (the rest pose is the mean pose). A frame's rotations, parents first:

* the rest pose is expressed in a torso frame: z along the spine (root to neck), x from one
  hip to the other (the elbows' when there are no hips), y = z x x;
* a joint with one child (children at no offset, the arms' ball joints at the neck, do not
  count): the parent's rotation, then the smallest rotation that turns the
  child's rest direction onto the observed one (a bone has no twist to observe);
* a joint with several children (the root with the spine and both hips, the neck with
  the head and the arms): the rotation that best maps the rest offsets onto the observed
  ones (Kabsch). The root is the pelvis: its hips are a rigid offset from it, not joints
  at no offset from it (two joints at one point, one of them where no body joint is).

"Observed" is measured from where the skeleton has put the joint so far (forward kinematics
of the rotations above it), not from the joint's own observed position: the bones are rigid
while the observed distances between joints vary from frame to frame, and aiming each bone
at its child's observed position from the skeleton's joint keeps those length errors from
adding up down a chain (on the synthetic 86_01 session, 8 cameras: 31 mm mean error of the
fitted joints against 34 mm aiming from the observed joints, the chain positions at 29 mm).

Local rotations are written as intrinsic ZYX Euler angles (BVH's usual order); the root
also has its translation. The result is a :class:`~core.motion.Motion` in the session's
world frame, metres, ready for :func:`core.io.save_motion`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from core.capture.align import AlignedChains
from core.capture.errors import CaptureError
from core.capture.kinematic import unit as _unit
from core.capture.model import CommonModel
from core.motion import Motion, continuous_angles
from core.skeleton import Skeleton

__all__ = ["SMOOTH_S", "reapply", "torso_frames"]

_EPS = 1e-9
MIN_BONE = 0.01
"""Bones shorter than this [m] are none: the joint sits on its parent. A few tenths of a
millimetre between a chain's base and its parent, aimed at, would set the parent's twist
at random (its rotation is fitted to all its children's offsets)."""


SMOOTH_S = 0.05
"""Width in [s] of the Gaussian that low-pass filters the joint positions over time before
the angles are fitted (about 2.6 Hz at half power). Every frame is carved and fitted on its
own, so its errors are independent from frame to frame after a few frames (their
autocorrelation falls to 0.2-0.3 within 3 frames at 30 fps), and a joint's angle from
two noisy positions 8 cm apart (an ankle to the foot's end) swings by tenths of a radian.
On the whole of 86_01 captured at 128^3 and 192^3 (``bench/capture_vocab.py``) the mean
joint error without end sites is smallest at this width: 32.8 -> 30.4 mm and 31.0 -> 29.9
mm (0.033 s: 30.8 / 29.8, 0.1 s: 32.0 / 33.0, where fast punches start to be cut)."""
MIN_WIDTH = 0.05
"""Two joints closer than this [m] across the spine (median over frames) cannot give the
root's lateral axis; the next pair is tried."""


def _swing(v: npt.NDArray[np.float64], u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(T, 3, 3) smallest rotations taking unit vectors v (T, 3) onto u (T, 3)."""
    axis = np.cross(v, u)
    s = np.linalg.norm(axis, axis=1)
    c = np.einsum("ti,ti->t", v, u)
    # Opposite vectors: any axis perpendicular to v.
    alt = np.cross(v, np.where(np.abs(v[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    axis = np.where((s < 1e-8)[:, None], _unit(alt), axis / np.maximum(s, _EPS)[:, None])
    angle = np.arctan2(s, c)
    out: npt.NDArray[np.float64] = Rotation.from_rotvec(axis * angle[:, None]).as_matrix()
    return out


def _kabsch(rest: npt.NDArray[np.float64], seen: npt.NDArray[np.float64]
            ) -> npt.NDArray[np.float64]:
    """(T, 3, 3) rotations R minimising sum_k |R rest_k - seen_tk|^2; rest (K, 3), seen
    (T, K, 3)."""
    h = np.einsum("ki,tkj->tij", rest, seen)  # (T, 3, 3)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", u, vt)))
    fix = np.broadcast_to(np.eye(3), h.shape).copy()
    fix[:, 2, 2] = d
    out: npt.NDArray[np.float64] = np.einsum("tji,tjk,tlk->til", vt, fix, u)
    return out


def torso_frames(model: CommonModel, positions: npt.NDArray[np.float64]
                 ) -> npt.NDArray[np.float64]:
    """(T, 3, 3) ``R_world_root``: columns lateral, forward, up, from (T, J, 3) positions."""
    names = model.names
    # Root to the neck's base, the torso's rigid part (the neck's top moves with the arms).
    top = names.index("neck_base") if "neck_base" in names else names.index("neck")
    up = _unit(positions[:, top] - positions[:, 0])
    side = None
    # The hips first: a rigid pelvis width apart, where the elbows swing with the arms (a
    # punch would turn the root, and every angle below it, with the elbow).
    for a, b in (("leg1_hip", "leg2_hip"), ("arm1_1", "arm2_1"), ("leg1_1", "leg2_1"),
                 ("arm1_end", "arm2_end"), ("leg1_end", "leg2_end"), ("arm1_1", "leg1_1"),
                 ("arm2_1", "leg2_1")):
        if a in names and b in names:
            side = positions[:, names.index(a)] - positions[:, names.index(b)]
            across = side - np.einsum("ti,ti->t", side, up)[:, None] * up
            if np.median(np.linalg.norm(across, axis=1)) >= MIN_WIDTH:
                break
    if side is None:
        raise CaptureError("the root's orientation needs two arms or two legs in the model; "
                           f"it has joints {list(names)}.")
    x = side - np.einsum("ti,ti->t", side, up)[:, None] * up
    bad = np.linalg.norm(x, axis=1) < 1e-6
    x[bad] = np.cross(up[bad], [0.0, 0.0, 1.0]) + 1e-6
    x = _unit(x)
    y = np.cross(up, x)
    return np.stack([x, y, up], axis=2)


def reapply(model: CommonModel, aligned: AlignedChains, fps: float, *, snap: float = 0.05,
            smooth_s: float = SMOOTH_S, positions: npt.ArrayLike | None = None
            ) -> tuple[Motion, npt.NDArray[np.float64]]:
    """The common model fitted to every frame.

    Args:
        model: the common model.
        aligned: the aligned chains of the frames (invalid frames already interpolated).
        fps: frame rate in [Hz].
        snap: see :meth:`CommonModel.positions`.
        smooth_s: the joint positions are low-pass filtered over time first, a Gaussian
            of this width in [s] (0 for none); see :data:`SMOOTH_S`.

    Returns:
        The motion (root translation in metres, rotations in radians, skeleton with the
        model's joints) and the (T, J, 3) joint positions it was fitted to, world frame,
        metres.
    """
    pos = model.positions(aligned, snap) if positions is None else \
        np.array(positions, dtype=np.float64)  # (T, J, 3)
    if not np.all(np.isfinite(pos)):
        raise CaptureError("some joints have no valid frame to take their position from.")
    if smooth_s < 0:
        raise CaptureError(f"the smoothing width (smooth_s, --smooth) must be >= 0 seconds; got "
                           f"{smooth_s!r}.")
    if smooth_s > 0 and len(pos) > 1:
        pos = gaussian_filter1d(pos, smooth_s * fps, axis=0, mode="nearest")
    n_t, n_j = pos.shape[:2]
    parents = model.parents
    children = [[k for k, p in enumerate(parents) if p == j] for j in range(n_j)]
    r_root = torso_frames(model, pos)  # (T, 3, 3)
    offsets = np.zeros((n_j, 3))
    for j in range(1, n_j):
        bone = pos[:, j] - pos[:, parents[j]]  # (T, 3)
        length = float(np.median(np.linalg.norm(bone, axis=1)))
        if length < MIN_BONE:
            continue  # the joint sits on its parent (a chain's base): no bone to aim
        local = np.einsum("tji,tj->ti", r_root, bone)  # in the root's frame
        offsets[j] = length * _unit(local.mean(axis=0))
    world = np.empty((n_t, n_j, 3, 3))
    fk = np.empty_like(pos)  # where the skeleton puts each joint (forward kinematics)
    for j in range(n_j):
        base = r_root if j == 0 else world[:, parents[j]]
        fk[:, j] = pos[:, 0] if j == 0 else fk[:, parents[j]] + np.einsum(
            "tij,j->ti", base, offsets[j])
        kids = [c for c in children[j] if np.linalg.norm(offsets[c]) > 0]
        if not kids:
            world[:, j] = base
        elif len(kids) == 1:
            c = kids[0]
            v = _unit(np.einsum("tij,j->ti", base, offsets[c]))
            u = _unit(pos[:, c] - fk[:, j])
            world[:, j] = np.einsum("tij,tjk->tik", _swing(v, u), base)
        else:
            seen = np.stack([pos[:, c] - fk[:, j] for c in kids], axis=1)
            world[:, j] = _kabsch(offsets[kids], seen)
    channels: list[tuple[str, ...]] = []
    orders: list[str] = []
    columns: list[npt.NDArray[np.float64]] = []
    for j in range(n_j):
        if j == 0:
            local = world[:, 0]
            columns.extend(pos[:, 0].T)
            chans: tuple[str, ...] = ("tx", "ty", "tz")
        elif not children[j]:
            channels.append(())
            orders.append("")
            continue
        else:
            local = np.einsum("tji,tjk->tik", world[:, parents[j]], world[:, j])
            chans = ()
        angles = Rotation.from_matrix(local).as_euler("ZYX")  # (T, 3)
        # The root's heading turns round (unwrapped); joints stay near their rest.
        columns.extend((np.unwrap(angles, axis=0) if j == 0 else continuous_angles(angles)).T)
        channels.append(chans + ("rz", "ry", "rx"))
        orders.append("ZYX")
    skeleton = Skeleton(model.names, model.parents, offsets, tuple(channels), tuple(orders))
    motion = Motion(np.stack(columns, axis=1), skeleton.channel_names(), fps, skeleton)
    return motion, pos
