"""Noisy copies of motions, standing in for a capture's error (benches and tests)."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from core.motion import Motion

__all__ = ["noisy"]


def noisy(motion: Motion, seed: int, step: int = 4, sigma: float = 0.01,
          correlated: float = 0.0) -> Motion:
    """Every ``step``-th frame, ``sigma`` [rad] of noise on every angle but the root's: white,
    or with ``correlated`` > 0 white noise smoothed over that many frames (a Gaussian's
    width) and scaled back to ``sigma``, like a capture's error, which persists a few
    frames.

    Examples:
        >>> m = Motion(np.zeros((8, 2)), ("a.rx", "root.tx"), 120.0)
        >>> out = noisy(m, seed=0, sigma=0.1)
        >>> out.n_frames, out.fps, bool(out.values[:, 1].any())  # the root stays as it was
        (2, 30.0, False)
    """
    m = Motion(motion.values[::step], motion.channels, motion.fps / step, motion.skeleton)
    vals = m.values.copy()
    angles = m.rotation_mask() & ~np.array([c.startswith("root.") for c in m.channels])
    noise = np.random.default_rng(seed).normal(0, 1.0, (len(vals), angles.sum()))
    if correlated > 0:
        noise = gaussian_filter1d(noise, correlated, axis=0)
        noise /= noise.std()
    vals[:, angles] += sigma * noise
    return Motion(vals, m.channels, m.fps, m.skeleton)
