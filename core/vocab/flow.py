"""A primitive's flow field: the next posture from the current one.

Sampled trajectories give (posture, displacement) pairs; the flow at any posture is the
distance-weighted mean displacement of its nearest samples (a KD-tree lookup). Each sample
also carries its phase (0 at the start of the trajectory, 1 at its end), so a posture that
a primitive passes twice (out and back) is told apart by where in the movement it is.

.. math:: f(x, \\tau) = \\frac{\\sum_{i \\in N_k} w_i v_i}{\\sum w_i}, \\quad
          w_i = 1 / (\\lVert (Px, c\\tau) - (Px_i, c\\tau_i) \\rVert + \\epsilon)

with :math:`P` the projection onto the vocabulary's principal axes. A step of synthesis
(:meth:`FlowField.step`) adds a pull towards the neighbours' mean posture,

.. math:: x_{t+1} = x_t + f(x_t, \\tau_t)
          + \\beta \\, \\mathrm{clip}\\Big(\\frac{\\sum w_i x_i}{\\sum w_i} - x_t\\Big),

clipped to ``PULL_CAP`` typical steps, so integration error does not accumulate off the
sampled trajectories (``beta = 0`` is the published flow).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from core.errors import DataError

__all__ = ["FlowField", "FlowSet", "Projection", "PULL_CAP"]

PULL_CAP = 2.0
"""A step's pull moves a posture at most this many typical steps: a behaviour switching to
a primitive whose samples start elsewhere glides over instead of jumping."""


def _weights(dist: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(Q, k) inverse-distance weights of neighbours at ``dist`` (Q, k), rows summing to 1."""
    w = 1.0 / (dist + 1e-9)
    ret: npt.NDArray[np.float64] = w / w.sum(axis=1, keepdims=True)
    return ret


def _advance(x: npt.NDArray[np.float64], w: npt.NDArray[np.float64],
             idx: npt.NDArray[np.int64], field: FlowField | FlowSet, pull: float,
             limit: npt.NDArray[np.float64] | float | None
             ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Postures ``x`` (Q, d) one step on, by their neighbours ``idx`` (Q, k) of ``field``
    weighted ``w``: the mean displacement plus ``pull`` of the way to the mean posture,
    each row's pull at most ``limit`` long ((Q,) or one for all; None: no limit); and the
    phase steps (Q,)."""
    nxt = x + np.einsum("qk,qkd->qd", w, field.steps[idx])
    if pull:
        v = pull * (np.einsum("qk,qkd->qd", w, field.postures[idx]) - x)
        if limit is not None:
            norm = np.linalg.norm(v, axis=1)
            v *= np.minimum(1.0, limit / np.maximum(norm, 1e-12))[:, None]
        nxt += v
    return nxt, np.sum(w * field.phase_steps[idx], axis=1)


@dataclass(frozen=True, eq=False)
class Projection:
    """Principal axes of postures, for fast neighbour lookups."""

    mean: npt.NDArray[np.float64]
    """(d,) mean posture, radians."""
    components: npt.NDArray[np.float64]
    """(q, d) orthonormal principal directions."""

    @classmethod
    def from_postures(cls, postures: npt.ArrayLike, n_components: int) -> Projection:
        x = np.asarray(postures, dtype=np.float64)
        mean = x.mean(axis=0)
        _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
        return cls(mean, vt[: min(n_components, vt.shape[0])])

    def __call__(self, x: npt.ArrayLike) -> npt.NDArray[np.float64]:
        return (np.asarray(x, dtype=np.float64) - self.mean) @ self.components.T


@dataclass(frozen=True, eq=False)
class FlowField:
    """Flow samples of one primitive and the tree to find them."""

    postures: npt.NDArray[np.float64]
    """(M, d) sample postures, radians."""
    phases: npt.NDArray[np.float64]
    """(M,) phase of each sample in [0, 1]."""
    steps: npt.NDArray[np.float64]
    """(M, d) displacement to the next posture, radians per frame."""
    phase_steps: npt.NDArray[np.float64]
    """(M,) phase advance per frame."""
    trajectory: npt.NDArray[np.int64]
    """(M,) which sampled trajectory each sample comes from."""
    index_in_trajectory: npt.NDArray[np.int64]
    """(M,) frame of the sample within its trajectory."""
    lengths: npt.NDArray[np.int64]
    """(R,) frames of each sampled trajectory."""
    starts: npt.NDArray[np.int64]
    """(R,) index of each trajectory's first sample."""
    projection: Projection
    phase_weight: float
    """Scale of phase against projected posture in the lookup, radians."""
    n_neighbors: int
    tree: cKDTree

    @classmethod
    def from_trajectories(cls, trajectories: npt.ArrayLike, projection: Projection, *,
                          n_neighbors: int = 8, phase_weight: float | None = None
                          ) -> FlowField:
        """Args: trajectories (R, L, d), radians, one frame apart."""
        traj = np.asarray(trajectories, dtype=np.float64)
        if traj.ndim != 3 or traj.shape[1] < 2:
            raise DataError(f"flow fields need (R, L >= 2, d) trajectories; got {traj.shape}.")
        r, length, d = traj.shape
        post = traj.reshape(-1, d)
        steps = np.concatenate([np.diff(traj, axis=1), np.diff(traj, axis=1)[:, -1:]],
                               axis=1).reshape(-1, d)
        phase = np.tile(np.linspace(0.0, 1.0, length), r)
        # The clock runs on at the last sample too: a posture whose nearest samples are
        # last frames would otherwise never reach the end of the movement.
        dphase = np.full(r * length, 1.0 / (length - 1))
        proj = projection(post)
        if phase_weight is None:
            # Phase counts as much as the spread of postures along the movement.
            phase_weight = float(np.linalg.norm(proj.std(axis=0))) or 1.0
        keys = np.concatenate([proj, phase_weight * phase[:, None]], axis=1)
        return cls(post, phase, steps, dphase, np.repeat(np.arange(r), length),
                   np.tile(np.arange(length), r), np.full(r, length, dtype=np.int64),
                   np.arange(r, dtype=np.int64) * length, projection, float(phase_weight),
                   int(n_neighbors), cKDTree(keys))

    def _keys(self, x: npt.NDArray[np.float64], phase: npt.NDArray[np.float64]
              ) -> npt.NDArray[np.float64]:
        return np.concatenate([self.projection(x), self.phase_weight * phase[:, None]], axis=1)

    def neighbours(self, x: npt.ArrayLike, phase: npt.ArrayLike | None = None
                   ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
        """Weights (Q, k) summing to 1 and sample indices (Q, k) of the nearest samples.

        Without ``phase`` the lookup is by posture alone.
        """
        xq = np.atleast_2d(np.asarray(x, dtype=np.float64))
        k = min(self.n_neighbors, len(self.postures))
        if phase is None:
            keys = self.projection(xq)
            tree = self._posture_tree()
        else:
            keys = self._keys(xq, np.atleast_1d(np.asarray(phase, dtype=np.float64)))
            tree = self.tree
        # Large batches (classification) take approximate neighbours: within 1.5x of the
        # true distance, several times faster in 10 dimensions.
        batch = len(keys) > 256
        dist, idx = tree.query(keys, k=k, workers=-1 if batch else 1, eps=0.5 if batch else 0)
        dist = dist.reshape(len(xq), k)
        idx = idx.reshape(len(xq), k)
        return _weights(dist), idx

    def _posture_tree(self) -> cKDTree:
        tree = self.__dict__.get("_ptree")
        if tree is None:
            tree = cKDTree(self.projection(self.postures))
            object.__setattr__(self, "_ptree", tree)
        return tree

    def phase_of(self, x: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(Q,) phase of the samples nearest each posture."""
        w, idx = self.neighbours(x)
        ret: npt.NDArray[np.float64] = np.sum(w * self.phases[idx], axis=1)
        return ret

    def __call__(self, x: npt.ArrayLike, phase: npt.ArrayLike
                 ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Flow at postures (Q, d) and phases (Q,): displacements (Q, d), phase steps (Q,)."""
        w, idx = self.neighbours(x, phase)
        return (np.einsum("qk,qkd->qd", w, self.steps[idx]),
                np.sum(w * self.phase_steps[idx], axis=1))

    def step(self, x: npt.ArrayLike, phase: npt.ArrayLike, pull: float = 0.0,
             cap: float | None = PULL_CAP
             ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """One integration step from postures (Q, d) at phases (Q,): the next postures and
        the phase steps (Q,).

        The flow's displacement, plus ``pull`` (in [0, 1]) of the way to the neighbours'
        mean posture: without it, integration error carries the posture off the sampled
        trajectories, where every later lookup is an extrapolation. The pull moves a
        posture at most ``cap`` typical steps (None: no limit).
        """
        xq = np.atleast_2d(np.asarray(x, dtype=np.float64))
        w, idx = self.neighbours(xq, phase)
        return _advance(xq, w, idx, self, pull, None if cap is None else
                        cap * self.typical_step())

    def typical_step(self) -> float:
        """Median length of the samples' steps, radians per frame (cached)."""
        step = self.__dict__.get("_typical_step")
        if step is None:
            step = float(np.median(np.linalg.norm(self.steps, axis=1)))
            object.__setattr__(self, "_typical_step", step)
        return step

    def projected_postures(self) -> npt.NDArray[np.float64]:
        """(M, q) sample postures on the projection's axes (cached)."""
        proj = self.__dict__.get("_proj")
        if proj is None:
            proj = self.projection(self.postures)
            object.__setattr__(self, "_proj", proj)
        return proj

    def lookahead(self, x: npt.ArrayLike, horizon: int, *, projected: bool = False,
                  neighbours: tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]] | None
                  = None) -> npt.NDArray[np.float64]:
        """(Q, horizon + 1, d) the nearest samples' own posture and next ``horizon``
        postures, weighted (with ``projected``, on the projection's q axes).

        The flow integrated along the sampled trajectories themselves: one lookup per
        posture instead of one per step, for classifying many frames at once.
        """
        w, idx = self.neighbours(x) if neighbours is None else neighbours
        traj = self.trajectory[idx]  # (Q, k)
        pos = self.index_in_trajectory[idx]
        ahead = pos[..., None] + np.arange(0, horizon + 1)  # (Q, k, H+1)
        ahead = np.minimum(ahead, (self.lengths[traj] - 1)[..., None])
        rows = self.starts[traj][..., None] + ahead
        source = self.projected_postures() if projected else self.postures
        ret: npt.NDArray[np.float64] = np.einsum("qk,qkhd->qhd", w, source[rows])
        return ret


@dataclass(frozen=True, eq=False)
class FlowSet:
    """Several flow fields on one projection, stepped together: one posture per field,
    one tree lookup for all (a Kalman filter per primitive, run side by side).

    The fields' lookup keys share one tree, each field's set apart along an extra axis
    by more than any distance within a field, so a posture only finds its own field's
    samples.
    """

    flows: tuple[FlowField, ...]
    tree: cKDTree
    offsets: npt.NDArray[np.int64]
    """(F + 1,) first sample of each field in the stacked arrays."""
    steps: npt.NDArray[np.float64]
    """(M, d) every field's displacements, stacked, radians per frame."""
    postures: npt.NDArray[np.float64]
    """(M, d) every field's sample postures, stacked, radians."""
    phase_steps: npt.NDArray[np.float64]
    """(M,) every field's phase steps, stacked."""
    separation: float

    @classmethod
    def from_flows(cls, flows: tuple[FlowField, ...] | list[FlowField]) -> FlowSet:
        flows = tuple(flows)
        if not flows:
            raise DataError("a flow set needs at least one flow field.")
        keys = [f.tree.data for f in flows]
        span = max(float(np.ptp(k, axis=0).max()) for k in keys)
        sep = 10.0 * (span + 1.0)
        stacked = np.concatenate([np.concatenate([k, np.full((len(k), 1), sep * i)], axis=1)
                                  for i, k in enumerate(keys)])
        return cls(flows, cKDTree(stacked),
                   np.r_[0, np.cumsum([len(f.postures) for f in flows])].astype(np.int64),
                   np.concatenate([f.steps for f in flows]),
                   np.concatenate([f.postures for f in flows]),
                   np.concatenate([f.phase_steps for f in flows]), sep)

    def step(self, x: npt.ArrayLike, phase: npt.ArrayLike, pull: float = 0.0,
             eps: float = 0.0, cap: float | None = PULL_CAP
             ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """:meth:`FlowField.step` of field ``i`` at posture ``x[i]`` (F, d) and phase
        ``phase[i]`` (F,), for every field at once; ``eps`` lets the lookup return
        neighbours within ``1 + eps`` of the nearest (faster far from the samples)."""
        xq = np.asarray(x, dtype=np.float64)
        ph = np.asarray(phase, dtype=np.float64)
        proj = self.flows[0].projection(xq)
        weights = np.array([f.phase_weight for f in self.flows])
        keys = np.concatenate([proj, (weights * ph)[:, None],
                               self.separation * np.arange(len(self.flows))[:, None]], axis=1)
        k = min(f.n_neighbors for f in self.flows)
        dist, idx = self.tree.query(keys, k=k, eps=eps)
        dist = dist.reshape(len(xq), k)
        idx = idx.reshape(len(xq), k)
        limit = None if cap is None else cap * np.array([f.typical_step() for f in self.flows])
        return _advance(xq, _weights(dist), idx, self, pull, limit)
