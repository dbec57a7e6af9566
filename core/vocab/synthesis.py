"""Primitives as flow-field models, and motion synthesised by integrating them.

Each primitive's exemplars are densely sampled by interpolation inside the group's
ellipsoid (:mod:`core.vocab.interpolate`), resampled to the primitive's typical duration,
and turned into a flow field (:mod:`core.vocab.flow`). Integrating the flow synthesises
the primitive,

.. math:: x_{t+1} = x_t + f(x_t, \\tau_t),

until the posture arrives in the end region (the last postures of the sampled
trajectories); a behaviour runs its primitives one after another.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from core.errors import DataError, ParameterError
from core.vocab.flow import FlowField, Projection
from core.vocab.interpolate import PrimitiveInterpolator
from core.vocab.matching import InstanceMatcher, limb_channels
from core.vocab.vocabulary import Vocabulary

__all__ = ["PrimitiveModel", "Synthesis", "build_primitive_models", "continuation_jumps", "CHAINS",
           "synthesize_primitive",
           "synthesize_behavior", "MAX_FRAMES", "END_PHASE"]

MAX_FRAMES = 1_000_000
"""Longest synthesis, in frames (hours at 120 fps; more is a typo, not a request)."""
END_PHASE = 0.9
"""Share of a primitive's time after which arriving in its end region ends a synthesis
(earlier, a posture passing near the end region halfway would cut the movement short)."""


@dataclass(frozen=True, eq=False)
class PrimitiveModel:
    """The forward model of one primitive."""

    primitive: int
    interpolator: PrimitiveInterpolator
    flow: FlowField
    start_posture: npt.NDArray[np.float64]
    """(d,) mean first posture of the exemplars, radians."""
    end_postures: npt.NDArray[np.float64]
    """(R, d) last postures of the sampled trajectories: the end region, radians."""
    end_radius: float
    """Distance to the nearest end posture that counts as arrived, radians."""
    length: int
    """Frames of a typical instance at the motion's rate."""
    end_tree: cKDTree
    matcher: InstanceMatcher
    """The primitive's recorded instances, matched limb by limb for prediction."""

    def proposal(self, posture: npt.NDArray[np.float64], previous: npt.NDArray[np.float64],
                 horizon: int) -> npt.NDArray[np.float64]:
        """(horizon, d) displacements ahead of ``posture`` (d,) that the recorded frames
        nearest in posture and velocity (``previous``: one frame earlier) went through,
        limb by limb, radians."""
        return self.matcher(posture, previous, horizon)


@dataclass(frozen=True, eq=False)
class Synthesis:
    """A synthesised motion."""

    values: npt.NDArray[np.float64]
    """(F, d) postures over the vocabulary's channels, radians, one frame apart."""
    primitives: npt.NDArray[np.int64]
    """(F,) primitive driving each frame."""
    reached_end: bool
    """The last primitive reached its end region before the frame limit."""


def _resample(traj: npt.NDArray[np.float64], length: int) -> npt.NDArray[np.float64]:
    """(R, n, d) -> (R, length, d) along time."""
    n = traj.shape[1]
    if n == length:
        return traj
    out: npt.NDArray[np.float64] = CubicSpline(np.linspace(0, 1, n), traj, axis=1)(
        np.linspace(0, 1, length))
    return out


CHAINS = ("hold", "likely", "mix", "match")
"""How a recorded continuation goes on past its run of segments (:func:`continuation_jumps`)."""


def continuation_jumps(vocab: Vocabulary, use: npt.NDArray[np.int64], chain: str = "likely",
                       velocity_scale: float = 20.0
                       ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """(T, m) int64 frames where a recorded continuation goes on after the last frame of a
    run of the segments ``use`` (-1 elsewhere, where nothing follows, and as padding),
    and (T, m) the share of continuations going on from each.

    After segment s, that is segment s + 1 when it is in ``use`` and performed next (a gap
    of unsegmented frames between them); otherwise the primitive following s's, by the
    transitions between consecutive segments of ``use`` only (what follows a held-out
    segment is not known): ``chain="likely"`` the most likely one, ``"mix"`` every one by
    its probability; each entered at the start of its instance in ``use`` nearest to s's
    last posture; ``"match"``: the frame of another segment of ``use`` nearest in posture
    and velocity (``velocity_scale`` frames, as the matching's) to s's last frame,
    whatever its primitive and phase. A continuation that ran into a held-out segment or
    the end of the recording thus goes on as the vocabulary says motion goes on, instead
    of holding its last posture.
    """
    if chain not in CHAINS[1:]:
        raise ParameterError(f"chain must be 'likely', 'mix' or 'match'; got {chain!r}.")
    f = vocab.features
    use = np.asarray(use, dtype=np.int64)
    m = 1 if chain == "likely" else max(vocab.n_primitives, 1)
    jump = np.full((len(f), m), -1, dtype=np.int64)
    weight = np.zeros((len(f), m))
    ok = np.zeros(len(f), dtype=bool)
    for a, b in vocab.bounds[use]:
        ok[a:b] = True
    in_use = np.zeros(vocab.n_segments, dtype=bool)
    in_use[use] = True
    lab, brk = vocab.primitive_labels, vocab.breaks
    pair = in_use[:-1] & in_use[1:] & ~brk[:-1] & (lab[:-1] >= 0) & (lab[1:] >= 0)
    counts = np.zeros((vocab.n_primitives, vocab.n_primitives))
    np.add.at(counts, (lab[:-1][pair], lab[1:][pair]), 1.0)
    long_enough = (vocab.bounds[:, 1] - vocab.bounds[:, 0]) >= 2  # an entry and one step
    seg_of = vocab.frame_table()[:, 1]
    if chain == "match":
        # Entries: allowed frames with an allowed frame before and after them.
        entry = np.flatnonzero(ok & np.r_[False, ok[:-1]] & np.r_[ok[1:], False])
        state = np.concatenate([f[entry], velocity_scale * (f[entry] - f[entry - 1])], 1)
        tree = cKDTree(state)
    for s in use:
        a, b = (int(x) for x in vocab.bounds[s])
        e = b - 1
        if b - a < 1 or (e + 1 < len(f) and ok[e + 1]):
            continue  # the recording goes on into an allowed frame
        nxt = s + 1
        if nxt < vocab.n_segments and in_use[nxt] and not brk[s] and long_enough[nxt]:
            jump[e, 0], weight[e, 0] = vocab.bounds[nxt, 0], 1.0
            continue
        if chain == "match":
            if e < 1 or not len(entry):
                continue
            q_state = np.concatenate([f[e], velocity_scale * (f[e] - f[e - 1])])
            _, near = tree.query(q_state, k=min(8, len(entry)))
            near = np.atleast_1d(near)
            near = near[seg_of[entry[near]] != s]  # not back into the segment itself
            if len(near):
                jump[e, 0], weight[e, 0] = entry[near[0]], 1.0
            continue
        p = int(lab[s])
        if p < 0:
            continue
        order = np.argsort(-counts[p], kind="stable")
        col = 0
        for q in order[:m]:
            entries = use[(lab[use] == q) & long_enough[use]]
            if counts[p, q] <= 0 or not len(entries):
                continue
            starts = vocab.bounds[entries, 0]
            jump[e, col] = starts[np.linalg.norm(f[starts] - f[e], axis=1).argmin()]
            weight[e, col] = counts[p, q]
            col += 1
    return jump, weight


def build_primitive_models(vocab: Vocabulary, use: npt.NDArray[np.int64],
                           projection: Projection, rng: np.random.Generator, *,
                           n_samples: int, n_neighbors: int, max_dims: int,
                           match_velocity: float, match_neighbors: int,
                           chain: str = "match") -> list[PrimitiveModel]:
    """One :class:`PrimitiveModel` per primitive of ``vocab``, from the segments ``use``.

    Args:
        vocab: the vocabulary.
        use: (S',) int64 segments to build from, sorted; a primitive none of them holds is
            built from all its segments, so every id stays usable.
        projection: the posture projection of flow lookups.
        rng: the sampling's generator (consumed primitive by primitive, in id order).
        n_samples: trajectories drawn inside each primitive's ellipsoid.
        n_neighbors: flow samples averaged per lookup.
        max_dims: local dimensions of a primitive's interpolation.
        match_velocity: how much a velocity difference counts against a posture
            difference when matching recorded frames, in [s].
        match_neighbors: recorded frames per limb a prediction follows.
        chain: how a prediction that runs past the end of its instance's run of
            segments goes on (:data:`CHAINS`): into the next primitive
            (:func:`continuation_jumps`), or ``"hold"`` its last posture.
    """
    durations = vocab.bounds[:, 1] - vocab.bounds[:, 0]
    limbs = limb_channels(vocab.channels, vocab.skeleton)
    segment_of_frame = vocab.frame_table()[:, 1]
    allowed = np.isin(segment_of_frame, use)
    jump, weight = (continuation_jumps(vocab, use, chain, match_velocity * vocab.fps)
                    if chain != "hold" else (None, None))
    models = []
    for p in range(vocab.n_primitives):
        members = use[vocab.primitive_labels[use] == p]
        if not len(members):
            members = np.flatnonzero(vocab.primitive_labels == p)  # keep every id usable
        interp = PrimitiveInterpolator.from_exemplars(vocab.embedding[members],
                                           vocab.exemplars[members], max_dims)
        length = max(3, int(round(np.median(durations[members]))))
        traj = _resample(interp.sample(n_samples, rng), length)  # (R, L, d)
        flow = FlowField.from_trajectories(traj, projection, n_neighbors=n_neighbors)
        ends = traj[:, -1]
        spread = np.linalg.norm(vocab.exemplars[members, -1]
                                - vocab.exemplars[members, -1].mean(axis=0), axis=1)
        radius = float(max(np.median(spread), 0.05 * np.linalg.norm(
            traj[:, -1].mean(axis=0) - traj[:, 0].mean(axis=0)), 1e-3))
        cand = np.isin(segment_of_frame, members)
        ok = allowed | cand
        # A primitive none of ``use`` holds reads its own segments too: its runs differ.
        matcher = InstanceMatcher.build(vocab.features, cand, ok, limbs,
                                        match_velocity * vocab.fps, match_neighbors,
                                        None if jump is None else
                                        jump if (ok == allowed).all() else
                                        _jumps_within(jump, ok), weight)
        models.append(PrimitiveModel(p, interp, flow, vocab.exemplars[members, 0].mean(0),
                                     ends, radius, length, cKDTree(ends), matcher))
    return models


def _jumps_within(jump: npt.NDArray[np.int64], ok: npt.NDArray[np.bool_]
                  ) -> npt.NDArray[np.int64]:
    """``jump`` kept where it is still valid for the allowed frames ``ok`` (T,)."""
    ends = ok & ~np.r_[ok[1:], False]
    t = np.clip(jump, 0, len(ok) - 2)
    keep = ends[:, None] & (jump >= 0) & ok[t] & ok[t + 1]
    return np.where(keep, jump, -1)


class Integrable(Protocol):
    """What :func:`run_primitive` integrates: a flow field and its end region (a
    :class:`PrimitiveModel`, or a skill program's field around adverb coordinates)."""

    @property
    def flow(self) -> FlowField: ...
    @property
    def end_tree(self) -> cKDTree: ...
    @property
    def end_radius(self) -> float: ...
    @property
    def length(self) -> int: ...


def run_primitive(m: Integrable, x: npt.NDArray[np.float64], phase: float,
                  max_frames: int, pull: float,
                  ease: tuple[float, float] | None = None
                  ) -> tuple[list[npt.NDArray[np.float64]], bool]:
    """Postures (each (d,), radians) from ``x`` at ``phase`` along ``m``'s flow, at most
    ``max_frames`` of them, and whether the end region was reached.

    ``ease`` = ``(speed, accel)`` [rad/frame]: the motion enters the field from ``speed``
    (how fast it arrived): the first step is at most ``speed + accel`` long and each next
    one at most ``accel`` longer, until the field's own step is shorter. A shortened step
    goes the field's way and advances the phase by the same share, so the path is the
    field's, entered at a speed a body can reach (a primitive whose instances start fast
    would otherwise jump from the pace it was entered at to its own).
    """
    out = [x]
    done = False
    limit = None if ease is None else float(ease[0])
    for _ in range(max_frames - 1):
        nxt, dp = m.flow.step(x[None], np.array([phase]), pull)
        dphase = float(dp[0])
        if limit is not None and ease is not None:
            limit += float(ease[1])
            norm = float(np.linalg.norm(nxt[0] - x))
            if norm > limit:
                nxt, dphase = x + (nxt - x) * (limit / norm), dphase * (limit / norm)
            else:
                limit = None  # up to the field's pace: from here, the field alone
        x = nxt[0]
        phase = min(1.0, phase + dphase)
        out.append(x)
        near_end = phase > END_PHASE and m.end_tree.query(x)[0] <= m.end_radius
        if phase >= 1.0 - 0.5 / m.length or near_end:
            done = True
            break
    return out, done


def start_phase(m: PrimitiveModel, x: npt.NDArray[np.float64]) -> float:
    """Phase to start from: 0 near the primitive's start *or end* postures, else the
    nearest samples' phase. Near the end counts as a start: one instance ends where the
    next begins (a walk's steps), so a posture there asks for the movement again, not for
    its last frame."""
    flow = m.flow
    px = flow.projection(x[None])
    pp = flow.projected_postures()
    ends = np.r_[flow.starts, flow.starts + flow.lengths - 1]
    d_edge = float(np.min(np.linalg.norm(pp[ends] - px, axis=1)))
    d_any = float(flow._posture_tree().query(px)[0][0])
    if d_edge <= 1.5 * d_any + 1e-9:
        return 0.0
    return float(flow.phase_of(x[None])[0])


def _check_frames(name: str, frames: int | None) -> None:
    if frames is not None and not 1 <= int(frames) <= MAX_FRAMES:
        raise ParameterError(f"{name} must be 1 to {MAX_FRAMES}; got {frames}.")


def synthesize_primitive(m: PrimitiveModel, start: npt.ArrayLike | None = None,
                         max_frames: int | None = None, *, pull: float) -> Synthesis:
    """Integrate ``x_{t+1} = x_t + f(x_t)`` from ``start`` (d,) (default: the mean start
    posture) until the end region or ``max_frames`` (default three typical lengths)."""
    _check_frames("max_frames", max_frames)
    if start is None:
        x, phase = m.start_posture.copy(), 0.0
    else:
        x = np.asarray(start, dtype=np.float64).copy()
        phase = start_phase(m, x)
    frames = max_frames or 3 * m.length
    out, done = run_primitive(m, x, phase, frames, pull)
    return Synthesis(np.array(out), np.full(len(out), m.primitive, dtype=np.int64), done)


def synthesize_behavior(models: list[PrimitiveModel], vocab: Vocabulary, behavior: int,
                        start: npt.ArrayLike | None = None, frames: int | None = None, *,
                        pull: float, mode: str = "likely", seed: int | None = None
                        ) -> Synthesis:
    """Run a behaviour's primitives in sequence, switching when one reaches its end.

    ``mode="likely"`` takes the most likely next primitive among the behaviour's own,
    ``"sample"`` draws it from the transition probabilities (with ``seed``).
    """
    if not 0 <= int(behavior) < vocab.n_behaviors:
        raise ParameterError(f"no behaviour {behavior}; behaviours are 0 to "
                             f"{vocab.n_behaviors - 1}.")
    if mode not in ("likely", "sample"):
        raise ParameterError(f"mode must be 'likely' or 'sample'; got {mode!r}.")
    seq = list(vocab.behaviors[int(behavior)].primitives)
    if not seq:
        raise DataError(f"behaviour {behavior} has no primitives.")
    if seed is not None and not 0 <= int(seed) < 2**63:
        raise ParameterError(f"seed must be a whole number from 0 to 2**63 - 1; got {seed}.")
    _check_frames("frames", frames)
    rng = np.random.default_rng(seed)
    total = frames or 2 * sum(models[p].length for p in seq)
    tr = vocab.transitions
    p = seq[0]
    x = models[p].start_posture.copy() if start is None else \
        np.asarray(start, dtype=np.float64).copy()
    values: list[npt.NDArray[np.float64]] = []
    labels: list[int] = []
    done = False
    while len(values) < total:
        m = models[p]
        part, done = run_primitive(m, x, 0.0, min(3 * m.length, total - len(values) + 1),
                                   pull)
        part = part if not values else part[1:]
        values.extend(part)
        labels.extend([p] * len(part))
        x = values[-1]
        row = tr[p, seq].copy() if len(seq) > 1 else np.ones(1)
        if row.sum() <= 0:
            row = np.ones(len(seq))
        if mode == "likely":
            here = seq.index(p) if p in seq else -1
            p = seq[(here + 1) % len(seq)] if tr[p, seq].sum() <= 0 else \
                seq[int(np.argmax(row))]
            if p == m.primitive and len(seq) > 1 and not done:
                p = seq[(seq.index(p) + 1) % len(seq)]
        else:
            p = seq[int(rng.choice(len(seq), p=row / row.sum()))]
    return Synthesis(np.array(values[:total]), np.array(labels[:total], dtype=np.int64),
                     done)
