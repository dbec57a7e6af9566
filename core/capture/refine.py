"""The common model fitted to the volumes of the frames whose reading failed, tracked.

The per-frame readings of the skeleton curve (:mod:`~core.capture.kinematic`) fail where a
posture hides its limbs: arms against the torso, a body folded to the floor, a subject
lying down. Their chains would then be interpolated from frames far away. Once the common
model is known (its tree and bone lengths), such a *hard* frame is instead *fitted*: the
bones are capsules whose axes are moved until the capsules' surfaces explain the volume's
surface voxels and their axes lie inside the volume, the bones keep their lengths and the
joints move at a plausible speed from the previous frame's (temporal coherence). Nothing
in the fit assumes a human: it fits whatever tree the common model found. Frames read
well keep their reading: on straight limbs the fit cannot tell where along the limb a
joint lies, the reading's density of joints can (fitting every frame took the 86_01
reference from 42.5 to 53.3 mm MPJPE; fitting only the hard ones gives 40.7).

A hard frame is solved twice, from its own reading (the chains' positions, interpolated
where the frame had none) and from the previous frame's fit, and keeps the solution of the
lower energy (both minimise the same energy, the temporal term included): a good reading
re-anchors the tracking, a failed one is outvoted by the track. A pull towards the
reading was tried and left out: at weights 0.005 and 0.02 it helped lying on the back by
1 mm and crossed arms by 2-4 mm but cost arms at the sides 24-32 mm.

The energy of joint positions ``X`` (J, 3), minimised by Levenberg-Marquardt with the
surface voxels re-assigned to their nearest capsule at each step (as in ICP):

.. math::
    E = \\overline{\\rho(d_v - R_{b(v)})^2}
        + \\alpha\\, \\overline{\\mathrm{out}(s)^2}
        + \\beta\\, \\overline{(|X_c - X_p| - L_b)^2}
        + \\gamma\\, \\overline{|X_j - X_j^{t-1}|^2}

with :math:`d_v` the distance of surface voxel ``v`` to the axis of its capsule ``b(v)``
of radius :math:`R_b`, :math:`\\rho` Huber's weight, ``out(s)`` the distance from the
volume of points ``s`` along each axis (0 inside), :math:`L_b` the bone's length. The radii
are measured once per session from the initial positions (for a solid cylinder of radius R
the median distance of its surface to the axis is R).

Reference: the articulated-ICP family of volumetric body fitting, e.g. G. K. M. Cheung,
S. Baker and T. Kanade, "Shape-from-silhouette of articulated objects and its use for
human body kinematics estimation and motion capture", CVPR 2003.
"""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from scipy.ndimage import binary_erosion
from scipy.spatial import cKDTree
from threadpoolctl import threadpool_limits

from core._validation import Interval, check_params
from core.capture.carve import Volume
from core.capture.errors import CaptureError
from core.capture.reapply import MIN_BONE  # a joint this near its parent moves with it
from core.parallel import Executor, run_all

__all__ = ["Cloud", "Refinement", "VolumeRefiner", "cloud_of"]

RATE = 30.0
"""Frame rate [Hz] at which ``temporal`` weighs a frame's displacement as given."""
RADIUS_FRAMES = 12
"""Frames the bones' radii are measured on."""
_SAMPLES = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
"""Where along each bone its axis is required to lie inside the volume."""


@dataclass(frozen=True, eq=False)
class Cloud:
    """What the refinement needs of one frame's volume (a few tens of kB)."""

    surface: npt.NDArray[np.float32]
    """(N, 3) centres of surface voxels (occupied, an empty face neighbour), world frame,
    metres; a seeded subsample of at most ``max_points``."""
    occupied: npt.NDArray[np.uint8]
    """The occupancy of the volume's bounding box, ``np.packbits`` of the (X, Y, Z) bools."""
    shape: tuple[int, int, int]
    """(X, Y, Z) voxels of the bounding box."""
    origin: npt.NDArray[np.float64]
    """(3,) centre of the box's voxel (0, 0, 0), world frame, metres."""
    voxel_size: float
    """Edge of a voxel in [m]."""


def cloud_of(volume: Volume, max_points: int = 1000, seed: int = 0) -> Cloud:
    """The :class:`Cloud` of a carved volume (its points on a grid of its voxel size)."""
    size = float(volume.voxel_size)
    lo_m = volume.points.min(axis=0)
    ijk = np.rint((volume.points - lo_m) / size).astype(np.int64)
    shape = cast(tuple[int, int, int], tuple(int(x) for x in ijk.max(axis=0) + 1))
    occ = np.zeros(shape, dtype=bool)
    occ[tuple(ijk.T)] = True
    # Pad so voxels on the box's faces count as surface.
    shell = occ & ~binary_erosion(np.pad(occ, 1), border_value=0)[1:-1, 1:-1, 1:-1]
    surf = np.argwhere(shell)
    if len(surf) > max_points:
        pick = np.random.default_rng(seed).choice(len(surf), max_points, replace=False)
        surf = surf[np.sort(pick)]
    return Cloud((lo_m + surf * size).astype(np.float32), np.packbits(occ.ravel()), shape,
                 lo_m.astype(np.float64), size)


@dataclass(frozen=True, eq=False)
class Refinement:
    """The refined joint positions of a session's frames."""

    positions: npt.NDArray[np.float64]
    """(T, J, 3) joint positions, world frame, metres."""
    source: npt.NDArray[np.int8]
    """(T,) which start won: 0 the frame's own reading, 1 the previous frame's fit, -1 none
    (no volume: the initial positions are kept)."""
    energy: npt.NDArray[np.float64]
    """(T,) final energy per frame [m^2] (NaN without a volume)."""
    radii: npt.NDArray[np.float64]
    """(B,) capsule radius of each bone [m], in the order of ``bones``."""
    bones: tuple[tuple[int, int], ...]
    """(parent joint, child joint) of each bone."""


class VolumeRefiner:
    """Fits a common model's tree to the volumes of hard frames (see the module).

    Args:
        iterations: Levenberg-Marquardt steps per start and frame.
        inside: weight of the axes-inside-the-volume term.
        length: weight of the bone-length term.
        temporal: weight of the previous frame's positions at 30 fps (:data:`RATE`; at
            other rates times (fps / 30)^2, so that the term weighs the joints' speed).
        huber: Huber's threshold [m] on a surface voxel's distance to its capsule (ghost
            voxels of the hull and held objects are explained by no bone).
    """

    _constraints = {
        "iterations": [Interval("int", 1, None)],
        "inside": [Interval("real", 0, None)],
        "length": [Interval("real", 0, None)],
        "temporal": [Interval("real", 0, None)],
        "huber": [Interval("real", 0, None, open_low=True)],
    }

    def __init__(self, *, iterations: int = 6, inside: float = 1.0, length: float = 1.0,
                 temporal: float = 0.05, huber: float = 0.02) -> None:
        self.iterations = iterations
        self.inside = inside
        self.length = length
        self.temporal = temporal
        self.huber = huber

    def refine(self, parents: tuple[int, ...], positions: npt.ArrayLike,
               clouds: list[Cloud | None], hard: npt.ArrayLike, fps: float = 30.0,
               jobs: int = 1, executor: Executor | None = None) -> Refinement:
        """Refine the hard frames of (T, J, 3) initial ``positions`` [m] of a tree given by
        ``parents`` (-1 for the root) against the frames' ``clouds`` (None: no volume).

        ``hard`` (T,) bool: the frames to fit (their reading failed somewhere); the others
        keep their positions and anchor the track. ``fps``: frame rate [Hz] (the
        temporal term weighs speed). ``jobs``: processes (fork) that share the runs of
        hard frames; ``executor``: runs them instead (a cluster's, :mod:`core.parallel`),
        each run shipped with the clouds it reads, for the same result bit for bit.
        """
        check_params(self)
        x0 = np.asarray(positions, dtype=np.float64)
        n_t, n_j = x0.shape[:2]
        todo = np.asarray(hard, dtype=bool)
        if jobs < 1:
            raise CaptureError(f"jobs must be at least 1; got {jobs}.")
        if not fps > 0:
            raise CaptureError(f"the frame rate must be positive; got {fps!r}.")
        if len(clouds) != n_t or len(parents) != n_j or todo.shape != (n_t,):
            raise CaptureError(f"refinement needs one cloud and one hard flag per frame and "
                               f"one parent per joint; got {len(clouds)} clouds and "
                               f"{todo.shape} flags for {n_t} frames, {len(parents)} parents "
                               f"for {n_j} joints.")
        # Bone lengths and radii from the frames read well (the hard ones' positions are
        # interpolated, or wrong).
        good = x0[~todo] if not todo.all() else x0
        length = np.array([np.median(np.linalg.norm(good[:, j] - good[:, p], axis=1))
                           if p >= 0 else 0.0 for j, p in enumerate(parents)])
        # Joints at their parent move with it: one variable for both.
        node = np.empty(n_j, dtype=np.int64)
        n_nodes = 0
        for j, p in enumerate(parents):
            if p >= 0 and length[j] < MIN_BONE:
                node[j] = node[p]
            else:
                node[j], n_nodes = n_nodes, n_nodes + 1
        bones = tuple((p, j) for j, p in enumerate(parents) if p >= 0 and length[j] >= MIN_BONE)
        if not bones:
            raise CaptureError("the common model has no bone to refine.")
        ends = np.array([(node[p], node[j]) for p, j in bones])  # (B, 2) node indices
        lengths = np.array([length[j] for _, j in bones])
        first = [int(np.flatnonzero(node == k)[0]) for k in range(n_nodes)]
        y0 = x0[:, first]  # (T, K, 3)
        read = clouds if todo.all() else \
            [c if not h else None for c, h in zip(clouds, todo, strict=True)]
        with threadpool_limits(1):  # BLAS threads only slow the small solves down
            radii = self._radii(y0, ends, lengths, read)
        out = x0.copy()
        source = np.full(n_t, -1, dtype=np.int8)
        energy = np.full(n_t, np.nan)
        # Runs of hard frames are independent: each starts from the frame before it.
        edges = np.flatnonzero(np.diff(np.concatenate([[0], todo.astype(np.int8), [0]])))
        runs = list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
        _WORK.update(refiner=self, rate=fps / RATE, clouds=clouds, y0=y0, ends=ends,
                     lengths=lengths, radii=radii)
        try:
            if executor is not None and len(runs) > 1:
                # Each run reads the clouds of its frames and of the frame before it.
                done = run_all(executor, _run, [
                    (r, {**_WORK, "clouds": {t: clouds[t] for t in range(max(r[0] - 1, 0),
                                                                         r[1])}})
                    for r in runs])
            elif jobs == 1 or len(runs) == 1:
                done = [_run(r) for r in runs]
            else:
                with ProcessPoolExecutor(min(jobs, len(runs)),
                                         mp_context=mp.get_context("fork")) as pool:
                    done = list(pool.map(_run, runs))
        finally:
            _WORK.clear()
        for (a, b), (y, k, e) in zip(runs, done, strict=True):
            out[a:b] = y[:, node]
            source[a:b] = k
            energy[a:b] = e
        return Refinement(out, source, energy, radii, bones)

    def _radii(self, y: npt.NDArray[np.float64], ends: npt.NDArray[np.int64],
               lengths: npt.NDArray[np.float64], clouds: list[Cloud | None]
               ) -> npt.NDArray[np.float64]:
        """(B,) radius of each bone [m]: fitted with the joints on up to
        :data:`RADIUS_FRAMES` frames spread over the session, the median over them. (The
        distance of the surface to a reading's axis would do only for a reading on the
        axis: one a few centimetres off widens every capsule.)"""
        have = [t for t, c in enumerate(clouds) if c is not None and len(c.surface)]
        size = next((c.voxel_size for c in clouds if c is not None), 0.02)
        if not have:
            return np.full(len(ends), 2 * size)
        pick = [have[int(i)] for i in np.unique(np.linspace(0, len(have) - 1, min(
            RADIUS_FRAMES, len(have))).round())]
        found = []
        for t in pick:
            cloud = clouds[t]
            assert cloud is not None  # internal: picked from have
            frame = _Frame(cloud)
            d, _ = _segments(frame.surface, y[t][ends[:, 0]], y[t][ends[:, 1]])
            near = np.argmin(d, axis=1)
            start = np.array([np.median(d[near == b, b]) if np.sum(near == b) > 10
                              else 2 * size for b in range(len(ends))])
            found.append(self._solve(y[t], None, frame, ends, lengths,
                                     np.clip(start, size, 0.25), fit_radii=True)[2])
        return np.clip(np.median(found, axis=0), size, 0.25)

    def _solve(self, start: npt.NDArray[np.float64], prev: npt.NDArray[np.float64] | None,
               frame: _Frame, ends: npt.NDArray[np.int64], lengths: npt.NDArray[np.float64],
               radii: npt.NDArray[np.float64], fit_radii: bool = False, rate: float = 1.0
               ) -> tuple[npt.NDArray[np.float64], float, npt.NDArray[np.float64]]:
        """Node positions (K, 3) minimising the energy from ``start``, the energy, and the
        radii (fitted too when ``fit_radii``)."""
        y, rad = start.copy(), radii.copy()
        lam = 1e-3
        r, jac = self._residuals(y, prev, frame, ends, lengths, rad, fit_radii, rate)
        cost = float(r @ r)
        for _ in range(self.iterations):
            g = jac.T @ r
            h = jac.T @ jac
            step = np.linalg.solve(h + lam * (np.diag(np.diag(h)) + 1e-9 * np.eye(len(h))), -g)
            y_new = y + step[:y.size].reshape(y.shape)
            rad_new = np.maximum(rad + step[y.size:], 0.0) if fit_radii else rad
            r_new, jac_new = self._residuals(y_new, prev, frame, ends, lengths, rad_new,
                                             fit_radii, rate)
            c_new = float(r_new @ r_new)
            if c_new < cost:
                done = cost - c_new < 1e-4 * cost
                y, rad, r, jac, cost = y_new, rad_new, r_new, jac_new, c_new
                lam = max(lam / 3, 1e-7)
                if done:
                    break
            else:
                lam *= 4
                if lam > 1e6:
                    break
        return y, cost, rad

    def _residuals(self, y: npt.NDArray[np.float64], prev: npt.NDArray[np.float64] | None,
                   frame: _Frame, ends: npt.NDArray[np.int64],
                   lengths: npt.NDArray[np.float64], radii: npt.NDArray[np.float64],
                   fit_radii: bool = False, rate: float = 1.0
                   ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Residuals (R,) and their Jacobian (R, 3K) at node positions ``y`` (K, 3); with
        ``fit_radii``, (R, 3K + B): the radii are variables too."""
        n_k = len(y)
        a, b = y[ends[:, 0]], y[ends[:, 1]]
        pts = frame.surface
        n_p = len(pts)
        d, u = _segments(pts, a, b)  # (N, B) distances and parameters
        bone = np.argmin(d - radii, axis=1)
        rows = np.arange(n_p)
        e = d[rows, bone] - radii[bone]
        t = u[rows, bone][:, None]
        w = np.where(np.abs(e) <= self.huber, 1.0,
                     np.sqrt(self.huber / np.maximum(np.abs(e), 1e-12))) / np.sqrt(n_p)
        n = pts - (a[bone] + t * (b - a)[bone])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        # Each row touches the two (distinct) nodes of one bone: plain assignment suffices.
        jd = np.zeros((n_p, n_k, 3))
        jd[rows, ends[bone, 0]] = -w[:, None] * (1 - t) * n
        jd[rows, ends[bone, 1]] = -w[:, None] * t * n
        blocks_r = [w * e]
        blocks_j = [jd.reshape(n_p, -1)]
        # Axes inside the volume: the distance of each axis sample outside to the surface.
        s = (a[:, None] + _SAMPLES[None, :, None] * (b - a)[:, None]).reshape(-1, 3)
        out = ~frame.inside(s)
        dist, idx = frame.tree.query(s)
        gap = np.where(out, np.maximum(dist - 0.5 * frame.voxel_size, 0.0), 0.0)
        g = (s - pts[idx]) / np.maximum(dist, 1e-12)[:, None] * out[:, None]
        k_in = np.sqrt(self.inside / len(s))
        bi = np.repeat(np.arange(len(ends)), len(_SAMPLES))
        ui = np.tile(_SAMPLES, len(ends))[:, None]
        ri = np.arange(len(s))
        ji = np.zeros((len(s), n_k, 3))
        ji[ri, ends[bi, 0]] = k_in * (1 - ui) * g
        ji[ri, ends[bi, 1]] = k_in * ui * g
        blocks_r.append(k_in * gap)
        blocks_j.append(ji.reshape(len(s), -1))
        # Bone lengths.
        v = b - a
        ln = np.linalg.norm(v, axis=1)
        dv = v / np.maximum(ln, 1e-12)[:, None]
        k_l = np.sqrt(self.length / len(ends))
        rb = np.arange(len(ends))
        jl = np.zeros((len(ends), n_k, 3))
        jl[rb, ends[:, 1]] = k_l * dv
        jl[rb, ends[:, 0]] = -k_l * dv
        blocks_r.append(k_l * (ln - lengths))
        blocks_j.append(jl.reshape(len(ends), -1))
        if prev is not None and self.temporal > 0:
            k_t = np.sqrt(self.temporal / n_k) * rate
            blocks_r.append(k_t * (y - prev).ravel())
            blocks_j.append(k_t * np.eye(3 * n_k))
        jac = np.concatenate(blocks_j)
        if fit_radii:
            jr = np.zeros((len(jac), len(ends)))
            jr[rows, bone] = -w
            jac = np.concatenate([jac, jr], axis=1)
        return np.concatenate(blocks_r), jac


_WORK: dict[str, Any] = {}
"""What forked workers inherit: the refiner, the clouds and the model's arrays."""


def _run(run: tuple[int, int], work: dict[str, Any] | None = None
         ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int8], npt.NDArray[np.float64]]:
    """Fit the hard frames ``run`` = (first, end) in order, each solved from its reading
    and from the previous frame's fit; returns their (n, K, 3) node positions, the start
    that won (0, 1, or -1 where a frame has no volume) and the energy. ``work``: what
    ``_WORK`` holds, given to a task that did not fork from this process."""
    w = _WORK if work is None else work
    me: VolumeRefiner = w["refiner"]
    a, b = run
    y0 = w["y0"]
    ys, src, en = y0[a:b].copy(), np.full(b - a, -1, dtype=np.int8), np.full(b - a, np.nan)
    prev = y0[a - 1] if a > 0 and w["clouds"][a - 1] is not None else None
    with threadpool_limits(1):  # BLAS threads only slow the small solves down
        for i, t in enumerate(range(a, b)):
            cloud = w["clouds"][t]
            if cloud is None or not len(cloud.surface):
                prev = None
                continue
            frame = _Frame(cloud)
            best = None
            for k, start in enumerate([y0[t]] + ([prev] if prev is not None else [])):
                y, e, _ = me._solve(start, prev, frame, w["ends"], w["lengths"], w["radii"],
                                    rate=w["rate"])
                if best is None or e < best[1]:
                    best = (y, e, k)
            assert best is not None  # internal: one start at least
            ys[i], en[i], src[i] = best
            prev = best[0]
    return ys, src, en


class _Frame:
    """A cloud made ready for the solver: float64 surface, its KD-tree, occupancy bits."""

    def __init__(self, cloud: Cloud) -> None:
        self.surface = cloud.surface.astype(np.float64)
        self.tree = cKDTree(self.surface)
        self.voxel_size = cloud.voxel_size
        self._origin = cloud.origin
        self._shape = np.array(cloud.shape)
        self._bits = np.unpackbits(cloud.occupied, count=int(np.prod(cloud.shape))).astype(bool)

    def inside(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """(M,) whether each of (M, 3) points [m] lies in an occupied voxel."""
        ijk = np.rint((points - self._origin) / self.voxel_size).astype(np.int64)
        ok = np.all((ijk >= 0) & (ijk < self._shape), axis=1)
        flat = np.ravel_multi_index(tuple(np.clip(ijk, 0, self._shape - 1).T),
                                    tuple(self._shape))
        out: npt.NDArray[np.bool_] = ok & self._bits[flat]
        return out


def _segments(p: npt.NDArray[np.float64], a: npt.NDArray[np.float64],
              b: npt.NDArray[np.float64]
              ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Distances (N, B) of points (N, 3) to segments a-b (B, 3) and the segments'
    parameters (N, B) of the closest points (by dot products, without the (N, B, 3)
    differences)."""
    v = b - a  # (B, 3)
    vv = np.maximum(np.einsum("bi,bi->b", v, v), 1e-12)
    pv = p @ v.T - np.einsum("bi,bi->b", a, v)  # (p - a) . v
    t = np.clip(pv / vv, 0.0, 1.0)
    pa2 = np.einsum("ni,ni->n", p, p)[:, None] - 2 * p @ a.T + np.einsum("bi,bi->b", a, a)
    d2 = pa2 - 2 * t * pv + t * t * vv
    return np.sqrt(np.maximum(d2, 0.0)), t
