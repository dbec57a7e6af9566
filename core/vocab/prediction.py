"""Prediction of the next frames of observed motion by every primitive.

From recent motion, a primitive's prediction follows its recorded instances from the
frames nearest in posture and velocity, limb by limb (:mod:`core.vocab.matching`),
mixed per channel with the last few frame differences in proportions learned by
cross-fitting (:mod:`core.vocab.correction`). A recorded continuation that reaches the end
of its run of training segments goes on from the training frame nearest in posture and
velocity (``ForwardModels(chain=...)``; before, it held its last posture: 1 s ahead on
recombined-csv-00 0.839 -> 0.769 rad, on long-bvh-00 0.276 -> 0.083). From a posture
alone, the primitive's flow is integrated from the phase of the nearest samples.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from core.errors import DataError
from core.vocab.correction import PredictionCorrection
from core.vocab.synthesis import PrimitiveModel
from core.vocab.vocabulary import Vocabulary

__all__ = ["fit_correction", "predict_next"]

ModelBuilder = Callable[[npt.NDArray[np.int64]], Sequence[PrimitiveModel]]
"""Builds the primitives' models from a set of segments (without correction)."""


def fit_correction(vocab: Vocabulary, segments: npt.NDArray[np.int64], build: ModelBuilder,
                   *, folds: int, history: int, horizon: int
                   ) -> PredictionCorrection | None:
    """How far each channel trusts the proposal against the recent motion, learned by
    cross-fitting: models built by ``build`` without one fold of ``segments`` predict that
    fold's frames (every third one). None with fewer than two folds or too few samples.

    Args:
        vocab: the vocabulary whose motion (``features``) is predicted.
        segments: (S',) int64 segments the models are built from.
        build: models from a subset of ``segments``.
        folds: folds of the cross-fitting (at most one per segment).
        history: recent frame differences a prediction uses.
        horizon: steps ahead with coefficients of their own.
    """
    f = vocab.features
    use = segments[np.argsort(vocab.bounds[segments, 0])]
    folds = min(folds, len(use))
    if folds < 2:
        return None
    k = history
    proposals, differences, targets = [], [], []
    for i in range(folds):
        held = use[i::folds]
        rest = np.setdiff1d(use, held)
        models = build(rest)
        seen = set(vocab.primitive_labels[rest].tolist())
        for s in held:
            p = int(vocab.primitive_labels[s])
            if p < 0 or p not in seen:  # unassigned, or its model would be built
                # from the held segments
                continue
            a, b = (int(x) for x in vocab.bounds[s])
            for t in range(max(a, k), min(b, len(f) - horizon - 1), 3):
                proposals.append(models[p].proposal(f[t], f[t - 1], horizon))
                differences.append(f[t - k + 1:t + 1][::-1] - f[t - k:t][::-1])
                targets.append(f[t + 1:t + 1 + horizon] - f[t])
    if len(proposals) < 2 * (1 + k):
        return None
    return PredictionCorrection.from_samples(np.array(proposals), np.array(differences),
                                    np.array(targets))


def predict_next(models: Sequence[PrimitiveModel], posture: npt.ArrayLike, horizon: int,
                 previous: npt.ArrayLike | None = None, *, history: int, pull: float,
                 correction: Callable[[], PredictionCorrection | None] | None = None
                 ) -> npt.NDArray[np.float64]:
    """(P, horizon, d): each primitive's next ``horizon`` postures from ``posture`` (d,),
    radians.

    Args:
        models: the primitives' models, in id order.
        posture: (d,) the current posture.
        horizon: frames ahead.
        previous: the frames just before ``posture``: (d,) one, or (k, d) oldest first
            (the last ``history`` are used). With them, the recorded frames nearest in
            posture and velocity are followed (:meth:`PrimitiveModel.proposal`) and mixed
            with the recent motion by ``correction``'s result; without, the flow is
            integrated from the phase of the nearest samples.
        history: recent frames used.
        pull: share of the way to the nearest samples added to each flow step.
        correction: gives the learned correction (called only with ``previous``).
    """
    x0 = np.asarray(posture, dtype=np.float64)
    d = len(models[0].start_posture) if models else 0
    if x0.shape != (d,):
        raise DataError(f"a posture has the vocabulary's {d} channels; got shape "
                        f"{x0.shape}.")
    out = np.empty((len(models), horizon, d))
    if previous is not None:
        prev = np.atleast_2d(np.asarray(previous, dtype=np.float64))
        if prev.ndim != 2 or prev.shape[1] != d or not len(prev):
            raise DataError(f"previous postures are (k, {d}) or ({d},); got shape "
                            f"{np.shape(previous)}.")
        diffs = np.diff(np.concatenate([prev[-history:], x0[None]]), axis=0)[::-1]
        corr = None if correction is None else correction()
        for m in models:
            prop = m.proposal(x0, prev[-1], horizon)
            out[m.primitive] = x0 + (prop if corr is None else corr(prop, diffs))
        return out
    for m in models:
        x, phase = x0.copy(), float(m.flow.phase_of(x0[None])[0])
        for h in range(horizon):
            nxt, dp = m.flow.step(x[None], np.array([phase]), pull)
            x = nxt[0]
            phase = min(1.0, phase + float(dp[0]))
            out[m.primitive, h] = x
    return out
