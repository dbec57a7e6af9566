"""Behaviours as stretches of motion whose windowed statistics stay alike.

A behaviour (walking, a set of squats, clapping) is something done for a while: over a
second or two its postures keep the same mean and the same spread, whatever the phase of
each swing. Each frame is described by the mean and the standard deviation of every channel
over a window centred on it; frames of one behaviour form one compact group of such
descriptors, wherever and how often the behaviour comes back. The groups are found by
k-means for every k up to ``k_max``, each labelling smoothed over ``min_run_s`` (a
behaviour lasts longer than that), and the number of behaviours is the k of the best mean
silhouette (with ``parsimony`` below 1, the smallest k within that share of the best).
Each channel counts with a weight, the body beyond its joint
(:func:`core.vocab.features.extent_weights`): a toe's or a finger's glitch must not make
one behaviour two.

This replaces the published meta-level (a second spatio-temporal Isomap over the
primitive sequence, :mod:`core.vocab.behaviors`, still there as ``behaviors="meta"``),
which needs each hand-over between primitives to recur three times: on the development
suite (``bench/suite``, ``python bench/vocab_scores.py --suite``) it reaches 0.72 / 0.78
mean behaviour accuracy on the recombined CMU groups and 0.61 on four-minute performances,
this 0.995 / 0.95 and 0.95 (suite mean 0.96; CMU 86_01 / 86_09 0.99 / 1.00, with the
entry refinement of :func:`core.vocab.behaviors.refine_boundaries`).

References:
    P. J. Rousseeuw, "Silhouettes: a graphical aid to the interpretation and validation of
    cluster analysis", J. Comput. Appl. Math. 20, 1987.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.cluster.vq import kmeans2
from scipy.ndimage import uniform_filter1d
from scipy.spatial.distance import cdist

from core._validation import Interval, check_is_fitted, check_params
from core.errors import DataError
from core.vocab.behaviors import join_short_runs
from core.vocab.primitives import renumber

__all__ = ["window_descriptors", "silhouette", "WindowBehaviors", "WindowClassifier"]


def window_descriptors(values: npt.ArrayLike, fps: float, width_s: float,
                       starts: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
    """(T, 2D) mean and standard deviation of every channel over a centred window.

    Args:
        values: (T, D) channels per frame (radians).
        fps: frame rate in [Hz].
        width_s: half-width of the window in [s].
        starts: (F,) first frame of each file of a collection: no window runs across the
            end of a file (each file's end frames are repeated, as the motion's are).
    """
    x = np.asarray(values, dtype=np.float64)
    fs = None if starts is None else np.asarray(starts, dtype=np.int64)
    if fs is not None and len(fs) > 1:
        edges = [*fs.tolist(), len(x)]
        return np.concatenate([window_descriptors(x[a:b], fps, width_s)
                               for a, b in zip(edges[:-1], edges[1:], strict=True)], axis=0)
    size = max(1, int(round(2 * width_s * fps)) | 1)
    mean = uniform_filter1d(x, size, axis=0, mode="nearest")
    sq = uniform_filter1d(x * x, size, axis=0, mode="nearest")
    return np.concatenate([mean, np.sqrt(np.maximum(sq - mean * mean, 0.0))], axis=1)


def silhouette(x: npt.ArrayLike, labels: npt.ArrayLike) -> float:
    """Mean silhouette of a labelling (Euclidean); 0 for a single group.

    Args:
        x: (N, F) points.
        labels: (N,) int group of each point.
    """
    pts = np.asarray(x, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.int64)
    ids, inv = np.unique(lab, return_inverse=True)
    if len(ids) < 2:
        return 0.0
    d = cdist(pts, pts)  # (N, N)
    sums = np.stack([d[:, inv == g].sum(axis=1) for g in range(len(ids))], axis=1)  # (N, K)
    counts = np.bincount(inv, minlength=len(ids)).astype(np.float64)
    own = counts[inv] - 1
    a = sums[np.arange(len(pts)), inv] / np.maximum(own, 1)
    other = sums / counts[None, :]
    other[np.arange(len(pts)), inv] = np.inf
    b = other.min(axis=1)
    s = np.where(own > 0, (b - a) / np.maximum(np.maximum(a, b), 1e-300), 0.0)
    return float(s.mean())


def _mode_filter(labels: npt.NDArray[np.int64], width: int) -> npt.NDArray[np.int64]:
    """Sliding-window majority of labels (the end labels repeated past the ends)."""
    if width <= 1 or len(labels) == 0:
        return labels.copy()
    k = int(labels.max()) + 1
    counts = uniform_filter1d(np.eye(k)[labels], width, axis=0, mode="nearest")  # (N, K)
    counts[np.arange(len(labels)), labels] += 1e-6  # ties keep a frame's own label
    ret: npt.NDArray[np.int64] = np.argmax(counts, axis=1).astype(np.int64)
    return ret


def _absorb_short(labels: npt.NDArray[np.int64], min_len: int) -> npt.NDArray[np.int64]:
    """Runs shorter than ``min_len`` samples take the label of their longer neighbour."""
    return join_short_runs(labels, np.ones(len(labels)), min_len)


def _weighted(x: npt.NDArray[np.float64], weights: npt.ArrayLike | None, what: str
              ) -> npt.NDArray[np.float64]:
    """``x`` (T, D) with each channel scaled by its weight (a window's mean and spread
    scale with it)."""
    if weights is None:
        return x
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (x.shape[1],) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise DataError(f"{what}: weights must be {x.shape[1]} finite values >= 0, one per "
                        f"channel; got shape {w.shape}.")
    return x * w[None, :]


def _standardise(desc: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64],
                                                         npt.NDArray[np.float64], float]:
    """Descriptors centred and divided by one scale for all channels (a still channel must
    not be blown up to unit spread); also the mean and the scale."""
    mean = desc.mean(axis=0)
    scale = float(desc.std(axis=0).mean()) or 1.0
    return (desc - mean) / scale, mean, scale


@dataclass(frozen=True, eq=False)
class _Candidate:
    tried: int
    """k of the k-means."""
    k: int
    """Behaviours left after smoothing."""
    labels: npt.NDArray[np.int64]
    """(N,) int64 smoothed labels of the sampled frames."""
    score: float


class WindowBehaviors:
    """Behaviour of every frame from windowed statistics, their number chosen by the data.

    Args:
        width_s: half-width in [s] of the window of each frame's mean and spread.
        rate: frames per second at which descriptors are clustered (the motion is sampled
            down to it: a behaviour lasts seconds, so 10 Hz loses nothing).
        k_max: most behaviours considered.
        parsimony: the chosen k is the smallest whose silhouette is at least this share of
            the best k's (1 takes the best).
        min_run_s: shortest run of one behaviour in [s]; shorter runs join a neighbour.
        min_silhouette: a split into behaviours whose silhouette stays below this is no
            structure: the motion is one behaviour.
        n_init: k-means restarts per k.
        max_points: at most this many sampled frames enter a silhouette (evenly spaced),
            so its cost stays bounded on long motions.
        seed: seed of the k-means starts.

    Attributes:
        labels_: (T,) int64 behaviour of each frame, numbered by first appearance.
        n_behaviors_: the number chosen.
        scores_: {k: silhouette} of every k of the k-means tried (1: the single
            behaviour, 0 by definition), after smoothing; a k whose smoothed labelling
            repeats an earlier one is left out.
        chosen_k_: the k of the k-means whose labelling was kept.
        descriptors_: (N, 2D) standardised descriptors of the sampled frames.
        step_: frames between sampled frames.
    """

    _constraints = {
        "width_s": [Interval("real", 0, None, open_low=True)],
        "rate": [Interval("real", 0, None, open_low=True)],
        "k_max": [Interval("int", 1, None)],
        "parsimony": [Interval("real", 0, 1)],
        "min_run_s": [Interval("real", 0, None)],
        "min_silhouette": [Interval("real", -1, 1)],
        "n_init": [Interval("int", 1, None)],
        "max_points": [Interval("int", 10, None)],
        "seed": [Interval("int", 0, None)],
    }

    def __init__(self, *, width_s: float = 1.0, rate: float = 10.0, k_max: int = 10,
                 parsimony: float = 1.0, min_run_s: float = 1.0,
                 min_silhouette: float = 0.25, n_init: int = 4,
                 max_points: int = 2500, seed: int = 0) -> None:
        self.width_s = width_s
        self.rate = rate
        self.k_max = k_max
        self.parsimony = parsimony
        self.min_run_s = min_run_s
        self.min_silhouette = min_silhouette
        self.n_init = n_init
        self.max_points = max_points
        self.seed = seed

    def _best_split(self, desc: npt.NDArray[np.float64], run: int, rng: np.random.Generator
                    ) -> tuple[_Candidate, list[_Candidate]]:
        """The chosen labelling of ``desc`` (N, F), in time order, and every candidate."""
        n = len(desc)
        probe = np.unique(np.linspace(0, n - 1, min(n, self.max_points)).astype(np.int64))
        candidates = [_Candidate(1, 1, np.zeros(n, dtype=np.int64), 0.0)]
        for k in range(2, min(self.k_max, n // max(run, 1)) + 1):
            best_lab, best_cost = None, np.inf
            for _ in range(self.n_init):
                centres, lab = kmeans2(desc, k, minit="++", seed=rng)
                cost = float(((desc - centres[lab]) ** 2).sum())
                if cost < best_cost:
                    best_lab, best_cost = lab.astype(np.int64), cost
            assert best_lab is not None
            lab = renumber(_absorb_short(_mode_filter(best_lab, run | 1), run))
            if lab.max() + 1 < 2 or any(c.k == lab.max() + 1 and np.array_equal(c.labels, lab)
                                        for c in candidates):
                continue
            candidates.append(_Candidate(k, int(lab.max()) + 1, lab,
                                         silhouette(desc[probe], lab[probe])))
        best = max(c.score for c in candidates)
        # Below this silhouette no split is real structure (Rousseeuw's "no substantial
        # structure"): one behaviour, whose own silhouette is undefined, is kept.
        chosen = min((c for c in candidates if c.score >= self.parsimony * best and c.k > 1
                      and c.score >= self.min_silhouette),
                     key=lambda c: c.k, default=candidates[0])
        return chosen, candidates

    def fit(self, values: npt.ArrayLike, y: object = None, *, fps: float,
            weights: npt.ArrayLike | None = None) -> WindowBehaviors:
        """Label the frames of ``values`` (T, D) recorded at ``fps`` [Hz], each channel
        counted with its ``weights`` (D,) (:func:`core.vocab.features.extent_weights`;
        None: all alike)."""
        check_params(self)
        x = np.asarray(values, dtype=np.float64)
        if x.ndim != 2 or len(x) < 2:
            raise DataError(f"behaviours need (T, D) channels over at least 2 frames; got "
                            f"shape {x.shape}.")
        x = _weighted(x, weights, "behaviours")
        n_frames = len(x)
        step = max(1, int(round(fps / self.rate)))
        desc, _, _ = _standardise(window_descriptors(x, fps, self.width_s)[::step])  # (N, 2D)
        n = len(desc)
        run = max(1, int(round(self.min_run_s * fps / step)))
        rng = np.random.default_rng(self.seed)
        chosen, candidates = self._best_split(desc, run, rng)
        labels = chosen.labels
        # Sample i stands at frame i * step: every frame takes its nearest sample's label.
        nearest = np.minimum(np.round(np.arange(n_frames) / step).astype(np.int64), n - 1)
        self.labels_ = renumber(labels[nearest])
        self.n_behaviors_ = int(self.labels_.max()) + 1
        self.scores_ = {c.tried: c.score for c in candidates}
        self.chosen_k_ = chosen.tried
        self.descriptors_ = desc
        self.step_ = step
        return self


class WindowClassifier:
    """Behaviour of each frame of a new motion, by the nearest behaviour of a vocabulary.

    Fitted on a vocabulary's own frames and behaviours: each behaviour is the centre of its
    frames' window descriptors (standardised as in :class:`WindowBehaviors`); a new frame
    takes the behaviour whose centre is nearest in units of that behaviour's spread, and
    runs shorter than ``min_run_s`` join a neighbour.

    Args:
        width_s: half-width in [s] of the descriptor window (the vocabulary's).
        min_run_s: shortest run of one behaviour in [s].

    Attributes:
        centres_: (B, 2D) descriptor centre of each behaviour.
        spread_: (B,) root-mean-square distance of a behaviour's frames to its centre.
        mean_, scale_: (2D,) and scalar, the training descriptors' standardisation.
        weights_: (D,) weight of each channel, or None.
    """

    _constraints = {
        "width_s": [Interval("real", 0, None, open_low=True)],
        "min_run_s": [Interval("real", 0, None)],
    }

    def __init__(self, *, width_s: float = 1.0, min_run_s: float = 2.0) -> None:
        self.width_s = width_s
        self.min_run_s = min_run_s

    def fit(self, values: npt.ArrayLike, labels: npt.ArrayLike, *, fps: float,
            weights: npt.ArrayLike | None = None, starts: npt.ArrayLike | None = None
            ) -> WindowClassifier:
        """Learn from (T, D) ``values`` at ``fps`` [Hz] and their (T,) behaviour labels,
        each channel counted with its ``weights`` (D,) (None: all alike), as the
        behaviours were found; ``starts`` (F,) first frames of a collection's files, so
        no window runs across the end of one."""
        check_params(self)
        x = np.asarray(values, dtype=np.float64)
        lab = np.asarray(labels, dtype=np.int64)
        if x.ndim != 2 or len(x) != len(lab) or not (lab >= 0).any():
            raise DataError(f"a classifier needs (T, D) values and (T,) labels, some >= 0; got "
                            f"shapes {x.shape} and {lab.shape}.")
        self.weights_ = None if weights is None else np.asarray(weights, dtype=np.float64)
        x = _weighted(x, self.weights_, "classifier")
        z, self.mean_, self.scale_ = _standardise(window_descriptors(x, fps, self.width_s,
                                                                     starts))
        ids = np.arange(int(lab.max()) + 1)
        self.centres_ = np.stack([z[lab == b].mean(axis=0) if (lab == b).any()
                                  else np.full(z.shape[1], np.inf) for b in ids])
        self.spread_ = np.array([np.sqrt(((z[lab == b] - self.centres_[b]) ** 2).sum(axis=1)
                                         .mean()) if (lab == b).any() else 1.0 for b in ids])
        self.spread_ = np.maximum(self.spread_, 1e-3 * (float(self.spread_.max()) or 1.0))
        return self

    def predict(self, values: npt.ArrayLike, *, fps: float) -> npt.NDArray[np.int64]:
        """(T,) int64 behaviour of each frame of ``values`` (the vocabulary's channels)."""
        check_is_fitted(self, "centres_")
        x = np.asarray(values, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.centres_.shape[1] // 2:
            raise DataError(f"values must be (T, {self.centres_.shape[1] // 2}) over the "
                            f"vocabulary's channels; got shape {x.shape}.")
        x = _weighted(x, self.weights_, "classifier")
        z = (window_descriptors(x, fps, self.width_s) - self.mean_) / self.scale_
        d = cdist(z, np.where(np.isfinite(self.centres_), self.centres_, 1e300))
        lab = np.argmin(d / self.spread_[None, :], axis=1).astype(np.int64)
        run = max(1, int(round(self.min_run_s * fps)))
        return _absorb_short(_mode_filter(lab, run | 1), run)
