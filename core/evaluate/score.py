"""Score an unsupervised temporal segmentation of a motion against human behaviour labels
(evaluation: raises :class:`~core.errors.DataError` for mismatched labellings)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.cluster.vq import kmeans2
from scipy.optimize import linear_sum_assignment

from core.errors import DataError, FormatError, ParameterError
from core.vocab.classification import majority_filter

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class TrialLabels:
    """Human behaviour labels of one trial.

    Attributes:
        name: Trial name, e.g. ``"86_01"``.
        frames: Number of frames T.
        labels: Distinct label names in order of first appearance.
        frame_labels: (T,) int64, index into ``labels`` for every 0-based frame.
        boundaries: (B,) int64, 0-based first frame of every segment but the first.
        windows: (B, 2) int64, 0-based inclusive [first, last] transition window
            of each boundary (the last segment's placeholder window is dropped).
        in_transition: (T,) bool, True for frames inside any of ``windows``.
    """

    name: str
    frames: int
    labels: tuple[str, ...]
    frame_labels: IntArray
    boundaries: IntArray
    windows: IntArray
    in_transition: npt.NDArray[np.bool_]


def load_labels(path: str | Path, trial: str) -> TrialLabels:
    """Read one trial's labels from a labels JSON file.

    The file holds ``{"fps": .., "trials": {name: {"frames": T, "segments":
    [{"label": str, "end": int, "transition": [first, last]}, ...]}}}`` with
    1-based inclusive frame numbers; segment ends must increase strictly and
    the last one must equal ``frames``. Transition windows need not contain
    their segment end (some human labels don't) and may overlap.

    Args:
        path: Path of the JSON file.
        trial: Trial name, a key of ``"trials"``.

    Returns:
        The trial's labels, converted to 0-based frame indices.

    Raises:
        FormatError: If the file is unreadable or malformed, or lacks ``trial``.
    """
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"cannot read labels file: {exc}", path=path) from exc
    except json.JSONDecodeError as exc:
        raise FormatError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno) from exc
    trials = data.get("trials") if isinstance(data, dict) else None
    if not isinstance(trials, dict):
        raise FormatError("missing 'trials' object", path=path)
    if trial not in trials:
        raise FormatError(f"no trial {trial!r}; available: {', '.join(sorted(trials))}", path=path)
    try:
        entry = trials[trial]
        frames = _as_int(entry["frames"])
        segments = entry["segments"]
        names = [seg["label"] for seg in segments]
        ends = [_as_int(seg["end"]) for seg in segments]
        wins = [[_as_int(v) for v in seg["transition"]] for seg in segments]
    except (KeyError, TypeError, ValueError) as exc:
        raise FormatError(f"trial {trial!r}: malformed entry ({exc!r})", path=path) from exc
    if frames < 1 or not segments or not all(isinstance(n, str) for n in names):
        raise FormatError(f"trial {trial!r}: need frames >= 1 and named segments", path=path)
    if any(b <= a for a, b in zip([0] + ends, ends, strict=False)) or ends[-1] != frames:
        raise FormatError(f"trial {trial!r}: segment ends must increase up to frames", path=path)
    if any(len(w) != 2 or not 1 <= w[0] <= w[1] <= frames for w in wins):
        raise FormatError(f"trial {trial!r}: bad transition window", path=path)
    labels = tuple(dict.fromkeys(names))
    starts = np.array([0] + ends[:-1], dtype=np.int64)
    frame_labels = np.repeat(np.array([labels.index(n) for n in names], dtype=np.int64),
                             np.diff(np.append(starts, frames)))
    windows = np.array(wins[:-1], dtype=np.int64).reshape(-1, 2) - 1
    in_transition = np.zeros(frames, dtype=bool)
    for first, last in windows:
        in_transition[first:last + 1] = True
    return TrialLabels(trial, frames, labels, frame_labels, starts[1:], windows, in_transition)


def _as_int(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
        raise DataError(f"not an integer: {value!r}")
    return int(value)


def _contingency(pred: npt.ArrayLike, truth: npt.ArrayLike, mask: npt.ArrayLike | None
                 ) -> tuple[npt.NDArray[np.int64], IntArray, int]:
    """Return the (P, G) contingency table, the (P,) predicted ids and the frame count."""
    p, t = np.asarray(pred).ravel(), np.asarray(truth).ravel()
    if p.shape != t.shape:
        raise DataError(f"pred has {p.size} frames, truth {t.size}")
    if mask is not None:
        keep = np.asarray(mask, dtype=bool).ravel()
        if keep.shape != p.shape:
            raise DataError("mask must have one entry per frame")
        p, t = p[keep], t[keep]
    pred, truth = p, t
    if np.any(truth < 0):
        raise DataError("truth ids must be non-negative")
    p_ids, p_inv = np.unique(pred, return_inverse=True)
    t_ids, t_inv = np.unique(truth, return_inverse=True)
    table = np.zeros((p_ids.size, t_ids.size), dtype=np.int64)
    np.add.at(table, (p_inv, t_inv), 1)
    return table, p_ids.astype(np.int64), pred.size


def hungarian_accuracy(pred: npt.ArrayLike, truth: npt.ArrayLike,
                       mask: npt.ArrayLike | None = None) -> float:
    """Accuracy after the best one-to-one matching of predicted to true ids.

    Args:
        pred: (T,) int predicted cluster id per frame; -1 (unassigned) is always wrong.
        truth: (T,) int non-negative true label id per frame.
        mask: Optional (T,) bool; only frames where it is True are scored.

    Returns:
        Fraction of scored frames whose matched id is right; NaN if none are scored.
    """
    table, p_ids, n = _contingency(pred, truth, mask)
    if n == 0:
        return float("nan")
    table = table[p_ids >= 0]
    rows, cols = linear_sum_assignment(table, maximize=True)
    return float(table[rows, cols].sum() / n)


def nmi(pred: npt.ArrayLike, truth: npt.ArrayLike, mask: npt.ArrayLike | None = None) -> float:
    """Normalised mutual information, arithmetic-mean normalisation (as sklearn's default).

    Args:
        pred: (T,) int predicted cluster id per frame; -1 is one more cluster.
        truth: (T,) int non-negative true label id per frame.
        mask: Optional (T,) bool; only frames where it is True are scored.

    Returns:
        NMI in [0, 1]; 1.0 when both sides have a single cluster (or no frames).
    """
    table, _, n = _contingency(pred, truth, mask)
    if table.shape[0] == table.shape[1] and table.shape[0] <= 1:
        return 1.0
    p = table / n
    pi, pj = p.sum(axis=1), p.sum(axis=0)
    nz = p > 0
    mi = float(np.sum(p[nz] * np.log(p[nz] / np.outer(pi, pj)[nz])))
    h_pred, h_true = (float(-np.sum(q[q > 0] * np.log(q[q > 0]))) for q in (pi, pj))
    if mi <= 0.0:
        return 0.0
    return float(np.clip(mi / max((h_pred + h_true) / 2, np.finfo(float).eps), 0.0, 1.0))


def boundary_f1(pred_boundaries: npt.ArrayLike, trial: TrialLabels, fps: float,
                tol_s: float = 0.25) -> tuple[float, float, float]:
    """Precision, recall and F1 of predicted behaviour boundaries.

    A predicted boundary can match a labelled one when it lies inside that
    boundary's transition window or within ``tol_s`` seconds of it; a maximum
    one-to-one matching is counted. With no predicted boundaries precision is
    1, with no labelled ones recall is 1 (so both empty gives F1 = 1).

    Args:
        pred_boundaries: (P,) int 0-based first frames of new predicted segments.
        trial: Human labels.
        fps: Frames per second.
        tol_s: Tolerance in seconds around a labelled boundary.

    Returns:
        (precision, recall, f1).
    """
    pred = np.unique(np.asarray(pred_boundaries, dtype=np.int64).ravel())
    true, win = trial.boundaries, trial.windows
    hit = ((pred[:, None] >= win[None, :, 0]) & (pred[:, None] <= win[None, :, 1])) | (
        np.abs(pred[:, None] - true[None, :]) <= tol_s * fps)
    return _matched_f1(hit)


def boundary_agreement(a: npt.ArrayLike, b: npt.ArrayLike, tol: float) -> float:
    """F1 of two sets of boundaries (frames) matched one-to-one within ``tol`` frames (1 when
    both are empty), e.g. two segmentations of one motion."""
    x = np.unique(np.asarray(a, dtype=np.int64).ravel())
    y = np.unique(np.asarray(b, dtype=np.int64).ravel())
    return _matched_f1(np.abs(x[:, None] - y[None, :]) <= tol)[2]


def _matched_f1(hit: npt.NDArray[np.bool_]) -> tuple[float, float, float]:
    """Precision, recall and F1 of a maximum one-to-one matching of predicted (rows) to true
    (columns) boundaries where ``hit`` allows it."""
    matched = 0
    if hit.any():
        rows, cols = linear_sum_assignment(hit, maximize=True)
        matched = int(hit[rows, cols].sum())
    precision = matched / hit.shape[0] if hit.shape[0] else 1.0
    recall = matched / hit.shape[1] if hit.shape[1] else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return float(precision), float(recall), float(f1)


def boundaries_from_labels(frame_labels: npt.ArrayLike) -> IntArray:
    """Frames where the label changes, runs of -1 continuing the previous label.

    Args:
        frame_labels: (T,) int label per frame; -1 is unassigned (leading -1
            frames take the first assigned label).

    Returns:
        (B,) int64 0-based indices t with label[t] != label[t-1] after filling.
    """
    lab = np.asarray(frame_labels, dtype=np.int64).ravel()
    known = np.flatnonzero(lab >= 0)
    if known.size == 0:
        return np.zeros(0, dtype=np.int64)
    filled = lab[known[np.maximum(np.searchsorted(known, np.arange(lab.size), "right") - 1, 0)]]
    return (np.flatnonzero(filled[1:] != filled[:-1]) + 1).astype(np.int64)


def coverage_scores(pred_frame_labels: npt.ArrayLike, trial: TrialLabels) -> tuple[float, float]:
    """Segmentation score of Krüger et al. (IEEE TMM 2017), in our reading.

    Our reading of their definition: the prediction is split into found
    segments (maximal runs of one id; runs of -1 are not segments). Each found
    segment is matched to the labelled segment it overlaps most (earliest on
    ties). A labelled segment scores the fraction of its frames that lie inside
    found segments matched to it; the result is the mean over labelled
    segments. "strict" counts all frames; "tolerant" leaves transition-window
    frames out of numerator and denominator (matching is unchanged), skipping
    labelled segments that lie wholly inside transitions.

    Args:
        pred_frame_labels: (T,) int predicted id per frame.
        trial: Human labels with ``trial.frames == T``.

    Returns:
        (strict, tolerant), each in [0, 1].
    """
    pred = np.asarray(pred_frame_labels, dtype=np.int64).ravel()
    if pred.size != trial.frames:
        raise DataError(f"prediction has {pred.size} frames, trial {trial.frames}")
    change = np.flatnonzero(pred[1:] != pred[:-1]) + 1
    f_start = np.concatenate([[0], change])
    f_end = np.concatenate([change, [pred.size]])
    keep = pred[f_start] >= 0
    f_start, f_end = f_start[keep], f_end[keep]
    g_start = np.concatenate([[0], trial.boundaries])
    g_end = np.concatenate([trial.boundaries, [trial.frames]])
    lo = np.maximum(f_start[:, None], g_start[None, :])
    hi = np.minimum(f_end[:, None], g_end[None, :])
    overlap = np.maximum(hi - lo, 0)
    ok = np.concatenate([[0], np.cumsum(~trial.in_transition)])  # non-transition prefix counts
    scores = []
    for tolerant in (False, True):
        covered = np.zeros(g_start.size)
        if f_start.size:
            best = np.argmax(overlap, axis=1)
            rows = np.arange(f_start.size)
            a, b = lo[rows, best], np.maximum(hi[rows, best], lo[rows, best])
            np.add.at(covered, best, ok[b] - ok[a] if tolerant else b - a)
        total = (ok[g_end] - ok[g_start]) if tolerant else (g_end - g_start)
        valid = total > 0
        scores.append(float(np.mean(covered[valid] / total[valid])) if valid.any()
                      else float("nan"))
    return scores[0], scores[1]


def kmeans_baseline(values: npt.ArrayLike, n_clusters: int, fps: float, seed: int = 0,
                    restarts: int = 10) -> IntArray:
    """Plain baseline: standardise, k-means (best of ``restarts``), 1 s majority filter.

    Args:
        values: (T, D) float features per frame (D may be 1 or a 1-D array).
        n_clusters: Number of clusters k.
        fps: Frames per second (sets the filter width to about 1 s, made odd).
        seed: Seed for ``numpy.random.default_rng`` used by all restarts.
        restarts: Number of k-means++ runs; the lowest distortion is kept.

    Returns:
        (T,) int64 cluster id per frame.
    """
    x = np.asarray(values, dtype=np.float64)
    x = x.reshape(len(x), -1)
    if not 1 <= n_clusters <= len(x):
        raise ParameterError(f"need 1 <= n_clusters <= {len(x)} frames, got {n_clusters}")
    std = x.std(axis=0)
    x = (x[:, std > 0] - x[:, std > 0].mean(axis=0)) / std[std > 0]
    labels = np.zeros(len(x), dtype=np.int64)
    if x.shape[1]:
        rng = np.random.default_rng(seed)
        best = np.inf
        for _ in range(restarts):
            centroids, lab = kmeans2(x, n_clusters, minit="++", missing="warn", seed=rng)
            distortion = float(np.sum((x - centroids[lab]) ** 2))
            if distortion < best:
                best, labels = distortion, lab.astype(np.int64)
    return majority_filter(labels, int(round(fps)) // 2 * 2 + 1)


def score_trial(pred_frame_labels: npt.ArrayLike, trial: TrialLabels, fps: float
                ) -> dict[str, float]:
    """All scores of one predicted labelling against a trial's human labels.

    Accuracy and NMI leave out frames in transition windows; boundaries are
    ``boundaries_from_labels(pred_frame_labels)`` scored with ``boundary_f1``.

    Args:
        pred_frame_labels: (T,) int predicted id per frame (-1 unassigned).
        trial: Human labels with ``trial.frames == T``.
        fps: Frames per second.

    Returns:
        Dict with float values for "accuracy", "nmi", "boundary_precision",
        "boundary_recall", "boundary_f1", "strict" and "tolerant".
    """
    pred = np.asarray(pred_frame_labels, dtype=np.int64).ravel()
    if pred.size != trial.frames:
        raise DataError(f"prediction has {pred.size} frames, trial {trial.frames}")
    mask = ~trial.in_transition
    precision, recall, f1 = boundary_f1(boundaries_from_labels(pred), trial, fps)
    strict, tolerant = coverage_scores(pred, trial)
    return {
        "accuracy": hungarian_accuracy(pred, trial.frame_labels, mask),
        "nmi": nmi(pred, trial.frame_labels, mask),
        "boundary_precision": precision,
        "boundary_recall": recall,
        "boundary_f1": f1,
        "strict": strict,
        "tolerant": tolerant,
    }
