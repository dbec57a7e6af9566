"""Meta-level behaviours: spatio-temporal Isomap over the primitive-labelled segment sequence.

At the meta level every segment is its primitive (a one-hot point) plus a small share of its
own embedding, so the spatial neighbours of a segment are the other instances of its
primitive. A pair of consecutive segments then has common temporal neighbours exactly when
the same primitive-to-primitive transition happens again elsewhere; ``c_atn`` collapses such
pairs, so a recurring sequence ("walk" = left step, right step, ...) collapses to one group,
while ``c_ctn`` keeps each primitive's instances together. Sweep-and-prune of that embedding
gives the behaviours.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.ndimage import uniform_filter1d

from core.cluster import SweepAndPrune
from core.manifold import StIsomap
from core.params import DeriveParams
from core.vocab.primitives import renumber
from core.vocab.sources import frame_files, segment_breaks

__all__ = ["BehaviorResult", "derive_behaviors", "meta_level", "rare_transitions",
           "absorb_short_runs", "join_short_runs", "MIN_RECURRENCE", "ENTRY_S",
           "refine_boundaries", "primitive_sequence"]

_RADIUS = 0.5
"""Neighbourhood radius at the meta level, in one-hot units: distinct labels lie sqrt(2)
apart, instances of one label within a few hundredths."""
MIN_RECURRENCE = 3
"""A change of primitive must happen this often to join its two sides in one behaviour."""
_TYPICAL = 0.95
"""Share of a behaviour's own frames that count as typical of it: a boundary moves back
to where frames stop being that likely under the behaviour it ends."""
ENTRY_S: float = DeriveParams.defaults()["entry_s"]
"""A stretch at a behaviour boundary that neither behaviour's frames resemble and that lasts
at least this long [s] is the movement into the next behaviour (sitting down to look around,
standing up to clap) and belongs to it; chosen by leave-one-group-out on the development
suite (0.5 to 3 s tried; 0 turns it off). Declared in :class:`core.params.DeriveParams`."""
_FENCE = 1.5
"""Tukey's fence: a frame lies outside a behaviour when its negative log-likelihood under the
behaviour's median and spread exceeds the upper quartile of the behaviour's own frames by
this many interquartile ranges."""
_JITTER = 0.01
"""Share of a segment's own (normalised) embedding added to its one-hot point, so that
neighbours within a label are ranked by similarity."""


@dataclass(frozen=True, eq=False)
class BehaviorResult:
    """Behaviours of one segmentation."""

    segment_labels: npt.NDArray[np.int64]
    """(S,) int64 behaviour of each segment."""
    frame_labels: npt.NDArray[np.int64]
    """(T,) int64 behaviour of each frame after boundary refinement, -1 outside segments."""
    embedding: npt.NDArray[np.float64]
    """(S, d) float64 meta-level ST-Isomap embedding (first meta level)."""
    levels: tuple[npt.NDArray[np.int64], ...]
    """Segment labels at each meta level above the behaviours, until nothing collapses."""


def _one_hot_points(labels: npt.NDArray[np.int64], embedding: npt.NDArray[np.float64]
                    ) -> npt.NDArray[np.float64]:
    k = int(labels.max()) + 1
    e = embedding - embedding.mean(axis=0)
    e = e / (np.abs(e).max() or 1.0)
    return np.concatenate([np.eye(k)[labels], _JITTER * e], axis=1)


def rare_transitions(labels: npt.NDArray[np.int64], min_count: int = MIN_RECURRENCE
                     ) -> npt.NDArray[np.bool_]:
    """(S,) True after a segment whose change of label to the next happens fewer than
    ``min_count`` times in the whole sequence.

    Such a change is where one behaviour hands over to another; seen twice (walk, then
    punch; later walk, then a kick that noise made look like the punch) its two instances
    would be common temporal neighbours and collapse the two behaviours into one.
    """
    lab = np.asarray(labels, dtype=np.int64)
    out = np.zeros(len(lab), dtype=bool)
    if len(lab) < 2:
        return out
    pair = lab[:-1] * (int(lab.max()) + 1) + lab[1:]
    out[:-1] = (lab[:-1] != lab[1:]) & (np.bincount(pair)[pair] < min_count)
    return out


def meta_level(labels: npt.NDArray[np.int64], embedding: npt.NDArray[np.float64], *,
               c_ctn: float, c_atn: float, c_offset: float, n_components: int,
               breaks: npt.NDArray[np.bool_] | None = None
               ) -> tuple[npt.NDArray[np.int64], StIsomap]:
    """One meta level: labels of the level below in, grouped labels out.

    Rare changes of label (:func:`rare_transitions`) are cut like ``breaks``: only a
    sequence that recurs collapses into a behaviour.
    """
    pts = _one_hot_points(labels, embedding)
    if len(pts) < 3:
        return np.zeros(len(pts), dtype=np.int64), None  # type: ignore[return-value]
    rare = rare_transitions(labels)
    breaks = rare if breaks is None else (np.asarray(breaks, dtype=bool) | rare)
    with warnings.catch_warnings():
        # Cut at its rare changes, the meta-level graph falls apart by design; joining the
        # parts by their closest points is what is wanted, not a problem to report.
        warnings.filterwarnings("ignore", message="StIsomap: the neighbourhood graph")
        st = StIsomap(radius=_RADIUS, n_components=n_components, c_ctn=c_ctn, c_atn=c_atn,
                      c_offset=c_offset).fit(pts, breaks=breaks)
    out = SweepAndPrune(threshold=_RADIUS).fit_predict(st.embedding_)
    return renumber(out), st


def _runs(labels: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    starts = np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]])
    return starts, np.r_[starts[1:], len(labels)]


def join_short_runs(labels: npt.ArrayLike, durations: npt.ArrayLike, min_run: float
                    ) -> npt.NDArray[np.int64]:
    """Runs shorter than ``min_run`` (summed ``durations``) take the label of their longer
    neighbour, shortest first; labels keep their ids.

    Args:
        labels: (N,) int label per item (segment or sample), in time order.
        durations: (N,) duration of each item, in the unit of ``min_run``.
    """
    lab = np.asarray(labels, dtype=np.int64).copy()
    dur = np.asarray(durations, dtype=np.float64)
    while True:
        starts, ends = _runs(lab)
        if len(starts) <= 1:
            return lab
        run_d = np.add.reduceat(dur, starts)
        r = int(np.argmin(run_d))
        if run_d[r] >= min_run:
            return lab
        a, b = starts[r], ends[r]
        if r == 0:
            lab[a:b] = lab[b]
        elif r == len(starts) - 1:
            lab[a:b] = lab[a - 1]
        else:
            lab[a:b] = lab[a - 1] if run_d[r - 1] >= run_d[r + 1] else lab[b]


def absorb_short_runs(labels: npt.ArrayLike, durations: npt.ArrayLike, min_run_s: float
                      ) -> npt.NDArray[np.int64]:
    """Runs of segments shorter than ``min_run_s`` join a neighbouring run (the longer one).

    A behaviour is something done for a while; a lone segment between two runs is a
    transition, not a behaviour of its own.
    """
    return renumber(join_short_runs(labels, durations, min_run_s))


def _neg_loglik(z: npt.NDArray[np.float64], mean: npt.NDArray[np.float64],
                sd: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(n,) negative log-likelihood of frames under a diagonal Gaussian (up to a constant)."""
    ret: npt.NDArray[np.float64] = 0.5 * (((z - mean) / sd) ** 2).sum(axis=1) + np.log(sd).sum()
    return ret


def _file_spans(n: int, starts: npt.ArrayLike | None
                ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(T,) first frame and stop frame of the file each of ``n`` frames lies in (one file
    when ``starts`` is None)."""
    s = np.array([0] if starts is None else starts, dtype=np.int64)
    f = frame_files(s, n)
    stop = np.r_[s[1:], n]
    return s[f], stop[f]


def refine_boundaries(frame_labels: npt.ArrayLike, features: npt.ArrayLike, fps: float,
                      window_s: float, entry_s: float = ENTRY_S,
                      starts: npt.ArrayLike | None = None) -> npt.NDArray[np.int64]:
    """Move each behaviour boundary to the best frame within ``window_s`` of it.

    Segment edges are only as fine as the segmentation; each boundary between behaviours X
    and Y moves to the frame that best splits the window into frames likelier under X and
    frames likelier under Y (a diagonal Gaussian per behaviour over standardised,
    quarter-second smoothed features), then back to where the frames stop being typical of
    X: a behaviour ends when the performer leaves it, not halfway into the next one.

    A movement into the next behaviour can last longer than the window and resemble
    neither side (sitting down before looking around, standing up before clapping
    standing): the split gives it to the side it is less unlike, usually X. When the frames
    around a boundary that lie outside both behaviours (:func:`_entries`) span at least
    ``entry_s`` seconds, the boundary moves back to where they begin; 0 turns this off.

    ``starts`` (F,) first frame of each file of a collection: a file's end is no boundary
    to move, and no window reaches into another file.
    """
    fl = np.asarray(frame_labels, dtype=np.int64)
    f = np.asarray(features, dtype=np.float64)
    z = (f - f.mean(axis=0)) / (f.std(axis=0) + 1e-6)
    z = uniform_filter1d(z, max(1, int(fps * 0.25)), axis=0)
    ids = np.unique(fl[fl >= 0])
    means = {int(b): z[fl == b].mean(axis=0) for b in ids}
    # Each behaviour's own spread (floored so a still channel does not dominate).
    spread = {int(b): np.maximum(z[fl == b].std(axis=0), 0.1) for b in ids}
    # How unlikely a behaviour's own frames get under it: beyond this a frame has left it.
    typical = {int(b): float(np.quantile(_neg_loglik(z[fl == b], means[b], spread[b]),
                                         _TYPICAL)) for b in ids}
    w = max(1, int(window_s * fps))
    first, stop = _file_spans(len(fl), starts)
    cuts = np.flatnonzero((fl[1:] != fl[:-1]) & (fl[1:] >= 0) & (fl[:-1] >= 0)
                          & (first[1:] == first[:-1])) + 1
    out = fl.copy()
    for k, e in enumerate(cuts):
        x, y = int(fl[e - 1]), int(fl[e])
        # The window stays clear of the neighbouring boundaries so runs keep their order.
        lo = max((cuts[k - 1] + e) // 2 if k > 0 else 0, int(first[e]))
        hi = min((e + cuts[k + 1]) // 2 if k + 1 < len(cuts) else len(fl), int(stop[e]))
        a, b = max(lo, e - w), min(hi, e + w)
        dx = _neg_loglik(z[a:b], means[x], spread[x])
        dy = _neg_loglik(z[a:b], means[y], spread[y])
        cost = np.r_[0.0, np.cumsum(dx)] + (dy.sum() - np.r_[0.0, np.cumsum(dy)])
        c = a + int(np.argmin(cost))
        # The behaviour ends where the performer leaves it, not halfway into the next one.
        while c > a and dx[c - 1 - a] > typical[x]:
            c -= 1
        out[a:c] = x
        out[c:b] = y
    if entry_s > 0 and len(cuts):
        out = _entries(out, z, entry_s * fps, starts)
    return out


def _robust_model(z: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64],
                                                      npt.NDArray[np.float64], float]:
    """Median and spread (scaled median absolute deviation, floored as in
    :func:`refine_boundaries`) of a behaviour's frames ``z`` (n, D), and the Tukey fence of
    their negative log-likelihoods. Robust, so that the frames of a transition the coarse
    labels gave the behaviour (a tenth of a short one's) do not widen it."""
    med = np.median(z, axis=0)
    sd = np.maximum(1.4826 * np.median(np.abs(z - med), axis=0), 0.1)
    q1, q3 = np.quantile(_neg_loglik(z, med, sd), [0.25, 0.75])
    return med, sd, float(q3 + _FENCE * (q3 - q1))


def _entries(labels: npt.NDArray[np.int64], z: npt.NDArray[np.float64], min_frames: float,
             starts: npt.ArrayLike | None = None) -> npt.NDArray[np.int64]:
    """``labels`` with each boundary X -> Y moved back to the start of the frames around it
    that lie outside both X and Y (beyond each one's fence), when those frames span at least
    ``min_frames``: a movement of its own at the hand-over is the entry into Y. Shorter
    stretches are hand-overs and keep the boundary where the likelihoods put it."""
    ids = np.unique(labels[labels >= 0])
    models = {int(b): _robust_model(z[labels == b]) for b in ids}
    first, stop = _file_spans(len(labels), starts)
    cuts = np.flatnonzero((labels[1:] != labels[:-1]) & (labels[1:] >= 0)
                          & (labels[:-1] >= 0) & (first[1:] == first[:-1])) + 1
    out = labels.copy()
    for k, e in enumerate(cuts):
        x, y = int(labels[e - 1]), int(labels[e])
        lo = max((cuts[k - 1] + e) // 2 if k > 0 else 0, int(first[e]))
        hi = min((e + cuts[k + 1]) // 2 if k + 1 < len(cuts) else len(labels), int(stop[e]))
        mx, sx, fx = models[x]
        my, sy, fy = models[y]
        # Going back from the boundary: frames of X outside X; going on: frames of Y
        # outside Y. Each stretch ends at the first frame inside (or at a gap).
        back = (labels[lo:e] == x) & (_neg_loglik(z[lo:e], mx, sx) > fx)
        on = (labels[e:hi] == y) & (_neg_loglik(z[e:hi], my, sy) > fy)
        s = e - (int(np.argmin(back[::-1])) if not back.all() else len(back))
        u = e + (int(np.argmin(on)) if not on.all() else len(on))
        if s < e and u - s >= min_frames:
            out[s:e] = y
    return out


def primitive_sequence(primitives: npt.NDArray[np.int64], behaviors: npt.NDArray[np.int64],
                       behavior: int, breaks: npt.NDArray[np.bool_] | None = None
                       ) -> list[int]:
    """The primitives a behaviour runs, in the order it usually runs them.

    Primitives that make up at least a tenth of the behaviour's segments, ordered by the
    transitions seen inside it, starting from the one it most often starts with. With
    ``breaks`` (S,) bool, True after the last segment of each file of a collection, no
    step from one file's last segment to the next file's first counts, and each file's
    first segment starts a run.
    """
    idx = np.flatnonzero((behaviors == behavior) & (primitives >= 0))
    if not len(idx):
        return []
    prims = primitives[idx]
    counts = np.bincount(prims)
    keep = [int(p) for p in np.flatnonzero(counts >= max(1, 0.1 * len(idx)))]
    starts, _ = _runs(behaviors)
    cut = np.zeros(len(primitives), dtype=bool) if breaks is None else \
        np.asarray(breaks, dtype=bool)
    if cut.any():  # a file's first segment starts a run whatever the last file ended with
        starts = np.union1d(starts, np.flatnonzero(cut[:-1]) + 1)
    first = [int(primitives[s]) for s in starts if behaviors[s] == behavior]
    start = max(keep, key=lambda p: (first.count(p), counts[p]))
    seq = [start]
    while len(seq) < len(keep):
        cur = seq[-1]
        nxt = [int(primitives[i + 1]) for i in idx if i + 1 < len(primitives)
               and not cut[i] and primitives[i] == cur and behaviors[i + 1] == behavior
               and int(primitives[i + 1]) in keep and int(primitives[i + 1]) not in seq]
        if nxt:
            seq.append(max(set(nxt), key=nxt.count))
        else:
            seq.append(max((p for p in keep if p not in seq), key=lambda p: counts[p]))
    return seq


def _recurring(labels: npt.NDArray[np.int64], embedding: npt.NDArray[np.float64]
               ) -> npt.NDArray[np.int64]:
    """Labels where a primitive seen only once stands for the nearest recurring one.

    A behaviour is built from primitives that recur; a one-off segment has no common
    temporal neighbour and would stand alone at the meta level.
    """
    counts = np.bincount(labels)
    lone = counts[labels] < 2
    if lone.all() or not lone.any():
        return labels
    ref = np.flatnonzero(~lone)
    out = labels.copy()
    for i in np.flatnonzero(lone):
        j = ref[np.argmin(np.linalg.norm(embedding[ref] - embedding[i], axis=1))]
        out[i] = labels[j]
    return renumber(out)


def derive_behaviors(primitives: npt.ArrayLike, embedding: npt.ArrayLike, bounds: npt.ArrayLike,
                     features: npt.ArrayLike, fps: float, *, c_ctn: float, c_atn: float,
                     c_offset: float, n_components: int, min_run_s: float, refine_s: float,
                     max_levels: int = 5, entry_s: float = ENTRY_S,
                     starts: npt.ArrayLike | None = None) -> BehaviorResult:
    """Behaviours, refined frame labels and the higher meta levels.

    Args:
        primitives: (S,) primitive of each segment.
        embedding: (S, d) primitive-level embedding of the segments.
        bounds: (S, 2) [start, stop) frames.
        features: (T, D) the vocabulary's channels per frame (for boundary refinement).
        fps: frame rate in [Hz].
        entry_s: see :func:`refine_boundaries`.
        starts: (F,) first frame of each file of a collection (None: one motion): no
            segment of one file is the temporal neighbour of one in the next.
    """
    prim = np.asarray(primitives, dtype=np.int64)
    emb = np.asarray(embedding, dtype=np.float64)
    b = np.asarray(bounds, dtype=np.int64)
    feats = np.asarray(features, dtype=np.float64)
    dur = (b[:, 1] - b[:, 0]) / fps
    kw: dict[str, Any] = dict(c_ctn=c_ctn, c_atn=c_atn, c_offset=c_offset,
                              n_components=n_components)
    fs = None if starts is None else np.asarray(starts, dtype=np.int64)
    if fs is not None and len(fs) > 1:
        kw["breaks"] = segment_breaks(b, fs)
    beh, st = meta_level(_recurring(prim, emb), emb, **kw)
    beh = absorb_short_runs(beh, dur, min_run_s)
    meta_emb = st.embedding_ if st is not None else np.zeros((len(prim), n_components))
    frames = np.full(len(feats), -1, dtype=np.int64)
    for s, (a, e) in enumerate(b):
        frames[a:e] = beh[s]
    if refine_s > 0 and beh.max() > 0:
        outside = frames < 0  # frames between given segments (bounds edited by hand)
        frames = refine_boundaries(frames, feats, fps, refine_s, entry_s, starts)
        frames[outside] = -1
    levels: list[npt.NDArray[np.int64]] = []
    cur = beh
    for _ in range(max_levels):
        if cur.max() == 0:
            break
        nxt, _ = meta_level(cur, meta_emb, **kw)
        if nxt.max() >= cur.max():
            break  # nothing collapsed further
        levels.append(nxt)
        cur = nxt
    return BehaviorResult(beh, frames, meta_emb, tuple(levels))
