"""Sweep-and-prune clustering: axis-aligned splits wherever sorted points leave a gap.

Shared by vocabulary derivation (embedded segments) and capture (points of a spherical shell).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from core._validation import Interval, check_params
from core.errors import DataError

__all__ = ["SweepAndPrune", "sweep_and_prune", "radius_components"]


def _default_threshold(x: npt.NDArray[np.float64], factor: float) -> float:
    # A gap counts when it is ``factor`` times the typical spacing of neighbouring points,
    # floored at a small fraction of the data's extent so collapsed clusters (spacing ~ 0)
    # are not shattered by round-off.
    if len(x) < 2:
        return np.inf
    d, _ = cKDTree(x).query(x, k=2)
    spacing = float(np.median(d[:, 1]))
    extent = float(np.max(x.max(axis=0) - x.min(axis=0)))
    return max(factor * spacing, 0.02 * extent, 1e-12)


PAIR_BUDGET = 4_000_000
"""Most point pairs :func:`radius_components` holds at once (about 100 MB)."""


def radius_components(x: npt.ArrayLike, radius: float, *, budget: int = PAIR_BUDGET
                      ) -> npt.NDArray[np.int64]:
    """Connected components of the graph joining points within ``radius`` of each other.

    Single linkage at ``radius``, found a block of points at a time so that no more than
    about ``budget`` pairs are held (points in a dense clump have many neighbours each).
    The time still grows with the pairs: a clump of 20k points all within the radius takes
    about 30 s (5k: 3 s).

    Args:
        x: (N, d) points.
        radius: distance in the points' unit.

    Returns:
        (N,) int64 component of each point, numbered by first appearance.
    """
    pts = np.asarray(x, dtype=np.float64)
    n = len(pts)
    tree = cKDTree(pts)
    degree = tree.query_ball_point(pts, radius, return_length=True)  # (N,) self included
    cum = np.cumsum(degree)  # (N,) pairs of the points up to each one
    comp = np.arange(n)  # (N,) a member's index names each component found so far
    start = 0
    while start < n:
        # As many points as the budget holds the pairs of, at least one.
        held = cum[start - 1] if start else 0
        stop = min(n, max(start + 1, int(np.searchsorted(cum, held + budget, side="right"))))
        block = cKDTree(pts[start:stop])
        pairs = block.sparse_distance_matrix(tree, radius, output_type="ndarray")
        a = comp[pairs["i"] + start]
        b = comp[pairs["j"]]
        on = a != b
        if on.any():
            # Components so far joined by this block's pairs; each point takes its new one.
            g = sp.coo_matrix((np.ones(int(on.sum())), (a[on], b[on])), shape=(n, n))
            _, merged = connected_components(g, directed=False)
            # The smallest member index names each merged component (stable numbering).
            first = np.full(n, n, dtype=np.int64)
            np.minimum.at(first, merged, np.arange(n))
            comp = first[merged[comp]]
        start = stop
    _, first_seen, inv = np.unique(comp, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first_seen))
    ret: npt.NDArray[np.int64] = order[inv].astype(np.int64)
    return ret


def sweep_and_prune(x: npt.ArrayLike, threshold: float, reach: float | None = None
                    ) -> npt.NDArray[np.int64]:
    """Cluster labels from recursive axis-aligned gap splitting.

    A group is split on the first coordinate (in order) whose sorted values leave a gap
    larger than ``threshold``; the parts are split again until no gap remains.

    Args:
        x: (N, d) points.
        threshold: gap size in the points' unit.
        reach: when given, the splitting starts from the connected components of the
            points closer than ``reach`` (:func:`radius_components`) instead of from one
            group: points no chain of such steps joins are never one cluster. With many
            groups the projections of the others fill every gap between two of them on
            every axis, and a single interval would hold them all.

    Returns:
        (N,) int64 labels, numbered by the order of each cluster's first point.
    """
    pts = np.asarray(x, dtype=np.float64)
    if pts.ndim != 2:
        raise DataError(f"sweep_and_prune needs (N, d) points; got shape {pts.shape}.")
    n = len(pts)
    labels = np.full(n, -1, dtype=np.int64)
    if reach is None or n < 2:
        stack = [np.arange(n)]
    else:
        comp = radius_components(pts, reach)
        order = np.argsort(comp, kind="stable")
        stack = np.split(order, np.flatnonzero(np.diff(comp[order])) + 1)
    groups: list[npt.NDArray[np.int64]] = []
    while stack:
        idx = stack.pop()
        for axis in range(pts.shape[1]):
            order = idx[np.argsort(pts[idx, axis], kind="stable")]
            gaps = np.diff(pts[order, axis])
            cut = np.flatnonzero(gaps > threshold)
            if len(cut):
                stack.extend(np.split(order, cut + 1))
                break
        else:
            groups.append(idx)
    groups.sort(key=lambda g: int(g.min()))
    for k, g in enumerate(groups):
        labels[g] = k
    return labels


class SweepAndPrune:
    """Sweep-and-prune clustering with a data-derived gap threshold.

    Args:
        threshold: gap in the data's unit; None derives it as
            ``max(gap_factor * median nearest-neighbour distance, 0.02 * extent)``.
        gap_factor: multiple of the typical spacing that makes a gap.
        reach: points no chain of steps shorter than this joins are never one cluster
            (:func:`sweep_and_prune`); None: no such bound.

    Attributes:
        labels_: (N,) int64 cluster of each point.
        threshold_: the gap threshold used.
        n_clusters_: number of clusters.
    """

    _constraints = {
        "threshold": [None, Interval("real", 0, None, open_low=True)],
        "gap_factor": [Interval("real", 0, None, open_low=True)],
        "reach": [None, Interval("real", 0, None, open_low=True)],
    }

    def __init__(self, *, threshold: float | None = None, gap_factor: float = 4.0,
                 reach: float | None = None) -> None:
        self.threshold = threshold
        self.gap_factor = gap_factor
        self.reach = reach

    def fit(self, x: npt.ArrayLike, y: object = None) -> SweepAndPrune:
        check_params(self)
        pts = np.asarray(x, dtype=np.float64)
        if pts.ndim != 2 or len(pts) == 0:
            raise DataError(f"SweepAndPrune needs a non-empty (N, d) array; got shape "
                            f"{pts.shape}.")
        if not np.all(np.isfinite(pts)):
            raise DataError("SweepAndPrune got NaN or infinite coordinates.")
        self.threshold_ = (_default_threshold(pts, self.gap_factor) if self.threshold is None
                           else float(self.threshold))
        self.labels_ = sweep_and_prune(pts, self.threshold_, self.reach)
        self.n_clusters_ = int(self.labels_.max()) + 1
        return self

    def fit_predict(self, x: npt.ArrayLike, y: object = None) -> npt.NDArray[np.int64]:
        return self.fit(x).labels_


