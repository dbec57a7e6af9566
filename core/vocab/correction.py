"""How far to trust a primitive's proposal against the motion just observed.

A primitive's instances say where the movement goes; the last few frames say how this
instance moves now. Per channel ``c`` and step ahead ``h`` the displacement is fitted as

.. math:: x_{t+h,c} - x_{t,c} \\approx a_{hc} D_{hc}
          + \\sum_{j<k} b_{hcj} (x_{t-j,c} - x_{t-j-1,c})

with :math:`D` the primitive's proposed displacement and :math:`k` recent frame
differences. Fitted on predictions of models that did not see those frames
(cross-fitting): a model asked about its own instance is too good, and would be trusted
too much. The weights are refitted so that the mean posture error, not the squared one,
is what is minimised: a few frames of jitter in a noisy channel should not decide the
coefficients of every frame (iteratively reweighted least squares).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from core.errors import DataError

__all__ = ["PredictionCorrection"]


def _solve(a: npt.NDArray[np.float64], y: npt.NDArray[np.float64],
           w: npt.NDArray[np.float64], ridge: float) -> npt.NDArray[np.float64]:
    """Weighted ridge per (step, channel). a (N, H, d, m), y (N, H, d), w (N,) ->
    (H, d, m)."""
    ata = np.einsum("n,nhdi,nhdj->hdij", w, a, a)
    aty = np.einsum("n,nhdi,nhd->hdi", w, a, y)
    m = a.shape[-1]
    scale = np.trace(ata, axis1=2, axis2=3)[..., None, None] / m + 1e-12
    return np.linalg.solve(ata + ridge * scale * np.eye(m), aty[..., None])[..., 0]


@dataclass(frozen=True, eq=False)
class PredictionCorrection:
    """Per channel and step ahead, the mix of a proposal and the recent motion."""

    coef: npt.NDArray[np.float64]
    """(K, H, d, 1 + K) coefficients when ``k`` = 1..K recent differences are known (row
    ``k - 1``; entries past ``1 + k`` are zero): the proposal's, then one per difference,
    newest first."""

    @property
    def history(self) -> int:
        """Recent frame differences the correction uses at most."""
        return int(self.coef.shape[0])

    @property
    def horizon(self) -> int:
        """Steps ahead with coefficients of their own."""
        return int(self.coef.shape[1])

    @classmethod
    def from_samples(cls, proposals: npt.ArrayLike, differences: npt.ArrayLike,
                     targets: npt.ArrayLike, *, ridge: float = 1e-3, iterations: int = 3
                     ) -> PredictionCorrection:
        """Args:
            proposals: (N, H, d) proposed displacements from the current posture, radians.
            differences: (N, K, d) the last K frame differences, newest first, radians.
            targets: (N, H, d) what followed: ``x_{t+h} - x_t``, radians.
        """
        d_ = np.asarray(proposals, dtype=np.float64)
        g = np.asarray(differences, dtype=np.float64)
        y = np.asarray(targets, dtype=np.float64)
        if d_.ndim != 3 or y.shape != d_.shape or g.ndim != 3 or len(g) != len(d_) \
                or g.shape[2] != d_.shape[2]:
            raise DataError(f"a prediction correction needs proposals and targets (N, H, d) "
                            f"and differences (N, K, d); got {d_.shape}, {y.shape} and "
                            f"{g.shape}.")
        n, h, d = d_.shape
        k_max = g.shape[1]
        if n < 2 * (1 + k_max):
            raise DataError(f"a prediction correction needs at least {2 * (1 + k_max)} "
                            f"observed points; got {n}.")
        coef = np.zeros((k_max, h, d, 1 + k_max))
        for k in range(1, k_max + 1):
            a = np.concatenate([d_[..., None],
                                np.broadcast_to(g[:, None, :k].transpose(0, 1, 3, 2),
                                                (n, h, d, k))], axis=3)  # (N, H, d, 1+k)
            w = np.ones(n)
            for _ in range(iterations + 1):
                c = _solve(a, y, w, ridge)
                err = np.linalg.norm(np.einsum("nhdm,hdm->nhd", a, c) - y, axis=2).mean(1)
                w = 1.0 / np.maximum(err, 1e-3 * (np.median(err) + 1e-12))
            coef[k - 1, :, :, : 1 + k] = c
        return cls(coef)

    def __call__(self, proposal: npt.ArrayLike, differences: npt.ArrayLike
                 ) -> npt.NDArray[np.float64]:
        """(h, d) corrected displacements from the current posture.

        Args:
            proposal: (h, d) proposed displacements, any h; past the fitted horizon the
                proposal's own steps continue from the last corrected one.
            differences: (k, d) recent frame differences, newest first, k >= 1 (only the
                first :attr:`history` are used).
        """
        p = np.asarray(proposal, dtype=np.float64)
        g = np.asarray(differences, dtype=np.float64)[: self.history]
        if len(g) == 0:
            return p.copy()
        k = len(g)
        h = min(len(p), self.horizon)
        c = self.coef[k - 1, :h]  # (h, d, 1 + K)
        out = np.empty_like(p)
        out[:h] = c[..., 0] * p[:h] + np.einsum("hdj,jd->hd", c[..., 1:1 + k], g)
        if len(p) > h:
            out[h:] = out[h - 1] + p[h:] - p[h - 1]
        return out
