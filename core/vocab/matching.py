"""Motion matching over a primitive's recorded instances, limb by limb.

A prediction from observed motion starts from the recorded frames of the primitive's
instances nearest to the current posture and velocity, and follows what was recorded
after them. The match is made per limb (the legs, the arms, the neck and head, the trunk
of :func:`core.vocab.features.find_limbs`): the body's parts move partly independently, so
the nearest frame for the whole body fits each part worse than a frame found for that
part alone. Held-out 10-frame prediction on CMU 86_01 / 86_09, as a share of constant
velocity's error: whole-body matches 0.80 / 0.84, limb by limb 0.71 / 0.81 (mixed with
the recent motion, :mod:`core.vocab.correction`: 0.665 / 0.606 and 0.639 / 0.606).

Recorded frames are matched, not the flow's time-normalised samples, because the
displacement per frame of an instance is only right at its own speed (the samples,
mixed likewise: 0.666 / 0.669).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from core.errors import DataError
from core.skeleton import Skeleton
from core.vocab.features import find_limbs

__all__ = ["InstanceMatcher", "limb_channels"]


def limb_channels(channels: Sequence[str], skeleton: Skeleton | None
                  ) -> tuple[npt.NDArray[np.int64], ...]:
    """Channel indices of the trunk and of each limb of ``skeleton``
    (:func:`core.vocab.features.find_limbs`), covering every channel once.

    Channels are named ``"<joint>.<dof>"``; ``root.*`` and channels of joints the skeleton
    lacks belong to the trunk. Without a skeleton, all channels form one group.
    """
    if skeleton is None:
        return (np.arange(len(channels), dtype=np.int64),)
    group_of_joint = np.zeros(skeleton.n_joints, dtype=np.int64)  # 0: the trunk
    for g, joints in enumerate(find_limbs(skeleton), start=1):
        group_of_joint[joints] = g
    names = {n: j for j, n in enumerate(skeleton.names)}
    group = np.array([group_of_joint[names.get(c.split(".")[0], 0)] for c in channels],
                     dtype=np.int64)
    return tuple(np.flatnonzero(group == g) for g in np.unique(group))


@dataclass(frozen=True, eq=False)
class InstanceMatcher:
    """Nearest recorded frames in posture and velocity, per limb, and what followed them."""

    values: npt.NDArray[np.float64]
    """(T, d) the recorded motion, radians."""
    frames: npt.NDArray[np.int64]
    """(M,) frames that may be matched (their previous frame is recorded too)."""
    stop: npt.NDArray[np.int64]
    """(M,) last frame each match's continuation may use: the end of its run of allowed
    frames (a continuation never reads a frame the model was not given)."""
    limbs: tuple[npt.NDArray[np.int64], ...]
    """Channel indices matched together, covering every channel once."""
    velocity_scale: float
    """Frames: a velocity difference counts this many times against a posture difference."""
    n_neighbors: int
    trees: tuple[cKDTree, ...]
    """One tree per limb over (posture, velocity_scale * velocity) of :attr:`frames`."""
    ends: npt.NDArray[np.bool_] | None = None
    """(T,) the last frames of the runs of allowed frames (with :attr:`jump`)."""
    jump: npt.NDArray[np.int64] | None = None
    """(T, m) for the last frame of a run of allowed frames, the frames a continuation
    may go on from (entries of the instance recorded next, or of likely next primitives;
    their displacements are added from there on), -1 elsewhere and as padding; None: a
    continuation holds its last posture at :attr:`stop`."""
    jump_weight: npt.NDArray[np.float64] | None = None
    """(T, m) share of the continuations that go on from each :attr:`jump` at a run's
    first end (later ends go on from the first column)."""

    @classmethod
    def build(cls, values: npt.ArrayLike, candidates: npt.ArrayLike, allowed: npt.ArrayLike,
              limbs: Sequence[npt.ArrayLike], velocity_scale: float, n_neighbors: int,
              jump: npt.ArrayLike | None = None, jump_weight: npt.ArrayLike | None = None
              ) -> InstanceMatcher:
        """Args:
            values: (T, d) recorded motion, radians.
            candidates: (T,) bool, frames of the primitive's instances.
            allowed: (T,) bool, frames the model may read (candidates among them).
            limbs: channel index groups covering every channel once.
            jump: (T,) or (T, m) int64, see :attr:`jump`: at the end of a run of allowed
                frames, allowed frames whose next frames are allowed too, or -1.
            jump_weight: (T, m) float, see :attr:`jump_weight` (default: one column, 1).
        """
        v = np.asarray(values, dtype=np.float64)
        cand = np.asarray(candidates, dtype=bool)
        ok = np.asarray(allowed, dtype=bool)
        if v.ndim != 2 or cand.shape != (len(v),) or ok.shape != (len(v),):
            raise DataError(f"a matcher needs values (T, d) and masks (T,); got {v.shape}, "
                            f"{cand.shape} and {ok.shape}.")
        groups = tuple(np.asarray(g, dtype=np.int64) for g in limbs)
        if sorted(np.concatenate(groups).tolist()) != list(range(v.shape[1])):
            raise DataError(f"limbs must cover each of the {v.shape[1]} channels once.")
        frames = np.flatnonzero(cand & ok & np.r_[False, ok[:-1]])
        if not len(frames):
            raise DataError("no recorded frames to match: the primitive needs an instance "
                            "of at least two frames.")
        # End of each run of allowed frames, for every frame.
        idx = np.arange(len(v))
        last = np.where(ok & ~np.r_[ok[1:], False], idx, len(v))
        stop = np.minimum.accumulate(last[::-1])[::-1][frames]
        vel = v[frames] - v[frames - 1]
        trees = tuple(cKDTree(np.concatenate([v[frames][:, g], velocity_scale * vel[:, g]],
                                             axis=1)) for g in groups)
        jumps, weights, ends = None, None, None
        if jump is not None:
            jumps = np.asarray(jump, dtype=np.int64)
            jumps = jumps[:, None] if jumps.ndim == 1 else jumps
            weights = (np.where(jumps >= 0, 1.0, 0.0) if jump_weight is None else
                       np.asarray(jump_weight, dtype=np.float64).reshape(jumps.shape))
            ends = ok & ~np.r_[ok[1:], False]
            target = np.clip(jumps, 0, len(v) - 2)
            valid = (jumps < 0) | ((jumps < len(v) - 1) & ends[:, None] & ok[target]
                                   & ok[target + 1])
            if len(jumps) != len(v) or not valid.all() or (weights < 0).any():
                raise DataError("a matcher's jumps are (T, m) frames, -1 except at the end "
                                "of a run of allowed frames, each to an allowed frame "
                                "followed by an allowed one, with weights >= 0.")
        return cls(v, frames, stop, groups, float(velocity_scale), int(n_neighbors), trees,
                   ends, jumps, weights)

    def _steps(self, start: npt.NDArray[np.int64], first: npt.NDArray[np.int64],
               horizon: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """(k, horizon) frames each step of a continuation from ``start`` (k,) goes from
        and to: along the recording, through :attr:`jump` at the end of a run (column
        ``first`` (k,) at the first end, column 0 after), and standing still (from = to)
        at an end without one."""
        if self.jump is None or self.ends is None:
            raise DataError("this matcher has no jumps: a continuation stops at its run's "
                            "end.")
        ok_end = self.ends
        src = np.empty((len(start), horizon), dtype=np.int64)
        dst = np.empty_like(src)
        cur, col = start.copy(), first.copy()
        for h in range(horizon):
            at_end = ok_end[cur]
            j = self.jump[cur, col]
            a = np.where(at_end & (j >= 0), j, cur)
            b = np.where(at_end & (j < 0), cur, a + 1)
            src[:, h], dst[:, h] = a, b
            col = np.where(at_end, 0, col)
            cur = b
        return src, dst

    def __call__(self, posture: npt.ArrayLike, previous: npt.ArrayLike, horizon: int
                 ) -> npt.NDArray[np.float64]:
        """(horizon, d) displacements from ``posture`` (d,) that the nearest matches of
        each limb went through next (``previous``: the frame before ``posture``), weighted
        by inverse distance, radians."""
        x = np.asarray(posture, dtype=np.float64)
        vel = x - np.asarray(previous, dtype=np.float64)
        k = min(self.n_neighbors, len(self.frames))
        out = np.empty((horizon, len(x)))
        ahead = np.arange(0, horizon + 1)
        for g, tree in zip(self.limbs, self.trees, strict=True):
            dist, i = tree.query(np.concatenate([x[g], self.velocity_scale * vel[g]]), k=k)
            dist, i = np.atleast_1d(dist), np.atleast_1d(i)
            w = 1.0 / (dist + 1e-9)
            if self.jump_weight is None or (self.frames[i] + horizon <= self.stop[i]).all():
                rows = np.minimum(self.frames[i][:, None] + ahead, self.stop[i][:, None])
                seg = self.values[rows[..., None], g]  # (k, horizon + 1, c)
                disp = seg[:, 1:] - seg[:, :1]
            else:
                # A continuation that meets its run's end within the horizon branches
                # into the jumps there, by their weights.
                wj = self.jump_weight[self.stop[i]]  # (k, m)
                late = self.frames[i] + horizon <= self.stop[i]
                wj = np.where(late[:, None] | ~(wj > 0).any(axis=1, keepdims=True),
                              np.eye(1, wj.shape[1]), wj)
                wj = wj / wj.sum(axis=1, keepdims=True)
                n, c = np.nonzero(wj > 0)
                src, dst = self._steps(self.frames[i][n], c, horizon)
                disp = np.cumsum(self.values[dst[..., None], g]
                                 - self.values[src[..., None], g], axis=1)
                w = w[n] * wj[n, c]
            out[:, g] = np.einsum("k,khc->hc", w / w.sum(), disp)
        return out
