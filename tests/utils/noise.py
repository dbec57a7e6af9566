"""Noisy copies of real motions, standing in for a capture's error."""

import numpy as np
from scipy.ndimage import gaussian_filter1d

from core.motion import Motion


def noisy_30fps(motion, seed, sigma, correlated=0.0):
    """Every 4th frame (30 fps), ``sigma`` rad of noise on every angle but the root's:
    white, or smoothed over ``correlated`` frames and scaled back to ``sigma``."""
    m = Motion(motion.values[::4], motion.channels, 30.0, motion.skeleton)
    vals = m.values.copy()
    angles = m.rotation_mask() & ~np.array([c.startswith("root.") for c in m.channels])
    rng = np.random.default_rng(seed)
    if correlated:
        noise = gaussian_filter1d(rng.normal(0, 1, (len(vals), angles.sum())), correlated,
                                  axis=0)
        vals[:, angles] += sigma * noise / noise.std()
    else:
        vals[:, angles] += rng.normal(0, sigma, (len(vals), angles.sum()))
    return Motion(vals, m.channels, m.fps, m.skeleton)
