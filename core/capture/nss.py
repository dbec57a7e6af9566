"""Nonlinear Spherical Shells: a skeleton curve from one frame's volume (Chu, Jenkins and
Mataric, CVPR 2003).

Isomap over the voxels (neighbours by voxel adjacency) maps the pose-dependent volume to a
pose-invariant "Da Vinci" posture with the limbs straight out from the centre; concentric
spherical shells around its centre of mass are cut into clusters by sweep-and-prune; the
clusters' centroids, linked across adjacent shells where their voxels touch, form a tree,
placed back in the original pose at the centroids of each cluster's voxels.

Engineering choices (over the paper's text), each for robustness on carved hulls:

* Landmarks are chosen by geodesic farthest-point sampling (each landmark's Dijkstra row is
  needed anyway), so every limb's end holds one and landmark MDS does not fold a limb that
  random landmarks missed; 40 of them keep a 128^3 frame near 0.05 s.
* Clusters are linked wherever their voxels touch, not only on adjacent shells: the
  embedding squeezes the short, thick head into one or two shells, and its voxels then touch
  the neck's two shells away (with adjacent shells only the head was an isolated node and
  no limb end). Links within a shell count three times their length.
* The links are reduced to their minimum spanning tree (lengths in the embedding), so a
  hand that touches the hip cannot close a loop, and side branches shorter than
  ``min_branch`` nodes that hold less than ``min_share`` of the voxels (surface bumps,
  carving ghosts), or that point inward (a leaf no further out than its junction, such as
  the centre's own cluster), are pruned; the head, short in the embedding but heavy, is kept.

On carved frames of the synthetic 86_01 session (128^3, 8 cameras, carving margin 0) this
gives five leaves in 23 of 30 spread-out frames (most others: an arm carved into the torso),
against 15 of 30 with adjacent-shell links, node-count pruning and random landmarks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from core._validation import Interval, check_params
from core.capture.errors import EmptyVolumeError
from core.cluster import sweep_and_prune
from core.manifold import geodesic_distances, landmark_mds

__all__ = ["SkeletonCurve", "NonlinearSphericalShells"]


@dataclass(frozen=True, eq=False)
class SkeletonCurve:
    """A frame's skeleton curve: a tree of nodes in the original pose."""

    nodes: npt.NDArray[np.float64]
    """(M, 3) node positions, world frame, metres."""
    embedded: npt.NDArray[np.float64]
    """(M, 3) the same nodes in the Da Vinci posture (embedding units, metres)."""
    edges: npt.NDArray[np.int64]
    """(E, 2) node pairs joined by the curve."""
    shell: npt.NDArray[np.int64]
    """(M,) shell of each node, 0 at the centre."""
    point_node: npt.NDArray[np.int64]
    """(N,) node each voxel belongs to."""
    embedding: npt.NDArray[np.float64]
    """(N, 3) the voxels in the Da Vinci posture."""

    def degrees(self) -> npt.NDArray[np.int64]:
        return np.bincount(self.edges.ravel(), minlength=len(self.nodes))

    @property
    def leaves(self) -> npt.NDArray[np.int64]:
        return np.flatnonzero(self.degrees() == 1)


class NonlinearSphericalShells:
    """Skeleton curves of volumes.

    Args:
        n_shells: concentric shells from the centre of mass to the furthest voxel.
        landmarks: Isomap landmarks, by geodesic farthest-point sampling.
        gap: sweep-and-prune gap inside a shell, in voxel edges.
        min_branch: side branches of fewer nodes than this are pruned (bumps of the
            surface, not limbs) ...
        min_share: ... unless they hold at least this fraction of the voxels.
        max_points: larger volumes are merged 2x2x2 until they have at most this many
            voxels (speed; the curve follows the shape, not the voxel count).
    """

    _constraints = {
        "n_shells": [Interval("int", 2, None)],
        "landmarks": [Interval("int", 4, None)],
        "gap": [Interval("real", 0, None, open_low=True)],
        "min_branch": [Interval("int", 0, None)],
        "min_share": [Interval("real", 0, 1)],
        "max_points": [Interval("int", 10, None)],
    }

    def __init__(self, *, n_shells: int = 16, landmarks: int = 40, gap: float = 2.0,
                 min_branch: int = 3, max_points: int = 8000, min_share: float = 0.02
                 ) -> None:
        self.min_share = min_share
        self.max_points = max_points
        self.n_shells = n_shells
        self.landmarks = landmarks
        self.gap = gap
        self.min_branch = min_branch

    def fit(self, points: npt.ArrayLike, voxel_size: float) -> SkeletonCurve:
        """The skeleton curve of (N, 3) voxel centres of edge ``voxel_size`` [m]."""
        check_params(self)
        pts = np.asarray(points, dtype=np.float64)
        if len(pts) < 10:
            raise EmptyVolumeError(f"a volume of {len(pts)} voxels is too small for a "
                                   "skeleton curve.")
        full = pts
        while len(pts) > self.max_points:
            # Merge 2x2x2 voxels: the curve needs the shape, not every voxel of it.
            voxel_size *= 2
            pts = cast(npt.NDArray[np.float64],
                       np.unique(np.floor(pts / voxel_size).astype(np.int64), axis=0)
                       * voxel_size + voxel_size / 2)
        # Voxel adjacency (26-neighbourhood); keep the largest connected piece.
        tree = cKDTree(pts)
        pairs = tree.query_pairs(voxel_size * 1.75, output_type="ndarray")
        w = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
        n = len(pts)
        graph = sp.coo_matrix((w, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
        graph = graph + graph.T
        _, comp = connected_components(graph, directed=False)
        keep = np.flatnonzero(comp == np.bincount(comp).argmax())
        sub = pts[keep]
        g = graph[keep][:, keep]
        emb = _davinci(g, len(sub), self.landmarks)
        # Shells around the embedded centre of mass.
        centre = emb.mean(axis=0)
        radius = np.linalg.norm(emb - centre, axis=1)
        edges_r = np.linspace(0.0, radius.max() + 1e-9, self.n_shells + 1)
        shell_of = np.clip(np.searchsorted(edges_r, radius, side="right") - 1, 0,
                           self.n_shells - 1)
        node_of = np.full(len(sub), -1, dtype=np.int64)
        node_shell: list[int] = []
        thr = self.gap * voxel_size
        for s in range(self.n_shells):
            idx = np.flatnonzero(shell_of == s)
            if not len(idx):
                continue
            lab = sweep_and_prune(emb[idx], thr)
            base = len(node_shell)
            node_of[idx] = base + lab
            node_shell.extend([s] * (int(lab.max()) + 1))
        # Nodes joined where their voxels touch: on adjacent shells as in the paper, but also
        # two shells apart (the embedding squeezes short thick parts such as the head, whose
        # voxels then skip a shell) and within a shell (at a cost), so no node is isolated;
        # the spanning tree keeps the shortest links.
        gc = g.tocoo()
        a, b = node_of[gc.row], node_of[gc.col]
        shells = np.asarray(node_shell, dtype=np.int64)
        m = len(node_shell)
        near = a < b
        key = np.unique(a[near] * m + b[near])  # unique links as one int64 key each
        e = np.stack([key // m, key % m], axis=1)
        counts = np.bincount(node_of, minlength=m).astype(np.float64)[:, None]
        nodes = np.stack([np.bincount(node_of, sub[:, k], m) for k in range(3)], 1) / counts
        embedded = np.stack([np.bincount(node_of, emb[:, k], m) for k in range(3)], 1) / counts
        e = _prune(_spanning_tree(e, embedded, shells, m), m, self.min_branch,
                   counts[:, 0] / len(sub), self.min_share, shells)
        point_node = np.full(n, -1, dtype=np.int64)
        point_node[keep] = node_of
        full_emb = np.full((n, 3), np.nan)
        full_emb[keep] = emb
        if len(full) != n:  # every original voxel takes the node of its merged voxel
            _, near = cKDTree(pts).query(full)
            point_node, full_emb = point_node[near], full_emb[near]
        return SkeletonCurve(nodes, embedded, e, shells, point_node, full_emb)


def _davinci(graph: sp.csr_matrix, n: int, landmarks: int) -> npt.NDArray[np.float64]:
    """(n, 3) Isomap of the voxels on their adjacency graph (landmark MDS of geodesics),
    landmarks by geodesic farthest-point sampling from the point furthest from point 0."""
    k = min(landmarks, n)
    rows = np.empty((k, n))
    start = int(np.argmax(geodesic_distances(graph, [0])[0]))
    lm = [start]
    nearest = np.full(n, np.inf)
    for i in range(k):
        rows[i] = geodesic_distances(graph, [lm[i]])[0]
        nearest = np.minimum(nearest, rows[i])
        if i + 1 < k:
            lm.append(int(np.argmax(nearest)))
    return landmark_mds(rows, np.asarray(lm), 3).embedding


def _prune(edges: npt.NDArray[np.int64], m: int, min_branch: int,
           share: npt.NDArray[np.float64], min_share: float, shells: npt.NDArray[np.int64]
           ) -> npt.NDArray[np.int64]:
    """Drop side branches shorter than ``min_branch`` nodes (from a leaf to a junction)
    holding less than ``min_share`` of the voxels (``share`` per node), or pointing inward."""
    if min_branch <= 1 or not len(edges):
        return edges
    adj: dict[int, set[int]] = {i: set() for i in range(m)}
    for a, b in edges:
        adj[int(a)].add(int(b))
        adj[int(b)].add(int(a))
    changed = True
    while changed:
        changed = False
        for leaf in [k for k, v in adj.items() if len(v) == 1]:
            path = [leaf]
            prev, cur = None, leaf
            while len(adj[cur]) <= 2 and len(path) <= min_branch:
                nxt = [x for x in adj[cur] if x != prev]
                if not nxt:
                    break
                prev, cur = cur, nxt[0]
                path.append(cur)
            inward = shells[leaf] <= shells[cur]  # a limb's end lies outward of its base
            if len(adj[cur]) >= 3 and len(path) - 1 < min_branch \
                    and (inward or share[path[:-1]].sum() < min_share):
                for a, b in zip(path[:-1], path[1:], strict=True):
                    adj[a].discard(b)
                    adj[b].discard(a)
                changed = True
                break
    out = sorted({(min(a, b), max(a, b)) for a, vs in adj.items() for b in vs})
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def _spanning_tree(edges: npt.NDArray[np.int64], embedded: npt.NDArray[np.float64],
                   shells: npt.NDArray[np.int64], m: int) -> npt.NDArray[np.int64]:
    """The minimum spanning forest of the node links (lengths in the embedding, links
    within a shell counted three times): the curve is a tree even where a limb touches the
    body."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    if not len(edges):
        return np.zeros((0, 2), dtype=np.int64)
    w = np.linalg.norm(embedded[edges[:, 0]] - embedded[edges[:, 1]], axis=1) + 1e-9
    w = w * np.where(shells[edges[:, 0]] == shells[edges[:, 1]], 3.0, 1.0)
    g = sp.coo_matrix((w, (edges[:, 0], edges[:, 1])), shape=(m, m)).tocsr()
    t = minimum_spanning_tree(g).tocoo()
    return np.stack([t.row, t.col], axis=1).astype(np.int64)
