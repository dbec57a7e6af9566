"""Long performances for the scaling benches: CMU 86_01 / 86_09 and generated routines.

One motion of ``minutes`` at 120 fps, made of pieces taken in turn: a CMU trial (each
piece played 0.9-1.1 times as fast, by resampling, with 0.01 rad of correlated noise on
its angles) and a generated exercise routine (:func:`bench.suite.exercises.make_routine`,
a new seed each time), cut so the total is exact. Deterministic from ``seed``. The pieces
are joined end to end, so a segment may span a seam (one motion, as the derivation of one
file sees it); the collection derivation of several files keeps them apart.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from bench._common import load_trial
from core.motion import Motion

__all__ = ["long_motion", "FPS"]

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
