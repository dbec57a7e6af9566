"""The use cases of a vocabulary's forward models: ``synthesize``, ``predict_report`` and
``classify``, over their parameter tables (:mod:`core.params`), as the command line, the
web API and the benches call them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from core.errors import DataError
from core.motion import Motion
from core.params import ClassifyParams, PredictParams, SynthesisParams
from core.vocab.features import repair_nans, rotation_vector_joints, vocabulary_features
from core.vocab.forward import ForwardModels, Synthesis
from core.vocab.vocabulary import Vocabulary

__all__ = ["observe", "synthesize", "constant_velocity", "PredictionReport",
           "predict_report", "Classification", "classify"]


def observe(vocab: Vocabulary, motion: Motion, *, name: str = "the motion") -> Motion:
    """``motion`` as ``vocab`` sees it: its channels, in its order, radians (NaNs
    repaired). ``name`` says which motion in the error when channels are missing."""
    feats = vocabulary_features(repair_nans(motion), vocab.params.get("channels"),
                                rotation_vectors=rotation_vector_joints(vocab.channels))
    missing = [c for c in vocab.channels if c not in feats.channels]
    if missing:
        raise DataError(f"{name} lacks the vocabulary's channels {missing[:5]}; classify "
                        "motions of the same skeleton.")
    return feats.select(vocab.channels)


def synthesize(models: ForwardModels, *, primitive: int | None = None,
               behavior: int | None = None, start: npt.ArrayLike | None = None,
               params: SynthesisParams | None = None) -> Synthesis:
    """A primitive's motion, or a behaviour's (its primitives in turn), from ``start``
    (d,) (default: the mean start posture), up to ``params.frames``.

    A behaviour's next primitive is the likeliest one without ``params.seed``; with one,
    it is drawn from the transition probabilities by a generator of that seed.
    """
    p = params or SynthesisParams()
    if (primitive is None) == (behavior is None):
        raise DataError("give exactly one of 'primitive' or 'behavior'.")
    if primitive is not None:
        return models.synthesize(primitive, start, p.frames)
    assert behavior is not None  # narrowed above
    return models.synthesize_behavior(behavior, start, p.frames, seed=p.seed,
                                      mode="likely" if p.seed is None else "sample")


def constant_velocity(values: npt.ArrayLike, frame: int, horizon: int
                      ) -> npt.NDArray[np.float64]:
    """(horizon, d) the baseline prediction: frame ``frame`` of ``values`` (T, d) moved on
    by its last frame difference, step after step."""
    v = np.asarray(values, dtype=np.float64)
    out: npt.NDArray[np.float64] = v[frame] + np.arange(1, horizon + 1)[:, None] * (
        v[frame] - v[frame - 1])
    return out


@dataclass(frozen=True)
class PredictionReport:
    """Each primitive's prediction error over the frames after ``frame``, beside constant
    velocity's."""

    frame: int
    horizon: int
    errors: npt.NDArray[np.float64]
    """(P,) RMS over the ``horizon`` frames of each primitive's posture error, [rad]."""
    constant_velocity: float
    """The same of constant velocity, [rad]."""
    held_out: int | None
    """On the vocabulary's own motion: the segment holding ``frame``, which the models
    were built without (so the figures are those of new motion); else None."""
    held_out_primitive: int | None
    """The held-out segment's primitive (-1: unassigned)."""
    in_sample: bool
    """The held-out segment is its primitive's only instance: the figure is in-sample."""


def predict_report(models: ForwardModels, values: npt.ArrayLike, frame: int,
                   params: PredictParams | None = None, *, fps: float | None = None
                   ) -> PredictionReport:
    """Predict ``params.horizon`` after ``frame`` of ``values`` (T, d) (the vocabulary's
    channels, :func:`observe`) with every primitive, the frames before as the recent
    motion. A horizon in seconds counts frames at ``fps`` [frames/s], the rate of
    ``values`` (default: the vocabulary's).

    On the vocabulary's own motion the models would remember what follows ``frame``; they
    are built again without the segment holding it, as for new motion.
    """
    p = params or PredictParams()
    v = np.asarray(values, dtype=np.float64)
    k = p.horizon.frames(models.vocabulary_.fps if fps is None else fps)
    if not 1 <= frame < len(v) - k:
        raise DataError(f"frame must leave {k} frames after it and one before: 1 to "
                        f"{len(v) - k - 1}; got {frame}.")
    vocab = models.vocabulary_
    held: int | None = None
    prim: int | None = None
    in_sample = False
    s = int(vocab.frame_table()[frame, 1]) if frame < vocab.n_frames else -1
    if s >= 0 and v.shape == vocab.features.shape and np.allclose(v, vocab.features):
        held, prim = s, int(vocab.primitive_labels[s])
        models = ForwardModels(**models.get_params()).fit(
            vocab, [x for x in range(vocab.n_segments) if x != s])
        in_sample = prim >= 0 and int(np.sum(vocab.primitive_labels == prim)) == 1
    pred = models.predict(v[frame], k, previous=v[max(0, frame - models.history):frame])
    truth = v[frame + 1:frame + 1 + k]
    err = np.sqrt(np.mean(np.sum((pred - truth) ** 2, axis=2), axis=1))
    cv = constant_velocity(v, frame, k)
    return PredictionReport(frame, k, err, float(np.sqrt(np.mean(np.sum((cv - truth) ** 2,
                                                                        axis=1)))),
                            held, prim, in_sample)


@dataclass(frozen=True)
class Classification:
    """Each frame's primitive and behaviour."""

    primitives: npt.NDArray[np.int64]
    """(T,) primitive best modelling each frame."""
    behaviors: npt.NDArray[np.int64]
    """(T,) behaviour of each frame."""

    @property
    def runs(self) -> int:
        """Intervals of one primitive."""
        return 1 + int((self.primitives[1:] != self.primitives[:-1]).sum())

    def csv(self) -> str:
        """``frame,primitive,behavior`` per frame, with its header."""
        lines = ["frame,primitive,behavior"] + [
            f"{t},{int(p)},{int(b)}"
            for t, (p, b) in enumerate(zip(self.primitives, self.behaviors, strict=True))]
        return "\n".join(lines) + "\n"


def classify(models: ForwardModels, values: npt.ArrayLike, fps: float,
             params: ClassifyParams | None = None) -> Classification:
    """The primitive and behaviour of each frame of ``values`` (T, d) (the vocabulary's
    channels) at ``fps`` [frames/s], by ``params.method``."""
    p = params or ClassifyParams()
    prims = models.classify(values, method=p.method)
    return Classification(prims, models.classify_behaviors(values, fps, prims))
