"""Derive a behaviour vocabulary from one long motion or a collection (Jenkins and Mataric)."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from core.errors import DataError
from core.manifold import knn
from core.motion import Motion
from core.parallel import Executor, blocks, current, gather, run_all, submit_all, using
from core.params import DeriveParams
from core.vocab.behaviors import (
    ENTRY_S,
    MIN_RECURRENCE,
    BehaviorResult,
    derive_behaviors,
    refine_boundaries,
)
from core.vocab.distance import (
    boundary_shifts,
    distance_points,
    exact_distance_bytes,
    segment_distances,
)
from core.vocab.features import (
    FK_BLOCK,
    block_centroids,
    extent_weights,
    find_limbs,
    gimbal_joints,
    repair_nans,
    rotation_vector_joints,
    selected_channels,
    up_axis,
    vocabulary_features,
)
from core.vocab.file_behaviors import join_across_files
from core.vocab.landmarks import landmark_points
from core.vocab.neighbours import segment_neighbours
from core.vocab.normalize import time_normalise
from core.vocab.primitives import cluster_primitives, renumber, unassign_rare
from core.vocab.segment import Segmentation, Segmenter, check_bounds, min_segment_frames
from core.vocab.sources import (
    SourceFile,
    check_files,
    check_within_files,
    file_starts,
    frame_files,
    segment_breaks,
    segment_files,
    segment_limits,
)
from core.vocab.vocabulary import Vocabulary, default_names
from core.vocab.windows import WindowBehaviors, window_descriptors

__all__ = ["VocabularyLearner", "Progress", "learner_from_params", "derive",
           "Derivation"]


Progress = Callable[[float, str], None]
"""Called with the fraction done (0..1) and what is happening."""

MIN_SEGMENTS = 6
"""Fewer segments than this cannot show a primitive performed more than once."""

MAX_PHASE_S = 3.0
"""Runs longer than this [s] are behaviours, not phases of one (exercise bouts and the CMU
behaviours last 3 s and more; a phase of a cycle lasts about one window)."""


def _root_position(motion: Motion, up: str = "y") -> tuple[float, float, float] | None:
    if motion.skeleton is None:
        return None
    root = motion.skeleton.names[0]
    out = [0.0, 0.0, 0.0]  # stand at the origin, at the performer's height
    k = "xyz".index(up)
    ch = f"{root}.t{up}"
    if ch in motion.channels:
        out[k] = float(np.median(motion.values[:, motion.index(ch)]))
    return (out[0], out[1], out[2])


def sharing_groups(labels: np.ndarray, primitives: np.ndarray, share: float, *,
                   n_labels: int) -> np.ndarray:
    """(n_labels,) int64 group of each behaviour label: labels whose segments' primitive
    histograms have a Bhattacharyya coefficient of at least ``share`` are joined
    (transitively). Labels no segment has stay on their own."""
    hist = np.zeros((n_labels, max(int(primitives.max()) + 1, 1)))
    ok = primitives >= 0  # unassigned segments say nothing about shared primitives
    np.add.at(hist, (labels[ok], primitives[ok]), 1.0)
    rows = hist.sum(axis=1, keepdims=True)
    root = np.sqrt(np.divide(hist, rows, out=np.zeros_like(hist), where=rows > 0))
    close = (root @ root.T) >= share
    _, comp = connected_components(close, directed=False)
    ret: np.ndarray = comp.astype(np.int64)
    return ret


def recurring_groups(labels: np.ndarray, durations: np.ndarray, *, n_labels: int,
                     min_count: int = MIN_RECURRENCE, max_phase_s: float = MAX_PHASE_S
                     ) -> np.ndarray:
    """(n_labels,) int64 group of each behaviour label: two labels that hand over to each
    other at least ``min_count`` times in runs shorter than ``max_phase_s`` are phases of
    one behaviour, as the meta level's recurring transitions are: a cycle of three
    movements longer than the window is one behaviour, not three. Long runs are
    behaviours of their own however often one follows the other (walk, then punch, in a
    long performance).

    Args:
        labels: (S,) int behaviour of each segment, in time order.
        durations: (S,) segment durations in [s].
    """
    group = np.arange(n_labels)
    while True:
        lab = group[labels]
        starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
        runs = lab[starts]
        length = np.add.reduceat(durations, starts) if len(starts) else np.zeros(0)
        short = length < max_phase_s
        both = short[:-1] & short[1:]
        counts = np.zeros((n_labels, n_labels), dtype=np.int64)
        np.add.at(counts, (runs[:-1][both], runs[1:][both]), 1)
        join = counts >= min_count
        if not join.any():
            return group
        _, comp = connected_components(join | join.T | np.eye(n_labels, dtype=bool),
                                       directed=False)
        group = comp[group].astype(np.int64)


def window_behaviors(features: np.ndarray, bounds: np.ndarray, fps: float, *, width_s: float,
                     parsimony: float, k_max: int, min_run_s: float, n_components: int,
                     primitives: np.ndarray | None = None, share: float = 1.0,
                     refine_s: float = 0.0, weights: np.ndarray | None = None,
                     entry_s: float = ENTRY_S) -> BehaviorResult:
    """Behaviours of :class:`~core.vocab.windows.WindowBehaviors` as a
    :class:`~core.vocab.behaviors.BehaviorResult`.

    A segment's behaviour is the one most of its frames have; its behaviour embedding is
    the leading principal components of the descriptor at its middle frame; ``weights``
    (D,) weigh the channels (None: all alike).

    With ``share`` below 1, behaviours whose segments are instances of the same primitives
    (Bhattacharyya coefficient of their histograms of sweep-and-prune groups, rare ones
    included, at least ``share``) are one behaviour performed twice. That joined 86_01's
    walks, which only its right toe's drift told apart, but also distinct behaviours whose
    segments fall into the few coarse primitives of a recombined performance (0.91 against
    0.99 without); weighting the channels by the body beyond their joint joins the walks
    without it, so ``share`` is 1 by default. A collection's files each take this on
    their own (:func:`collection_window_behaviors`).
    """
    wb = WindowBehaviors(width_s=width_s, parsimony=parsimony, k_max=k_max,
                         min_run_s=min_run_s).fit(features, fps=fps, weights=weights)
    frames = wb.labels_
    seg = np.array([np.bincount(frames[a:b]).argmax() for a, b in bounds], dtype=np.int64)
    if primitives is not None and share < 1.0:
        to = sharing_groups(seg, primitives, share, n_labels=int(frames.max()) + 1)
        seg, frames = to[seg], to[frames]
    to = recurring_groups(seg, (bounds[:, 1] - bounds[:, 0]) / fps,
                          n_labels=int(frames.max()) + 1)
    seg, frames = to[seg], to[frames]
    seg_r = renumber(seg)
    # Frames keep their own (finer) boundaries; a behaviour that is the majority of no
    # segment gives its frames to the segment's behaviour, so both tables name the same set.
    ids = {int(a): int(b) for a, b in zip(seg, seg_r, strict=True)}
    of_segment = np.full(len(frames), -1, dtype=np.int64)  # -1 in gaps between segments
    for s, (a, b) in enumerate(bounds):
        of_segment[a:b] = seg_r[s]
    mapped = np.array([ids.get(int(f), -1) for f in range(int(frames.max()) + 1)])[frames]
    frames = np.where((mapped >= 0) & (of_segment >= 0), mapped, of_segment)
    if refine_s > 0 and frames.max() > 0:
        # A window straddling a hand-over describes neither side: move each boundary to
        # the frame that best splits its neighbourhood (as the meta level does).
        frames = refine_boundaries(frames, features, fps, refine_s, entry_s)
        frames = np.where(of_segment >= 0, frames, -1)  # gaps stay outside every behaviour
    mid = np.minimum((bounds[:, 0] + bounds[:, 1]) // 2 // wb.step_, len(wb.descriptors_) - 1)
    d = wb.descriptors_[mid] - wb.descriptors_[mid].mean(axis=0)
    u, sv, _ = np.linalg.svd(d, full_matrices=False)
    emb = (u * sv)[:, :n_components]
    emb = np.pad(emb, ((0, 0), (0, n_components - emb.shape[1])))
    return BehaviorResult(seg_r, frames.astype(np.int64), emb, ())


def file_behavior_tasks(features: np.ndarray, bounds: np.ndarray, fps: float,
                        files: Sequence[SourceFile], *, n_components: int,
                        weights: np.ndarray | None, width_s: float,
                        primitives: np.ndarray | None = None,
                        file_inputs: Sequence[tuple[np.ndarray, np.ndarray] | None] | None
                        = None, **kw: Any) -> tuple[list[int], list[tuple[Any, ...]]]:
    """The files that have segments, and for each the arguments of its behaviours' task
    (:func:`_file_window_behaviors`): its features (alone, where ``file_inputs`` has
    them), segments and primitives. Args: as :func:`file_window_behaviors`."""
    seg_file = segment_files(bounds, file_starts(files))
    # A file too short for a segment has no behaviour.
    used = [i for i in range(len(files)) if (seg_file == i).any()]

    def inputs(i: int) -> tuple[np.ndarray, np.ndarray | None]:
        f = files[i]
        if not file_inputs or file_inputs[i] is None:
            return features[f.start:f.stop], weights
        return file_inputs[i]  # type: ignore[return-value]

    tasks = [(inputs(i)[0], bounds[seg_file == i] - files[i].start, fps,
              None if primitives is None else primitives[seg_file == i],
              dict(kw, width_s=width_s, n_components=n_components, weights=inputs(i)[1]))
             for i in used]
    return used, tasks


def file_window_behaviors(features: np.ndarray, bounds: np.ndarray, fps: float,
                          files: Sequence[SourceFile], *, n_components: int,
                          weights: np.ndarray | None, width_s: float,
                          primitives: np.ndarray | None = None,
                          file_inputs: Sequence[tuple[np.ndarray, np.ndarray] | None] | None
                          = None, found: Sequence[BehaviorResult] | None = None, **kw: Any
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each file's behaviours found as if it were derived alone (:func:`window_behaviors`),
    numbered apart across files, before any is joined.

    Args: as :func:`collection_window_behaviors`; ``file_inputs`` per file None or its
        (T_f, D_f) features alone and their (D_f,) weights, to find its behaviours with
        (:func:`collection_features`); ``found`` the behaviours of the files with segments
        found already, from the tasks of :func:`file_behavior_tasks` (None: found here).

    Returns:
        (S,) int64 behaviour of each segment, (T,) int64 of each frame (-1 in gaps), and
        the (T, 2D) standardised window descriptors of the weighted channels.
    """
    starts = file_starts(files)
    seg_file = segment_files(bounds, starts)
    seg = np.zeros(len(bounds), dtype=np.int64)
    frames = np.full(len(features), -1, dtype=np.int64)
    offset = 0
    used, tasks = file_behavior_tasks(features, bounds, fps, files, n_components=n_components,
                                      weights=weights, width_s=width_s,
                                      primitives=primitives, file_inputs=file_inputs, **kw)
    if found is None:
        pool = current()  # each file's behaviours are its own: a task each, on a cluster
        found = run_all(pool, _file_window_behaviors, tasks,
                        sizes=[len(t[0]) for t in tasks]) if pool is not None else \
            [_file_window_behaviors(*t) for t in tasks]
    for i, r in zip(used, found, strict=True):
        f, mine = files[i], seg_file == i
        seg[mine] = r.segment_labels + offset
        frames[f.start:f.stop] = np.where(r.frame_labels >= 0, r.frame_labels + offset, -1)
        offset += int(max(r.segment_labels.max(), r.frame_labels.max())) + 1
    x = features if weights is None else features * weights[None, :]
    desc = window_descriptors(x, fps, width_s, starts)  # (T, 2D)
    desc = (desc - desc.mean(axis=0)) / (float(desc.std(axis=0).mean()) or 1.0)
    return seg, frames, desc


def apply_groups(seg: np.ndarray, frames: np.ndarray, group: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(S,) and (T,) int64 behaviours of segments and frames once the labels of one
    ``group`` (B,) are one, numbered 0.. in order of first segment (-1 stays -1)."""
    seg_r = renumber(group[seg])
    lut = np.full(int(group.max()) + 1 if len(group) else 1, -1, dtype=np.int64)
    lut[group[seg]] = seg_r  # a group's number, by its segments
    out = np.where(frames >= 0, lut[group[np.maximum(frames, 0)]], -1)
    return seg_r, out


def collection_window_behaviors(features: np.ndarray, bounds: np.ndarray, fps: float,
                                files: Sequence[SourceFile], *, n_components: int,
                                weights: np.ndarray | None, width_s: float,
                                primitives: np.ndarray | None = None,
                                assigned: np.ndarray | None = None,
                                file_inputs: Sequence[tuple[np.ndarray, np.ndarray] | None]
                                | None = None, found: Sequence[BehaviorResult] | None = None,
                                **kw: Any) -> BehaviorResult:
    """:func:`window_behaviors` of a collection: each file's behaviours found as if it
    were derived alone (:func:`file_window_behaviors`), then the same behaviour in two
    files joined (:func:`~core.vocab.file_behaviors.join_across_files`); the behaviour
    embedding is the leading principal components of the descriptors at each segment's
    middle, over all files.

    Args:
        features: (T, D) the collection's channels per frame, radians.
        bounds: (S, 2) [start, stop) frames of the segments, none across a file's end.
        files: the files, one after another.
        primitives: (S,) int sweep-and-prune group of each segment, shared across files.
        assigned: (S,) int primitive of each segment, -1 unassigned (rare groups
            dissolved), whose histograms the join compares; None: ``primitives``.
        file_inputs, found: see :func:`file_window_behaviors`.
        kw: the other arguments of :func:`window_behaviors`.
    """
    seg, frames, desc = file_window_behaviors(features, bounds, fps, files,
                                              n_components=n_components, weights=weights,
                                              width_s=width_s, primitives=primitives,
                                              file_inputs=file_inputs, found=found, **kw)
    starts = file_starts(files)
    group = join_across_files(desc, frames, frame_files(starts, len(features)),
                              segment_labels=seg,
                              segment_primitives=primitives if assigned is None else assigned)
    seg_r, frames = apply_groups(seg, frames, group)
    mid = desc[(bounds[:, 0] + bounds[:, 1]) // 2]
    d = mid - mid.mean(axis=0)
    u, sv, _ = np.linalg.svd(d, full_matrices=False)
    emb = (u * sv)[:, :n_components]
    emb = np.pad(emb, ((0, 0), (0, n_components - emb.shape[1])))
    return BehaviorResult(seg_r, frames, emb, ())


def _file_window_behaviors(features: np.ndarray, bounds: np.ndarray, fps: float,
                           primitives: np.ndarray | None, kw: dict[str, Any]
                           ) -> BehaviorResult:
    """:func:`window_behaviors` of one file of a collection (a task of its own)."""
    return window_behaviors(features, bounds, fps, primitives=primitives, **kw)


class VocabularyLearner:
    """Performance-derived behaviour vocabulary, in five steps.

    1. segmentation (KCS, or the z-function for motions without a skeleton), unless ``fit``
       is given the segment bounds (edited by hand, :meth:`Vocabulary.resegment`);
    2. time normalisation of every segment to ``n_samples`` frames;
    3. spatio-temporal Isomap of the segments (k = ``n_neighbors``, ``c_ctn``, ``c_offset``)
       and sweep-and-prune into primitives (gap ``gap`` median neighbour distances, or an
       absolute ``threshold``);
    4. transition probabilities between primitives;
    5. behaviours: by default (``behaviors="windows"``, :mod:`core.vocab.windows`) the
       stretches whose windowed posture statistics stay alike, their number chosen by
       silhouette; or (``"meta"``, as published) a meta-level spatio-temporal Isomap of the
       primitive sequence (``c_atn`` collapses recurring transitions), boundaries refined
       to the frame within ``refine_s``, higher levels until nothing collapses. Either way
       runs shorter than ``min_run_s`` join their neighbours.

    Args:
        method: segmentation, ``"auto"``, ``"kcs"``, ``"angles"`` or ``"zfunction"``.
        n_samples: frames per time-normalised segment (n).
        n_neighbors: k of the primitive-level ST-Isomap.
        c_ctn: common-temporal-neighbour factor.
        c_atn: adjacent-temporal-neighbour factor at the meta level (1 at the primitive
            level, as the method prescribes).
        c_offset: offset of temporal neighbours that are not spatial neighbours, in median
            neighbour distances.
        ctn_support: spatial neighbours a pair of common temporal neighbours must share at
            the primitive level (see :class:`~core.manifold.StIsomap`); 2 keeps a noisy
            transition segment from joining two primitives, 0 is the published relation.
        gap: sweep-and-prune gap, in median neighbour distances.
        threshold: absolute sweep-and-prune threshold (embedding units); overrides ``gap``.
        n_components: embedding dimension at both levels.
        min_run_s: shortest behaviour run in [s].
        refine_s: how far a behaviour boundary may move to the best frame, in [s].
        entry_s: frames at a behaviour boundary that resemble neither behaviour for at least
            this long [s] are the movement into the next one (sitting down, standing up)
            and join it (:func:`~core.vocab.behaviors.refine_boundaries`); 0 turns it off.
        min_len_s, max_len_s: segment length limits in [s].
        smooth_s: KCS smooths the limb centroids over this many seconds (a Gaussian's
            width) before it looks for the ends of swings; 1/60 is nearly none.
        max_shift_s: segments are compared with each of their ends moved by up to this
            many seconds, the closest fit counting (:mod:`core.vocab.distance`): the ends of
            swings found in noisy motion move by a few frames. 0 compares the exemplars as
            they are cut, as published.
        channels: channel names or patterns the vocabulary sees; None for every joint
            angle plus root pitch and roll (no root translation, no heading).
        behaviors: ``"windows"`` or ``"meta"`` (step 5).
        window_s: half-width in [s] of the windows behaviours are described by.
        parsimony: the number of behaviours is the smallest whose silhouette reaches this
            share of the best one's.
        max_behaviors: most behaviours considered.
        share: behaviours whose primitive histograms overlap this much (Bhattacharyya
            coefficient) are joined; 1 joins none.
        extent_weight: windows: a channel counts in proportion to its joint's distal
            extent (the body beyond it) up to this share of the median extent, fully
            above it (:func:`~core.vocab.features.extent_weights`); 0 counts all alike.
        min_instances: windows: a primitive is performed at least this often; the
            segments of rarer groups join the nearest primitive when they are as close to
            it as its instances are to each other, and are otherwise unassigned (-1).
        n_jobs: processes for geodesic searches.
        memory_mb: memory for the segment distances [MB]: all pairs
            (:func:`~core.vocab.distance.segment_distances`) when they fit, else their
            points approximated by landmark MDS (:mod:`core.vocab.landmarks`).

    Attributes:
        vocabulary_: the :class:`Vocabulary`.
        segmentation_: the segmentation (method ``"given"`` when ``fit`` was given bounds).
        st_isomap_: the primitive-level :class:`~core.manifold.StIsomap`.
        timings_: seconds per step.
    """

    _constraints = DeriveParams.constraints()
    """Declared once, with defaults, units and help, in :class:`core.params.DeriveParams`."""

    def __init__(self, **params: Any) -> None:
        """Keyword arguments: the parameters of :class:`core.params.DeriveParams`, whose
        defaults the others take. Stored as given; checked in :meth:`fit`."""
        unknown = sorted(set(params) - set(self._constraints))
        if unknown:
            raise TypeError(f"VocabularyLearner got unexpected parameters {unknown}; its "
                            f"parameters are {sorted(self._constraints)}.")
        self.__dict__.update({**DeriveParams.defaults(), **params})

    if TYPE_CHECKING:  # the parameters, set in __init__ from the table
        def __getattr__(self, name: str) -> Any: ...

    def get_params(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self._constraints}

    def check_params(self) -> DeriveParams:
        """The parameters as a table; :class:`~core.errors.ParameterError` for one out of
        range."""
        return DeriveParams(**self.get_params())

    def fit(self, motion: Motion, y: object = None, *, bounds: npt.ArrayLike | None = None,
            progress: Progress | None = None, source: dict[str, Any] | None = None,
            files: Sequence[SourceFile] | None = None) -> VocabularyLearner:
        """Derive the vocabulary of ``motion``.

        Args:
            motion: the performance, (T, D) channels.
            y: ignored.
            bounds: (S, 2) int [start, end) frames of the segments to use instead of
                segmenting (step 1 skipped): sorted, not overlapping, within the motion, each
                at least ``min_len_s`` long; ``max_len_s`` does not apply (a segment joined
                by hand may be long). Gaps belong to no segment.
            progress: called with the fraction done and what is happening.
            source: where the motion came from, kept in the vocabulary.
            files: the files of a collection, one after another in ``motion``
                (:func:`core.vocab.collection.collect`); each is segmented on its own,
                and no segment, temporal neighbour, transition or window runs across the
                end of one. None (or one file): ``motion`` is one performance.
        """
        p = self.check_params()
        parts = check_files(files or (), motion.n_frames)
        starts = file_starts(parts) if len(parts) > 1 else None
        report = progress or (lambda f, m: None)
        timings: dict[str, float] = {}
        t0 = time.perf_counter()

        report(0.0, "reading channels")
        alone: list[Motion | None] = []
        if starts is None:
            motion = repair_nans(motion)
            up = up_axis(motion)
            feats = vocabulary_features(motion, p.channels, up=up)
        else:
            motion, feats, up, alone = collection_features(motion, parts, p.channels)
        if np.all(np.ptp(feats.values, axis=0) < 1e-9):
            raise DataError("every channel the vocabulary sees is constant: the motion does "
                            "not move, so there is nothing to derive.")
        timings["features"] = time.perf_counter() - t0

        report(0.05, "segmenting")
        t = time.perf_counter()
        if bounds is None:
            segmenter = Segmenter(method=p.method, min_len_s=p.min_len_s,
                                  max_len_s=p.max_len_s, smooth_s=p.smooth_s)
            if starts is None:
                one = _kcs_files(segmenter, motion, [(0, motion.n_frames)],
                                 lambda i, cen: segmenter.fit(motion, centroids=cen
                                                              ).segmentation_)
                segmentation = segmenter.fit(motion).segmentation_ if one is None else \
                    one[0]
            else:
                segmentation = _segment_files(segmenter, motion, parts)
            bounds = segmentation.bounds
            if len(bounds) < MIN_SEGMENTS:
                raise DataError(f"the motion ({motion.duration:.1f} s) splits into only "
                                f"{len(bounds)} segments; a vocabulary needs at least "
                                f"{MIN_SEGMENTS}. Give a longer performance.")
        else:
            segmentation = Segmentation(check_bounds(
                bounds, motion.n_frames, min_len=min_segment_frames(p.min_len_s,
                                                                    motion.fps)), "given")
            bounds = segmentation.bounds
            check_within_files(bounds, parts)
            if len(bounds) < MIN_SEGMENTS:
                raise DataError(f"{len(bounds)} segments given; a vocabulary needs at least "
                                f"{MIN_SEGMENTS}: split some, or join fewer.")
        timings["segmentation"] = time.perf_counter() - t

        weights = extent_weights(motion.skeleton, feats.channels, p.extent_weight)
        own = [None if m is None else
               (m.values, extent_weights(motion.skeleton, m.channels, p.extent_weight))
               for m in alone]
        behave: dict[str, Any] = dict(
            width_s=p.window_s, parsimony=p.parsimony, k_max=p.max_behaviors,
            min_run_s=p.min_run_s, n_components=p.n_components, share=p.share,
            refine_s=p.refine_s, entry_s=p.entry_s, weights=weights)
        pool = current()

        def start_behaviors() -> list[Future[BehaviorResult]]:
            """Each file's windowed behaviours as tasks on the executor, found beside the
            distances and the primitives: they need the primitives only to join by
            ``share`` (below 1), and they keep the workers busy while the MDS and the
            primitives are found here."""
            if pool is None or p.behaviors != "windows" or starts is None or p.share < 1.0:
                return []
            _, tasks = file_behavior_tasks(feats.values, bounds, motion.fps, parts,
                                           file_inputs=own, **behave)
            return submit_all(pool, _file_window_behaviors, tasks,
                              sizes=[len(t[0]) for t in tasks])

        report(0.3, f"normalising {len(bounds)} segments")
        t = time.perf_counter()
        # Each file's behaviours first (the longest file's is the longest task), then the
        # distances' blocks fill the workers beside them.
        early = start_behaviors()
        exemplars = time_normalise(feats.values, bounds, p.n_samples)  # (S, n, d)
        shifts = boundary_shifts(p.max_shift_s, motion.fps)
        # An end moves within its own file.
        limits = None if starts is None else segment_limits(bounds, starts, motion.n_frames)
        if exact_distance_bytes(len(bounds), len(shifts), exemplars[0].size) > \
                p.memory_mb * 2**20:
            # Too many segments for all pairs: the points of their MDS approximated by
            # landmark MDS (core.vocab.landmarks), or each one's nearest by an index (a
            # sparse matrix of distances, core.vocab.neighbours).
            if p.large == "landmarks":
                points = landmark_points(feats.values, bounds, p.n_samples, shifts,
                                         exemplars=exemplars, memory_mb=p.memory_mb,
                                         limits=limits)
            else:
                points = segment_neighbours(feats.values, bounds, p.n_samples, shifts,
                                            exemplars=exemplars, memory_mb=p.memory_mb,
                                            limits=limits)
        elif p.max_shift_s > 0:
            # Distances that boundary jitter does not change, as points (core.vocab.distance).
            dist = segment_distances(feats.values, bounds, p.n_samples, shifts, limits,
                                     exemplars=exemplars)
            points = distance_points(dist)
        else:
            points = exemplars.reshape(len(exemplars), -1)
        timings["normalisation"] = time.perf_counter() - t

        report(0.4, "spatio-temporal Isomap of the segments")
        t = time.perf_counter()
        try:
            threshold = p.threshold
            if threshold is None and starts is not None:
                threshold = p.gap * within_file_scale(points, segment_breaks(bounds, starts))
            prim, st, thr = cluster_primitives(points, n_neighbors=p.n_neighbors,
                                               c_ctn=p.c_ctn, c_offset=p.c_offset,
                                               ctn_support=p.ctn_support,
                                               n_components=p.n_components, gap=p.gap,
                                               threshold=threshold, n_jobs=p.n_jobs,
                                               breaks=None if starts is None else
                                               segment_breaks(bounds, starts))
            clusters = prim  # sweep-and-prune's groups, before rare ones are dissolved
            if p.behaviors == "windows" and p.min_instances > 1:
                # The meta level needs every segment labelled; the windows do not.
                prim = unassign_rare(prim, points, min_instances=p.min_instances)
        except BaseException:
            for fut in early:  # a job that failed leaves no work behind
                fut.cancel()
            raise
        timings["primitives"] = time.perf_counter() - t

        report(0.7, f"{int(prim.max()) + 1} primitives; finding behaviours")
        t = time.perf_counter()
        # Resources, not results (memory_mb picks the exact or the indexed distances, which
        # agree; a saved vocabulary keeps the parameters it had before it existed).
        params = {k: v for k, v in p.to_dict().items() if k not in ("n_jobs", "memory_mb")}
        params["channels"] = None if p.channels is None else list(p.channels)
        params["threshold_used"] = thr
        params["up_axis"] = up
        if p.behaviors == "windows" and starts is not None:
            res = collection_window_behaviors(
                feats.values, bounds, motion.fps, parts, primitives=clusters, assigned=prim,
                file_inputs=own, found=gather(early) if early else None, **behave)
        elif p.behaviors == "windows":
            res = window_behaviors(feats.values, bounds, motion.fps, width_s=p.window_s,
                                   parsimony=p.parsimony, k_max=p.max_behaviors,
                                   min_run_s=p.min_run_s, n_components=p.n_components,
                                   primitives=clusters, share=p.share,
                                   refine_s=p.refine_s, entry_s=p.entry_s,
                                   weights=weights)
        else:
            res = derive_behaviors(prim, st.embedding_, bounds, feats.values, motion.fps,
                                   c_ctn=p.c_ctn, c_atn=p.c_atn, c_offset=p.c_offset,
                                   n_components=p.n_components, min_run_s=p.min_run_s,
                                   refine_s=p.refine_s, entry_s=p.entry_s, starts=starts)
        timings["behaviors"] = time.perf_counter() - t
        n_p = max(int(prim.max()) + 1, 0)
        n_b = int(res.segment_labels.max()) + 1
        self.vocabulary_ = Vocabulary(
            fps=motion.fps, n_frames=motion.n_frames, channels=feats.channels, bounds=bounds,
            exemplars=exemplars, embedding=st.embedding_, features=feats.values,
            primitive_labels=prim, primitive_names=default_names("primitive", n_p),
            behavior_labels=res.segment_labels, frame_behaviors=res.frame_labels,
            behavior_embedding=res.embedding,
            behavior_names=default_names("behaviour", n_b), levels=res.levels,
            params=params, source=dict(source or {}, frames=motion.n_frames, fps=motion.fps),
            skeleton=motion.skeleton, root_position=_root_position(motion, up),
            files=parts if len(parts) > 1 else ())
        self.segmentation_ = segmentation
        self.st_isomap_ = st
        timings["total"] = time.perf_counter() - t0
        self.timings_ = timings
        report(1.0, "done")
        return self


def collection_features(motion: Motion, files: Sequence[SourceFile],
                        channels: Sequence[str] | None
                        ) -> tuple[Motion, Motion, str, list[Motion | None]]:
    """The motion of a collection with NaNs repaired, its features and up axis, each file's
    found as if it were alone (:func:`~core.vocab.features.vocabulary_features` of the
    file: its own NaN repair, up axis and angle unwrapping), so a file's features in a
    collection are its features alone. Only the joints seen as rotation vectors are the
    collection's: when one file comes near a joint's gimbal lock, every file sees it so
    (in CMU 86_01 with the suite's first two routines, one routine's; 86_01's windowed
    behaviour boundaries moved by up to 32 frames), and the features alone of the files
    that would not are returned too, for each file's own behaviours.

    Args:
        motion: (T, D) the concatenation.
        files: the files, one after another.
        channels: the vocabulary's channel selection (None: the default).

    Returns:
        The repaired concatenation, its (T, D') features, the up axis most files have,
        and per file its features alone where their channels differ (None where not).
    """
    parts = [repair_nans(motion.frames(f.start, f.stop)) for f in files]
    # The joints any file sees as rotation vectors (cheap, here) are every file's.
    own = [gimbal_joints(m, selected_channels(m, channels)[0]) for m in parts]
    every = sorted({j for js in own for j in js})
    # Each file's features are its own: a task each, on a cluster (twice the work for a
    # file that sees other joints alone).
    found = _each(_file_features, [(m, channels, every) for m in parts],
                  sizes=[m.n_frames * (1 if sorted(js) == every else 2)
                         for m, js in zip(parts, own, strict=True)])
    ups = [u for u, _, _ in found]
    feats = [f for _, f, _ in found]
    alone = [a for _, _, a in found]
    up = max(dict.fromkeys(ups), key=ups.count)
    return Motion.concatenate(parts), Motion.concatenate(feats), up, alone


def _file_features(part: Motion, channels: Sequence[str] | None, every: Sequence[str]
                   ) -> tuple[str, Motion, Motion | None]:
    """One file's up axis, its features with the collection's rotation-vector joints
    ``every`` and its features alone where they differ (None where not); a task."""
    up = up_axis(part)
    alone = vocabulary_features(part, channels, up=up)
    if sorted(rotation_vector_joints(alone.channels)) == list(every):
        return up, alone, None
    return up, vocabulary_features(part, channels, up=up, rotation_vectors=every), alone


@dataclass(frozen=True)
class _Relayed:
    """A task that gives back, beside its result, the warnings it gave: a worker's
    warnings would reach no one, so they are given again where it was submitted."""

    fn: Callable[..., Any]

    @property
    def __name__(self) -> str:  # the task's name on a cluster's dashboard
        return self.fn.__name__

    def __call__(self, *args: Any) -> tuple[Any, list[tuple[type[Warning], str]]]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            out = self.fn(*args)
        return out, [(w.category, str(w.message)) for w in caught]


def _each(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]],
          sizes: Sequence[float] | None = None) -> list[Any]:
    """``[fn(*t) for t in tasks]``, each a task on :func:`core.parallel.current` when
    there is one (the largest ``sizes`` first), its warnings given again here."""
    pool = current()
    if pool is None:
        return [fn(*t) for t in tasks]
    out = run_all(pool, _Relayed(fn), tasks, sizes=sizes)
    for _, caught in out:
        for category, message in caught:
            warnings.warn(message, category, stacklevel=3)
    return [r for r, _ in out]


def within_file_scale(points: np.ndarray, breaks: np.ndarray) -> float:
    """The unit of sweep-and-prune's gap in a collection: each file's median distance of a
    segment to its nearest other segment of the same file, the median over files.

    One motion's unit is the median nearest-neighbour distance; in a collection a
    segment's nearest neighbour may be its performance in another take, nearer than any
    repetition in its own, and a file with many segments would set everyone's unit.

    Args:
        points: (S, q) segments as points (:func:`~core.vocab.distance.distance_points`),
            or (S, S) sparse distances to each one's nearest
            (:func:`~core.vocab.neighbours.segment_neighbours`).
        breaks: (S,) bool, True after the last segment of each file.
    """
    ends = np.flatnonzero(breaks) + 1
    meds = []
    if sp.issparse(points):
        file_of = np.r_[0, np.cumsum(breaks)[:-1]]  # (S,) file of each segment
        m = sp.coo_matrix(points)
        own = (m.row != m.col) & (file_of[m.row] == file_of[m.col])
        nearest = np.full(m.shape[0], np.inf)
        np.minimum.at(nearest, m.row[own], m.data[own])
        for a, b in zip(np.r_[0, ends[:-1]], ends, strict=True):
            d = nearest[a:b][np.isfinite(nearest[a:b])]
            if len(d):
                meds.append(float(np.median(d)))
        return float(np.median(meds)) if meds else 1.0
    for a, b in zip(np.r_[0, ends[:-1]], ends, strict=True):
        if b - a < 2:
            continue
        d, _ = knn(np.ascontiguousarray(points[a:b], dtype=np.float64), 1)  # (S_f, 1)
        meds.append(float(np.median(d[:, 0])))
    scale = float(np.median(meds)) if meds else 0.0
    return scale if scale > 0 else 1.0


def _kcs_files(segmenter: Segmenter, motion: Motion, spans: Sequence[tuple[int, int]],
               then: Callable[[int, np.ndarray], Segmentation]) -> list[Segmentation] | None:
    """``then(i, centroids)`` for the (T_f, L, 3) limb centroids of KCS of each [start,
    stop) span of ``motion`` (a collection's files), called here as soon as a span's are
    in. They are found in blocks of frames of each span as
    :func:`~core.vocab.features.limb_centroids` cuts them, a task each on
    :func:`core.parallel.current`: nearly all of KCS's work, in tasks of even size however
    unequal the files. None without an executor or KCS."""
    pool = current()
    limbs = find_limbs(motion) if motion.skeleton is not None else []
    if pool is None or not limbs or segmenter.method not in ("auto", "kcs"):
        return None
    cuts = [blocks(b - a, FK_BLOCK) for a, b in spans]
    tasks = [(motion.frames(a + u, a + v), limbs)
             for (a, _), cut in zip(spans, cuts, strict=True) for u, v in cut]
    owner = [i for i, cut in enumerate(cuts) for _ in cut]
    got: list[list[np.ndarray]] = [[] for _ in spans]
    out: list[Segmentation | None] = [None] * len(spans)

    def arrived(k: int, cen: np.ndarray) -> None:
        i = owner[k]
        got[i].append(cen)
        if len(got[i]) == len(cuts[i]):  # KCS of this file here while blocks run there
            out[i] = then(i, np.concatenate(got[i], axis=0))

    run_all(pool, block_centroids, tasks, on_result=arrived)
    return [then(i, np.zeros((0, len(limbs), 3))) if r is None else r
            for i, r in enumerate(out)]


def _segment_files(segmenter: Segmenter, motion: Motion, files: Sequence[SourceFile]
                   ) -> Segmentation:
    """Each file of a collection segmented on its own, the bounds in the concatenation."""
    def kcs(i: int, cen: np.ndarray) -> Segmentation:
        f = files[i]
        return _segment_file(segmenter, motion.frames(f.start, f.stop), f.name, cen)

    segs = _kcs_files(segmenter, motion, [(f.start, f.stop) for f in files], kcs)
    if segs is None:  # each file is segmented on its own: a task each, on a cluster
        tasks = [(segmenter, motion.frames(f.start, f.stop), f.name) for f in files]
        pool = current()
        segs = run_all(pool, _segment_file, tasks, sizes=[f.n_frames for f in files]) \
            if pool is not None else [_segment_file(*t) for t in tasks]
    out = [seg.bounds + f.start for seg, f in zip(segs, files, strict=True)]
    methods = [seg.method for seg in segs]
    method = methods[0] if len(set(methods)) == 1 else "+".join(dict.fromkeys(methods))
    return Segmentation(np.concatenate(out, axis=0), method)


def _segment_file(segmenter: Segmenter, part: Motion, name: str,
                  centroids: np.ndarray | None = None) -> Segmentation:
    """One file of a collection segmented (a task of its own, or from its limb
    ``centroids`` found already); errors name the file."""
    try:
        seg: Segmentation = segmenter.fit(part, centroids=centroids).segmentation_
    except DataError as e:
        raise DataError(f"{name}: {e}") from None
    return seg


def learner_from_params(params: Mapping[str, Any], *, n_jobs: int = 1) -> VocabularyLearner:
    """A learner with the parameters a vocabulary was derived with (its ``params``), so it
    can be derived again the same way (from edited segment bounds, or to undo that)."""
    kw = {k: params[k] for k in VocabularyLearner._constraints if k in params}
    # A vocabulary saved before channels were weighted found its behaviours unweighted.
    kw.setdefault("extent_weight", 0.0)
    # One saved before entry movements joined the next behaviour kept the split's boundary.
    kw.setdefault("entry_s", 0.0)
    kw["n_jobs"] = n_jobs
    return VocabularyLearner(**kw)


@dataclass(frozen=True, eq=False)
class Derivation:
    """What :func:`derive` gives: the vocabulary and how it was found."""

    vocabulary: Vocabulary
    segmentation: Segmentation
    timings: dict[str, float]
    """Seconds per step, and ``"total"``."""


def derive(motion: Motion, params: DeriveParams | None = None, *,
           progress: Progress | None = None, source: dict[str, Any] | None = None,
           executor: Executor | None = None) -> Derivation:
    """Derive the behaviour vocabulary of ``motion`` with ``params`` (defaults when None):
    the one use case behind ``p2v derive``, the derivation jobs and the benches.

    Args:
        motion: the performance, (T, D) channels.
        params: the derivation's parameters, validated already (a table is checked when it
            is made).
        progress: called with the fraction done and what is happening.
        source: where the motion came from, kept in the vocabulary.
        executor: runs the independent pieces (blocks of segment distances, geodesic
            searches) there, a cluster's say (:mod:`core.parallel`); the vocabulary is the
            same bit for bit. Default :func:`core.parallel.current`.
    """
    p = params or DeriveParams()
    with using(current() if executor is None else executor):
        learner = VocabularyLearner(**p.to_dict()).fit(motion, progress=progress,
                                                       source=source)
    return Derivation(learner.vocabulary_, learner.segmentation_, learner.timings_)
