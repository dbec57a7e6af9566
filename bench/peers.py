"""Peer methods that p2v's behaviour segmentation is compared with.

Each peer takes per-frame features ``values`` (T, D) and returns a (T,) int64 label per
frame, is deterministic given ``seed`` and is told the true number of behaviours:

* ``kmeans_peer``: the plain baseline of ``core.evaluate.score.kmeans_baseline``.
* ``hmm_peer``: a sticky Gaussian HMM (hmmlearn), diagonal covariances, on standardised,
  PCA-reduced features at about 30 fps; Viterbi decoding.
* ``changepoint_peer``: kernel change-point detection (ruptures, RBF kernel, PELT) at
  about 10 fps, then k-means of the segments' mean and spread.

Run: python bench/peers.py   (smoke test: a synthetic sequence and CMU 86_01 / 86_09)
"""

from __future__ import annotations

import logging
import sys
import warnings
from collections.abc import Callable
from contextlib import contextmanager

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
from scipy.cluster.vq import kmeans2  # noqa: E402

from core.evaluate.score import kmeans_baseline  # noqa: E402

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

HMM_FPS = 30.0
"""Rate [Hz] the HMM sees: behaviours last seconds, so 30 fps loses little and EM runs 4x
faster than at 120 fps."""

HMM_DWELL_S = 2.0
"""Expected stay [s] in one state that sets the HMM's stickiness: shorter than any behaviour
one would label, longer than a gait cycle, so the prior discourages flicker without
dictating the segment lengths."""

CPD_FPS = 10.0
"""Rate [Hz] the change-point search sees (kernel PELT is up to quadratic in the length)."""

CPD_MIN_S = 1.0
"""Shortest segment [s] the change-point search may cut: about one gait cycle, so periodic
motion is not cut into its phases."""

PCA_VARIANCE = 0.95
"""Fraction of the standardised variance the PCA keeps (capped by ``PCA_MAX_DIMS``)."""

PCA_MAX_DIMS = 12
"""Most PCA components kept: diagonal Gaussians and kernel distances in more dimensions
mostly model noise, and EM gets slower."""


def _check(values: npt.ArrayLike, n_clusters: int, fps: float) -> FloatArray:
    x = np.asarray(values, dtype=np.float64)
    x = x.reshape(len(x), -1)
    if not 1 <= n_clusters <= len(x):
        raise ValueError(f"need 1 <= n_clusters <= {len(x)} frames, got {n_clusters}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if not np.all(np.isfinite(x)):
        raise ValueError("values must be finite")
    return x


def _block_means(x: FloatArray, step: int) -> FloatArray:
    """Means of consecutive blocks of ``step`` frames (the last may be shorter).

    Averaging rather than picking every ``step``-th frame keeps the information of all
    frames and damps capture jitter.
    """
    if step == 1:
        return x.copy()
    starts = np.arange(0, len(x), step)
    counts = np.diff(np.append(starts, len(x)))
    return np.add.reduceat(x, starts, axis=0) / counts[:, None]


def _upsample(labels: IntArray, step: int, n_frames: int) -> IntArray:
    return np.repeat(np.asarray(labels, dtype=np.int64), step)[:n_frames]


def _standard_pca(x: FloatArray, variance: float = PCA_VARIANCE,
                  max_dims: int = PCA_MAX_DIMS) -> FloatArray:
    """Standardise every non-constant column, then project on the leading principal axes.

    Standardising first gives every channel the same say (joint angles differ widely in
    range); the components are not whitened so that the minor ones, mostly noise, stay
    small.

    Returns:
        (N, C) scores on the C >= 1 leading components; (N, 0) if every column is constant.
    """
    std = x.std(axis=0)
    keep = std > 1e-12 * max(1.0, float(np.abs(x).max(initial=0.0)))
    if not keep.any():
        return np.zeros((len(x), 0))
    z = (x[:, keep] - x[:, keep].mean(axis=0)) / std[keep]
    _, s, vt = np.linalg.svd(z, full_matrices=False)
    ratio = np.cumsum(s**2) / np.sum(s**2)
    dims = int(min(np.searchsorted(ratio, variance) + 1, max_dims, len(s)))
    return z @ vt[:dims].T


def kmeans_peer(values: npt.ArrayLike, n_clusters: int, fps: float, seed: int = 0) -> IntArray:
    """k-means of the standardised frames (k-means++, best of 10), then a 1 s majority filter.

    Args:
        values: (T, D) float features per frame.
        n_clusters: Number of behaviours k.
        fps: Frames per second.
        seed: Random seed.

    Returns:
        (T,) int64 cluster id per frame.
    """
    return kmeans_baseline(_check(values, n_clusters, fps), n_clusters, fps, seed=seed)


def hmm_peer(values: npt.ArrayLike, n_states: int, fps: float, seed: int = 0,
             restarts: int = 6, short_iter: int = 10, n_iter: int = 100) -> IntArray:
    """Sticky Gaussian HMM with diagonal covariances, fitted by EM, decoded by Viterbi.

    The frames are averaged down to about ``HMM_FPS``, standardised and reduced by PCA
    (``PCA_VARIANCE`` of the variance, at most ``PCA_MAX_DIMS`` components). Stickiness:
    the transition matrix starts with self-transition 1 - 1/d, d the frames of
    ``HMM_DWELL_S``, and has a Dirichlet prior with that mean worth as many transitions as
    a state's share of the frames, so the fitted stay probabilities are pulled about
    halfway towards it; where the states' Gaussians overlap (noise, similar poses) this
    keeps Viterbi from flickering between them. Initialisation: ``restarts`` k-means++
    clusterings (means and per-cluster variances), each followed by ``short_iter`` EM
    iterations; the one with the highest log-likelihood is run on to convergence (the usual
    short-runs strategy, at a fraction of the cost of running every start to the end).

    Args:
        values: (T, D) float features per frame.
        n_states: Number of states (the true number of behaviours).
        fps: Frames per second.
        seed: Random seed.
        restarts: Number of initialisations.
        short_iter: EM iterations of each initialisation before the best is picked.
        n_iter: Most further EM iterations of the best.

    Returns:
        (T,) int64 state per frame.
    """
    from hmmlearn.hmm import GaussianHMM

    x = _check(values, n_states, fps)
    step = max(1, int(round(fps / HMM_FPS)))
    z = _standard_pca(_block_means(x, step))
    k = n_states
    if z.shape[1] == 0 or k == 1:
        return np.zeros(len(x), dtype=np.int64)
    if len(z) < 2 * k:  # too few frames to fit k Gaussians
        return kmeans_peer(x, k, fps, seed)
    dwell = max(2.0, HMM_DWELL_S * fps / step)
    sticky = np.full((k, k), 1.0 / (dwell * (k - 1)))
    np.fill_diagonal(sticky, 1.0 - 1.0 / dwell)
    min_covar = 1e-3 * float(np.mean(z.var(axis=0)))  # relative to the data, so scale-free
    rng = np.random.default_rng(seed)
    best_ll, best = -np.inf, None
    with _quiet_hmmlearn():
        for _ in range(restarts):
            means, lab = kmeans2(z, k, minit="++", missing="warn", seed=rng)
            covars = np.array([z[lab == j].var(axis=0) if np.sum(lab == j) > 1
                               else z.var(axis=0) for j in range(k)]) + min_covar
            model = GaussianHMM(k, covariance_type="diag", min_covar=min_covar,
                                transmat_prior=1.0 + len(z) / k * sticky, algorithm="viterbi",
                                n_iter=short_iter, tol=1e-4 * len(z), params="stmc",
                                init_params="")
            model.startprob_ = np.full(k, 1.0 / k)
            model.transmat_ = sticky.copy()
            model.means_ = means
            model.covars_ = covars
            ll = _fit(model, z)
            if ll > best_ll:
                best_ll, best = ll, model
        if best is not None:
            best.n_iter = n_iter
            if _fit(best, z) == -np.inf:  # the long run broke down: decode nothing from it
                best = None
        if best is None:
            return kmeans_peer(x, k, fps, seed)
        _, states = best.decode(z, algorithm="viterbi")
    return _upsample(states, step, len(x))


def _fit(model, z: FloatArray) -> float:
    """Run (or continue) EM; the log-likelihood, -inf if the run degenerated."""
    try:
        model.fit(z)
        ll = float(model.score(z))
    except (ValueError, np.linalg.LinAlgError):  # e.g. a state lost all its frames
        return -np.inf
    return ll if np.isfinite(ll) else -np.inf


@contextmanager
def _quiet_hmmlearn():
    """Silence hmmlearn's log warnings (rounding-level likelihood decreases near
    convergence, "degenerate solution" notes on tiny inputs) and numpy's warnings."""
    logger = logging.getLogger("hmmlearn")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def changepoint_peer(values: npt.ArrayLike, n_clusters: int, fps: float,
                     seed: int = 0) -> IntArray:
    """Kernel change-point detection, then k-means of the segments.

    The frames are averaged down to about ``CPD_FPS``, standardised and reduced by PCA as
    for the HMM. ruptures' ``KernelCPD`` (RBF kernel, median-heuristic bandwidth, PELT)
    cuts segments of at least ``CPD_MIN_S``; the penalty is BIC-like, log(n) per change
    point for n samples: the RBF cost of a segment is at most its length, so this charges a
    change about log(n) samples' worth of fit, independent of the feature dimension. Each
    segment is described by the mean and the standard deviation of its features (the spread
    tells a periodic behaviour from a still pose with the same mean), in the units of the
    standardised features, and the segments are clustered by k-means weighted by their
    length, so that many short segments cannot outvote the long ones. The descriptors are
    not standardised again across segments: over a handful of segments that would blow up
    the minor components, mostly noise, which the PCA deliberately leaves small.

    Args:
        values: (T, D) float features per frame.
        n_clusters: Number of behaviours k.
        fps: Frames per second.
        seed: Random seed (bandwidth sample and k-means).

    Returns:
        (T,) int64 cluster id per frame.
    """
    import ruptures
    from scipy.spatial.distance import pdist
    from sklearn.cluster import KMeans

    x = _check(values, n_clusters, fps)
    step = max(1, int(round(fps / CPD_FPS)))
    z = _standard_pca(_block_means(x, step))
    if z.shape[1] == 0 or n_clusters == 1:
        return np.zeros(len(x), dtype=np.int64)
    n = len(z)
    rng = np.random.default_rng(seed)
    min_size = max(2, int(round(CPD_MIN_S * fps / step)))
    ends = [n]
    if n >= 2 * min_size:
        sample = z if n <= 2000 else z[np.sort(rng.choice(n, 2000, replace=False))]
        d2 = pdist(sample, metric="sqeuclidean")
        med = float(np.median(d2[d2 > 0])) if np.any(d2 > 0) else 1.0
        algo = ruptures.KernelCPD(kernel="rbf", min_size=min_size, params={"gamma": 1.0 / med})
        ends = algo.fit(z).predict(pen=float(np.log(n)))
    bounds = np.concatenate([[0], np.asarray(ends, dtype=np.int64)])
    lengths = np.diff(bounds)
    desc = np.array([np.concatenate([z[a:b].mean(axis=0), z[a:b].std(axis=0)])
                     for a, b in zip(bounds[:-1], bounds[1:], strict=True)])
    if len(desc) <= n_clusters:  # every segment is a cluster of its own
        seg_labels = np.arange(len(desc), dtype=np.int64)
    else:
        km = KMeans(n_clusters, n_init=10, random_state=int(rng.integers(2**31 - 1)))
        seg_labels = km.fit(desc, sample_weight=lengths.astype(np.float64)).labels_
    per_sample = np.repeat(np.asarray(seg_labels, dtype=np.int64), lengths)
    return _upsample(per_sample, step, len(x))


PEERS: dict[str, Callable[..., IntArray]] = {
    "k-means, true k": kmeans_peer,
    "sticky HMM, true k": hmm_peer,
    "change points + k-means, true k": changepoint_peer,
}
"""Display name -> peer ``f(values, k, fps, seed=0) -> (T,) int64 labels``."""


def _synthetic(fps: float = 120.0, seconds: float = 10.0, channels: int = 10, seed: int = 0
               ) -> tuple[FloatArray, IntArray]:
    """Regimes A B C A of sinusoids with regime-specific frequencies and offsets, plus noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fps)) / fps
    params = [(rng.uniform(0.5, 2.0, channels), rng.normal(0, 1, channels),
               rng.uniform(0, 2 * np.pi, channels)) for _ in range(3)]
    parts, truth = [], []
    for regime in (0, 1, 2, 0):
        freq, offset, phase = params[regime]
        parts.append(offset + np.sin(2 * np.pi * freq * t[:, None] + phase))
        truth.append(np.full(len(t), regime))
    x = np.concatenate(parts)
    return x + rng.normal(0, 0.1, x.shape), np.concatenate(truth).astype(np.int64)


def main() -> None:
    from bench._common import LABELS, load_trial, median_time, table
    from core.evaluate.score import hungarian_accuracy, load_labels, score_trial

    x, truth = _synthetic()
    rows = []
    for name, peer in PEERS.items():
        secs, lab = median_time(lambda p=peer: p(x, 3, 120.0, seed=0))
        again = peer(x, 3, 120.0, seed=0)
        rows.append([name, hungarian_accuracy(lab, truth), secs, bool(np.array_equal(lab, again))])
    print(f"synthetic A B C A, {len(x)} frames x {x.shape[1]} channels at 120 fps")
    print(table(["peer", "accuracy", "time [s]", "deterministic"], rows))

    rows = []
    for trial in ("86_01", "86_09"):
        m = load_trial(trial)
        labels = load_labels(LABELS, trial)
        feats = m.values[:, m.rotation_mask()]
        k = len(labels.labels)
        for name, peer in PEERS.items():
            secs, lab = median_time(lambda p=peer, f=feats, k=k, fps=m.fps: p(f, k, fps, seed=0))
            s = score_trial(lab, labels, m.fps)
            rows.append([trial, name, k, s["accuracy"], s["nmi"], s["boundary_f1"], secs])
    print()
    print(table(["trial", "peer", "k", "accuracy", "nmi", "boundary F1", "time [s]"], rows))


if __name__ == "__main__":
    main()
