"""Derive a behaviour vocabulary from one long motion (Jenkins and Mataric's PDBV)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from core._validation import Interval, Options
from core._validation import check_params as _check_params
from core.errors import DataError
from core.motion import Motion
from core.vocab.behaviors import derive_behaviors
from core.vocab.distance import boundary_shifts, distance_points, segment_distances
from core.vocab.features import repair_nans, up_axis, vocabulary_features
from core.vocab.normalize import time_normalise
from core.vocab.primitives import cluster_primitives
from core.vocab.segment import Segmenter
from core.vocab.vocabulary import Vocabulary

__all__ = ["VocabularyLearner", "Progress"]

Progress = Callable[[float, str], None]
"""Called with the fraction done (0..1) and what is happening."""

MIN_SEGMENTS = 6
"""Fewer segments than this cannot show a primitive performed more than once."""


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


class VocabularyLearner:
    """Performance-derived behaviour vocabulary, in five steps.

    1. segmentation (KCS, or the z-function for motions without a skeleton);
    2. time normalisation of every segment to ``n_samples`` frames;
    3. spatio-temporal Isomap of the segments (k = ``n_neighbors``, ``c_ctn``, ``c_offset``)
       and sweep-and-prune into primitives (gap ``gap`` median neighbour distances, or an
       absolute ``threshold``);
    4. transition probabilities between primitives;
    5. meta-level spatio-temporal Isomap of the primitive sequence (``c_atn`` collapses
       recurring transitions) into behaviours; runs shorter than ``min_run_s`` join their
       neighbours; boundaries refined to the frame within ``refine_s``; higher levels until
       nothing collapses.

    Args:
        method: segmentation, ``"auto"``, ``"kcs"`` or ``"zfunction"``.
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
        min_len_s, max_len_s: segment length limits in [s].
        smooth_s: KCS smooths the limb centroids over this many seconds (a Gaussian's
            width) before it looks for the ends of swings; 1/60 is nearly none.
        max_shift_s: segments are compared with each of their ends moved by up to this
            many seconds, the closest fit counting (:mod:`core.vocab.distance`): the ends of
            swings found in noisy motion move by a few frames. 0 compares the exemplars as
            they are cut, as published.
        channels: channel names or patterns the vocabulary sees; None for every joint
            angle plus root pitch and roll (no root translation, no heading).
        n_jobs: processes for geodesic searches.

    Attributes:
        vocabulary_: the :class:`Vocabulary`.
        segmentation_: the segmentation.
        st_isomap_: the primitive-level :class:`~core.manifold.StIsomap`.
        timings_: seconds per step.
    """

    _constraints = {
        "method": [Options(("auto", "kcs", "zfunction"))],
        "n_samples": [Interval("int", 2, None)],
        "n_neighbors": [Interval("int", 1, None)],
        "c_ctn": [Interval("real", 1, None)],
        "c_atn": [Interval("real", 1, None)],
        "c_offset": [Interval("real", 0, None)],
        "ctn_support": [Interval("int", 0, None)],
        "gap": [Interval("real", 0, None, open_low=True)],
        "threshold": [None, Interval("real", 0, None, open_low=True)],
        "n_components": [Interval("int", 1, None)],
        "min_run_s": [Interval("real", 0, None)],
        "refine_s": [Interval("real", 0, None)],
        "min_len_s": [Interval("real", 0, None, open_low=True)],
        "max_len_s": [Interval("real", 0, None, open_low=True)],
        "smooth_s": [Interval("real", 0, None)],
        "max_shift_s": [Interval("real", 0, None)],
        "channels": [None, list, tuple],
        "n_jobs": [Interval("int", -1, None)],
    }

    def __init__(self, *, method: str = "auto", n_samples: int = 50, n_neighbors: int = 5,
                 c_ctn: float = 10.0, c_atn: float = 50.0, c_offset: float = 1.0,
                 ctn_support: int = 2, gap: float = 0.5, threshold: float | None = None,
                 n_components: int = 6,
                 min_run_s: float = 1.0, refine_s: float = 0.5, min_len_s: float = 0.2,
                 max_len_s: float = 1.5, smooth_s: float = 1 / 15,
                 max_shift_s: float = 0.1, channels: Sequence[str] | None = None,
                 n_jobs: int = 1) -> None:
        self.method = method
        self.n_samples = n_samples
        self.n_neighbors = n_neighbors
        self.c_ctn = c_ctn
        self.c_atn = c_atn
        self.c_offset = c_offset
        self.ctn_support = ctn_support
        self.gap = gap
        self.threshold = threshold
        self.n_components = n_components
        self.min_run_s = min_run_s
        self.refine_s = refine_s
        self.min_len_s = min_len_s
        self.max_len_s = max_len_s
        self.smooth_s = smooth_s
        self.max_shift_s = max_shift_s
        self.channels = channels
        self.n_jobs = n_jobs

    def get_params(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self._constraints}

    def check_params(self) -> VocabularyLearner:
        """Raise :class:`~core.errors.ParameterError` for a parameter out of range."""
        _check_params(self)
        return self

    def fit(self, motion: Motion, y: object = None, *, progress: Progress | None = None,
            source: dict[str, Any] | None = None) -> VocabularyLearner:
        """Derive the vocabulary of ``motion``."""
        self.check_params()
        report = progress or (lambda f, m: None)
        timings: dict[str, float] = {}
        t0 = time.perf_counter()

        report(0.0, "reading channels")
        motion = repair_nans(motion)
        up = up_axis(motion)
        feats = vocabulary_features(motion, self.channels, up=up)
        if np.all(np.ptp(feats.values, axis=0) < 1e-9):
            raise DataError("every channel the vocabulary sees is constant: the motion does "
                            "not move, so there is nothing to derive.")
        timings["features"] = time.perf_counter() - t0

        report(0.05, "segmenting")
        t = time.perf_counter()
        seg = Segmenter(method=self.method, min_len_s=self.min_len_s,
                        max_len_s=self.max_len_s, smooth_s=self.smooth_s).fit(motion)
        bounds = seg.segmentation_.bounds
        if len(bounds) < MIN_SEGMENTS:
            raise DataError(f"the motion ({motion.duration:.1f} s) splits into only "
                            f"{len(bounds)} segments; a vocabulary needs at least "
                            f"{MIN_SEGMENTS}. Give a longer performance.")
        timings["segmentation"] = time.perf_counter() - t

        report(0.3, f"normalising {len(bounds)} segments")
        t = time.perf_counter()
        exemplars = time_normalise(feats.values, bounds, self.n_samples)  # (S, n, d)
        if self.max_shift_s > 0:
            # Distances that boundary jitter does not change, as points (core.vocab.distance).
            shifts = boundary_shifts(self.max_shift_s, motion.fps)
            points = distance_points(segment_distances(feats.values, bounds, self.n_samples,
                                                       shifts))
        else:
            points = exemplars.reshape(len(exemplars), -1)
        timings["normalisation"] = time.perf_counter() - t

        report(0.4, "spatio-temporal Isomap of the segments")
        t = time.perf_counter()
        prim, st, thr = cluster_primitives(points, n_neighbors=self.n_neighbors,
                                           c_ctn=self.c_ctn, c_offset=self.c_offset,
                                           ctn_support=self.ctn_support,
                                           n_components=self.n_components, gap=self.gap,
                                           threshold=self.threshold, n_jobs=self.n_jobs)
        timings["primitives"] = time.perf_counter() - t

        report(0.7, f"{int(prim.max()) + 1} primitives; finding behaviours")
        t = time.perf_counter()
        params = {k: v for k, v in self.get_params().items() if k != "n_jobs"}
        params["channels"] = None if self.channels is None else list(self.channels)
        params["threshold_used"] = thr
        params["up_axis"] = up
        res = derive_behaviors(prim, st.embedding_, bounds, feats.values, motion.fps,
                               c_ctn=self.c_ctn, c_atn=self.c_atn, c_offset=self.c_offset,
                               n_components=self.n_components, min_run_s=self.min_run_s,
                               refine_s=self.refine_s)
        timings["behaviors"] = time.perf_counter() - t
        n_p = int(prim.max()) + 1
        n_b = int(res.segment_labels.max()) + 1
        self.vocabulary_ = Vocabulary(
            fps=motion.fps, n_frames=motion.n_frames, channels=feats.channels, bounds=bounds,
            exemplars=exemplars, embedding=st.embedding_, features=feats.values,
            primitive_labels=prim, primitive_names=tuple(f"primitive {p}" for p in range(n_p)),
            behavior_labels=res.segment_labels, frame_behaviors=res.frame_labels,
            behavior_embedding=res.embedding,
            behavior_names=tuple(f"behavior {b}" for b in range(n_b)), levels=res.levels,
            params=params, source=dict(source or {}, frames=motion.n_frames, fps=motion.fps),
            skeleton=motion.skeleton, root_position=_root_position(motion, up))
        self.segmentation_ = seg.segmentation_
        self.st_isomap_ = st
        timings["total"] = time.perf_counter() - t0
        self.timings_ = timings
        report(1.0, "done")
        return self
