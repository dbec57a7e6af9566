"""Behaviours of a collection: each file's found on its own, the same one in two files joined.

The windowed behaviours (:mod:`core.vocab.windows`) choose their number by silhouette,
which over many files at once prefers the few coarsest splits (a walk and an exercise
routine are further apart than a punch and a kick) and meets ``max_behaviors`` sooner:
on CMU 86_01, 86_09 and two generated routines derived as one, 86_01 and 86_09 fell from
0.99 / 1.00 behaviour accuracy alone to 0.78 / 0.69 (``bench/collection.py``). Each file's
behaviours are therefore found as if it were derived alone, and a behaviour of one file
is the same as one of another when each is the other's nearest by a statistic
(:data:`RULES`) and that statistic is within a threshold. Two behaviours of one file are
never joined: its own derivation told them apart.

The distance of the windows' centres over the larger spread (``"spread"``, chosen on CMU
data alone) joined jogging to knee raises (1.02) while the walks of 86_01 and 86_09 sat at
1.08: the windows' mean and spread of each channel do not tell look-alike exercises
apart. Primitives are found over all files at once, so the same movement in two files is
the same primitive: ``bench/collection_suite.py`` (CMU 86 and generated collections of
routines that share some exercises, each file with one of a pair of look-alikes, other
rates, bodies and noise) chose ``"primitives"`` at 0.3 by leave-one-group-out: no wrong
join in ten held-out groups (11 with ``"spread"``, 11 with ``"sibling"``) and 10 missed
(9 and 1), mean joint behaviour accuracy 0.905 (0.844, 0.888).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["join_across_files", "pair_statistics", "join_pairs", "RULES", "JOIN_RULE",
           "JOIN_THRESHOLD"]

RULES = ("spread", "sibling", "primitives", "sibling*primitives", "segments",
         "sibling*segments", "sibling*tempo")
"""Statistics of a pair of behaviours of two files, smaller for more alike:

* ``spread``: distance of their windows' centres over the larger of their RMS spreads;
* ``sibling``: distance of the centres over the smaller of each one's distance to its
  nearest other behaviour of its own file (inf when neither file has another);
* ``primitives``: 1 - Bhattacharyya coefficient of their segments' primitive histograms
  (primitives are found over all files at once, so they are shared);
* ``sibling*primitives``: the product of the two;
* ``segments``: how far the segments of each are from the nearest segment of the other
  (time-normalised exemplars, the median over its segments, the larger of both ways),
  over how far a segment of each is from the nearest other of its own (the larger of
  the two): about 1 when one's repetitions are as alike as the other's;
* ``sibling*segments``: the product of ``sibling`` and ``segments``;
* ``sibling*tempo``: ``sibling`` times the ratio of the two's median segment durations
  (the larger over the smaller): the windows and the time-normalised exemplars both
  forget how fast a movement is, and jogging is a knee raise at twice the pace.
"""

JOIN_RULE = "primitives"
"""The statistic the collection's behaviours are joined by (see :data:`RULES`)."""

JOIN_THRESHOLD = 0.3
"""A pair is joined when its statistic is at most this (chosen by
``bench/collection_suite.py``, leave-one-group-out)."""


def _centres(z: npt.NDArray[np.float64], labels: npt.NDArray[np.int64], n: int
             ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(n, F) centre and (n,) RMS spread of each label's frames (inf for one with none)."""
    cen = np.full((n, z.shape[1]), np.inf)
    spread = np.full(n, np.inf)
    for b in range(n):
        x = z[labels == b]
        if len(x):
            cen[b] = x.mean(axis=0)
            spread[b] = float(np.sqrt(((x - cen[b]) ** 2).sum(axis=1).mean()))
    return cen, spread


def _segment_ratio(points: npt.NDArray[np.float64], labels: npt.NDArray[np.int64], n: int
                   ) -> npt.NDArray[np.float64]:
    """(n, n) the ``segments`` statistic of :data:`RULES` (inf for labels without two
    segments: their repetitions give no scale)."""
    from scipy.spatial.distance import cdist

    d = cdist(points, points)  # (S, S)
    np.fill_diagonal(d, np.inf)
    members = [np.flatnonzero(labels == b) for b in range(n)]
    own = np.array([float(np.median(d[np.ix_(m, m)].min(axis=1))) if len(m) > 1 else np.inf
                    for m in members])  # (n,) repetition scale of each
    out = np.full((n, n), np.inf)
    for a in range(n):
        for b in range(a + 1, n):
            ma, mb = members[a], members[b]
            if len(ma) < 2 or len(mb) < 2:
                continue
            block = d[np.ix_(ma, mb)]
            cross = max(float(np.median(block.min(axis=1))), float(np.median(block.min(axis=0))))
            out[a, b] = out[b, a] = cross / max(own[a], own[b], 1e-12)
    return out


def pair_statistics(descriptors: npt.ArrayLike, labels: npt.ArrayLike,
                    frame_file: npt.ArrayLike, *,
                    segment_labels: npt.ArrayLike | None = None,
                    segment_primitives: npt.ArrayLike | None = None,
                    segment_points: npt.ArrayLike | None = None,
                    segment_durations: npt.ArrayLike | None = None
                    ) -> tuple[dict[str, npt.NDArray[np.float64]], npt.NDArray[np.int64]]:
    """Every statistic of :data:`RULES` for every pair of behaviour labels.

    Args:
        descriptors: (T, F) standardised window descriptors of every frame.
        labels: (T,) int behaviour of each frame, numbered apart across files, -1 for none.
        frame_file: (T,) int file of each frame.
        segment_labels: (S,) int behaviour of each segment (same numbering); with
            ``segment_primitives`` (S,) int primitive of each (-1 unassigned). Without
            them ``primitives`` is 0 for every pair (it says nothing).
        segment_points: (S, q) each segment's time-normalised exemplar, flattened (with
            ``segment_labels``); without them ``segments`` is 0 for every pair.
        segment_durations: (S,) each segment's duration (any unit; with
            ``segment_labels``); without them the tempo ratio is 1 for every pair.

    Returns:
        ``{rule: (B, B) float64}``, inf on the diagonal, between labels of one file and for
        labels no frame has; and the (B,) int64 file of each label (-1 for none).
    """
    z = np.asarray(descriptors, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.int64)
    ff = np.asarray(frame_file, dtype=np.int64)
    n = int(lab.max()) + 1 if lab.size else 0
    ok = lab >= 0
    cen, spread = _centres(z[ok], lab[ok], n)
    owner = np.full(n, -1, dtype=np.int64)
    owner[lab[ok]] = ff[ok]
    real = np.isfinite(spread)
    c0 = np.where(real[:, None], cen, 0.0)
    d = np.linalg.norm(c0[:, None] - c0[None], axis=2)  # (B, B) centre distances
    bad = ~real[:, None] | ~real[None] | (owner[:, None] == owner[None])
    same = (owner[:, None] == owner[None]) & real[:, None] & real[None] & ~np.eye(n, dtype=bool)
    sib = np.where(same, d, np.inf).min(axis=1) if n else np.zeros(0)  # (B,) own-file nearest
    out: dict[str, npt.NDArray[np.float64]] = {}
    out["spread"] = d / np.maximum(np.maximum(spread[:, None], spread[None]), 1e-12)
    with np.errstate(invalid="ignore", divide="ignore"):
        out["sibling"] = d / np.maximum(np.minimum(sib[:, None], sib[None]), 1e-12)
    prim = np.zeros((n, n))
    if segment_labels is not None and segment_primitives is not None:
        sl = np.asarray(segment_labels, dtype=np.int64)
        sp = np.asarray(segment_primitives, dtype=np.int64)
        keep = (sp >= 0) & (sl >= 0)
        hist = np.zeros((n, int(sp.max()) + 1 if sp.size else 1))
        np.add.at(hist, (sl[keep], sp[keep]), 1.0)
        rows = hist.sum(axis=1, keepdims=True)
        root = np.sqrt(np.divide(hist, rows, out=np.zeros_like(hist), where=rows > 0))
        prim = 1.0 - root @ root.T
    out["primitives"] = prim
    with np.errstate(invalid="ignore"):
        out["sibling*primitives"] = out["sibling"] * prim
    seg_r = np.zeros((n, n))
    if segment_labels is not None and segment_points is not None:
        seg_r = _segment_ratio(np.asarray(segment_points, dtype=np.float64),
                               np.asarray(segment_labels, dtype=np.int64), n)
    out["segments"] = seg_r
    with np.errstate(invalid="ignore"):  # inf * 0 is nan, then inf below
        out["sibling*segments"] = out["sibling"] * seg_r
    tempo = np.ones((n, n))
    if segment_labels is not None and segment_durations is not None:
        sl = np.asarray(segment_labels, dtype=np.int64)
        dur = np.asarray(segment_durations, dtype=np.float64)
        med = np.array([float(np.median(dur[sl == b])) if (sl == b).any() else np.nan
                        for b in range(n)])  # (n,) median duration of each
        with np.errstate(invalid="ignore", divide="ignore"):
            tempo = np.maximum(med[:, None] / med[None], med[None] / med[:, None])
    with np.errstate(invalid="ignore"):
        out["sibling*tempo"] = out["sibling"] * tempo
    for k, v in out.items():
        out[k] = np.where(bad | np.isnan(v), np.inf, v)
    return out, owner


def join_pairs(stat: npt.ArrayLike, owner: npt.ArrayLike, threshold: float
               ) -> npt.NDArray[np.int64]:
    """(B,) int64 group of each label: pairs of labels of two files that are each other's
    nearest in the other's file by ``stat`` (B, B) and within ``threshold`` are joined,
    closest first, a group holding at most one label per file."""
    r = np.asarray(stat, dtype=np.float64)
    own = np.asarray(owner, dtype=np.int64)
    n = len(own)
    group = np.arange(n)
    pairs = []
    files = np.unique(own[own >= 0])
    for a in range(n):
        if own[a] < 0:
            continue
        for f in files:
            if f == own[a]:
                continue
            cand = np.flatnonzero(own == f)
            b = int(cand[np.argmin(r[a, cand])])
            mine = np.flatnonzero(own == own[a])
            back = int(mine[np.argmin(r[b, mine])])
            if back == a and a < b and r[a, b] <= threshold:
                pairs.append((float(r[a, b]), a, b))
    members = {i: {int(own[i])} for i in range(n)}
    for _, a, b in sorted(pairs):  # closest first; a group holds one behaviour per file
        ga, gb = int(group[a]), int(group[b])
        if ga == gb or members[ga] & members[gb]:
            continue
        group[group == gb] = ga
        members[ga] |= members.pop(gb)
    return group


def join_across_files(descriptors: npt.ArrayLike, labels: npt.ArrayLike,
                      frame_file: npt.ArrayLike, *,
                      segment_labels: npt.ArrayLike | None = None,
                      segment_primitives: npt.ArrayLike | None = None,
                      rule: str = JOIN_RULE, threshold: float = JOIN_THRESHOLD
                      ) -> npt.NDArray[np.int64]:
    """(B,) group of each behaviour label, behaviours of different files joined.

    Args:
        descriptors: (T, F) standardised window descriptors of every frame.
        labels: (T,) int behaviour of each frame, numbered apart across files (a label
            belongs to one file), -1 for none.
        frame_file: (T,) int file of each frame.
        segment_labels, segment_primitives: see :func:`pair_statistics` (needed by the
            rules that read primitives).
        rule: one of :data:`RULES`.
        threshold: the most ``rule``'s statistic may be for a pair to be joined.

    Returns:
        (B,) int64, B = labels.max() + 1: labels with one group are one behaviour.
    """
    if rule not in RULES:
        raise ValueError(f"unknown join rule {rule!r}; choose from {list(RULES)}")
    if "primitives" in rule and (segment_labels is None or segment_primitives is None):
        raise ValueError(f"the join rule {rule!r} compares the behaviours' primitives: give "
                         "segment_labels and segment_primitives, or another rule.")
    stats, owner = pair_statistics(descriptors, labels, frame_file,
                                   segment_labels=segment_labels,
                                   segment_primitives=segment_primitives)
    if len(owner) < 2:
        return np.arange(len(owner), dtype=np.int64)
    return join_pairs(stats[rule], owner, threshold)


