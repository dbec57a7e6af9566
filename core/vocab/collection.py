"""Many motions, one vocabulary: the motions of a collection made one, and derived.

The motions are put one after another (:func:`collect`) and derived as one long motion that
knows where each file begins (:class:`~core.vocab.derive.VocabularyLearner` with
``files``): each file is segmented on its own, and no segment, temporal neighbour, common
temporal neighbour, transition or behaviour window runs across the end of a file, while
every segment is compared with every other, so a movement performed in several files is
one primitive.

Motions must be of one body. Their channels are matched by name:

* the same channels in another order are put in the first motion's order;
* when every motion's channels include those of one of them, the vocabulary uses the
  channels all have (that one's), with a warning naming what each file loses;
* otherwise (each has channels the others lack, or the shared joints hang from different
  parents) the collection is refused, naming the files and what differs.

Motions at another frame rate than the first are resampled to the first's
(:meth:`core.motion.Motion.resample`, cubic), with a warning; the vocabulary records each
file's own rate. The first motion's skeleton is the vocabulary's.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from core.errors import DataError
from core.motion import Motion
from core.parallel import current, using
from core.params import DeriveParams
from core.vocab.derive import Derivation, Progress, VocabularyLearner
from core.vocab.sources import SourceFile
from core.vocab.vocabulary import Vocabulary

__all__ = ["Collection", "collect", "derive_collection", "segment_counts", "MAX_LISTED"]

MAX_LISTED = 6
"""Channels named per file in a message about channels that differ."""


@dataclass(frozen=True, eq=False)
class Collection:
    """The motions of a collection, one after another."""

    motion: Motion
    """The concatenation, at the first motion's rate, over the channels all share."""
    files: tuple[SourceFile, ...]
    """Where each file lies in it."""
    notes: tuple[str, ...] = ()
    """What was done to make the motions one (channels dropped, rates changed)."""


def _listed(names: Sequence[str]) -> str:
    shown = ", ".join(names[:MAX_LISTED])
    return shown + (f" and {len(names) - MAX_LISTED} more" if len(names) > MAX_LISTED else "")


def _check_skeletons(motions: Sequence[Motion], names: Sequence[str]) -> None:
    """Refuse motions whose shared joints hang from different parents."""
    first = motions[0].skeleton
    if first is None:
        return
    parent = {n: (first.names[p] if p >= 0 else None)
              for n, p in zip(first.names, first.parents, strict=True)}
    for m, name in zip(motions[1:], names[1:], strict=True):
        sk = m.skeleton
        if sk is None:
            continue
        other = {n: (sk.names[p] if p >= 0 else None)
                 for n, p in zip(sk.names, sk.parents, strict=True)}
        moved = [f"{j} (under {parent[j]} in {names[0]}, under {other[j]} in {name})"
                 for j in parent if j in other and parent[j] != other[j]]
        if moved:
            raise DataError(f"{names[0]} and {name} have different skeletons: joint "
                            f"{_listed(moved)}. A collection is of one body; derive them "
                            "separately.")


def _shared_channels(motions: Sequence[Motion], names: Sequence[str]
                     ) -> tuple[tuple[str, ...], list[str]]:
    """The channels every motion has, in the first motion's order, and the notes; refuse
    when no motion's channels are the shared ones (each lacks some another has)."""
    sets = [set(m.channels) for m in motions]
    common = set.intersection(*sets)
    if not any(s == common for s in sets):
        union = set.union(*sets)
        lacks = [f"{n} lacks {len(union - s)} channels of joints "
                 f"{_listed(sorted({c.rsplit('.', 1)[0] for c in union - s}))}"
                 for n, s in zip(names, sets, strict=True) if union - s]
        raise DataError("the motions' channels cannot be matched: " + "; ".join(lacks)
                        + ". A collection needs motions of one skeleton, or motions whose "
                        "channels all include one motion's; select the same channels (p2v "
                        "convert) or derive them separately.")
    order = tuple(c for c in motions[0].channels if c in common)
    notes = [f"{n}: {len(s) - len(common)} channels the others lack are left out "
             f"({_listed(sorted(s - common))})"
             for n, s in zip(names, sets, strict=True) if s != common]
    return order, notes


def collect(motions: Sequence[Motion], names: Sequence[str] | None = None) -> Collection:
    """The motions one after another, ready to derive one vocabulary from.

    Args:
        motions: two or more motions of one body (one motion is a collection of one).
        names: the file name of each (default ``motion 0``, ``motion 1``, ...), unique.

    Raises:
        DataError: the motions cannot be matched (different skeletons, channels that no
            motion's channels include, repeated names).
    """
    ms = list(motions)
    if not ms:
        raise DataError("a collection needs at least one motion.")
    labels = [str(n) for n in (names if names is not None else
                               [f"motion {i}" for i in range(len(ms))])]
    if len(labels) != len(ms):
        raise DataError(f"{len(labels)} names for {len(ms)} motions; give one per motion.")
    if len(set(labels)) != len(labels):
        dup = sorted({n for n in labels if labels.count(n) > 1})
        raise DataError(f"the files of a collection need different names; repeated: {dup}.")
    _check_skeletons(ms, labels)
    channels, notes = _shared_channels(ms, labels)
    fps = ms[0].fps
    parts: list[Motion] = []
    files: list[SourceFile] = []
    at = 0
    for given, name in zip(ms, labels, strict=True):
        own = given.fps
        m = given.select(channels) if given.channels != channels else given
        if abs(own - fps) > 1e-9:
            m = m.resample(fps=fps)
            notes.append(f"{name}: resampled from {own:g} to {fps:g} Hz (the first "
                         "motion's rate)")
        # The first motion's skeleton drives every part (a collection is of one body).
        parts.append(Motion(m.values, channels, fps, ms[0].skeleton))
        files.append(SourceFile(name, at, m.n_frames, own))
        at += m.n_frames
    for note in notes:
        warnings.warn(note, stacklevel=2)
    return Collection(Motion.concatenate(parts), tuple(files), tuple(notes))


def derive_collection(motions: Sequence[Motion], params: DeriveParams | None = None, *,
                      names: Sequence[str] | None = None, progress: Progress | None = None,
                      source: dict[str, Any] | None = None,
                      executor: Executor | None = None) -> Derivation:
    """One vocabulary of several motions (``p2v derive A B C``, a session's derivation
    job over its motions): the use case behind both.

    Args:
        motions: the performances, of one body (:func:`collect` says what is matched).
        params: the derivation's parameters (defaults when None).
        names: each motion's file name, kept in the vocabulary's :attr:`files`.
        progress: called with the fraction done and what is happening.
        source: kept in the vocabulary (``files`` lists the names).
        executor: runs the independent pieces there (as :func:`~core.vocab.derive.derive`).

    Returns:
        A :class:`~core.vocab.derive.Derivation` whose vocabulary's frames are those of
        the concatenation; :meth:`~core.vocab.vocabulary.Vocabulary.frame_table` with a
        file gives that file's frames.
    """
    col = collect(motions, names)
    p = params or DeriveParams()
    src = dict(source or {}, files=[f.name for f in col.files])
    if col.notes:
        src["notes"] = list(col.notes)
    with using(current() if executor is None else executor):
        learner = VocabularyLearner(**p.to_dict()).fit(col.motion, progress=progress,
                                                       source=src, files=col.files)
    return Derivation(learner.vocabulary_, learner.segmentation_, learner.timings_)


def segment_counts(vocab: Vocabulary) -> npt.NDArray[np.int64]:
    """(P, F) int64 segments of each primitive from each file of ``vocab``."""
    counts = np.zeros((vocab.n_primitives, len(vocab.sources)), dtype=np.int64)
    ok = vocab.primitive_labels >= 0
    np.add.at(counts, (vocab.primitive_labels[ok], vocab.segment_file[ok]), 1)
    return counts
