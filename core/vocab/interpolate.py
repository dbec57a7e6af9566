"""New motions inside a primitive: RBF interpolation over its exemplars, ellipsoid sampling.

The exemplars of a primitive sit at their embedding coordinates; scattered-data
interpolation (radial basis functions with a linear term, as in Rose, Cohen and
Bodenheimer's verbs and adverbs) maps any point of the group's region to a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.interpolate import RBFInterpolator

from core.errors import DataError

__all__ = ["PrimitiveInterpolator", "sample_ellipsoid"]


def sample_ellipsoid(centre: npt.NDArray[np.float64], axes: npt.NDArray[np.float64],
                     n: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
    """(n, r) points uniform inside the ellipsoid ``centre + axes.T @ u``, ``|u| <= 1``.

    Args:
        centre: (r,) centre.
        axes: (r, r) rows are the semi-axes.
    """
    r = len(centre)
    u = rng.standard_normal((n, r))
    u /= np.linalg.norm(u, axis=1, keepdims=True) + 1e-12
    u *= rng.random((n, 1)) ** (1.0 / r)
    return centre + u @ axes


@dataclass(frozen=True, eq=False)
class PrimitiveInterpolator:
    """Trajectories of one primitive as a function of a point in its local coordinates.

    Local coordinates are the principal axes of the group's embedded points (at most
    ``max_dims`` of them, and fewer than the group has members so the linear term is
    determined).
    """

    mean: npt.NDArray[np.float64]
    """(k,) centre of the group in the embedding."""
    basis: npt.NDArray[np.float64]
    """(r, k) principal directions of the group in the embedding."""
    axes: npt.NDArray[np.float64]
    """(r, r) semi-axes of the ellipsoid holding every member, local coordinates."""
    local: npt.NDArray[np.float64]
    """(m, r) members in local coordinates."""
    exemplars: npt.NDArray[np.float64]
    """(m, n, d) the members' time-normalised trajectories, radians."""
    rbf: RBFInterpolator | None

    @classmethod
    def from_exemplars(cls, embedding: npt.ArrayLike, exemplars: npt.ArrayLike,
                       max_dims: int = 3, smoothing: float = 1e-6) -> PrimitiveInterpolator:
        """Args: embedding (m, k) members' coordinates; exemplars (m, n, d)."""
        e = np.asarray(embedding, dtype=np.float64)
        y = np.asarray(exemplars, dtype=np.float64)
        m = len(e)
        if m == 0 or len(y) != m:
            raise DataError("a primitive needs at least one exemplar with coordinates.")
        mean = e.mean(axis=0)
        r = max(0, min(max_dims, m - 2, e.shape[1]))
        if r == 0:
            return cls(mean, np.zeros((0, e.shape[1])), np.zeros((0, 0)), np.zeros((m, 0)),
                       y, None)
        _, sv, vt = np.linalg.svd(e - mean, full_matrices=False)
        basis = vt[:r]
        local = (e - mean) @ basis.T  # (m, r)
        sd = sv[:r] / np.sqrt(max(m - 1, 1))
        sd = np.where(sd > 1e-12, sd, 1e-12)
        scale = float(np.sqrt(np.max(np.sum((local / sd) ** 2, axis=1)))) or 1.0
        axes = np.diag(sd * scale)
        rbf = RBFInterpolator(local, y.reshape(m, -1), kernel="thin_plate_spline",
                              degree=1, smoothing=smoothing)
        return cls(mean, basis, axes, local, y, rbf)

    @property
    def n_dims(self) -> int:
        return int(self.basis.shape[0])

    def trajectories(self, points: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(q, n, d) interpolated trajectories at (q, r) local points."""
        m, n, d = self.exemplars.shape
        if self.rbf is None:
            pts = np.asarray(points, dtype=np.float64).reshape(-1, max(self.n_dims, 1))
            return np.repeat(self.exemplars.mean(axis=0)[None], len(pts), axis=0)
        out = self.rbf(np.asarray(points, dtype=np.float64).reshape(-1, self.n_dims))
        ret: npt.NDArray[np.float64] = out.reshape(-1, n, d)
        return ret

    def sample(self, count: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """(count + m, n, d): the exemplars and ``count`` trajectories from inside the
        group's ellipsoid (dense sampling of the primitive's manifold)."""
        if self.rbf is None or count == 0:
            jitter = []
            if count and len(self.exemplars) > 1:
                w = rng.dirichlet(np.ones(len(self.exemplars)), size=count)
                jitter = [np.einsum("qm,mnd->qnd", w, self.exemplars)]
            return np.concatenate([self.exemplars, *jitter], axis=0)
        pts = sample_ellipsoid(np.zeros(self.n_dims), self.axes, count, rng)
        return np.concatenate([self.exemplars, self.trajectories(pts)], axis=0)
