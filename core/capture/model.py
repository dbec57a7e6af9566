"""The common kinematic model: joints where the aligned frames agree there is one.

Each frame's model puts joints where its chains bend; a joint that only bends now and then
(an elbow held straight half the time) is missed by some frames and seen by others. In the
aligned coordinates (arc-length fractions along named chains) the joints of all frames are
pooled into a Gaussian kernel density; its peaks above a threshold are the common joints:

.. math::
    \\hat p_c(f) = \\frac{1}{n_c} \\sum_{i} \\mathcal N(f;\\, f_i,\\, h^2) \\,/\\,
    \\mathcal N(0;\\, 0,\\, h^2)

so that a joint found at the same place in every one of the chain's ``n_c`` valid frames
peaks at 1. Left and right limbs are pooled (one density for the arms, one for the legs) so
both sides get the same joints; a pair of alike legs that never shows a knee or an ankle
bend (a subject standing straight) gets it where captures find it (:data:`LIMB_JOINTS`),
since a leg without a knee is no human's. A whole arm gets its elbow and wrist at their
distance from the hand, scaled by the subject's size (:data:`LIMB_REACH`,
:func:`body_size`): an arm held straight shows no bend, and its chain's base, the curve's
fork, moves with it; two such arms get shoulders (:data:`SHOULDER`). A joint seen in at
least ``min_peak`` = 15% of the frames is a joint: an elbow held straight most of the time
bends in few frames (on the synthetic 86_01 punches its peak is 0.22, the wrists' 0.19; at
0.25 both were missed, the arms one bone from the neck to the hand). Chain bases and ends
are joints too: the root where the torso passes nearest the volume's centre (the innermost
NSS shell, median over frames; the paper roots its model at the torso), the neck at the
torso's top where the arms fork, an end site at every chain's end, and a ball joint
``<arm>_base`` for each arm at no offset from the ``neck_base``, so each arm turns on its
own. The neck's base is a torso joint at each frame's widest cross-section below the fork
(:func:`~core.capture.kinematic.neck_base`): the curve's arms fork at the top of the
shoulders, 8-14 cm above the clavicles' roots, and hung from there the arms' bases were the
model's worst joints (80-110 mm on the capture suite). The torso's joints below the base
keep their share of the hips-to-base length, which is rigid where the fork moves with the
arms. A leg's chain starts at its hip (placed on the thigh's axis by
:class:`~core.capture.kinematic.FrameKinematics`, not at the fork of the curve at the
crotch): ``<leg>_hip``, a child of the root, which is the pelvis (the hips a rigid offset
from it; a ball joint at no offset from the root for each leg put two joints at one point,
9 and 13 cm from any body joint of the humanoid).

Reference: C.-W. Chu, O. C. Jenkins and M. J. Mataric, "Markerless kinematic model and
motion capture from volume sequences", CVPR 2003.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from core._validation import Interval, SubsetOf, check_params
from core.capture.align import AlignedChains
from core.capture.errors import CaptureError
from core.capture.kinematic import unit

__all__ = ["CommonModel", "CommonModeller", "body_size", "joint_density"]

_POOLS = {"arm1": ("arm1", "arm2"), "arm2": ("arm1", "arm2"),
          "leg1": ("leg1", "leg2"), "leg2": ("leg1", "leg2")}

NECK_BASE = "neck_base"
"""The torso's joint the arms hang from, at each frame's own fraction
(:attr:`~core.capture.align.AlignedChains.neck_base`)."""

LIMB_JOINTS = {"arm": (0.47, 0.76), "leg": (0.46, 0.91)}
"""Arc-length fractions of the elbow and the wrist along an arm's chain (neck to hand), of
the knee and the ankle along a leg's (hip to toes), where the capture finds them when they
bend: the 86_01 reference at 8 cameras (the same at scale 1.2: 0.48 / 0.74, 0.46 / 0.91).
A limb held straight never shows its joint: a knee of a standing subject, a wrist of an arm
pressed to the body."""

LIMB_REACH = {"arm": (0.47, 0.28)}
"""Distances of the elbow and the wrist from an arm chain's end (the fingertips), as
multiples of :func:`body_size`: the median over the capture suite's trials at 8 cameras
(subjects scaled 0.8-1.2, limbs 0.8-1.3 thick, amputees; the two holding a stick left
out), where the humanoid's elbow lay at 0.435-0.51 and its wrist at 0.27-0.30. Measured
from the end because the curve's fork, the chain's base, moves with the arm (raised, the
elbow lies at 0.50-0.53 of the chain; lowered, at 0.43-0.45), while the hand is where the
chain ends."""

SHOULDER = (0.20, 0.085, 0.22, 0.30)
"""The shoulder ``<arm>_shoulder`` of a pair of arms placed by reach, as multiples of
:func:`body_size`: the point at the third from the neck's base and the fourth from the
elbow (the humanoid's clavicle, 0.198 m, and humerus, 0.277 m, over a body size of 0.91)
nearest the point out to the side of the neck's base by the first and up the torso by
the second (0.183 and 0.077 m: the humanoid's shoulder is rigid in its thorax). One bone
from the neck's base to the elbow cannot follow an arm whose shoulder it leaves out: in
jumping jacks that distance changes by 17 cm, and the skeleton put the elbow, found
within 2 cm, 4.7 cm off."""

REACH_LENGTH = (0.7, 1.1)
"""The typical chain length, as a multiple of :func:`body_size`, of a limb that gets joints
by reach: the suite's whole arms are 0.8-1.0, a forearm's stump about 0.5, an arm holding
a stick 1.15."""


@dataclass(frozen=True, eq=False)
class CommonModel:
    """A kinematic tree whose joints lie at fixed fractions along named chains."""

    names: tuple[str, ...]
    """The J joint names, parents first; ``*_end`` are end sites."""
    parents: tuple[int, ...]
    """Parent of each joint, -1 for the root."""
    chains: tuple[str, ...]
    """The chain each joint lies on."""
    fractions: npt.NDArray[np.float64]
    """(J,) arc-length fraction of each joint along its chain, 0 at the chain's base; NaN:
    at its parent's point (a ball joint of its own)."""
    peaks: npt.NDArray[np.float64]
    """(J,) density peak of each found joint (1: in every frame), NaN for bases and ends."""
    from_end: npt.NDArray[np.float64] | None = None
    """(J,) float64 distance in metres along its chain from the chain's end of a joint
    placed by reach (:data:`LIMB_REACH`), NaN for a joint at its fixed fraction; None: no
    such joint. Its ``fractions`` entry is then the median over frames."""
    spans: tuple[tuple[int, int, int, float], ...] = ()
    """Shoulders, placed in each frame between their parent (the neck's base) and their
    elbow: ``(joint, elbow, the other arm's elbow, body size [m])`` (:data:`SHOULDER`)."""

    def __post_init__(self) -> None:
        f = np.array(self.fractions, dtype=np.float64)
        if f.shape != (len(self.names),) or len(self.parents) != len(self.names):
            raise CaptureError(f"a common model needs one parent and one fraction per joint; "
                               f"got {len(self.names)} names, {len(self.parents)} parents, "
                               f"fractions of shape {f.shape}.")
        object.__setattr__(self, "fractions", f)
        object.__setattr__(self, "peaks", np.array(self.peaks, dtype=np.float64))
        e = np.full(len(self.names), np.nan) if self.from_end is None \
            else np.array(self.from_end, dtype=np.float64)
        if e.shape != (len(self.names),):
            raise CaptureError(f"a common model needs one from_end distance per joint; got "
                               f"shape {e.shape} for {len(self.names)} joints.")
        object.__setattr__(self, "from_end", e)

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def chain_names(self) -> tuple[str, ...]:
        """The chains the model has, in template order."""
        return tuple(dict.fromkeys(self.chains))

    def positions(self, aligned: AlignedChains, snap: float = 0.0) -> npt.NDArray[np.float64]:
        """(T, J, 3) joint positions of every frame, world frame, metres.

        Args:
            aligned: the frames' chains.
            snap: a found joint (finite ``peaks``) moves to the frame's own joint on the
                chain when one lies within this fraction of it (0: fixed fractions).
        """
        n_t = aligned.n_frames
        out = np.empty((n_t, self.n_joints, 3))
        fr = aligned.fractions
        ends = self.from_end
        # The torso is rigid from the hips to the neck's base; above it the fork moves with
        # the arms. Joints below the base keep their share of the hips-to-base length.
        base, stretch = np.nan, np.ones(n_t)
        if NECK_BASE in self.names and aligned.neck_base is not None:
            base = float(self.fractions[self.names.index(NECK_BASE)])  # > 0: a median fraction
            stretch = np.where(np.isfinite(aligned.neck_base), aligned.neck_base / base, 1.0)
        for j, (chain, f) in enumerate(zip(self.chains, self.fractions, strict=True)):
            if np.isnan(f):  # a ball joint at no offset from its parent
                out[:, j] = out[:, self.parents[j]]
                continue
            s = aligned.samples[:, aligned.index(chain)]  # (T, S, 3)
            f_t = f * stretch if chain == "torso" and f <= base else np.full(n_t, f)
            if ends is not None and np.isfinite(ends[j]):
                # Each frame's own length: the fork, the chain's base, moves with the limb.
                # A frame that did not see the chain has it blended from its neighbours,
                # shorter than either: its fraction is theirs, blended alike.
                length = np.linalg.norm(np.diff(s, axis=1), axis=2).sum(axis=1)  # (T,) m
                seen = aligned.valid[:, aligned.index(chain)] & (length > ends[j])
                if seen.any():
                    when = np.arange(n_t)
                    f_t = np.interp(when, when[seen], 1 - ends[j] / length[seen])
                f_t = np.clip(f_t, 0.02, 0.98)
            if snap > 0 and np.isfinite(self.peaks[j]) and aligned.frame_joints:
                for t, found in enumerate(aligned.frame_joints):
                    own = found.get(chain)
                    if own is not None and len(own):
                        near = own[np.argmin(np.abs(own - f_t[t]))]
                        if abs(near - f_t[t]) <= snap:
                            f_t[t] = near
            k = np.clip(np.searchsorted(fr, f_t) - 1, 0, len(fr) - 2)
            w = ((f_t - fr[k]) / (fr[k + 1] - fr[k]))[:, None]
            rows = np.arange(n_t)
            out[:, j] = (1 - w) * s[rows, k] + w * s[rows, k + 1]
        for j, elbow, other, size in self.spans:
            # Out to the side of the neck's base, across the two elbows (both arms' chains
            # start at one fork of the curve, which gives no side), then where the arm's
            # bones reach.
            hang = out[:, self.parents[j]]
            up = unit(hang - out[:, 0])
            across = _level(out[:, elbow] - out[:, other], up)
            if "leg1_hip" in self.names and "leg2_hip" in self.names:
                # The elbows' axis turns with an arm held forward, the hips' with a
                # twisted trunk: between the two.
                hips = _level(out[:, self.names.index("leg1_hip")] -
                              out[:, self.names.index("leg2_hip")], up)
                hips *= np.where(np.sum(hips * across, axis=1, keepdims=True) < 0, -1.0, 1.0)
                across = unit(across + hips)
            rigid = hang + size * (SHOULDER[0] * across + SHOULDER[1] * up)
            out[:, j] = _between(hang, out[:, elbow], SHOULDER[2] * size, SHOULDER[3] * size,
                                 rigid)
        return out


def _level(v: npt.NDArray[np.float64], up: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(T, 3) unit directions of ``v`` without their part along unit ``up`` (both (T, 3))."""
    return unit(v - np.sum(v * up, axis=1, keepdims=True) * up)


def _between(p: npt.NDArray[np.float64], c: npt.NDArray[np.float64], a: float, b: float,
             toward: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(T, 3) points at distance ``a`` from ``p`` and ``b`` from ``c`` nearest ``toward``
    (all (T, 3)); where the spheres do not meet, on the line from ``p`` to ``c`` in the
    proportion ``a : b``."""
    pc = c - p
    d = np.linalg.norm(pc, axis=1, keepdims=True)  # (T, 1)
    u = pc / np.maximum(d, 1e-12)
    x = (d * d + a * a - b * b) / (2 * np.maximum(d, 1e-12))  # along u from p
    r2 = a * a - x * x
    off = toward - p
    v = _level(off, u)
    meet = (r2 > 0) & (d > 1e-9)
    on_line = p + u * d * (a / (a + b))
    out: npt.NDArray[np.float64] = np.where(meet, p + x * u + np.sqrt(np.maximum(r2, 0)) * v,
                                            on_line)
    return out


def body_size(aligned: AlignedChains) -> float:
    """A length in metres that scales with the subject, whatever the posture; NaN if unknown.

    The median of three readings of it: the longer arm's chain and the longer leg's (90th
    percentile over the frames that found them: a limb is cut short, never grown, by a
    fold or a touch), and the torso and head together (median). Any one of them fails
    somewhere (legs merge in sitting, thick legs end early, the head sinks between raised
    arms); the median of three, over the subject's scale, stayed within 0.84-1.03 m on the
    capture suite's 28 trials at 8 cameras.
    """
    lengths = np.where(aligned.valid, aligned.lengths, np.nan)  # (T, C) m

    def longest(pair: tuple[str, str]) -> float:
        cols = [aligned.index(c) for c in pair if c in aligned.names]
        x = lengths[:, cols].ravel() if cols else np.array([])
        x = x[np.isfinite(x)]
        return float(np.percentile(x, 90)) if len(x) else np.nan

    readings = [longest(("arm1", "arm2")), longest(("leg1", "leg2"))]
    if "torso" in aligned.names and "head" in aligned.names:
        th = lengths[:, aligned.index("torso")] + lengths[:, aligned.index("head")]
        readings.append(float(np.median(th[np.isfinite(th)])) if np.isfinite(th).any()
                        else np.nan)
    r = np.array([x for x in readings if np.isfinite(x)])
    return float(np.median(r)) if len(r) >= 2 else np.nan


def joint_density(fractions: npt.ArrayLike, n_frames: int, bandwidth: float,
                  grid: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(G,) normalised kernel density of joint ``fractions`` over ``grid`` (see module)."""
    f = np.asarray(fractions, dtype=np.float64)
    g = np.asarray(grid, dtype=np.float64)
    if not len(f) or n_frames <= 0:
        return np.zeros(len(g))
    k = np.exp(-0.5 * ((g[:, None] - f[None, :]) / bandwidth) ** 2)
    out: npt.NDArray[np.float64] = k.sum(axis=1) / n_frames
    return out


class CommonModeller:
    """The common kinematic model of aligned frames (kernel density of their joints).

    Args:
        bandwidth: kernel width, as a fraction of a chain's length.
        min_peak: density peaks below this (share of frames showing the joint) are noise.
        margin: peaks nearer than this fraction to a chain's base or end are that base
            or end (already joints).
        min_valid: chains valid in fewer than this fraction of frames are left out.
        min_gap: peaks nearer each other than this fraction of the chain are one joint
            (the higher peak): a limb's joints are a quarter of it or more apart, and a
            bone of a few centimetres has an angle no capture can measure.
        pool_tolerance: left and right limbs pool their joints when their median lengths
            differ by at most this fraction (a leg missing below the knee, at half the
            other's length, keeps its own).
        complete_limbs: the kinds of limb (``"arm"``, ``"leg"``) whose pair, when alike
            (pooled) and showing fewer than two joints, gets the missing ones at their
            :data:`LIMB_JOINTS` fractions (a found joint takes the nearer of the two, and
            the other keeps its proportion to it); a
            limb of its own (an amputee's) keeps what it shows. Legs only by default: on
            the capture suite (8 cameras) the knees of straight legs take lying on the side
            from 73.7 to 56.7 mm MPJPE and jumping jacks from 52.4 to 42.1, and cost
            sitting on the floor 1.9 mm; the arms' wrists (at fixed fractions) cost the
            toe touch 8 mm and crossed arms 10.
        min_whole: limbs are completed only when at least this share of the frames found
            every chain of the model: with 4 cameras, whose hulls grow ghost limbs in most
            frames, knees on them cost lying on the side 80 mm and the spin 44.
        reach_limbs: the kinds of limb (``"arm"``) whose elbow and wrist are put at their
            :data:`LIMB_REACH` distances from the chain's end, scaled by :func:`body_size`,
            in place of any density peak within ``min_gap`` of them: only when most frames
            found the whole body (``min_whole``) and the chain's typical length is a whole
            limb's (:data:`REACH_LENGTH` times the body size; a forearm's stump, or an arm
            lengthened by a held stick, keeps what it shows). A bend a capture finds on an
            arm held straight is rare (an elbow's peak is 0.22 on the 86_01 punches) and
            often spurious (0.33-0.37 of straight arms). When both arms are placed so, each
            elbow hangs from a shoulder (:data:`SHOULDER`).
        neck_base: the arms hang from a joint ``neck_base`` on the torso, at each frame's
            neck base (:func:`~core.capture.kinematic.neck_base`), not from the neck at the
            torso's top where the curve's arms fork; only when at least ``min_whole`` of
            the frames found every chain (False: never). On the capture suite's 8-camera
            trials this takes 86_01 from 43.6 to 34.2 mm and kneeling on one knee from
            52.8 to 34.2; without the ``min_whole`` condition, 4-camera hulls (whose ghosts
            widen the sections) lost up to 50 mm and the toe touch, mostly fitted, 16.
    """

    _constraints = {
        "bandwidth": [Interval("real", 0, 0.5, open_low=True)],
        "min_peak": [Interval("real", 0, None, open_low=True)],
        "margin": [Interval("real", 0, 0.5)],
        "min_valid": [Interval("real", 0, 1)],
        "min_gap": [Interval("real", 0, 1)],
        "pool_tolerance": [Interval("real", 0, None)],
        "complete_limbs": [SubsetOf(tuple(LIMB_JOINTS))],
        "min_whole": [Interval("real", 0, 1)],
        "reach_limbs": [SubsetOf(tuple(LIMB_REACH))],
        "neck_base": [bool],
    }

    def __init__(self, *, bandwidth: float = 0.03, min_peak: float = 0.15,
                 margin: float = 0.08, min_valid: float = 0.05, min_gap: float = 0.15,
                 pool_tolerance: float = 0.25,
                 complete_limbs: tuple[str, ...] = ("leg",), min_whole: float = 0.5,
                 reach_limbs: tuple[str, ...] = ("arm",),
                 neck_base: bool = True) -> None:
        self.neck_base = neck_base
        self.reach_limbs = reach_limbs
        self.min_whole = min_whole
        self.pool_tolerance = pool_tolerance
        self.complete_limbs = complete_limbs
        self.bandwidth = bandwidth
        self.min_peak = min_peak
        self.margin = margin
        self.min_valid = min_valid
        self.min_gap = min_gap

    def fit(self, aligned: AlignedChains) -> CommonModel:
        """The common model: torso (root, spine joints, neck), then head, arms and legs."""
        check_params(self)
        share = aligned.valid.mean(axis=0)
        have = {c for c, s in zip(aligned.names, share, strict=True) if s >= self.min_valid}
        if "torso" not in have:
            raise CaptureError(f"the torso was found in {share[aligned.index('torso')]:.0%} "
                               "of the frames; a model needs it in at least "
                               f"{self.min_valid:.0%} (are the arms or the head carved "
                               "away? try a finer resolution or more cameras).")
        missing = [c for c in aligned.names if c not in have]
        if missing:
            warnings.warn(f"chains {missing} were found in too few frames and are left out "
                          "of the model.", stacklevel=2)
        grid = np.linspace(0.0, 1.0, 401)
        names: list[str] = []
        parents: list[int] = []
        chains: list[str] = []
        fracs: list[float] = []
        peaks: list[float] = []
        ends: list[float] = []

        def add(name: str, parent: int, chain: str, f: float, peak: float,
                end: float = np.nan) -> int:
            names.append(name)
            parents.append(parent)
            chains.append(chain)
            fracs.append(f)
            peaks.append(peak)
            ends.append(end)
            return len(names) - 1

        # Joints from a prior are hung on chains the frames found: only when most frames
        # found the whole body (a hull of few cameras grows ghost limbs, and a knee on a
        # ghost is one more joint off).
        modelled = [aligned.index(c) for c in aligned.names if c in have]
        whole = float(aligned.valid[:, modelled].all(axis=1).mean()) >= self.min_whole
        typical = {c: float(np.nanmedian(aligned.lengths[aligned.valid[:, aligned.index(c)],
                                                         aligned.index(c)]))
                   for c in have}

        size = body_size(aligned)

        def inner(chain: str) -> list[tuple[float, float, float]]:
            # Left and right pool their joints only when they are alike: a leg that ends at
            # the knee (an amputee) has its own joints, not its other leg's at its fractions.
            pool = [c for c in _POOLS.get(chain, (chain,)) if c in have
                    and abs(typical[c] / typical[chain] - 1) <= self.pool_tolerance]
            f = np.concatenate([aligned.joints[aligned.index(c)] for c in pool])
            n = int(sum(aligned.valid[:, aligned.index(c)].sum() for c in pool))
            d = joint_density(f, n, self.bandwidth, grid)
            top: npt.NDArray[np.intp] | list[np.intp] = \
                np.flatnonzero((d[1:-1] >= d[:-2]) & (d[1:-1] > d[2:])) + 1
            top = [i for i in top if d[i] >= self.min_peak
                   and self.margin < grid[i] < 1 - self.margin]
            # Peaks nearer than 3 kernel widths, or than min_gap, are one joint: the higher.
            gap = max(3 * self.bandwidth, self.min_gap)
            kept: list[np.intp] = []
            for i in sorted(top, key=lambda i: -d[i]):
                if all(abs(grid[i] - grid[k]) >= gap for k in kept):
                    kept.append(i)
            found = [(float(grid[i]), float(d[i])) for i in sorted(kept)]
            kind = chain.rstrip("12")
            reach = LIMB_REACH.get(kind) if kind in self.reach_limbs and whole else None
            if reach is not None and np.isfinite(size) and \
                    REACH_LENGTH[0] <= typical[chain] / size <= REACH_LENGTH[1]:
                placed = [(1 - r * size / typical[chain], r * size) for r in reach]
                placed = [(min(max(f, self.margin), 1 - self.margin), e) for f, e in placed]
                # A joint by reach takes the density where it lies, so a frame that bends
                # near it snaps there (CommonModel.positions); other peaks stay if apart.
                out = [(f, float(np.interp(f, grid, d)), e) for f, e in placed]
                out += [(f, p, np.nan) for f, p in found
                        if all(abs(f - q) >= gap for q, _ in placed)]
                return sorted(out)
            prior = LIMB_JOINTS.get(kind) if kind in self.complete_limbs and whole else None
            if prior is None or len(pool) < 2 or len(found) >= 2:
                return [(f, p, np.nan) for f, p in found]
            # A found joint is the prior's nearer one, and the missing one keeps the prior's
            # proportion to it (a chain whose hip sits lower, as in sitting, has its ankle
            # and knee nearer its base alike); none found: both from the prior. No density
            # peak: NaN.
            if found:
                f0 = found[0][0]
                k0 = int(np.argmin([abs(f0 - q) for q in prior]))
                scale = f0 / prior[k0]
                found += [(min(q * scale, 1 - self.margin), float("nan"))
                          for k, q in enumerate(prior) if k != k0]
            else:
                found = [(q, float("nan")) for q in prior]
            return [(f, p, np.nan) for f, p in sorted(found)]

        joints_of = {c: inner(c) for c in have}
        reached = {c for c in ("arm1", "arm2") if c in have and joints_of[c]
                   and np.isfinite(joints_of[c][0][2])}
        shoulders: dict[str, int] = {}
        elbows: dict[str, int] = {}

        def chain_joints(chain: str, parent: int, prefix: str) -> None:
            if len(reached) == 2 and chain in reached:
                parent = shoulders[chain] = add(f"{prefix}shoulder", parent, chain, np.nan,
                                                np.nan)
            for k, (f, p, e) in enumerate(joints_of[chain], start=1):
                parent = add(f"{prefix}{k}", parent, chain, f, p, e)
                if k == 1:
                    elbows[chain] = parent
            add(f"{prefix}end", parent, chain, 1.0, np.nan)

        centre = aligned.centre
        c = float(np.nanmedian(centre)) if centre is not None and np.isfinite(centre).any() \
            else 0.0
        root = add("root", -1, "torso", c, np.nan)
        parent = root
        # Only from a good reading, as the limbs' priors: a hull of few cameras, whose
        # ghosts widen its sections, or a session mostly fitted (a body folded to the
        # floor) keeps the arms at the fork.
        nb = aligned.neck_base if self.neck_base and whole else None
        top = float(np.nanmedian(nb)) if nb is not None and np.isfinite(nb).any() else 1.0
        for k, (f, p) in enumerate((f, p) for f, p, _ in joints_of["torso"]
                                   if c + self.margin < f < top - self.margin):
            parent = add(f"spine{k + 1}", parent, "torso", f, p)
        if top < 1:
            parent = add(NECK_BASE, parent, "torso", top, np.nan)
        neck = add("neck", parent, "torso", 1.0, np.nan)
        hang = parent if top < 1 else neck
        for chain in ("head", "arm1", "arm2", "leg1", "leg2"):
            if chain not in have:
                continue
            if chain == "head":
                base = neck
            elif chain.startswith("arm"):  # a ball joint at the neck's base: each arm turns alone
                base = add(f"{chain}_base", hang, chain, np.nan if top < 1 else 0.0, np.nan)
            else:  # a leg's chain starts at its hip, a rigid pelvis offset from the root
                base = add(f"{chain}_hip", root, chain, 0.0, np.nan)
            chain_joints(chain, base, f"{chain}_")
        spans = tuple((shoulders[c], elbows[c], elbows[o], size)
                      for c, o in (("arm1", "arm2"), ("arm2", "arm1")) if c in shoulders)
        return CommonModel(tuple(names), tuple(parents), tuple(chains), np.array(fracs),
                           np.array(peaks), np.array(ends), spans)
