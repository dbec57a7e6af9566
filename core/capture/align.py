"""Alignment of frame models across time: which chain is which, in common coordinates.

Chu, Jenkins and Mataric align the frames with one Isomap over every frame's skeleton
points, linking corresponding points of adjacent frames at distance zero so they collapse
onto each other. With a template of named chains that alignment reduces to two questions,
answered here directly:

* which arm (leg) of frame t is which arm (leg) of frame t-1: the pairing with the smaller
  summed distance between the chains' resampled points (temporal continuity, the zero
  distance links of the paper), carried across frames where a chain is missing or cut
  short (a track keeps its last whole chain: thighs folded under a kneeling body had the
  legs swap sides, and the arms with them, for half of a session); and, where
  the body shows it, the arm on the side of ``leg1``'s hip is ``arm1`` (an arm that comes
  back after a while against the body keeps its own name, not its neighbour's);
* where along a chain a point lies: its arc-length fraction from the chain's base, the
  coordinate in which the same point of every frame collapses to one value.

Chains longer than their median length by more than ``length_tolerance``, or shorter by
more than that (limbs: more than ``short_tolerance``), are marked invalid (a limb cut short
by the volume's edge, a forearm merged into the torso, a head taken for an arm); invalid
samples are interpolated in time from the valid ones. A short limb has lost a part, and its
joints at fixed fractions slide along what is left, so it is held to the tighter bound.

Every frame is carved and fitted on its own, so a chain's points carry errors independent
from frame to frame, with outliers among them (a foot's end found at the heel in one frame
and at the toes in the next, a chain end mis-split where limbs touch). A running median over
``median`` frames (per sample coordinate, after the interpolation) removes a lone outlier
while keeping steady motion as it was (the median of three evenly moving points is the
middle one) and, unlike a Gaussian, without blurring a turn or a contact. On the synthetic
86_01 sessions (``bench/capture.py``) it lowers the mean joint error without end sites from
31.2 to 29.9 mm with 8 cameras, 37.1 to 35.4 with 6 and 60.5 to 57.3 with 4.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt
from scipy.ndimage import median_filter
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order

from core._validation import Interval, validate_params
from core.capture.errors import CaptureError
from core.capture.kinematic import CHAINS, FrameModel, arc_length
from core.errors import ParameterError

__all__ = ["AlignedChains", "align_frames", "follow", "resample_polyline"]

LIMBS = ("arm1", "arm2", "leg1", "leg2")
"""The chains held to ``short_tolerance``."""

UNEQUAL = 0.75
"""A pair of limbs whose shorter is under this share of the other's length in most frames
(median) are unlike (an amputee's), each with its typical length."""

MIN_PLAUSIBLE = 0.6
"""Share of a pair's chains that must be whole (within the length tolerances of the pair's
typical length) for its tracks to skip the others: kneeling on both knees at 8 cameras has
0.63 of its legs whole, lying on the back at 4 cameras 0.53, a shank amputee 0.84."""

NEW_TRACK = 0.25
"""A lone chain further than this, in [m] (mean over its samples), from the one track seen
so far starts the other track."""


SIDE_FRACTION = 0.25
"""Where along an arm (arc-length fraction from the neck) its side of the body is read:
the upper arm, near the shoulder."""
MIN_HIP_WIDTH = 0.05
"""Hips closer than this [m] across the spine give no side (legs forking at one point)."""
SIDE_COS = 0.5
"""An arm is on a leg's side when its offset across the body makes an angle under 60
degrees with the hips' axis; between, continuity decides."""


@dataclass(frozen=True, eq=False)
class AlignedChains:
    """Every frame's chains in common coordinates."""

    names: tuple[str, ...]
    """The C chain names (:data:`~core.capture.kinematic.CHAINS`)."""
    fractions: npt.NDArray[np.float64]
    """(S,) arc-length fractions of the samples along each chain, 0 at its base."""
    samples: npt.NDArray[np.float64]
    """(T, C, S, 3) chain points at ``fractions``, world frame, metres; interpolated in
    time where ``valid`` is False (NaN when a chain is never valid)."""
    valid: npt.NDArray[np.bool_]
    """(T, C) chain observed and plausible in that frame."""
    lengths: npt.NDArray[np.float64]
    """(T, C) chain lengths along the curve in [m], NaN when absent."""
    joints: tuple[npt.NDArray[np.float64], ...]
    """Per chain, the (n,) fractions of the joints found on it in its valid frames."""
    frame_joints: tuple[dict[str, npt.NDArray[np.float64]], ...] = ()
    """Per frame, chain name -> (n,) fractions of the joints found on it (valid chains)."""
    centre: npt.NDArray[np.float64] | None = None
    """(T,) fraction along the torso nearest the volume's centre, NaN where unknown."""
    tracked: npt.NDArray[np.bool_] | None = None
    """(T, C) chain followed from a neighbouring frame into this frame's curve (valid,
    but not found by the frame's own model), or None."""
    neck_base: npt.NDArray[np.float64] | None = None
    """(T,) fraction along the torso of the neck's base (the frame models' ``neck_base``,
    running median over ``median`` frames), NaN where the torso was not read (the model's
    fraction is used there); None: no frame measured it."""

    @property
    def n_frames(self) -> int:
        return int(self.samples.shape[0])

    def index(self, chain: str) -> int:
        try:
            return self.names.index(chain)
        except ValueError:
            raise CaptureError(f"chain {chain!r} not in the alignment. Available: "
                               f"{list(self.names)}") from None


def resample_polyline(poly: npt.ArrayLike, fractions: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(S, 3) points at arc-length ``fractions`` (S,) of a (K, 3) polyline, K >= 2."""
    p = np.asarray(poly, dtype=np.float64)
    f = np.asarray(fractions, dtype=np.float64)
    arc = arc_length(p)
    s = f * arc[-1]
    return np.stack([np.interp(s, arc, p[:, k]) for k in range(3)], axis=1)


def _interpolate(samples: npt.NDArray[np.float64], valid: npt.NDArray[np.bool_]) -> None:
    """Fill invalid frames of (T, C, S, 3) in place, linearly in time (held at the ends)."""
    t = np.arange(samples.shape[0])
    for c in range(samples.shape[1]):
        ok = np.flatnonzero(valid[:, c])
        if not len(ok):
            samples[:, c] = np.nan
            continue
        flat = samples[:, c].reshape(len(t), -1)
        for k in range(flat.shape[1]):
            flat[:, k] = np.interp(t, ok, flat[ok, k])
        samples[:, c] = flat.reshape(samples[:, c].shape)


TRACK_REACH = 0.15
"""A chain followed into a frame ends within this [m] of where it ended the frame before."""
TRACK_STEP = 0.1
"""... and its points moved at most this far on average [m] (a hand in a fast punch moves
about 10 cm a frame at 30 fps)."""


def _tree_path(n_nodes: int, edges: npt.NDArray[np.int64], a: int, b: int) -> list[int] | None:
    """Nodes on the tree path from ``a`` to ``b``, None when they are not connected."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n_nodes, n_nodes))
    _, parent = breadth_first_order(graph, a, directed=False, return_predecessors=True)
    if b != a and parent[b] < 0:
        return None
    out = [b]
    while out[-1] != a:
        out.append(int(parent[out[-1]]))
    return out[::-1]


def follow(tree: tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]],
           previous: npt.NDArray[np.float64], fractions: npt.NDArray[np.float64]
           ) -> npt.NDArray[np.float64] | None:
    """(K, 3) the path of a frame's skeleton curve (nodes (M, 3), edges (E, 2)) that
    continues a chain seen the frame before (``previous`` (S, 3) at ``fractions``), or None
    when the curve has no such path (:data:`TRACK_REACH`, :data:`TRACK_STEP`)."""
    nodes, edges = tree
    if len(nodes) < 2 or not len(edges):
        return None
    da = np.linalg.norm(nodes - previous[0], axis=1)
    db = np.linalg.norm(nodes - previous[-1], axis=1)
    a, b = int(np.argmin(da)), int(np.argmin(db))
    if a == b or da[a] > TRACK_REACH or db[b] > TRACK_REACH:
        return None
    path = _tree_path(len(nodes), edges, a, b)
    if path is None or len(path) < 2:
        return None
    poly = nodes[path]
    if arc_length(poly)[-1] <= 0:
        return None
    step = float(np.mean(np.linalg.norm(resample_polyline(poly, fractions) - previous, axis=1)))
    return poly if step <= TRACK_STEP else None


def align_frames(models: Sequence[FrameModel | None], *, n_samples: int = 41,
                 length_tolerance: float = 0.3, short_tolerance: float | None = 0.15,
                 median: int = 3,
                 trees: Sequence[tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]] | None]
                 | None = None,
                 chain_joints: Callable[[str, npt.NDArray[np.float64]],
                                        tuple[npt.NDArray[np.float64],
                                              npt.NDArray[np.float64]]] | None = None
                 ) -> AlignedChains:
    """Match the chains of every frame and put them in common coordinates.

    Args:
        models: one frame model per frame, None for a frame without a volume.
        n_samples: samples per chain.
        short_tolerance: a limb (arm, leg) shorter than its median by more than this
            fraction is invalid (``length_tolerance`` when None): a limb cut short has
            lost a part (a forearm carved into the torso), one a little long mostly has
            its parts. The torso and the head, whose lengths vary with where the neck
            fork falls, keep ``length_tolerance``.
        length_tolerance: a chain whose length differs from its median over the valid
            frames by more than this fraction is invalid in that frame.
        median: frames of the running median over the chains' points (odd; 1 for none).
        trees: per frame, the skeleton curve's (nodes (M, 3), edges (E, 2)), or None. A
            chain the frame's model lacks or got wrong (an arm against the body, limbs
            touching) is then followed from the frame before (or after) into the curve
            (:func:`follow`) before it is interpolated: ``tracked`` marks those frames.
        chain_joints: (name, nodes) -> (nodes, joint fractions) for a followed chain
            (:meth:`~core.capture.kinematic.FrameKinematics.chain_joints`); no joints
            when None.

    Returns:
        The aligned chains; raises :class:`CaptureError` when no frame has any chain.
    """
    validate_params("align_frames", {"n_samples": [Interval("int", 2, None)],
                                     "length_tolerance": [Interval("real", 0, None,
                                                                   open_low=True)],
                                     "median": [Interval("int", 1, None)]},
                    {"n_samples": n_samples, "length_tolerance": length_tolerance,
                     "median": median})
    short = length_tolerance if short_tolerance is None else float(short_tolerance)
    if not short > 0:
        raise ParameterError(f"The 'short_tolerance' parameter of align_frames must be > 0; "
                             f"got {short_tolerance!r}.")
    if median % 2 == 0:
        raise ParameterError(f"The 'median' parameter of align_frames must be odd; got {median}.")
    n = len(models)
    if n == 0 or all(m is None or not m.chains for m in models):
        raise CaptureError(f"none of the {n} frames has a skeleton curve with limbs; check "
                           "the silhouettes, the capture bounds and the carving resolution.")
    frac = np.linspace(0.0, 1.0, n_samples)
    names = CHAINS
    col = {c: i for i, c in enumerate(names)}
    samples = np.full((n, len(names), n_samples, 3), np.nan)
    lengths = np.full((n, len(names)), np.nan)
    joint_lists: list[list[npt.NDArray[np.float64]]] = [[] for _ in names]
    per_frame: list[dict[str, npt.NDArray[np.float64]]] = [{} for _ in range(n)]
    last: dict[str, npt.NDArray[np.float64]] = {}
    centre = np.full(n, np.nan)
    neck = np.full(n, np.nan)
    # A track follows only whole chains: a thigh folded under a kneeling body, its length
    # changing frame by frame, led the legs' tracks to swap sides. Whole is against the
    # pair's typical length (one each for an amputee's pair, the shorter well under the
    # other in most frames), and only where most of the pair's chains are whole: a loose
    # hull of few cameras cuts and grows limbs so often that its tracks, held, went stale.
    chain_lengths = [{} if m is None else
                     {c: float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
                      for c, p in m.chains.items()} for m in models]  # per frame [m]
    typical: dict[str, tuple[float, ...]] = {}
    for twins in (("leg1", "leg2"), ("arm1", "arm2")):
        per = [[lf[c] for c in twins if c in lf] for lf in chain_lengths if lf]
        both = np.array([sorted(x) for x in per if len(x) == 2]).reshape(-1, 2)
        every = np.array([x for xs in per for x in xs])
        if len(both) and float(np.median(both[:, 0] / both[:, 1])) < UNEQUAL:
            ls: tuple[float, ...] = (float(np.median(both[:, 0])), float(np.median(both[:, 1])))
        else:
            ls = (float(np.median(every)),) if len(every) else ()
        whole = [any(-short <= x / ref - 1 <= length_tolerance for ref in ls) for x in every]
        for c in twins:
            typical[c] = ls if whole and np.mean(whole) >= MIN_PLAUSIBLE else ()
    for t, m in enumerate(models):
        if m is None:
            continue
        centre[t] = m.centre
        neck[t] = m.neck_base
        res = {c: resample_polyline(p, frac) for c, p in m.chains.items()}
        lens = dict(chain_lengths[t])
        jts = dict(m.joints)
        pair: tuple[str, str]
        for pair in (("leg1", "leg2"), ("arm1", "arm2")):
            found = [c for c in pair if c in res]
            order = _match(found, pair, res, last)
            if pair[0] == "arm1":
                order = _by_side(found, order, res)
            moved = [(new, res[c], lens[c], jts[c]) for new, c in zip(order, found, strict=True)]
            for c in pair:
                res.pop(c, None)
                lens.pop(c, None)
                jts.pop(c, None)
            for new, r, length, j in moved:
                res[new], lens[new], jts[new] = r, length, j
        for c, r in res.items():
            samples[t, col[c]] = r
            lengths[t, col[c]] = lens[c]
            if typical.get(c) and not any(-short <= lens[c] / x - 1 for x in typical[c]):
                continue  # the track keeps its last whole chain
            last[c] = r
        per_frame[t] = jts
    valid = np.isfinite(lengths)
    for ci in range(len(names)):
        if valid[:, ci].any():
            med = float(np.median(lengths[valid[:, ci], ci]))
            dev = lengths[:, ci] / med - 1.0
            low = short if names[ci] in LIMBS else length_tolerance
            valid[:, ci] &= (dev <= length_tolerance) & (-dev <= low)
    tracked = np.zeros_like(valid)
    if trees is not None:
        if len(trees) != n:
            raise CaptureError(f"{len(trees)} skeleton curves for {n} frames.")
        _track(trees, samples, lengths, valid, tracked, per_frame, frac, names, chain_joints,
               length_tolerance)
    frame_joints = []
    for t in range(n):
        kept = {}
        for c, f in per_frame[t].items():
            if valid[t, col[c]]:
                kept[c] = np.asarray(f, dtype=np.float64)
                joint_lists[col[c]].append(kept[c])
        frame_joints.append(kept)
    centre[~valid[:, col["torso"]] | tracked[:, col["torso"]]] = np.nan
    neck[~valid[:, col["torso"]] | tracked[:, col["torso"]]] = np.nan
    if median > 1 and np.isfinite(neck).any():  # one frame's widest section may be an elbow's
        neck = _running_median(neck, median)
    _interpolate(samples, valid)
    if median > 1:
        for ci in range(len(names)):
            if valid[:, ci].any():
                samples[:, ci] = median_filter(samples[:, ci], size=(median, 1, 1),
                                               mode="nearest")
    joints = tuple(np.concatenate(j) if j else np.zeros(0) for j in joint_lists)
    return AlignedChains(names, frac, samples, valid, lengths, joints, tuple(frame_joints),
                         centre, tracked, neck if np.isfinite(neck).any() else None)


_Tree = tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]
"""A skeleton curve: nodes (M, 3) [m], edges (E, 2) node indices."""


def _track(trees: Sequence[_Tree | None],
           samples: npt.NDArray[np.float64], lengths: npt.NDArray[np.float64],
           valid: npt.NDArray[np.bool_], tracked: npt.NDArray[np.bool_],
           per_frame: list[dict[str, npt.NDArray[np.float64]]], frac: npt.NDArray[np.float64],
           names: Sequence[str],
           chain_joints: Callable[[str, npt.NDArray[np.float64]],
                                  tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]
           | None,
           tolerance: float) -> None:
    """Follow each chain into the frames where it is invalid, forwards then backwards from
    the frames where it is valid, in place (see :func:`align_frames`)."""
    n = len(trees)
    for c, name in enumerate(names):
        if not valid[:, c].any():
            continue
        typical = float(np.median(lengths[valid[:, c], c]))
        for order in (range(n), range(n - 1, -1, -1)):
            prev = None
            for t in order:
                if valid[t, c]:
                    prev = samples[t, c]
                    continue
                poly = None if prev is None or trees[t] is None else \
                    follow(cast(_Tree, trees[t]), prev, frac)  # not None: tested above
                length = float(arc_length(poly)[-1]) if poly is not None else np.nan
                if poly is None or abs(length / typical - 1) > tolerance:
                    prev = None  # the track is lost until the chain is seen again
                    continue
                if chain_joints is not None:
                    poly, found = chain_joints(name, poly)
                else:
                    found = np.zeros(0)
                samples[t, c] = resample_polyline(poly, frac)
                lengths[t, c] = length
                valid[t, c] = tracked[t, c] = True
                per_frame[t][name] = found
                prev = samples[t, c]


def _by_side(found: list[str], order: list[str], res: dict[str, npt.NDArray[np.float64]]
             ) -> list[str]:
    """Arm names that put ``arm1`` on ``leg1``'s side of the body where that is clear.

    Temporal continuity alone loses an arm's identity when the arm vanishes for a while
    (against the body) and comes back nearer the other arm's last track; the arms then
    stay swapped, and every left-right channel with them. The hips are on the leg chains'
    bases, a rigid pelvis width apart; each arm's upper part lies on its own side of the
    spine unless the arms cross.
    """
    need = ("torso", "leg1", "leg2")
    if not found or any(c not in res for c in need):
        return order
    torso = res["torso"]
    up: npt.NDArray[np.float64] = torso[-1] - torso[0]
    up = up / (np.linalg.norm(up) or 1.0)

    def flat(v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return v - float(v @ up) * up

    lateral = flat(res["leg1"][0] - res["leg2"][0])
    if np.linalg.norm(lateral) < MIN_HIP_WIDTH:
        return order
    k = max(1, int(round(SIDE_FRACTION * (len(torso) - 1))))
    if len(found) == 2:
        a = dict(zip(order, found, strict=True))
        d = flat(res[a["arm1"]][k] - res[a["arm2"]][k])
    else:
        d = flat(res[found[0]][k] - torso[-1]) * (1.0 if order[0] == "arm1" else -1.0)
    cos = float(d @ lateral) / (float(np.linalg.norm(d) * np.linalg.norm(lateral)) or 1.0)
    if cos < -SIDE_COS:
        return ["arm2" if n == "arm1" else "arm1" for n in order]
    return order


def _match(found: list[str], pair: tuple[str, str], res: dict[str, npt.NDArray[np.float64]],
           last: dict[str, npt.NDArray[np.float64]]) -> list[str]:
    """Track names for the ``found`` chains of a pair: the pairing nearest to the chains
    last seen under each name."""
    if not found:
        return []

    def cost(name: str, c: str) -> float:
        if name not in last:
            return 0.0
        return float(np.mean(np.linalg.norm(res[c] - last[name], axis=1)))

    if len(found) == 1:
        seen = [name for name in pair if name in last]
        if len(seen) == 1 and cost(seen[0], found[0]) > NEW_TRACK:
            return [next(name for name in pair if name not in last)]
        return [min(pair, key=lambda name: (name not in last, cost(name, found[0])))]
    straight = cost(pair[0], found[0]) + cost(pair[1], found[1])
    swapped = cost(pair[0], found[1]) + cost(pair[1], found[0])
    return list(pair) if straight <= swapped else [pair[1], pair[0]]


def _running_median(x: npt.NDArray[np.float64], size: int) -> npt.NDArray[np.float64]:
    """(T,) running median of ``x`` over ``size`` frames, NaNs left out (NaN stays NaN)."""
    half = size // 2
    out = np.full_like(x, np.nan)
    for t in np.flatnonzero(np.isfinite(x)):
        w = x[max(t - half, 0):t + half + 1]
        out[t] = np.median(w[np.isfinite(w)])
    return out
