"""A frame's kinematic model: the skeleton curve split into a torso and five chains, each
chain split into rigid parts where it bends.

Chu, Jenkins and Mataric (CVPR 2003) walk each section of the skeleton curve and start a new
rigid part where the skewness of the part's volume points exceeds a threshold. Here the
sections are fixed by a template (a torso and five chains, found from the tree's leaves) and a
part ends where its curve nodes leave the straight line through them by more than
``tolerance``: a Douglas-Peucker split of the section, the joint at the node of greatest
deviation. That is the same test (a straight part has no spread off its axis) on the nodes,
which are the centroids of the part's volume points, and it is repeatable where a voxel
count is not.

The template, from the tree's largest piece with at most ``n_limbs`` leaves after pruning
light short branches and then the lightest ones:

* the legs are found from the tree's shape, whatever the posture: of the ways to split
  the leaves into a pair and the rest, the legs' pair is the one whose part of the tree
  lies furthest from the rest's (the torso between them), and the hip node ``H`` is where
  the way between them starts (``_legs_by_topology``). On the capture suite's postures
  (``bench/capture_suite.py``, 8 cameras) this lowers the MPJPE of lying on the back from
  171 to 79 mm, sitting on the floor from 130 to 111, a toe touch from 164 to 126, at
  +1.5 mm on the 86_01 walk and punch; :func:`~core.capture.pipeline.capture` makes both
  readings of every frame and reads the whole session one way (``pipeline.AGREE``). With
  fewer than four leaves, or ``topology=False``:
* the legs are the lowest leaf (the session's world is z up: the subject stands on a
  foot) and the leaf whose path from it branches off first (at the crotch; the arms and
  the head branch off at the shoulders), the lower of leaves branching off within
  ``FORK_TIE`` of each other: not the two lowest leaves, since a kicking foot rises above
  the hands (on the synthetic 86_01 session the two lowest leaves took a hand for the
  kicking leg at the kicks' apex, 7 frames, with errors of 0.5 to 0.8 m on that leg);
* the hip node ``H`` is where the legs' paths and the path to the highest leaf meet;
* of the other leaves the head is the thickest (most voxels on the nodes of its branch's
  last ``end_length`` metres), the rest are arms; the head is not the highest leaf when the
  arms are raised, nor the nearest to ``H`` when an arm hangs against the body;
* the torso runs from ``H`` to ``S``, the furthest from ``H`` of the points where an arm's
  path leaves the head's path (the base of the neck); an arm whose path leaves the torso
  more than ``max_fork`` of the torso's length below ``S`` is an arm lying against the body,
  whose curve runs inside the torso, and is left out;
* chains run from ``S`` (head, arms) or ``H`` (legs) to their leaf; the torso's point
  nearest the volume's centre (NSS's innermost shell) is recorded for the root;
* a leg chain then starts at its hip, not at ``H``: the curve forks at the crotch, below
  and between the hips (about 11 cm from each on the synthetic humanoid), and turns from
  there into the thigh. The hip is placed on the thigh's axis (the principal axis of the
  chain between ``thigh`` fractions of its length, where its nodes are the centroids of the
  thigh's voxel cross-sections) at the axis' point nearest ``H``, moved up the axis by
  ``hip_lift`` of the chain's length (the hip joint sits above the crotch); the chain's
  nodes above the thigh's start are dropped. On the synthetic 86_01 session (8 cameras,
  128^3) this puts the hips 35 mm from the humanoid's femur joints, against 111 mm for ``H``.

Joint nodes are then moved off the corner the curve cuts: a node is the centroid of a
cross-section of the volume, and at a bent joint the section holds voxels of both parts, so
the node lies inside the bend (a knee tucked up in a kick, an elbow in a guard). Where the
chain turns by at least ``min_turn`` the joint goes to where the axes of its two parts (lines
through their nodes within ``corner_span`` of it) meet, if that is within ``corner`` of the
node. On the synthetic 86_01 session (8 cameras, 128^3, 30 fps) this lowers the mean error
of the knees in kicks from 33 to 28 mm and of the ankles from 30 to 26 mm.

A frame where the template cannot be found keeps the chains it has (see ``FrameModel``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from core._validation import Interval, check_params
from core.capture.nss import SkeletonCurve
from core.errors import ParameterError

__all__ = ["CHAINS", "FrameModel", "FrameKinematics", "arc_length", "nearest_fraction",
           "neck_base", "unit"]

CHAINS = ("torso", "head", "arm1", "arm2", "leg1", "leg2")
"""Chain names of the template; ``arm1``/``arm2`` (and legs) are matched across frames later."""


@dataclass(frozen=True, eq=False)
class FrameModel:
    """One frame's kinematic model: chain polylines with the joints found on them."""

    chains: dict[str, npt.NDArray[np.float64]] = field(default_factory=dict)
    """Chain name -> (K, 3) curve nodes from the chain's base to its end, world frame,
    metres. Missing chains are absent; arms and legs are in no particular order yet."""
    joints: dict[str, npt.NDArray[np.float64]] = field(default_factory=dict)
    """Chain name -> (n,) arc-length fractions in (0, 1) of the joints found on the chain."""
    note: str = ""
    """Why chains are missing, empty when all six were found."""
    centre: float = float("nan")
    """Arc-length fraction along the torso of the point nearest the volume's centre (the
    node of the skeleton curve's innermost shell): where the root goes. NaN without torso."""
    neck_base: float = float("nan")
    """Arc-length fraction along the torso of the neck's base, where the arms hang from
    (:func:`neck_base`); NaN when not measured."""

    @property
    def complete(self) -> bool:
        return all(c in self.chains for c in CHAINS)


NECK_REACH = 0.25
"""How far below the arms' fork, in [m] along the torso, the neck's base is looked for."""
NECK_SECTION = 0.45
"""Radius in [m] of the cross-sections searched for the neck's base (a chest's half-width
with arms held out)."""


def neck_base(torso: npt.NDArray[np.float64], head: npt.NDArray[np.float64],
              points: npt.NDArray[np.float64], voxel_size: float, step: float = 0.01
              ) -> float:
    """Arc-length fraction along ``torso`` (K, 3) of the neck's base: the widest of the
    volume's cross-sections within :data:`NECK_REACH` below the torso's top, the line of
    the shoulders.

    The curve's arms fork from the head's path where the shells part, at the top of the
    shoulders, 4-7 cm from the humanoid's upper neck and 8-14 cm above its neck base (the
    clavicles' roots), where the arms hang from. A cross-section is the volume's voxels
    within half a voxel of the plane normal to the curve, only the piece connected to the
    curve's point (an arm raised beside the head is a piece of its own). On six postures of
    the capture suite the widest one lies 2.7-4.0 cm (median) from the neck base, against
    4.5-13.6 cm for the fork.

    Args:
        torso: (K, 3) torso chain from the hips to the fork, world frame, metres.
        head: (L, 3) head chain from the fork, world frame, metres.
        points: (N, 3) the frame's voxel centres, world frame, metres.
        voxel_size: voxel edge in [m].
        step: spacing of the cross-sections along the curve in [m].

    Returns:
        The fraction in (0, 1], NaN when the torso is shorter than the reach.
    """
    path = np.vstack([torso, head[1:]])
    arc = arc_length(path)
    top = float(arc_length(torso)[-1])
    if top <= NECK_REACH or len(points) == 0:
        return float("nan")
    s = np.arange(top - NECK_REACH, top + 1e-9, step)

    def at(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.stack([np.interp(x, arc, path[:, i]) for i in range(3)], axis=1)

    centres = at(s)  # (P, 3) [m]
    axes = at(s + 0.06) - at(s - 0.06)  # the curve's direction over a neck's length
    axes /= np.maximum(np.linalg.norm(axes, axis=1, keepdims=True), 1e-12)
    reach = NECK_SECTION / voxel_size
    near = points[np.linalg.norm(points - centres.mean(axis=0), axis=1)
                  < NECK_SECTION + 0.5 * (NECK_REACH + 0.06)]
    height = near @ axes.T - np.einsum("ij,ij->i", centres, axes)  # (N, P) [m]
    size = 2 * int(np.ceil(reach)) + 1
    area = np.zeros(len(s))
    for i in range(len(s)):
        q = near[np.abs(height[:, i]) < 0.5 * voxel_size] - centres[i]
        # The section's plane in voxel units: a raster that ndimage labels in one pass.
        e1 = np.cross(axes[i], [1.0, 0.0, 0.0] if abs(axes[i, 0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axes[i], e1)
        uv = np.rint(np.stack([q @ e1, q @ e2], axis=1) / voxel_size).astype(np.int64) \
            + size // 2
        uv = uv[np.all((uv >= 0) & (uv < size), axis=1)]
        if not len(uv):
            continue
        grid = np.zeros((size, size), dtype=bool)
        grid[uv[:, 0], uv[:, 1]] = True
        label, _ = ndimage.label(grid, structure=np.ones((3, 3)))
        own = label[tuple(uv[np.argmin(np.abs(uv - size // 2).sum(axis=1))])]
        area[i] = np.count_nonzero(label == own)
    widest = len(area) - 1 - int(np.argmax(area[::-1]))  # of equals the top: the shoulders'
    return float(s[widest] / top)


def _adjacency(edges: npt.NDArray[np.int64], m: int) -> list[list[int]]:
    adj: list[list[int]] = [[] for _ in range(m)]
    for a, b in edges:
        adj[int(a)].append(int(b))
        adj[int(b)].append(int(a))
    return adj


def _bfs(adj: list[list[int]], lengths: dict[tuple[int, int], float], src: int
         ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Tree distances from ``src`` and the parent of every node on the way (-1 unreached)."""
    m = len(adj)
    dist = np.full(m, np.inf)
    parent = np.full(m, -1, dtype=np.int64)
    dist[src] = 0.0
    stack = [src]
    while stack:
        u = stack.pop()
        for v in adj[u]:
            if not np.isfinite(dist[v]):
                dist[v] = dist[u] + lengths[(min(u, v), max(u, v))]
                parent[v] = u
                stack.append(v)
    return dist, parent


def _path(parent: npt.NDArray[np.int64], src: int, dst: int) -> list[int]:
    """Nodes from ``src`` to ``dst`` given parents of a search from ``src``."""
    out = [dst]
    while out[-1] != src:
        out.append(int(parent[out[-1]]))
    return out[::-1]


def nearest_fraction(poly: npt.NDArray[np.float64], p: npt.NDArray[np.float64]) -> float:
    """Arc-length fraction of the point of polyline ``poly`` (K, 3) nearest to ``p`` (3,)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    w = np.clip(np.einsum("ki,ki->k", p - a, ab) / np.maximum(np.einsum("ki,ki->k", ab, ab),
                                                                1e-12), 0, 1)
    k = int(np.argmin(np.linalg.norm(a + w[:, None] * ab - p, axis=1)))
    seg = np.linalg.norm(ab, axis=1)
    total = float(seg.sum())
    return float((seg[:k].sum() + w[k] * seg[k]) / total) if total > 0 else 0.0


def unit(v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``v`` (..., 3) scaled to unit length along its last axis (zero vectors stay zero)."""
    out: npt.NDArray[np.float64] = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True),
                                                  1e-9)
    return out


def arc_length(poly: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(K,) arc length [m] from the first point to each point of a (K, 3) polyline."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])


def _hip_chain(poly: npt.NDArray[np.float64], thigh: tuple[float, float], lift: float
               ) -> npt.NDArray[np.float64]:
    """A leg chain (K, 3) from the fork to the toe, restarted at the hip (see the module).

    The thigh's axis is the principal axis of the chain's points between fractions
    ``thigh`` of its length; the hip is the axis' point nearest the fork, moved up the axis
    by ``lift`` times the chain's length. The chain's nodes above the thigh's start (the
    curve's turn from the fork into the thigh) are dropped."""
    arc = arc_length(poly)
    total = float(arc[-1])
    if total <= 0:
        return poly
    s = np.linspace(thigh[0], thigh[1], 9) * total
    pts = np.stack([np.interp(s, arc, poly[:, k]) for k in range(3)], axis=1)
    c = pts.mean(axis=0)
    axis = np.linalg.svd(pts - c, full_matrices=False)[2][0]
    if axis @ (pts[0] - pts[-1]) < 0:  # up the thigh, towards the hip
        axis = -axis
    hip = c + (float((poly[0] - c) @ axis) + lift * total) * axis
    return np.vstack([hip, poly[arc > thigh[0] * total]])


FORK_TIE = 0.1
"""Forks along the lowest leaf's path nearer than this, in [m], are one fork (see _legs)."""


def _legs(adj: list[list[int]], lengths: dict[tuple[int, int], float], leaves: list[int],
          z: npt.NDArray[np.float64]) -> list[int]:
    """The two leg leaves: the lowest leaf, and the leaf that branches off its path first.

    Seen from the lowest leaf (a foot), the other leg leaves the body's path at the crotch,
    the arms and the head only at the shoulders; so the other leg is the leaf whose path
    from the lowest leaf shares least with the paths to the other leaves (a kicking foot
    can be higher than the hands, so the second-lowest leaf is not always a foot). Leaves
    branching off within ``FORK_TIE`` of each other (a hand touching the thigh, a tree
    without a clear torso) are told apart by height, the lower one the leg."""
    low = min(leaves, key=lambda i: z[i])
    dist, parent = _bfs(adj, lengths, low)
    paths = {b: _path(parent, low, b) for b in leaves if b != low}

    def fork(b: int) -> float:
        on = set(paths[b])
        depth = 0.0
        for c, pc in paths.items():
            if c == b:
                continue
            shared = [n for n in pc if n in on]  # a prefix of pc: the tree is a tree
            depth = max(depth, float(dist[shared[-1]]))
        return depth

    forks = {b: fork(b) for b in paths}
    first = min(forks.values())
    other = min((b for b in paths if forks[b] <= first + FORK_TIE), key=lambda b: z[b])
    return [low, other]


def _legs_by_topology(adj: list[list[int]], lengths: dict[tuple[int, int], float],
                      leaves: list[int], thick: dict[int, float]
                      ) -> tuple[list[int], int] | None:
    """The two leg leaves and the hip node from the tree's shape alone, or None.

    Whatever the posture (bent to the floor with the hands at the feet, lying, sitting),
    the legs meet at one end of the torso and the arms and the head at the other: of the
    ways to split the leaves into two and the rest, the legs' is the one whose two parts
    of the tree lie furthest apart (the torso between them; any other pair shares the
    neck or the crotch with the rest). With four leaves (an arm against the body, a
    subject with one arm) the two pairs of a 2-2 split tie; the pair holding the thickest
    end (the head) is the upper body. None with fewer than four leaves or no gap.
    """
    if len(leaves) < 4:
        return None
    search = {leaf: _bfs(adj, lengths, leaf) for leaf in leaves}

    def nodes_between(a: int, b: int) -> list[int]:
        return _path(search[a][1], a, b)

    head = max(leaves, key=lambda leaf: thick[leaf])
    best: tuple[float, list[int], int] | None = None
    for i, a in enumerate(leaves):
        for b in leaves[i + 1:]:
            rest = [c for c in leaves if c not in (a, b)]
            pair = set(nodes_between(a, b))
            other: set[int] = set()
            for k, c in enumerate(rest):
                for e in rest[k + 1:]:
                    other |= set(nodes_between(c, e))
            if pair & other:
                continue
            # The way from the pair's part to the rest's: along the path from a to a leaf
            # of the rest, the last node in the pair's part and the first in the rest's.
            way = nodes_between(a, rest[0])
            x = max(k for k, n in enumerate(way) if n in pair)
            y = min(k for k, n in enumerate(way) if n in other)
            dist = search[a][0]
            gap = float(dist[way[y]] - dist[way[x]])
            score = gap - (1.0 if head in (a, b) else 0.0)
            if best is None or score > best[0]:
                best = (score, [a, b], way[x])
    if best is None or best[0] <= 0:
        return None
    return best[1], best[2]


def _corners(poly: npt.NDArray[np.float64], cut: list[int], reach: float, min_turn: float,
             span: float) -> npt.NDArray[np.float64]:
    """The chain with each joint node moved to where its two parts' axes meet.

    The nodes are centroids of the volume's cross-sections; at a bent joint a section
    holds both parts' voxels and its centroid lies inside the bend, so the curve cuts the
    corner (a knee tucked in a kick, an elbow in a guard). The bones' axes, lines through
    each part's other nodes, meet at the joint: the node moves to the midpoint of the
    axes' closest points, where the turn is at least ``min_turn`` [rad] and the move at
    most ``reach`` [m]. A part before the joint with fewer than two nodes within ``span``
    (an arm's chain that runs from the neck straight to a node by the elbow: the upper
    arm's sections went to the torso's shells) takes its axis through the joint node and
    its one node within ``span``, or else its two nodes nearest the joint."""
    out = poly.copy()
    arc = arc_length(poly)
    bounds = [0, *cut, len(poly) - 1]
    for i, k in enumerate(cut):
        a, b = bounds[i], bounds[i + 2]
        # The parts near the joint (a part's far end may turn: a foot, a hand), without
        # the joint's own node.
        ia = [j for j in range(a, k) if arc[k] - arc[j] <= span]
        ib = [j for j in range(k + 1, b + 1) if arc[j] - arc[k] <= span]
        if len(ia) == 1:
            # One node of the part near the joint (an upper arm whose other sections went
            # to the torso, so the chain jumps from the neck to the elbow): its axis runs
            # from that node through the joint's own node.
            ia = [ia[0], k]
        elif not ia:
            ia = list(range(max(a, k - 2), k))  # the part's two nodes nearest the joint
            if len(ia) == 1:
                ia = [k - 1, k]
        pa, pb = poly[ia], poly[ib]
        if len(pa) < 2 or len(pb) < 2:
            continue
        ca, cb = pa.mean(axis=0), pb.mean(axis=0)
        ua = np.linalg.svd(pa - ca, full_matrices=False)[2][0]
        ub = np.linalg.svd(pb - cb, full_matrices=False)[2][0]
        if ua @ (poly[k] - ca) < 0:
            ua = -ua  # towards the joint
        if ub @ (cb - poly[k]) < 0:
            ub = -ub  # away from the joint
        cos = float(np.clip(ua @ ub, -1.0, 1.0))
        if np.arccos(cos) < min_turn or 1 - cos * cos < 1e-6:
            continue
        w = ca - cb
        d, e = float(ua @ w), float(ub @ w)
        sa = (cos * e - d) / (1 - cos * cos)
        sb = (e - cos * d) / (1 - cos * cos)
        corner = 0.5 * (ca + sa * ua + cb + sb * ub)
        if np.linalg.norm(corner - poly[k]) <= reach:
            out[k] = corner
    return out


def _split(points: npt.NDArray[np.float64], tolerance: float, rel: float) -> list[int]:
    """Douglas-Peucker: interior indices where the polyline bends off its chord."""
    out: list[int] = []
    stack = [(0, len(points) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        chord = points[b] - points[a]
        length = float(np.linalg.norm(chord))
        mid = points[a + 1:b] - points[a]
        if length < 1e-9:
            dev = np.linalg.norm(mid, axis=1)
        else:
            u = chord / length
            dev = np.linalg.norm(mid - np.outer(mid @ u, u), axis=1)
        k = int(np.argmax(dev))
        if dev[k] > max(tolerance, rel * length):
            out.append(a + 1 + k)
            stack.extend([(a, a + 1 + k), (a + 1 + k, b)])
    return sorted(out)


class FrameKinematics:
    """Kinematic models of skeleton curves (torso + five chains, joints where chains bend).

    Args:
        tolerance: a part ends where its nodes leave its chord by more than this, in [m]
            (above the nodes' jitter, about a voxel edge).
        relative: ... or by more than this fraction of the chord's length.
        min_branch: leaf branches shorter than this, in [m], holding less than
            ``min_share`` of the voxels, are bumps, not limbs.
        min_share: see ``min_branch``.
        n_limbs: leaves kept (the shortest branches are pruned first), 5 for a person.
        end_length: length in [m] of a branch's end over which its thickness is measured.
        max_fork: an arm may leave the torso at most this fraction of the torso's length
            below the neck.
        thigh: fractions of a leg chain's length (from the fork) between which the curve
            is the thigh, whose axis places the hip.
        hip_lift: the hip lies this fraction of the leg chain's length up the thigh's axis
            from the axis' point nearest the fork (the hip joint sits above the crotch).
        corner: a joint node moves at most this far, in [m], to where its parts' axes meet
            (0: joints stay at their nodes).
        min_turn: the chain's turn at a joint, in [rad], from which the joint is moved.
        corner_span: arc length, in [m], on each side of a joint whose nodes give the
            parts' axes.
        topology: find the legs from the tree's shape (:func:`_legs_by_topology`), any
            posture; False, or fewer than four leaves: the lowest leaf and the leaf that
            branches off its path first (a standing subject).
    """

    _constraints = {
        "tolerance": [Interval("real", 0, None, open_low=True)],
        "relative": [Interval("real", 0, 1)],
        "min_branch": [Interval("real", 0, None)],
        "n_limbs": [Interval("int", 3, None)],
        "min_share": [Interval("real", 0, 1)],
        "end_length": [Interval("real", 0, None, open_low=True)],
        "max_fork": [Interval("real", 0, 1)],
        "hip_lift": [Interval("real", 0, 0.5)],
        "corner": [Interval("real", 0, None)],
        "min_turn": [Interval("real", 0, np.pi)],
        "corner_span": [Interval("real", 0, None, open_low=True)],
        "topology": [bool],
    }

    def __init__(self, *, tolerance: float = 0.04, relative: float = 0.12,
                 min_branch: float = 0.1, n_limbs: int = 5, end_length: float = 0.15,
                 max_fork: float = 0.3, min_share: float = 0.02,
                 thigh: tuple[float, float] = (0.2, 0.4), hip_lift: float = 0.04,
                 corner: float = 0.08, min_turn: float = 0.8, corner_span: float = 0.25,
                 topology: bool = True) -> None:
        self.topology = topology
        self.corner_span = corner_span
        self.corner = corner
        self.min_turn = min_turn
        self.thigh = thigh
        self.hip_lift = hip_lift
        self.min_share = min_share
        self.end_length = end_length
        self.max_fork = max_fork
        self.tolerance = tolerance
        self.relative = relative
        self.min_branch = min_branch
        self.n_limbs = n_limbs

    def fit(self, curve: SkeletonCurve) -> FrameModel:
        """The frame model of one skeleton curve (nodes in the world frame, z up)."""
        check_params(self)
        lo, hi = (float(x) for x in self.thigh)
        if not 0 < lo < hi < 1:
            raise ParameterError(f"The 'thigh' parameter of FrameKinematics must be two "
                                 f"fractions 0 < start < end < 1; got {self.thigh!r}.")
        nodes = curve.nodes
        m = len(nodes)
        if m < 3 or not len(curve.edges):
            return FrameModel(note="the skeleton curve has fewer than three nodes")
        adj = _adjacency(curve.edges, m)
        lengths = {(int(min(a, b)), int(max(a, b))): float(np.linalg.norm(nodes[a] - nodes[b]))
                   for a, b in curve.edges}
        # Keep the biggest tree of the forest.
        deg = np.array([len(a) for a in adj])
        start = int(np.argmax(deg))
        dist, _ = _bfs(adj, lengths, start)
        alive = np.isfinite(dist)
        adj = [a if alive[i] else [] for i, a in enumerate(adj)]
        size = np.bincount(curve.point_node[curve.point_node >= 0], minlength=m)
        adj = self._prune(adj, lengths, size)
        leaves = [i for i, a in enumerate(adj) if len(a) == 1]
        if len(leaves) < 3:
            return FrameModel(note=f"{len(leaves)} limb ends found, at least 3 needed")
        split = None
        if self.topology and len(leaves) >= 4:
            ends = {}
            for leaf in leaves:  # thickness: voxels on the nodes of its last end_length m
                dl, _ = _bfs(adj, lengths, leaf)
                ends[leaf] = float(np.mean(size[dl <= self.end_length]))
            split = _legs_by_topology(adj, lengths, leaves, ends)
        if split is not None:
            legs, hip = split
        else:
            legs = _legs(adj, lengths, leaves, nodes[:, 2])
            top = max((leaf for leaf in leaves if leaf not in legs), key=lambda i: nodes[i, 2])
            # H: the node on all three paths between the legs and the highest leaf.
            d0, p0 = _bfs(adj, lengths, legs[0])
            d1, _ = _bfs(adj, lengths, legs[1])
            dt, _ = _bfs(adj, lengths, top)
            on = [n for n in _path(p0, legs[0], legs[1])]
            hip = min(on, key=lambda n: d0[n] + d1[n] + dt[n])
        uppers = [leaf for leaf in sorted(leaves, key=lambda i: nodes[i, 2]) if leaf not in legs]
        dh, ph = _bfs(adj, lengths, hip)
        thick = []
        for u in uppers:
            du, _ = _bfs(adj, lengths, u)
            end = [n for n in _path(ph, hip, u) if du[n] <= self.end_length]
            thick.append(float(np.mean(size[end])))
        head = uppers[int(np.argmax(thick))]
        arms = [u for u in uppers if u != head]
        chains: dict[str, npt.NDArray[np.float64]] = {}
        for name, leg in zip(("leg1", "leg2"), legs, strict=True):
            chains[name] = _hip_chain(nodes[_path(ph, hip, leg)], (lo, hi), self.hip_lift)
        note = ""
        if arms:
            head_path = set(_path(ph, hip, head))
            # Where each arm's path leaves the head's path; the neck is the furthest of these.
            forks = [max((n for n in _path(ph, hip, a) if n in head_path), key=lambda n: dh[n])
                     for a in arms]
            neck = max(forks, key=lambda n: dh[n])
            chains["torso"] = nodes[_path(ph, hip, neck)]
            _, pn = _bfs(adj, lengths, neck)
            chains["head"] = nodes[_path(pn, neck, head)]
            kept = [a for a, f in zip(arms, forks, strict=True)
                    if dh[neck] - dh[f] <= self.max_fork * dh[neck]]
            for name, arm in zip(("arm1", "arm2"), kept, strict=False):
                chains[name] = nodes[_path(pn, neck, arm)]
            if len(kept) < 2:
                note = f"{2 - len(kept)} arm(s) not found (touching the body?)"
        else:
            note = "no arm found, so no neck: torso and head are left out"
        joints = {}
        for name, poly in list(chains.items()):
            if len(poly) < 2:
                del chains[name]
                continue
            arc = arc_length(poly)
            if arc[-1] <= 0:
                del chains[name]
                continue
            chains[name], joints[name] = self.chain_joints(name, poly)
        centre = float("nan")
        if "torso" in chains:
            inner = np.flatnonzero(curve.shell == 0)
            c0 = nodes[inner[np.argmax(size[inner])]] if len(inner) else nodes[hip]
            centre = nearest_fraction(chains["torso"], c0)
        if not note and len(chains) < len(CHAINS):
            note = f"chains {sorted(set(CHAINS) - set(chains))} of a single node left out"
        return FrameModel(chains, joints, note, centre)

    def chain_joints(self, name: str, poly: npt.NDArray[np.float64]
                     ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """A chain's (K, 3) nodes with its joints moved to their corners, and the (n,)
        arc-length fractions of its joints (where it bends off its chord)."""
        check_params(self)
        cut = _split(poly, self.tolerance, self.relative)
        if self.corner > 0 and name != "torso" and cut:
            poly = _corners(poly, cut, self.corner, self.min_turn, self.corner_span)
        arc = arc_length(poly)
        return poly, arc[cut] / arc[-1]

    def _prune(self, adj: list[list[int]], lengths: dict[tuple[int, int], float],
               size: npt.NDArray[np.int64]) -> list[list[int]]:
        """Drop light leaf branches shorter than ``min_branch``, then the lightest ones (fewest
        voxels: the head is short but heavy, a bump light) until at most ``n_limbs`` leaves
        are left."""
        adj = [list(a) for a in adj]

        def branches() -> list[tuple[float, float, list[int]]]:
            out = []
            for leaf in (i for i, a in enumerate(adj) if len(a) == 1):
                path, prev, cur, total = [leaf], -1, leaf, 0.0
                while True:
                    nxt = [x for x in adj[cur] if x != prev]
                    if len(adj[cur]) > 2 or not nxt or (cur != leaf and len(adj[cur]) != 2):
                        break
                    prev, cur = cur, nxt[0]
                    total += lengths[(min(prev, cur), max(prev, cur))]
                    path.append(cur)
                if len(adj[cur]) > 2:  # a branch ends at a junction, else the tree is a path
                    out.append((total, float(size[path[:-1]].sum()), path))
            return out

        while True:
            found = branches()
            n_leaves = sum(len(a) == 1 for a in adj)
            if not found:
                return adj
            heavy = self.min_share * float(size.sum())
            short = [b for b in found if b[0] < self.min_branch and b[1] < heavy]
            if short:
                path = min(short, key=lambda b: b[0])[2]
            elif n_leaves > self.n_limbs:
                path = min(found, key=lambda b: b[1])[2]
            else:
                return adj
            for a, b in zip(path[:-1], path[1:], strict=True):
                adj[a].remove(b)
                adj[b].remove(a)
