"""Adverbs: a primitive's interpolation space as parameters a programmer can set.

A primitive's exemplars sit at points of its local principal axes
(:class:`~core.vocab.interpolate.PrimitiveInterpolator`); the radial basis interpolation maps
any point there to a trajectory (Rose, Cohen and Bodenheimer's verbs and adverbs). An adverb
coordinate is a point on those axes in units of the members' standard deviation along each
axis: ``0`` is the group's centre, ``(1, 0)`` one standard deviation along its first axis.

.. math:: y(u) = \\mathrm{RBF}(\\sigma \\odot u), \\quad
          \\sigma_i = \\sqrt{\\tfrac{1}{m - 1} \\sum_j l_{ji}^2}

with :math:`l_{ji}` the members' local coordinates.

References:
    C. Rose, M. F. Cohen, B. Bodenheimer, "Verbs and Adverbs: Multidimensional Motion
    Interpolation", IEEE Computer Graphics and Applications 18(5), 1998.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from core.errors import ParameterError
from core.vocab.interpolate import PrimitiveInterpolator

if TYPE_CHECKING:
    from core.vocab.forward import ForwardModels, Synthesis

__all__ = ["AdverbSpace", "parse_coordinates", "synthesize_at", "ADVERB_LIMIT"]

ADVERB_LIMIT = 10.0
"""Largest coordinate accepted, in standard deviations (beyond, the interpolation is a wild
extrapolation; the members themselves lie within about 2)."""


def parse_coordinates(text: str) -> tuple[float, ...]:
    """``"0.2,-0.5"`` -> ``(0.2, -0.5)``: comma-separated numbers (``--at`` of the CLI)."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ParameterError(f"adverb coordinates are numbers separated by commas (e.g. "
                             f"0.2,-0.5); got {text!r}.") from None
    return values


def _resample(traj: npt.NDArray[np.float64], length: int) -> npt.NDArray[np.float64]:
    """(q, n, d) -> (q, length, d) along time (cubic spline, as the forward models do)."""
    n = traj.shape[1]
    if n == length:
        return traj
    out: npt.NDArray[np.float64] = CubicSpline(np.linspace(0, 1, n), traj, axis=1)(
        np.linspace(0, 1, length))
    return out


@dataclass(frozen=True, eq=False)
class AdverbSpace:
    """One primitive's adverbs: its interpolation's principal axes in standard deviations."""

    primitive: int
    """The primitive's id (-1 for a space built from an interpolator alone)."""
    interpolator: PrimitiveInterpolator
    length: int
    """Frames of a synthesised instance (the primitive's typical duration)."""
    sd: npt.NDArray[np.float64]
    """(r,) float64 members' standard deviation along each local axis, embedding units."""

    @classmethod
    def from_interpolator(cls, interpolator: PrimitiveInterpolator, length: int,
                          primitive: int = -1) -> AdverbSpace:
        """Args: interpolator of the primitive; length: frames of an instance."""
        local = interpolator.local  # (m, r)
        m = len(local)
        sd = np.sqrt(np.sum(local**2, axis=0) / max(m - 1, 1)) if local.shape[1] else \
            np.zeros(0)
        return cls(int(primitive), interpolator, int(length), np.maximum(sd, 1e-12))

    @classmethod
    def from_models(cls, models: ForwardModels, primitive: int) -> AdverbSpace:
        """The adverbs of ``primitive`` of fitted forward models."""
        from core._validation import check_is_fitted

        check_is_fitted(models, "models_")
        if not 0 <= int(primitive) < len(models.models_):
            raise ParameterError(f"no primitive {primitive}; primitives are 0 to "
                                 f"{len(models.models_) - 1}.")
        m = models.models_[int(primitive)]
        return cls.from_interpolator(m.interpolator, m.length, m.primitive)

    @property
    def n_axes(self) -> int:
        """How many adverbs the primitive has (0 for one with fewer than 3 members)."""
        return int(len(self.sd))

    def check(self, coordinates: Sequence[float] | npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(r,) coordinates, padded with zeros; a ParameterError for too many or bad ones."""
        u = np.atleast_1d(np.asarray(coordinates, dtype=np.float64))
        what = f"primitive {self.primitive}" if self.primitive >= 0 else "this primitive"
        if u.ndim != 1 or len(u) > self.n_axes:
            raise ParameterError(
                f"{what} has {self.n_axes} adverb axes; got {u.size} coordinates "
                f"({','.join(f'{x:g}' for x in u.ravel())}).")
        if not np.all(np.isfinite(u)) or np.any(np.abs(u) > ADVERB_LIMIT):
            raise ParameterError(f"adverb coordinates are finite and within +-{ADVERB_LIMIT:g} "
                                 f"standard deviations; got {u.tolist()}.")
        return np.pad(u, (0, self.n_axes - len(u)))

    def exemplar_coordinates(self) -> npt.NDArray[np.float64]:
        """(m, r) the members' coordinates, standard deviations."""
        return self.interpolator.local / self.sd

    def coordinates_of(self, embedding: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(q, r) coordinates of points (q, k) of the vocabulary's embedding."""
        e = np.atleast_2d(np.asarray(embedding, dtype=np.float64))
        return (e - self.interpolator.mean) @ self.interpolator.basis.T / self.sd

    def trajectories(self, coordinates: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(q, length, d) the primitive performed at coordinates (q, r), radians."""
        u = np.atleast_2d(np.asarray(coordinates, dtype=np.float64))
        u = np.stack([self.check(row) for row in u]) if len(u) else u
        return _resample(self.interpolator.trajectories(u * self.sd), self.length)

    def trajectory(self, coordinates: Sequence[float] | npt.ArrayLike
                   ) -> npt.NDArray[np.float64]:
        """(length, d) the primitive performed at ``coordinates`` (r,), radians."""
        out: npt.NDArray[np.float64] = self.trajectories(self.check(coordinates)[None])[0]
        return out

    def neighbourhood(self, coordinates: Sequence[float] | npt.ArrayLike, *,
                      radius: float = 0.15, count: int = 8) -> npt.NDArray[np.float64]:
        """(1 + count, length, d): the trajectory at ``coordinates`` and ``count`` more at
        ``radius`` standard deviations around it, in a fixed pattern (the samples of a flow
        field that performs the primitive there; no randomness, so a slider dragged back
        gives the same motion again)."""
        u = self.check(coordinates)
        if self.n_axes == 0:
            return self.trajectories(u[None])
        k = np.arange(count)
        ring = np.zeros((count, self.n_axes))
        ring[:, 0] = np.cos(2 * np.pi * k / count)
        if self.n_axes > 1:
            ring[:, 1] = np.sin(2 * np.pi * k / count)
        if self.n_axes > 2:
            ring[:, 2:] = np.where(k % 2, 1.0, -1.0)[:, None] / np.sqrt(self.n_axes)
        ring /= np.linalg.norm(ring, axis=1, keepdims=True)
        return self.trajectories(np.concatenate([u[None], u + radius * ring]))

    def main_channel(self, axis: int) -> int:
        """Index of the channel that moving along ``axis`` changes most (over the whole
        movement, from -1 to +1 standard deviation)."""
        if not 0 <= int(axis) < self.n_axes:
            raise ParameterError(f"axis must be 0 to {self.n_axes - 1}; got {axis}.")
        e = np.zeros(self.n_axes)
        e[int(axis)] = 1.0
        lo, hi = self.trajectories(np.stack([-e, e]))
        return int(np.argmax(np.mean(np.abs(hi - lo), axis=0)))


def synthesize_at(models: ForwardModels, primitive: int,
                  coordinates: Sequence[float] | npt.ArrayLike,
                  start: npt.ArrayLike | None = None, max_frames: int | None = None
                  ) -> Synthesis:
    """The primitive performed at adverb ``coordinates`` by a flow field over trajectories
    around them (:meth:`AdverbSpace.neighbourhood`), from ``start`` (d,) when given (a
    transition as between the steps of a skill program, :func:`core.vocab.program.perform`)
    or from the trajectory's own start.

    Returns:
        A :class:`~core.vocab.forward.Synthesis` (at most ``max_frames`` frames).
    """
    from core.vocab.forward import Synthesis
    from core.vocab.program import Step, perform

    space = AdverbSpace.from_models(models, primitive)
    u = space.check(coordinates)
    if max_frames is not None and not 1 <= int(max_frames) <= 1_000_000:
        raise ParameterError(f"max_frames must be 1 to 1000000; got {max_frames}.")
    name = models.vocabulary_.primitive_names[int(primitive)]
    step = Step("primitive", int(primitive), name, tuple(float(x) for x in u), 1, 1)
    perf = perform([step], models, start)
    n = len(perf.values) if max_frames is None else int(max_frames)
    return Synthesis(perf.values[:n], perf.primitives[:n], perf.reached_end)
