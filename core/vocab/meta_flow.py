"""The meta-level flow field: a behaviour performed by one field over its primitives.

Jenkins and Mataric hypothesise that a behaviour, like a primitive, can be a flow field:
one field whose samples are the behaviour's primitives' sampled trajectories, joined in the
behaviour's order, so that integrating it performs the whole sequence without indexing into
primitives (no switching rule). Here each joined trajectory ("chain") takes one sampled
trajectory of the first primitive and, for each next primitive, the sampled trajectory
whose start lies nearest the chain's end; the chains' phase runs from 0 to 1 over the whole
sequence, and the field is a :class:`~core.vocab.flow.FlowField` over them, stepped with the
forward models' pull.

This is an alternative to :meth:`ForwardModels.synthesize_behavior`'s switching, measured
against it in ``bench/meta_flow.py``; switching stays the default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from core._validation import check_is_fitted
from core.errors import DataError, ParameterError
from core.vocab.flow import FlowField
from core.vocab.forward import ForwardModels, Synthesis
from core.vocab.synthesis import END_PHASE

__all__ = ["BehaviorFlow", "GLIDE"]

GLIDE = 2.0
"""A chain glides from one primitive's end to the next one's start at this many paces of
the slower (a pace: the median step of the mean of a primitive's sampled trajectories)."""


def _pace(traj: npt.NDArray[np.float64]) -> float:
    """Median step of the mean of trajectories (R, L, d), radians per frame."""
    return float(np.median(np.linalg.norm(np.diff(traj.mean(axis=0), axis=0), axis=1)))


@dataclass(frozen=True, eq=False)
class BehaviorFlow:
    """One flow field performing a behaviour's primitive sequence."""

    behavior: int
    primitives: tuple[int, ...]
    """The behaviour's primitive sequence, in order."""
    flow: FlowField
    breaks: npt.NDArray[np.float64]
    """(P + 1,) float64 phase at which each primitive of the sequence begins, then 1."""
    end_tree: cKDTree
    end_radius: float
    """[rad] distance to the nearest chain end that counts as arrived."""
    length: int
    """Frames of one pass through the sequence."""
    pull: float

    @classmethod
    def fit(cls, models: ForwardModels, behavior: int) -> BehaviorFlow:
        """The field of ``behavior`` from fitted ``models``' sampled trajectories."""
        check_is_fitted(models, "models_")
        vocab = models.vocabulary_
        if not 0 <= int(behavior) < vocab.n_behaviors:
            raise ParameterError(f"no behaviour {behavior}; behaviours are 0 to "
                                 f"{vocab.n_behaviors - 1}.")
        seq = tuple(vocab.behaviors[int(behavior)].primitives)
        if not seq:
            raise DataError(f"behaviour {behavior} has no primitives.")
        trajs = []
        for p in seq:
            f = models.models_[p].flow
            n = int(f.lengths[0])
            trajs.append(f.postures.reshape(-1, n, f.postures.shape[1]))  # (R_p, L_p, d)
        picks = []  # per chain, the sampled trajectory of each primitive
        for r in range(max(len(t) for t in trajs)):
            pick = [trajs[0][r % len(trajs[0])]]
            for t in trajs[1:]:
                nearest = int(np.argmin(np.linalg.norm(t[:, 0] - pick[-1][-1], axis=1)))
                pick.append(t[nearest])
            picks.append(pick)
        # Where a chain's primitive ends away from the next one's start, the chain glides
        # over in a straight line at the slower primitive's pace (as a skill program's
        # transition does), the same number of frames in every chain so they stay aligned.
        gaps = []
        for i in range(len(seq) - 1):
            gap = np.median([np.linalg.norm(pk[i + 1][0] - pk[i][-1]) for pk in picks])
            pace = min(_pace(trajs[i]), _pace(trajs[i + 1]))
            gaps.append(int(np.ceil(gap / (GLIDE * pace))) if pace > 0 else 0)
        chains = []
        for pk in picks:
            parts = [pk[0]]
            for i, n in enumerate(gaps):
                if n > 1:
                    w = np.linspace(0, 1, n + 1)[1:-1, None]  # (n - 1, 1)
                    parts.append((1 - w) * pk[i][-1] + w * pk[i + 1][0])
                parts.append(pk[i + 1])
            chains.append(np.concatenate(parts))
        chains_arr = np.stack(chains)  # (R, L, d)
        length = chains_arr.shape[1]
        flow = FlowField.from_trajectories(chains_arr, models.projection_,
                                           n_neighbors=models.n_neighbors)
        sizes = np.array([t.shape[1] + (max(n - 1, 0) if i < len(gaps) else 0)
                          for i, (t, n) in enumerate(zip(trajs, [*gaps, 0], strict=True))])
        breaks = np.r_[0, np.cumsum(sizes)] / (length - 1)
        breaks[-1] = 1.0
        return cls(int(behavior), seq, flow, breaks, cKDTree(chains_arr[:, -1]),
                   float(models.models_[seq[-1]].end_radius), int(length),
                   float(models.pull))

    def primitive_at(self, phase: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """(Q,) primitive of the sequence that phases (Q,) fall in."""
        i = np.searchsorted(self.breaks, np.atleast_1d(phase), side="right") - 1
        return np.asarray(self.primitives, dtype=np.int64)[np.clip(i, 0, len(self.primitives)
                                                                   - 1)]

    def run(self, start: npt.ArrayLike | None = None, passes: int = 1) -> Synthesis:
        """Integrate the field ``passes`` times through the sequence (each pass from where
        the last ended, at phase 0), from ``start`` (d,) or the chains' mean start."""
        if not 1 <= int(passes) <= 10_000:
            raise ParameterError(f"passes must be 1 to 10000; got {passes}.")
        f = self.flow
        x = f.postures[f.starts].mean(axis=0) if start is None else \
            np.asarray(start, dtype=np.float64).copy()
        out, phases = [x], [0.0]
        reached = False
        for _ in range(int(passes)):
            phase = 0.0
            reached = False
            for _ in range(3 * self.length):
                nxt, dp = f.step(x[None], np.array([phase]), self.pull)
                x = nxt[0]
                phase = min(1.0, phase + float(dp[0]))
                out.append(x)
                phases.append(phase)
                near_end = phase > END_PHASE and self.end_tree.query(x)[0] <= self.end_radius
                if phase >= 1.0 - 0.5 / self.length or near_end:
                    reached = True
                    break
        return Synthesis(np.array(out), self.primitive_at(np.array(phases)), reached)
