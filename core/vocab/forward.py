"""Primitives as forward models: synthesis, prediction and classification of motion.

:class:`ForwardModels` is the estimator that builds every primitive's model from a
vocabulary (:mod:`core.vocab.synthesis`: flow fields, and motion synthesised along them)
and answers with them: prediction of observed motion (:mod:`core.vocab.prediction`,
recorded instances matched limb by limb, mixed with the last few frame differences in
proportions learned by cross-fitting) and classification (:mod:`core.vocab.classification`,
a sliding window of prediction errors or Kalman filters whose process model is each
primitive's flow).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from core._validation import Interval, Options, check_is_fitted, check_params
from core.errors import DataError, ParameterError
from core.vocab.classification import (
    behaviors_of,
    check_method,
    classify_frames,
    kalman_loglik,
    window_errors,
)
from core.vocab.correction import PredictionCorrection
from core.vocab.flow import FlowSet, Projection
from core.vocab.prediction import fit_correction, predict_next
from core.vocab.synthesis import (
    CHAINS,
    END_PHASE,
    MAX_FRAMES,
    PrimitiveModel,
    Synthesis,
    build_primitive_models,
    synthesize_behavior,
    synthesize_primitive,
)
from core.vocab.vocabulary import Vocabulary

__all__ = ["ForwardModels", "PrimitiveModel", "Synthesis", "MAX_FRAMES", "END_PHASE"]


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
        chain: how a prediction from observed motion that runs past the end of its
            recorded instance's run of segments goes on
            (:func:`~core.vocab.synthesis.continuation_jumps`): from the training frame
            nearest in posture and velocity (``"match"``), into the most likely next
            primitive (``"likely"``), into every next primitive by its probability
            (``"mix"``), or ``"hold"`` its last posture. Leave-one-group-out over CMU 86_09
            and one trial of each suite group chose ``"match"`` for every held-out group
            (0.25-0.5 s, p2v / constant velocity: 0.92 of hold's on average, no cell worse
            by more than 1%); ``"likely"`` and ``"mix"`` made recombined-csv-00 worse
            (0.5 s: 0.546 -> 0.622 rad), entering an instance at its start.
        random_state: seed of the sampling.

    Attributes:
        vocabulary_: the vocabulary the models were built from.
        models_: one :class:`PrimitiveModel` per primitive.
        projection_: the posture projection of lookups.
        flows_: every primitive's flow as one :class:`~core.vocab.flow.FlowSet` (the
            Kalman filters step them together).
        behavior_of_: (P,) behaviour most of each primitive's segments belong to.
        segments_: (S',) the segments the models were built from.
        correction_: the learned :class:`~core.vocab.correction.PredictionCorrection`
            (None when it cannot be learned); set by :meth:`fit_correction`, which the
            first prediction from observed motion calls: it fits the models
            ``correction_folds`` more times, which synthesis and classification do not
            need.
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
        "chain": [Options(CHAINS)],
        "random_state": [None, Interval("int", 0, None)],
    }

    def __init__(self, *, n_samples: int = 60, n_neighbors: int = 6, n_components: int = 10,
                 max_dims: int = 3, window: int = 10, pull: float = 0.2, history: int = 3,
                 match_neighbors: int = 8, match_velocity: float = 1 / 6,
                 correction_folds: int = 4, correction_horizon: int = 10,
                 chain: str = "match", random_state: int | None = 0) -> None:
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
        self.chain = chain
        self.random_state = random_state

    def get_params(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self._constraints}

    def fit(self, vocab: Vocabulary, segments: Sequence[int] | None = None) -> ForwardModels:
        """Build the models from ``vocab`` (only from ``segments`` when given)."""
        check_params(self)
        use = np.arange(vocab.n_segments) if segments is None else \
            np.asarray(sorted(set(int(s) for s in segments)), dtype=np.int64)
        if not len(use):
            raise DataError("no segments to build forward models from.")
        self.vocabulary_ = vocab
        self.projection_ = Projection.from_postures(
            vocab.exemplars[use].reshape(-1, len(vocab.channels)), self.n_components)
        self.models_ = self._build(use)
        self.segments_ = use
        self.flows_ = FlowSet.from_flows([m.flow for m in self.models_])
        if hasattr(self, "correction_"):
            del self.correction_
        counts = np.zeros((vocab.n_primitives, max(vocab.n_behaviors, 1)))
        ok = vocab.primitive_labels >= 0
        np.add.at(counts, (vocab.primitive_labels[ok], vocab.behavior_labels[ok]), 1)
        self.behavior_of_ = counts.argmax(axis=1)
        return self

    def _build(self, use: npt.NDArray[np.int64]) -> list[PrimitiveModel]:
        """The primitives' models from the segments ``use``, on the fitted projection."""
        return build_primitive_models(
            self.vocabulary_, use, self.projection_, np.random.default_rng(self.random_state),
            n_samples=self.n_samples, n_neighbors=self.n_neighbors, max_dims=self.max_dims,
            match_velocity=self.match_velocity, match_neighbors=self.match_neighbors,
            chain=self.chain)

    def _model(self, primitive: int) -> PrimitiveModel:
        check_is_fitted(self, "models_")
        if not 0 <= int(primitive) < len(self.models_):
            raise ParameterError(f"no primitive {primitive}; primitives are 0 to "
                                 f"{len(self.models_) - 1}.")
        return self.models_[int(primitive)]

    # -- synthesis ---------------------------------------------------------------------------
    def synthesize(self, primitive: int, start: npt.ArrayLike | None = None,
                   max_frames: int | None = None) -> Synthesis:
        """Integrate ``x_{t+1} = x_t + f(x_t)`` from ``start`` (default: the mean start
        posture) until the end region or ``max_frames`` (default three typical lengths)."""
        return synthesize_primitive(self._model(primitive), start, max_frames, pull=self.pull)

    def synthesize_behavior(self, behavior: int, start: npt.ArrayLike | None = None,
                            frames: int | None = None, *, mode: str = "likely",
                            seed: int | None = None) -> Synthesis:
        """Run a behaviour's primitives in sequence, switching when one reaches its end.

        ``mode="likely"`` takes the most likely next primitive among the behaviour's own,
        ``"sample"`` draws it from the transition probabilities.
        """
        check_is_fitted(self, "models_")
        return synthesize_behavior(self.models_, self.vocabulary_, behavior, start, frames,
                                   pull=self.pull, mode=mode, seed=seed)

    # -- prediction --------------------------------------------------------------------------
    def fit_correction(self) -> ForwardModels:
        """Learn :attr:`correction_` by cross-fitting on the vocabulary's own motion."""
        check_is_fitted(self, "models_")

        def build(rest: npt.NDArray[np.int64]) -> list[PrimitiveModel]:
            # As ForwardModels(...).fit(vocab, rest) would: its own projection and sampling.
            inner = ForwardModels(**{**self.get_params(), "correction_folds": 0})
            inner.vocabulary_ = self.vocabulary_
            inner.projection_ = Projection.from_postures(
                self.vocabulary_.exemplars[rest].reshape(-1, len(self.vocabulary_.channels)),
                self.n_components)
            return inner._build(rest)

        self.correction_ = fit_correction(self.vocabulary_, self.segments_, build,
                                          folds=self.correction_folds, history=self.history,
                                          horizon=self.correction_horizon)
        return self

    def correction(self) -> PredictionCorrection | None:
        """How far each channel trusts the proposal against the recent motion
        (:attr:`correction_`, learned on the first call; None with ``correction_folds=0``
        or too few segments)."""
        check_is_fitted(self, "models_")
        if not hasattr(self, "correction_"):
            self.fit_correction()
        return self.correction_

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
        return predict_next(self.models_, posture, horizon, previous, history=self.history,
                            pull=self.pull, correction=self.correction)

    # -- classification ----------------------------------------------------------------------
    def window_errors(self, values: npt.ArrayLike, stride: int = 2) -> npt.NDArray[np.float64]:
        """(T, P) how badly each primitive predicts the next ``window`` frames of each frame
        (:func:`core.vocab.classification.window_errors`)."""
        check_is_fitted(self, "models_")
        return window_errors(self.models_, self.projection_, values, self.window, stride)

    def kalman_loglik(self, values: npt.ArrayLike, measurement_std: float = 0.02
                      ) -> npt.NDArray[np.float64]:
        """(T, P) innovation log-likelihood of each frame under each primitive's Kalman
        filter (:func:`core.vocab.classification.kalman_loglik`)."""
        check_is_fitted(self, "models_")
        return kalman_loglik(self.models_, self.flows_, values, pull=self.pull,
                             measurement_std=measurement_std)

    def classify(self, values: npt.ArrayLike, method: str = "window",
                 smooth: int | None = None) -> npt.NDArray[np.int64]:
        """(T,) primitive best modelling each frame of ``values`` (the vocabulary's channels).

        Args:
            method: ``"window"`` (prediction errors over a sliding window) or ``"kalman"``.
            smooth: frames of the sliding window over which evidence is summed (default:
                half the shortest typical primitive length).
        """
        check_method(method)
        check_is_fitted(self, "models_")
        width = smooth or max(3, min(m.length for m in self.models_) // 2)
        cost = self.window_errors(values) if method == "window" else \
            -self.kalman_loglik(values)
        return classify_frames(cost, width)

    def behaviors_of(self, primitives: npt.ArrayLike, fps: float,
                     min_run_s: float = 1.0) -> npt.NDArray[np.int64]:
        """(T,) behaviour of each frame from its primitive, short runs absorbed."""
        check_is_fitted(self, "models_")
        return behaviors_of(self.behavior_of_, primitives, fps, min_run_s)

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
