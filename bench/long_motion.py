"""Long performances for the scaling benches: CMU 86_01 / 86_09 and generated routines.

One motion of ``minutes`` at 120 fps, made of pieces taken in turn: a CMU trial (each
piece played 0.9-1.1 times as fast, by resampling, with 0.01 rad of correlated noise on
its angles) and a generated exercise routine (:func:`bench.suite.exercises.make_routine`,
a new seed each time), cut so the total is exact. Deterministic from ``seed``. The pieces
are joined end to end, so a segment may span a seam (one motion, as the derivation of one
file sees it); the collection derivation of several files keeps them apart.

:func:`long_collection` makes the same length as many files instead, a user's takes: the
development suite's 120 fps AMC files (``bench/suite``: the generated routines of
``routines-amc`` and the recombined CMU performances of ``recombined-amc``, about ten
minutes) in turn with CMU 86_01 and 86_09, then, as long as more is wanted, a CMU trial
varied as above in turn with a newly generated routine; the last file is cut so the total
is exact. A shorter collection is the start of a longer one.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from bench._common import load_trial
from core.motion import Motion

__all__ = ["long_motion", "long_collection", "FPS"]

FPS = 120.0


def _varied(motion: Motion, rng: np.random.Generator) -> Motion:
    speed = rng.uniform(0.9, 1.1)
    m = motion.resample(n_frames=max(2, int(round(motion.n_frames / speed))))
    vals = m.values.copy()
    angles = m.rotation_mask() & ~np.array([c.startswith("root.") for c in m.channels])
    noise = gaussian_filter1d(rng.normal(0, 1.0, (len(vals), int(angles.sum()))), 2.0, axis=0)
    vals[:, angles] += 0.01 * noise / max(float(noise.std()), 1e-12)
    return Motion(vals, m.channels, FPS, motion.skeleton)


def long_motion(minutes: float, seed: int = 0) -> Motion:
    """``minutes`` of 120 fps motion on the CMU 86 skeleton's channels."""
    from bench.suite.exercises import make_routine

    rng = np.random.default_rng(seed)
    cmu = [load_trial(t) for t in ("86_01", "86_09")]
    channels = cmu[0].channels
    want = int(round(minutes * 60 * FPS))
    parts: list[np.ndarray] = []
    have, k = 0, 0
    while have < want:
        if k % 2 == 0:
            piece = _varied(cmu[(k // 2) % 2], rng)
        else:
            r = make_routine(int(seed * 1000 + k), fps=FPS).motion
            piece = r.select(channels) if r.channels != channels else r
        parts.append(piece.values)
        have += piece.n_frames
        k += 1
    values = np.concatenate(parts)[:want]
    return Motion(values, channels, FPS, cmu[0].skeleton)


def long_collection(minutes: float, seed: int = 0) -> tuple[list[Motion], list[str]]:
    """``minutes`` of 120 fps motion on the CMU 86 skeleton's channels as many files, and
    their names."""
    from bench.suite import build_suite
    from bench.suite.exercises import make_routine

    rng = np.random.default_rng(seed)
    cmu = {t: load_trial(t) for t in ("86_01", "86_09")}
    first = cmu["86_01"]
    channels = first.channels
    suite = {g: build_suite(groups=[g]) for g in ("routines-amc", "recombined-amc")}
    # The suite's files in turn with the CMU trials, so any length holds every kind.
    takes: list[tuple[str, Motion | None]] = []
    for k in range(max(len(v) for v in suite.values())):
        if k < len(cmu):
            name = ("86_01", "86_09")[k]
            takes.append((name, cmu[name]))
        for trials in suite.values():
            if k < len(trials):
                takes.append((trials[k].name, None))
    by_name = {t.name: t for trials in suite.values() for t in trials}
    want = int(round(minutes * 60 * FPS))
    motions: list[Motion] = []
    names: list[str] = []
    have, k = 0, 0
    while have < want:
        if k < len(takes):
            name, m = takes[k]
            piece = m if m is not None else by_name[name].motion()
        elif k % 2 == 0:
            name = f"86_0{1 + 8 * ((k // 2) % 2)}-varied-{k:03d}"
            piece = _varied(cmu[name[:5]], rng)
        else:
            name = f"routine-{k:03d}"
            piece = make_routine(int(seed * 1000 + 500 + k), fps=FPS).motion
        piece = piece.select(channels) if piece.channels != channels else piece
        piece = piece.frames(0, min(piece.n_frames, want - have))
        motions.append(Motion(piece.values, channels, FPS, first.skeleton))
        names.append(name)
        have += piece.n_frames
        k += 1
    return motions, names
