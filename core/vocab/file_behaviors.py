"""Behaviours of a collection: each file's found on its own, the same one in two files joined.

The windowed behaviours (:mod:`core.vocab.windows`) choose their number by silhouette,
which over many files at once prefers the few coarsest splits (a walk and an exercise
routine are further apart than a punch and a kick) and meets ``max_behaviors`` sooner:
on CMU 86_01, 86_09 and two generated routines derived as one, 86_01 and 86_09 fell from
0.99 / 1.00 behaviour accuracy alone to 0.78 / 0.69 (``bench/collection.py``). Each file's
behaviours are therefore found as if it were derived alone, and a behaviour of one file
is the same as one of another when each is the other's nearest among that file's
behaviours and their windowed statistics' centres lie within ``ratio`` times the larger
of their spreads (1.08 for 86_01's and 86_09's walks; the nearest pair of different
behaviours across those two files is at 1.67). Two behaviours of one file are never
joined: its own derivation told them apart.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["join_across_files", "JOIN_RATIO"]

JOIN_RATIO = 1.5
"""Centres of one behaviour in two files lie within this many spreads of each other."""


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


def join_across_files(descriptors: npt.ArrayLike, labels: npt.ArrayLike,
                      frame_file: npt.ArrayLike, *, ratio: float = JOIN_RATIO
                      ) -> npt.NDArray[np.int64]:
    """(B,) group of each behaviour label, behaviours of different files joined.

    Args:
        descriptors: (T, F) standardised window descriptors of every frame.
        labels: (T,) int behaviour of each frame, numbered apart across files (a label
            belongs to one file), -1 for none.
        frame_file: (T,) int file of each frame.
        ratio: see :data:`JOIN_RATIO`.

    Returns:
        (B,) int64, B = labels.max() + 1: labels with one group are one behaviour.
    """
    z = np.asarray(descriptors, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.int64)
    ff = np.asarray(frame_file, dtype=np.int64)
    n = int(lab.max()) + 1 if lab.size else 0
    group = np.arange(n)
    if n < 2:
        return group
    ok = lab >= 0
    cen, spread = _centres(z[ok], lab[ok], n)
    owner = np.full(n, -1, dtype=np.int64)
    owner[lab[ok]] = ff[ok]
    real = np.isfinite(spread)
    d = np.linalg.norm(np.where(real[:, None], cen, 0.0)[:, None]
                       - np.where(real[:, None], cen, 0.0)[None], axis=2)  # (B, B)
    r = d / np.maximum(np.maximum(spread[:, None], spread[None]), 1e-12)
    r[~real] = np.inf
    r[:, ~real] = np.inf
    r[owner[:, None] == owner[None]] = np.inf  # never two of one file
    # Nearest behaviour of each other file, both ways.
    pairs = []
    files = np.unique(owner[real])
    for a in range(n):
        for f in files:
            if not real[a] or f == owner[a]:
                continue
            cand = np.flatnonzero(owner == f)
            b = int(cand[np.argmin(r[a, cand])])
            mine = np.flatnonzero(owner == owner[a])
            back = int(mine[np.argmin(r[b, mine])])
            if back == a and a < b and r[a, b] <= ratio:
                pairs.append((float(r[a, b]), a, b))
    members = {i: {int(owner[i])} for i in range(n)}
    for _, a, b in sorted(pairs):  # closest first; a group holds one behaviour per file
        ga, gb = int(group[a]), int(group[b])
        if ga == gb or members[ga] & members[gb]:
            continue
        group[group == gb] = ga
        members[ga] |= members.pop(gb)
    return group
