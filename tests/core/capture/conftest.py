"""Shared data of the capture tests: a voxel stick person (the tiny rendered session is in
tests/conftest.py, shared with the app tests)."""

from __future__ import annotations

import numpy as np
import pytest

VS = 0.02  # voxel edge of the stick people [m]


def stick(a, b, r, vs=VS):
    """Voxel centres (N, 3) within ``r`` of the segment a-b, on a grid of edge ``vs``."""
    a, b = np.array(a, float), np.array(b, float)
    lo, hi = np.minimum(a, b) - r, np.maximum(a, b) + r
    g = np.stack(np.meshgrid(*[np.arange(x, y, vs) for x, y in zip(lo, hi, strict=True)],
                             indexing="ij"), -1).reshape(-1, 3)
    d = b - a
    t = np.clip(((g - a) @ d) / (d @ d), 0, 1)
    return g[np.linalg.norm(g - (a + t[:, None] * d), axis=1) <= r]


def stick_person(shift=(0.0, 0.0, 0.0), bend=0.3, vs=VS):
    """A stick person, z up: torso, head, an arm bent down at its elbow (0.3, 0, 1.4) by
    ``bend`` m, an arm straight out to (-0.6, 0, 1.4), two legs down to z = 0."""
    parts = [stick((0, 0, 0.9), (0, 0, 1.5), 0.12, vs), stick((0, 0, 1.45), (0, 0, 1.75), 0.08, vs),
             stick((0, 0, 1.4), (0.3, 0, 1.4), 0.04, vs),
             stick((0.3, 0, 1.4), (0.3, 0, 1.4 - bend), 0.04, vs),
             stick((0, 0, 1.4), (-0.6, 0, 1.4), 0.04, vs),
             stick((0.08, 0, 0.9), (0.1, 0, 0.0), 0.06, vs),
             stick((-0.08, 0, 0.9), (-0.1, 0, 0.0), 0.06, vs)]
    pts = np.unique(np.round(np.concatenate(parts) / vs).astype(int), axis=0) * vs
    return pts + np.asarray(shift)


@pytest.fixture
def person():
    """The :func:`stick_person` factory."""
    return stick_person


@pytest.fixture
def sticks():
    """The :func:`stick` factory."""
    return stick
