"""Model-free capture of a session: silhouettes to a skeleton and its motion.

The stages, after Chu, Jenkins and Mataric (CVPR 2003):

1. per frame, in a process pool: masks, voxel carving (:class:`~core.capture.carve.Carver`),
   the skeleton curve (:class:`~core.capture.nss.NonlinearSphericalShells`) and the frame's
   kinematic model (:class:`~core.capture.kinematic.FrameKinematics`);
2. alignment of the frames' chains (:func:`~core.capture.align.align_frames`);
3. the common kinematic model (:class:`~core.capture.model.CommonModeller`);
4. the hard frames' poses fitted to their volumes (:class:`~core.capture.refine.VolumeRefiner`);
5. reapplication to every frame as joint angles (:func:`~core.capture.reapply.reapply`).

A frame without a volume, seen whole by too few cameras, with much of its volume on the
capture volume's edge, or with a chain missing, cut by that edge or of implausible length,
is listed in ``CaptureResult.bad_frames`` with the reason in ``status``. The chains it
lacks are first interpolated from the frames around it (held before the first and after
the last); then, when it has a volume, the whole common model is fitted to that volume,
tracked from the frame before (``CaptureResult.fitted``; status "fitted to the volume").

Where the paper's steps are fragile on carved hulls, engineering variants serve the same
purpose (each module's docstring says what and why): a torso + five chains template found
from the curve's leaves; joints where a chain's nodes leave their chord (Douglas-Peucker) for
the skewness test; alignment by matching chains across frames (temporal continuity) with
arc-length fractions as the common coordinate, instead of one Isomap over all frames; one
kernel density per limb pair over those fractions for the common joints.

Example (``session`` from :func:`~core.capture.session.open_session`)::

    result = capture(session, jobs=2)
    save_motion(result.motion, "capture.bvh")      # core.io
    result.bad_frames                             # frames interpolated over
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import secrets
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from core.capture.align import AlignedChains, align_frames, resample_polyline
from core.capture.cameras import common_bounds
from core.capture.carve import Carver, Volume, hull_bounds
from core.capture.errors import CaptureError, EmptyVolumeError
from core.capture.kinematic import (
    FrameKinematics,
    FrameModel,
    nearest_fraction,
    neck_base,
)
from core.capture.model import CommonModel, CommonModeller
from core.capture.nss import NonlinearSphericalShells, SkeletonCurve
from core.capture.reapply import SMOOTH_S, reapply
from core.capture.refine import Cloud, VolumeRefiner, cloud_of
from core.capture.session import CaptureSession
from core.motion import Motion
from core.parallel import Executor, cached, current, run_all

__all__ = ["CaptureResult", "FrameOutcome", "capture", "frame_outcome", "session_bounds",
           "INTERMEDIATES"]

INTERMEDIATES = ("volumes", "curves", "models")
"""What ``keep_intermediate`` can keep."""


@dataclass(frozen=True, eq=False)
class FrameOutcome:
    """What the per-frame stages made of one frame."""

    model: FrameModel | None
    """The frame's kinematic model, None when it has no usable volume."""
    status: str
    """"ok", or why the frame is bad ("empty: ...", "outside: ...", a missing chain)."""
    volume: Volume | None = None
    curve: SkeletonCurve | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    """Time of each stage ("masks", "carve", "nss", "kinematic") in [s]."""
    tree: tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]] | None = None
    """The skeleton curve's nodes (M, 3) and edges (E, 2), for following chains across
    frames (a few kB, where the curve with its voxels is megabytes)."""
    upright: FrameModel | None = None
    """The frame read as standing (legs from the lowest leaf) where ``model`` read the legs
    from the tree's shape; None when only one reading was made."""
    cloud: Cloud | None = None
    """The volume's surface and occupancy for the refinement (:mod:`~core.capture.refine`)."""


@dataclass(frozen=True, eq=False)
class CaptureResult:
    """The captured skeleton and motion of a session's frames."""

    motion: Motion
    """Joint angles of the common model's skeleton, one row per frame; world frame of the
    session (z up), metres and radians; write it with :func:`core.io.save_motion`."""
    model: CommonModel
    positions: npt.NDArray[np.float64]
    """(T, J, 3) joint positions the motion was fitted to, world frame, metres."""
    frames: npt.NDArray[np.int64]
    """(T,) session frame of each row."""
    status: tuple[str, ...]
    """Per row, "ok" or what was wrong with the frame (its chains were interpolated)."""
    aligned: AlignedChains
    timings: dict[str, float]
    """Total seconds per stage over all frames (summed over workers), and "wall"."""
    volumes: list[Volume | None] | None = None
    curves: list[SkeletonCurve | None] | None = None
    frame_models: list[FrameModel | None] | None = None
    dropped: tuple[str, ...] = ()
    """Why cameras were left out (their silhouettes implausible), one line per camera."""
    fitted: npt.NDArray[np.bool_] | None = None
    """(T,) rows whose reading failed and whose common model was fitted to their volume
    (:mod:`~core.capture.refine`) rather than interpolated; None: not refined."""
    legs_agreement: float = float("nan")
    """Share of frames whose legs the two readings (tree shape, lowest leaf) found alike;
    at or above :data:`AGREE` the session was read standing (NaN: one reading)."""

    @property
    def bad_frames(self) -> tuple[int, ...]:
        """Session frames with some chain interpolated rather than observed."""
        return tuple(int(f) for f, s in zip(self.frames, self.status, strict=True) if s != "ok")


OUTSIDE_SHARE = 0.2
"""A frame whose voxels on the capture volume's sides or top are more than this share of
its voxels has left the volume; below it only the chains that end there are cut. (A loose
hull of few cameras reaches the sides with its ghosts: 4 cameras put up to 11% there.)"""


def _at_edge(points: npt.NDArray[np.float64], bounds: npt.NDArray[np.float64],
             reach: float) -> npt.NDArray[np.bool_]:
    """(N,) points within ``reach`` [m] of a side or the top of the volume (not the floor)."""
    near_lo = np.any(points[:, :2] < bounds[0, :2] + reach, axis=1)
    out: npt.NDArray[np.bool_] = near_lo | np.any(points > bounds[1] - reach, axis=1)
    return out


def frame_outcome(volume: Volume | None, bounds: npt.ArrayLike | None,
                  nss: NonlinearSphericalShells, kinematics: FrameKinematics,
                  keep: frozenset[str] = frozenset(),
                  upright: FrameKinematics | None = None, cloud: bool = True
                  ) -> FrameOutcome:
    """The per-frame stages after carving: the curve and the frame model of a volume.

    Args:
        volume: the frame's volume, None when carving left nothing.
        bounds: (2, 3) capture volume in [m]; a frame with much of its volume on the sides
            or top is bad ("outside"), a chain ending there is left out. None: no test.
        upright: a second reading of the frame (``FrameOutcome.upright``), or None.
        cloud: keep the volume's surface and occupancy (``FrameOutcome.cloud``), which
            the refinement of hard frames needs.
    """
    if volume is None:
        return FrameOutcome(None, "empty: no voxel survived carving")
    seconds: dict[str, float] = {}
    box = None if bounds is None else np.asarray(bounds, dtype=np.float64)
    if box is not None:
        share = float(_at_edge(volume.points, box, 1.01 * volume.voxel_size).mean())
        if share > OUTSIDE_SHARE:
            return FrameOutcome(None, f"outside: {share:.0%} of the volume is on the edge of "
                                "the capture volume", volume if "volumes" in keep else None)
    t = time.perf_counter()
    try:
        curve = nss.fit(volume.points, volume.voxel_size)
    except EmptyVolumeError as e:
        return FrameOutcome(None, f"empty: {e}", volume if "volumes" in keep else None)
    seconds["nss"] = time.perf_counter() - t
    t = time.perf_counter()
    models = []
    neck: npt.NDArray[np.float64] | None = None  # (3,) the neck's base [m]
    for kin in (kinematics, *((upright,) if upright is not None else ())):
        model = kin.fit(curve)
        if box is not None:  # a limb ending on the volume's edge is cut short
            cut = [c for c, poly in model.chains.items()
                   if _at_edge(poly[-1:], box, 2.0 * volume.voxel_size)[0]]
            if cut:
                note = f"cut by the edge of the capture volume: {', '.join(cut)}"
                model = FrameModel({c: p for c, p in model.chains.items() if c not in cut},
                                   {c: j for c, j in model.joints.items() if c not in cut},
                                   "; ".join(x for x in (model.note, note) if x), model.centre)
        if "torso" in model.chains and "head" in model.chains:
            torso = model.chains["torso"]
            if neck is None:  # the sections once a frame; another reading projects the point
                f = neck_base(torso, model.chains["head"], volume.points, volume.voxel_size)
                neck = resample_polyline(torso, [f])[0] if np.isfinite(f) else None
            else:
                f = nearest_fraction(torso, neck)
            model = replace(model, neck_base=f)
        models.append(model)
    seconds["kinematic"] = time.perf_counter() - t
    model = models[0]
    t = time.perf_counter()
    surface = cloud_of(volume) if cloud else None
    seconds["cloud"] = time.perf_counter() - t
    return FrameOutcome(model, "ok" if model.complete else model.note,
                        volume if "volumes" in keep else None,
                        curve if "curves" in keep else None, seconds,
                        (curve.nodes, curve.edges), models[1] if len(models) > 1 else None,
                        surface)


def _same_legs(a: FrameModel | None, b: FrameModel | None) -> bool | None:
    """Whether two readings of a frame end their legs at the same nodes; None if either
    lacks a leg."""
    if a is None or b is None or any(c not in m.chains for m in (a, b)
                                     for c in ("leg1", "leg2")):
        return None
    ends = [sorted(tuple(m.chains[c][-1]) for c in ("leg1", "leg2")) for m in (a, b)]
    return ends[0] == ends[1]


AGREE = 0.8
"""Share of frames whose legs the tree's shape and the lowest leaf read alike from which
the session is read standing (the lowest leaf, in every frame). On the capture suite with
8 cameras the standing trials agree in 0.87-1.00 of their frames (86_01 and its subjects,
squats, tuck jumps, a spin, kneeling, arms crossed), the toe touch in 0.84, sitting on
the floor 0.42, lying on the back 0.01. A threshold of 0.9, set before the squats were
rendered, read them by shape (166.5 mm against 80.0 standing); 0.8 lies in the wide gap
between sitting and the toe touch, which it reads standing (163.7 mm against 125.5 by
shape). Loose 4-camera hulls agree less (ghost limbs: 0.41-0.96) and are often read by
shape, where neither reading holds. One reading for the whole session: switching frame by
frame names the limbs differently from one frame to the next (lying on the back: 302 mm
against 79)."""


def _legs_reading(outcomes: list[FrameOutcome]) -> tuple[list[FrameOutcome], float]:
    """The outcomes with the session's reading of the legs, and the share of frames the
    two readings agree on (NaN when there was only one)."""
    same = [_same_legs(o.model, o.upright) for o in outcomes]
    known = [x for x in same if x is not None]
    if not known:
        return outcomes, float("nan")
    share = float(np.mean(known))
    if share < AGREE:
        return outcomes, share
    out = []
    for o in outcomes:
        m = o.upright if o.upright is not None else o.model
        status = o.status if m is None or o.upright is None else \
            ("ok" if m.complete else m.note)
        out.append(replace(o, model=m, status=status))
    return out, share


SNAP = 0.05
"""A found joint moves to the frame's own joint within this fraction of its chain
(:meth:`~core.capture.model.CommonModel.positions`)."""


_STATE: dict[str, Any] = {}
"""What forked workers inherit: the session, the carver and the estimators."""


def _on_border(mask: npt.NDArray[np.bool_]) -> bool:
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def _run(frame: int, state: dict[str, Any] | None = None) -> FrameOutcome:
    st = _STATE if state is None else state
    t = time.perf_counter()
    masks = st["session"].masks(frame)
    t_masks = time.perf_counter() - t
    t = time.perf_counter()
    # A silhouette on its image's border is cut: that camera constrains only the voxels it
    # sees (the carver does not reject unseen voxels), so with too few cameras seeing the
    # whole subject the hull grows ghosts and the frame is bad.
    cut = [i for i, m in enumerate(masks) if _on_border(m)]
    if len(masks) - len(cut) < st["min_views"]:
        names = [st["session"].cameras[i].name for i in cut]
        return FrameOutcome(None, f"outside: the subject leaves the view of cameras {names}",
                            seconds={"masks": t_masks})
    try:
        volume: Volume | None = st["carver"].carve(masks)
    except EmptyVolumeError:
        volume = None
    t_carve = time.perf_counter() - t
    out = frame_outcome(volume, st["carver"].bounds, st["nss"], st["kinematics"], st["keep"],
                        st["upright"], st["refine"])
    out.seconds.update(masks=t_masks, carve=t_carve)
    return out


@dataclass(frozen=True, eq=False)
class _Recipe:
    """What a cluster worker needs to run frames, small enough to ship with each task: the
    carver (its lookup tables are tens of MB) is built from it once per worker
    (:func:`core.parallel.cached`), exactly as this process builds its own."""

    token: str
    session: CaptureSession
    bounds: npt.NDArray[np.float64]
    """(2, 3) capture volume in [m]."""
    carving: dict[str, Any]
    """The carver's keywords (resolution, margin, tolerance)."""
    state: dict[str, Any]
    """The rest of ``_STATE``: estimators and settings."""


def _built(recipe: _Recipe) -> dict[str, Any]:
    carver = Carver(recipe.session.cameras, recipe.bounds, **recipe.carving)
    return {**recipe.state, "session": recipe.session, "carver": carver}


def _run_frames(recipe: _Recipe, frames: list[int]) -> list[FrameOutcome]:
    """A cluster task: some frames of a capture (:func:`_run` on the worker's state)."""
    state = cached(recipe.token, lambda: _built(recipe))
    return [_run(f, state) for f in frames]


def _shippable(session: CaptureSession) -> CaptureSession:
    """The session without what it loaded (decoded video, background models): a worker
    reads its frames from the session folder itself."""
    sources = [replace(s, frames=None) if s.frames is not None else s
               for s in session._sources]
    return replace(session, _sources=sources, _mog=None)


def _spread(frames: list[int], n: int) -> list[int]:
    """Up to ``n`` of ``frames`` spread evenly over them, in order."""
    pick = np.unique(np.linspace(0, len(frames) - 1, min(n, len(frames))).round())
    return [frames[int(i)] for i in pick]


MIN_CAMERAS = 4
"""Implausible cameras are dropped only while at least this many cameras remain."""


def _drop_implausible(session: CaptureSession, frames: list[int]
                      ) -> tuple[CaptureSession, tuple[str, ...]]:
    """The session without cameras whose silhouettes from frames fail the check."""
    import warnings

    if all(src.kind in ("masks", "still") for src in session._sources):
        return session, ()  # given masks are taken as they are
    checks = session.check_silhouettes(_spread(frames, 7))
    session._mog = None  # the check read frames out of order; MOG2 starts afresh
    bad = [i for i, c in enumerate(checks) if not c.ok]
    if not bad:
        return session, ()
    if len(session.cameras) - len(bad) < MIN_CAMERAS:
        for i in bad:
            warnings.warn(f"{checks[i].reason} It is kept: fewer than {MIN_CAMERAS} cameras "
                          "would remain.", stacklevel=3)
        return session, ()
    for i in bad:
        warnings.warn(f"{checks[i].reason} It is left out of this capture.", stacklevel=3)
    keep = [i for i in range(len(session.cameras)) if i not in bad]
    return session.subset(keep), tuple(checks[i].reason for i in bad)


BOUNDS_FRAMES = 12
"""Frames sampled to find a capture volume when the session gives none."""


def session_bounds(session: CaptureSession, frames: Iterable[int] | None = None
                   ) -> npt.NDArray[np.float64]:
    """(2, 3) capture volume of a session without bounds, metres: the box around the hull of
    up to :data:`BOUNDS_FRAMES` of ``frames`` (all when None), carved coarsely in the space at
    least half of the cameras see (an object partly out of some views is not cut)."""
    todo = list(range(session.n_frames)) if frames is None else list(frames)
    search = common_bounds(session.cameras, share=0.5)
    return hull_bounds(session.cameras, (session.masks(f) for f in _spread(todo, BOUNDS_FRAMES)),
                       search)


def _keep(keep_intermediate: bool | Iterable[str] | None) -> frozenset[str]:
    if keep_intermediate is None or keep_intermediate is False:
        return frozenset()
    if keep_intermediate is True:
        return frozenset(INTERMEDIATES)
    keep = frozenset(keep_intermediate)
    bad = sorted(keep - set(INTERMEDIATES))
    if bad:
        raise CaptureError(f"cannot keep {bad}; keep_intermediate takes some of "
                           f"{list(INTERMEDIATES)} (or True for all).")
    return keep


def capture(session: CaptureSession, frames: Iterable[int] | None = None, resolution: int = 128,
            jobs: int = 1, progress: Callable[[float, str], None] | None = None,
            keep_intermediate: bool | Iterable[str] | None = None, *,
            bounds: npt.ArrayLike | None = None, margin: float = 0.0, tolerance: int = 0,
            min_views: int | None = None, smooth_s: float = SMOOTH_S,
            check_cameras: bool = True, track: bool = False,
            nss: NonlinearSphericalShells | None = None,
            kinematics: FrameKinematics | None = None,
            modeller: CommonModeller | None = None, refine: bool = True,
            refiner: VolumeRefiner | None = None,
            executor: Executor | None = None) -> CaptureResult:
    """Capture a session's frames: carving, skeleton curves, a common model, its motion.

    Args:
        session: an opened session (:func:`~core.capture.session.open_session`).
        frames: session frames to capture, in order; all when None.
        resolution: voxels along the longest side of the capture volume.
        jobs: worker processes for the per-frame stages (fork), 1 to run in this process.
        progress: called with (fraction done, message) after each frame.
        keep_intermediate: True, or some of :data:`INTERMEDIATES`, to keep them in the result.
        bounds: (2, 3) capture volume in [m]; the session's when None.
        margin: carving margin in voxel edges (:class:`~core.capture.carve.Carver`); 0 keeps
            arms apart from the body where a looser hull would merge them.
        tolerance: cameras that may reject a voxel (carving).
        min_views: a frame seen whole (silhouette off the image border) by fewer cameras
            than this is bad ("outside"). Default: all cameras but two, at least 3.
        smooth_s: width in [s] of the low-pass filter over the joint positions
            (:data:`~core.capture.reapply.SMOOTH_S`; 0 for none).
        check_cameras: silhouettes made from frames or video are checked first
            (:meth:`~core.capture.session.CaptureSession.check_silhouettes`) and a camera
            whose silhouettes are implausible (a moved camera, a plate that no longer
            matches) is left out with a warning, while at least :data:`MIN_CAMERAS` remain;
            its reason is in ``CaptureResult.dropped``. (Carving that tolerates one camera's
            rejection instead loosens every frame's hull: on 86_01 with 8 cameras the MPJPE
            went from 42 to 113 mm.)
        track: a chain a frame's model lacks or got wrong is first followed into the
            frame's skeleton curve from the neighbouring frames
            (:func:`~core.capture.align.follow`; status "tracked ..."), and only then
            interpolated. Off by default: on the capture suite (8 cameras) it lowers the
            toe touch's MPJPE from 125.5 to 121.2 mm and the tuck jump's from 78.4 to
            77.9, but raises the spin's from 69.5 to 73.1 and 86_01's from 44.0 to 44.9.
        refine: a frame whose reading failed somewhere (a chain missing, cut or of
            implausible length) has the common model fitted to its volume, tracked from
            the frames before it (:class:`~core.capture.refine.VolumeRefiner`; status
            "fitted ..."), instead of its chains interpolated from the frames around it
            (False).
        nss, kinematics, modeller, refiner: the stages' estimators, defaults when None.
        executor: runs the per-frame stages and the refinement's runs instead of ``jobs``
            processes (a cluster's, :mod:`core.parallel`; default
            :func:`core.parallel.current`). Its workers read the frames from the session
            folder, which they must see at the same path (shared storage); the result is
            the one this process would give, bit for bit, for sessions whose masks do not
            depend on the frames before (exact masks, plates, stills; not MOG2 on frames
            without a plate, as with ``jobs`` > 1).

    Returns:
        The capture; raises :class:`CaptureError` when no frame gives a torso.
    """
    t_wall = time.perf_counter()
    if jobs < 1:
        raise CaptureError(f"jobs must be at least 1; got {jobs}.")
    keep = _keep(keep_intermediate)
    box = session.bounds if bounds is None else np.asarray(bounds, dtype=np.float64)
    todo = list(range(session.n_frames)) if frames is None else [int(f) for f in frames]
    bad = [f for f in todo if not 0 <= f < session.n_frames]
    if not todo or bad:
        raise CaptureError(f"frames must be a non-empty list of frames 0 to "
                           f"{session.n_frames - 1}; got {bad[:5] if bad else 'none'}.")
    dropped: tuple[str, ...] = ()
    if check_cameras:  # first, so a camera left out does not shape the capture volume
        session, dropped = _drop_implausible(session, todo)
    if box is None:  # no session.toml bounds: the hull's box over some of the frames
        box = session_bounds(session, todo)
    if executor is None:
        executor = current()
    t = time.perf_counter()
    carving: dict[str, Any] = {"resolution": resolution, "margin": margin,
                               "tolerance": tolerance}
    # On an executor each worker builds its own carver (_Recipe); one here would idle.
    carver = Carver(session.cameras, box, **carving) if executor is None else None
    t_lut = time.perf_counter() - t
    if min_views is None:
        min_views = max(3, len(session.cameras) - 2)
    _kinematics = kinematics or FrameKinematics()
    upright = None
    if _kinematics.topology:  # both readings of the legs; the session picks one
        upright = copy.copy(_kinematics)
        upright.topology = False
    _STATE.update(session=session, carver=carver, nss=nss or NonlinearSphericalShells(),
                  kinematics=_kinematics, keep=keep, min_views=min_views, upright=upright,
                  refine=refine)
    outcomes: list[FrameOutcome] = []

    def tick(out: FrameOutcome) -> None:
        outcomes.append(out)
        if progress is not None:
            progress(len(outcomes) / len(todo), f"frame {len(outcomes)} of {len(todo)}")

    try:
        if executor is not None:
            recipe = _Recipe(secrets.token_hex(8), _shippable(session), box, carving,
                             {k: v for k, v in _STATE.items() if k not in ("session", "carver")})
            # Tasks of a few frames: few enough that shipping them costs little, many
            # enough that the workers finish together.
            size = max(1, min(4, len(todo) // 32))
            parts = [todo[a:a + size] for a in range(0, len(todo), size)]

            def ticks(_: int, outs: list[FrameOutcome]) -> None:
                for out in outs:
                    tick(out)

            run_all(executor, _run_frames, [(recipe, part) for part in parts], ticks)
        elif jobs == 1 or len(todo) == 1:
            for f in todo:
                tick(_run(f))
        else:
            ctx = mp.get_context("fork")
            chunk = max(1, min(8, len(todo) // (4 * jobs)))
            with ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
                for out in pool.map(_run, todo, chunksize=chunk):
                    tick(out)
    finally:
        _STATE.clear()
    outcomes, agreement = _legs_reading(outcomes)
    t = time.perf_counter()
    models = [o.model for o in outcomes]
    aligned = align_frames(models, trees=[o.tree for o in outcomes] if track else None,
                           chain_joints=_kinematics.chain_joints)
    t_align = time.perf_counter() - t
    t = time.perf_counter()
    model = (modeller or CommonModeller()).fit(aligned)
    t_model = time.perf_counter() - t
    used = [aligned.index(c) for c in model.chain_names()]
    # A frame whose chains the model uses were all read is not hard, whatever else its
    # reading missed (the arm an amputee does not have).
    hard = np.array([o.model is None or not aligned.valid[i, used].all()
                     for i, o in enumerate(outcomes)])
    refined = None
    t = time.perf_counter()
    if refine and hard.any():
        refined = (refiner or VolumeRefiner()).refine(
            model.parents, model.positions(aligned, SNAP), [o.cloud for o in outcomes], hard,
            fps=session.fps, jobs=jobs, executor=executor)
    t_refine = time.perf_counter() - t
    t = time.perf_counter()
    motion, positions = reapply(model, aligned, session.fps, snap=SNAP, smooth_s=smooth_s,
                                positions=None if refined is None else refined.positions)
    t_reapply = time.perf_counter() - t
    fitted = np.zeros(len(outcomes), dtype=bool) if refined is None else refined.source >= 0
    status = []
    for i, o in enumerate(outcomes):
        if o.status != "ok" and o.model is None and not fitted[i]:
            status.append(o.status)
            continue
        off = [aligned.names[c] for c in used if not aligned.valid[i, c]]
        followed = [aligned.names[c] for c in used
                    if aligned.tracked is not None and aligned.tracked[i, c]]
        what = ([f"{'fitted to the volume' if fitted[i] else 'interpolated'} "
                 f"{', '.join(off) if off else 'all chains'}"] if off or fitted[i] else []) + \
            ([f"tracked {', '.join(followed)}"] if followed else [])
        if what:
            status.append("; ".join(what) + (f" ({o.status})" if o.status != "ok" else ""))
        else:
            status.append("ok")
    timings = {"lut": t_lut, "align": t_align, "model": t_model, "refine": t_refine,
               "reapply": t_reapply}
    for stage in ("masks", "carve", "nss", "kinematic"):
        timings[stage] = float(sum(o.seconds.get(stage, 0.0) for o in outcomes))
    timings["wall"] = time.perf_counter() - t_wall
    return CaptureResult(
        motion, model, positions, np.asarray(todo, dtype=np.int64), tuple(status), aligned,
        timings,
        volumes=[o.volume for o in outcomes] if "volumes" in keep else None,
        curves=[o.curve for o in outcomes] if "curves" in keep else None,
        frame_models=models if "models" in keep else None, dropped=dropped,
        legs_agreement=agreement, fitted=fitted)
