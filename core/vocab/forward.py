"""Primitives as forward models: synthesis, prediction and classification of motion.

Each primitive's exemplars are densely sampled by interpolation inside the group's
ellipsoid, resampled to the primitive's typical duration, and turned into a flow field
(:mod:`core.vocab.flow`). Integrating the flow synthesises motion; a behaviour runs its
primitives one after another; predictions from every primitive classify observed motion,
by a sliding window of prediction errors or by Kalman filters whose process model is
each primitive's flow. Predictions from recent motion follow the primitive's recorded
instances from the frames that match the current posture and velocity, limb by limb
(:mod:`core.vocab.matching`), mixed with the last few frame differences in proportions
learned by cross-fitting (:mod:`core.vocab.correction`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline
from scipy.ndimage import uniform_filter1d
from scipy.spatial import cKDTree

from core._validation import Interval, check_is_fitted, check_params
from core.errors import DataError, ParameterError
from core.vocab.correction import PredictionCorrection
from core.vocab.flow import FlowField, FlowSet, Projection
from core.vocab.interpolate import PrimitiveInterpolator
from core.vocab.matching import InstanceMatcher, limb_channels
from core.vocab.vocabulary import Vocabulary

__all__ = ["ForwardModels", "PrimitiveModel", "Synthesis"]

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
    """(R, d) last postures of the sampled trajectories: the end region."""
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
    return CubicSpline(np.linspace(0, 1, n), traj, axis=1)(np.linspace(0, 1, length))


class ForwardModels:
    """Flow-field forward models of every primitive of a vocabulary.

    Args:
        n_samples: trajectories drawn inside each primitive's ellipsoid (besides its
            exemplars).
        n_neighbors: flow samples averaged per lookup.
        n_components: principal axes of posture used for lookups.
        max_dims: local dimensions of a primitive's interpolation.
        window: frames of prediction compared with the observation when classifying.
        pull: share of the way to the nearest samples' mean posture added to each step of
            synthesis (0: the flow alone, as published).
        history: recent frame differences a prediction from observed motion uses.
        match_neighbors: recorded frames per limb a prediction from observed motion
            follows.
        match_velocity: seconds; how much a velocity difference counts against a
            posture difference when matching recorded frames.
        correction_folds: folds of the cross-fitting that learns how far to trust the
            proposal against the recent motion (0: the proposal alone).
        correction_horizon: steps ahead with coefficients of their own (further steps
            follow the proposal).
        random_state: seed of the sampling.

    Attributes:
        models_: one :class:`PrimitiveModel` per primitive.
        projection_: the posture projection of lookups.
        behavior_of_: (P,) behaviour most of each primitive's segments belong to.
        segments_: (S',) the segments the models were built from.

    The correction (:meth:`correction`) is learned on the first prediction from observed
    motion, not in ``fit``: it fits the models ``correction_folds`` more times, which
    synthesis and classification do not need.
    """

    _constraints = {
        "n_samples": [Interval("int", 0, None)],
        "n_neighbors": [Interval("int", 1, None)],
        "n_components": [Interval("int", 1, None)],
        "max_dims": [Interval("int", 0, None)],
        "window": [Interval("int", 1, None)],
        "pull": [Interval("real", 0.0, 1.0)],
        "history": [Interval("int", 1, None)],
        "match_neighbors": [Interval("int", 1, None)],
        "match_velocity": [Interval("real", 0.0, None)],
        "correction_folds": [Interval("int", 0, 0), Interval("int", 2, None)],
        "correction_horizon": [Interval("int", 1, None)],
        "random_state": [None, Interval("int", 0, None)],
    }

    def __init__(self, *, n_samples: int = 60, n_neighbors: int = 6, n_components: int = 10,
                 max_dims: int = 3, window: int = 10, pull: float = 0.2, history: int = 3,
                 match_neighbors: int = 8, match_velocity: float = 1 / 6,
                 correction_folds: int = 4, correction_horizon: int = 10,
                 random_state: int | None = 0) -> None:
        self.n_samples = n_samples
        self.n_neighbors = n_neighbors
        self.n_components = n_components
        self.max_dims = max_dims
        self.window = window
        self.pull = pull
        self.history = history
        self.match_neighbors = match_neighbors
        self.match_velocity = match_velocity
        self.correction_folds = correction_folds
        self.correction_horizon = correction_horizon
        self.random_state = random_state

    def get_params(self) -> dict[str, object]:
        return {k: getattr(self, k) for k in self._constraints}

    def fit(self, vocab: Vocabulary, segments: Sequence[int] | None = None) -> ForwardModels:
        """Build the models from ``vocab`` (only from ``segments`` when given)."""
        check_params(self)
        use = np.arange(vocab.n_segments) if segments is None else \
            np.asarray(sorted(set(int(s) for s in segments)), dtype=np.int64)
        if not len(use):
            raise DataError("no segments to build forward models from.")
        rng = np.random.default_rng(self.random_state)
        self.vocabulary_ = vocab
        self.projection_ = Projection.fit(vocab.exemplars[use].reshape(-1, len(vocab.channels)),
                                          self.n_components)
        durations = vocab.bounds[:, 1] - vocab.bounds[:, 0]
        limbs = limb_channels(vocab.channels, vocab.skeleton)
        segment_of_frame = vocab.frame_table()[:, 1]
        allowed = np.isin(segment_of_frame, use)
        models = []
        for p in range(vocab.n_primitives):
            members = use[vocab.primitive_labels[use] == p]
            if not len(members):
                members = np.flatnonzero(vocab.primitive_labels == p)  # keep every id usable
            interp = PrimitiveInterpolator.fit(vocab.embedding[members],
                                               vocab.exemplars[members], self.max_dims)
            length = max(3, int(round(np.median(durations[members]))))
            traj = _resample(interp.sample(self.n_samples, rng), length)  # (R, L, d)
            flow = FlowField.from_trajectories(traj, self.projection_,
                                               n_neighbors=self.n_neighbors)
            ends = traj[:, -1]
            spread = np.linalg.norm(vocab.exemplars[members, -1]
                                    - vocab.exemplars[members, -1].mean(axis=0), axis=1)
            radius = float(max(np.median(spread), 0.05 * np.linalg.norm(
                traj[:, -1].mean(axis=0) - traj[:, 0].mean(axis=0)), 1e-3))
            cand = np.isin(segment_of_frame, members)
            matcher = InstanceMatcher.build(vocab.features, cand, allowed | cand, limbs,
                                            self.match_velocity * vocab.fps,
                                            self.match_neighbors)
            models.append(PrimitiveModel(p, interp, flow, vocab.exemplars[members, 0].mean(0),
                                         ends, radius, length, cKDTree(ends), matcher))
        self.models_ = models
        self.segments_ = use
        self.__dict__.pop("_correction", None)
        self.__dict__.pop("_flows", None)
        counts = np.zeros((vocab.n_primitives, max(vocab.n_behaviors, 1)))
        ok = vocab.primitive_labels >= 0
        np.add.at(counts, (vocab.primitive_labels[ok], vocab.behavior_labels[ok]), 1)
        self.behavior_of_ = counts.argmax(axis=1)
        return self

    def _model(self, primitive: int) -> PrimitiveModel:
        check_is_fitted(self, "models_")
        if not 0 <= int(primitive) < len(self.models_):
            raise ParameterError(f"no primitive {primitive}; primitives are 0 to "
                                 f"{len(self.models_) - 1}.")
        return self.models_[int(primitive)]

    # -- synthesis ---------------------------------------------------------------------------
    def _run(self, m: PrimitiveModel, x: npt.NDArray[np.float64], phase: float,
             max_frames: int) -> tuple[list[npt.NDArray[np.float64]], bool]:
        out = [x]
        done = False
        for _ in range(max_frames - 1):
            nxt, dp = m.flow.step(x[None], np.array([phase]), self.pull)
            x = nxt[0]
            phase = min(1.0, phase + float(dp[0]))
            out.append(x)
            near_end = phase > END_PHASE and m.end_tree.query(x)[0] <= m.end_radius
            if phase >= 1.0 - 0.5 / m.length or near_end:
                done = True
                break
        return out, done

    @staticmethod
    def _start_phase(m: PrimitiveModel, x: npt.NDArray[np.float64]) -> float:
        """Phase to start from: 0 near the primitive's start *or end* postures, else the
        nearest samples' phase. Near the end counts as a start: one instance ends where
        the next begins (a walk's steps), so a posture there asks for the movement again,
        not for its last frame."""
        flow = m.flow
        px = flow.projection(x[None])
        pp = flow.projected_postures()
        ends = np.r_[flow.starts, flow.starts + flow.lengths - 1]
        d_edge = float(np.min(np.linalg.norm(pp[ends] - px, axis=1)))
        d_any = float(flow._posture_tree().query(px)[0][0])
        if d_edge <= 1.5 * d_any + 1e-9:
            return 0.0
        return float(flow.phase_of(x[None])[0])

    def synthesize(self, primitive: int, start: npt.ArrayLike | None = None,
                   max_frames: int | None = None) -> Synthesis:
        """Integrate ``x_{t+1} = x_t + f(x_t)`` from ``start`` (default: the mean start
        posture) until the end region or ``max_frames`` (default three typical lengths)."""
        m = self._model(primitive)
        if max_frames is not None and not 1 <= int(max_frames) <= MAX_FRAMES:
            raise ParameterError(f"max_frames must be 1 to {MAX_FRAMES}; got {max_frames}.")
        if start is None:
            x, phase = m.start_posture.copy(), 0.0
        else:
            x = np.asarray(start, dtype=np.float64).copy()
            phase = self._start_phase(m, x)
        frames = max_frames or 3 * m.length
        out, done = self._run(m, x, phase, frames)
        return Synthesis(np.array(out), np.full(len(out), m.primitive, dtype=np.int64), done)

    def synthesize_behavior(self, behavior: int, start: npt.ArrayLike | None = None,
                            frames: int | None = None, *, mode: str = "likely",
                            seed: int | None = None) -> Synthesis:
        """Run a behaviour's primitives in sequence, switching when one reaches its end.

        ``mode="likely"`` takes the most likely next primitive among the behaviour's own,
        ``"sample"`` draws it from the transition probabilities.
        """
        check_is_fitted(self, "models_")
        vocab = self.vocabulary_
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
        if frames is not None and not 1 <= int(frames) <= MAX_FRAMES:
            raise ParameterError(f"frames must be 1 to {MAX_FRAMES}; got {frames}.")
        rng = np.random.default_rng(seed)
        total = frames or 2 * sum(self.models_[p].length for p in seq)
        tr = vocab.transitions
        p = seq[0]
        x = self.models_[p].start_posture.copy() if start is None else \
            np.asarray(start, dtype=np.float64).copy()
        values, labels = [], []
        done = False
        while len(values) < total:
            m = self.models_[p]
            part, done = self._run(m, x, 0.0, min(3 * m.length, total - len(values) + 1))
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

    # -- prediction and classification -------------------------------------------------------
    def correction(self) -> PredictionCorrection | None:
        """How far each channel trusts the proposal against the recent motion, learned on
        the first call and kept (None with ``correction_folds=0`` or too few segments)."""
        check_is_fitted(self, "models_")
        if "_correction" not in self.__dict__:
            self.__dict__["_correction"] = self._fit_correction()
        return self.__dict__["_correction"]

    def _fit_correction(self) -> PredictionCorrection | None:
        vocab = self.vocabulary_
        f = vocab.features
        use = self.segments_[np.argsort(vocab.bounds[self.segments_, 0])]
        folds = min(self.correction_folds, len(use))
        if folds < 2:
            return None
        k, horizon = self.history, self.correction_horizon
        proposals, differences, targets = [], [], []
        for i in range(folds):
            held = use[i::folds]
            rest = np.setdiff1d(use, held)
            models = ForwardModels(**{**self.get_params(), "correction_folds": 0}
                                   ).fit(vocab, rest)
            seen = set(vocab.primitive_labels[rest].tolist())
            for s in held:
                p = int(vocab.primitive_labels[s])
                if p < 0 or p not in seen:  # unassigned, or its model would be built
                    # from the held segments
                    continue
                a, b = (int(x) for x in vocab.bounds[s])
                for t in range(max(a, k), min(b, len(f) - horizon - 1), 3):
                    proposals.append(models.models_[p].proposal(f[t], f[t - 1], horizon))
                    differences.append(f[t - k + 1:t + 1][::-1] - f[t - k:t][::-1])
                    targets.append(f[t + 1:t + 1 + horizon] - f[t])
        if len(proposals) < 2 * (1 + k):
            return None
        return PredictionCorrection.fit(np.array(proposals), np.array(differences),
                                        np.array(targets))

    def predict(self, posture: npt.ArrayLike, horizon: int,
                previous: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
        """(P, horizon, d): each primitive's next ``horizon`` postures from ``posture``.

        ``previous`` are the frames just before ``posture``: (d,) one, or (k, d) oldest
        first (:attr:`history` of them are used). With them, the primitive's recorded frames
        nearest in posture and velocity, limb by limb, are followed along what was recorded
        after them (:meth:`PrimitiveModel.proposal`), and their displacements mixed with the
        recent motion (:meth:`correction`); without, the flow is integrated from the phase
        of the nearest samples.
        """
        check_is_fitted(self, "models_")
        x0 = np.asarray(posture, dtype=np.float64)
        d = len(self.vocabulary_.channels)
        if x0.shape != (d,):
            raise DataError(f"a posture has the vocabulary's {d} channels; got shape "
                            f"{x0.shape}.")
        out = np.empty((len(self.models_), horizon, d))
        if previous is not None:
            prev = np.atleast_2d(np.asarray(previous, dtype=np.float64))
            if prev.ndim != 2 or prev.shape[1] != d or not len(prev):
                raise DataError(f"previous postures are (k, {d}) or ({d},); got shape "
                                f"{np.shape(previous)}.")
            diffs = np.diff(np.concatenate([prev[-self.history:], x0[None]]), axis=0)[::-1]
            corr = self.correction()
            for m in self.models_:
                prop = m.proposal(x0, prev[-1], horizon)
                out[m.primitive] = x0 + (prop if corr is None else corr(prop, diffs))
            return out
        for m in self.models_:
            x, phase = x0.copy(), float(m.flow.phase_of(x0[None])[0])
            for h in range(horizon):
                nxt, dp = m.flow.step(x[None], np.array([phase]), self.pull)
                x = nxt[0]
                phase = min(1.0, phase + float(dp[0]))
                out[m.primitive, h] = x
        return out

    def window_errors(self, values: npt.ArrayLike, stride: int = 2) -> npt.NDArray[np.float64]:
        """(T, P) how badly each primitive predicts the next ``window`` frames of each frame
        (mean squared error on the principal axes, radians^2, the frame's own posture
        included). Evaluated every ``stride`` frames and held in between: neighbouring
        frames of a 60 Hz or faster motion tell the same story."""
        check_is_fitted(self, "models_")
        v = np.asarray(values, dtype=np.float64)
        n = len(v)
        w = self.window
        if n < 2:
            raise DataError("classification needs at least 2 frames.")
        at = np.arange(0, n, max(1, int(stride)))
        idx = np.minimum(at[:, None] + np.arange(0, w + 1), n - 1)  # (T', W+1)
        # Compared on the principal axes: most of the variance, a sixth of the work.
        target = self.projection_(v)[idx]  # (T', W+1, q)
        errors = np.empty((len(at), len(self.models_)))
        for m in self.models_:
            pred = m.flow.lookahead(v[at], w, projected=True)  # (T', W+1, q)
            errors[:, m.primitive] = np.mean(np.sum((target - pred) ** 2, axis=2), axis=1)
        return np.repeat(errors, np.diff(np.r_[at, n]), axis=0)

    def kalman_loglik(self, values: npt.ArrayLike, measurement_std: float = 0.02
                      ) -> npt.NDArray[np.float64]:
        """(T, P) innovation log-likelihood of each frame under each primitive's Kalman
        filter (process model: the primitive's flow step, its pull uncapped; diagonal
        covariances, process noise capped at the primitives' mean). The filters run side
        by side, one lookup per frame for all."""
        check_is_fitted(self, "models_")
        v = np.asarray(values, dtype=np.float64)
        n, d = v.shape
        r = measurement_std**2
        flows = self._flow_set()
        # Process noise per primitive (P, d), at most the primitives' mean: a primitive may
        # be surer than the others but not vaguer, or a one-off primitive with wide steps
        # wins every frame it models badly (the walk of a captured 86_01: agreement 0.56
        # uncapped, 0.84 capped).
        spread = np.stack([np.var(m.flow.steps, axis=0) for m in self.models_])
        q = np.minimum(spread, spread.mean(axis=0)) + 1e-8
        x = np.repeat(v[:1], len(self.models_), axis=0)  # (P, d) filtered postures
        var = np.full_like(x, r)
        phase = np.array([float(m.flow.phase_of(v[:1])[0]) for m in self.models_])
        out = np.zeros((n, len(self.models_)))
        for t in range(1, n):
            # Approximate neighbours (within 6x the nearest distance): a wrong primitive's
            # filter sits far from its samples, where exact lookups are slowest and the
            # answer matters least. On 86_01 and 86_09: agreement within 0.011 of exact
            # lookups', three to four times faster. The pull is not capped here: it is
            # evidence, and a posture far from a primitive's samples should cost it in full.
            x_pred, dp = flows.step(x, phase, self.pull, eps=5.0, cap=None)
            var_pred = var + q
            s = var_pred + r
            nu = v[t] - x_pred
            out[t] = -0.5 * np.sum(nu * nu / s + np.log(2 * np.pi * s), axis=1) / d
            k = var_pred / s
            x = x_pred + k * nu
            var = (1 - k) * var_pred
            phase = phase + dp
            phase[phase >= 1.0] = 0.0  # a new instance starts
        return out

    def _flow_set(self) -> FlowSet:
        flows = self.__dict__.get("_flows")
        if flows is None:
            flows = FlowSet.from_flows([m.flow for m in self.models_])
            self.__dict__["_flows"] = flows
        return flows

    def classify(self, values: npt.ArrayLike, method: str = "window",
                 smooth: int | None = None) -> npt.NDArray[np.int64]:
        """(T,) primitive best modelling each frame of ``values`` (the vocabulary's channels).

        Args:
            method: ``"window"`` (prediction errors over a sliding window) or ``"kalman"``.
            smooth: frames of the sliding window over which evidence is summed (default:
                half the shortest typical primitive length).
        """
        if method not in ("window", "kalman"):
            raise ParameterError(f"method must be 'window' or 'kalman'; got {method!r}.")
        check_is_fitted(self, "models_")
        width = smooth or max(3, min(m.length for m in self.models_) // 2)
        if method == "window":
            cost = self.window_errors(values)
        else:
            cost = -self.kalman_loglik(values)
        cost = uniform_filter1d(cost, width, axis=0, mode="nearest")
        return np.argmin(cost, axis=1).astype(np.int64)

    def behaviors_of(self, primitives: npt.ArrayLike, fps: float,
                     min_run_s: float = 1.0) -> npt.NDArray[np.int64]:
        """(T,) behaviour of each frame from its primitive, short runs absorbed."""
        from core.vocab.score import majority_filter

        check_is_fitted(self, "models_")
        beh = self.behavior_of_[np.asarray(primitives, dtype=np.int64)]
        width = max(1, int(round(min_run_s * fps)) | 1)
        return majority_filter(beh, width) if len(beh) > width else beh

    def classify_behaviors(self, values: npt.ArrayLike, fps: float,
                           primitives: npt.ArrayLike | None = None) -> npt.NDArray[np.int64]:
        """(T,) behaviour of each frame of ``values`` (the vocabulary's channels): the
        nearest windowed behaviour (:meth:`Vocabulary.classify_behaviors`), or for a
        meta-level vocabulary the behaviour of each frame's primitive (``primitives``, by
        default :meth:`classify`'s)."""
        check_is_fitted(self, "models_")
        behs = self.vocabulary_.classify_behaviors(values, fps)
        if behs is None:
            prims = self.classify(values) if primitives is None else primitives
            behs = self.behaviors_of(prims, fps)
        return behs

