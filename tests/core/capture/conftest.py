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


HIPS = ((0.08, 0.0, 0.9), (-0.08, 0.0, 0.9))
"""The stick person's hips: where its legs (0.9 m long) start, inside the torso's bottom."""


def stick_feet(swing=0.0):
    """The stick person's feet (ends of its legs from :data:`HIPS`), the +x leg swung
    ``swing`` m forward (+y), the other as far back."""
    z = 0.9 - np.sqrt(0.9 ** 2 - swing ** 2)
    return (0.1, swing, z), (-0.1, -swing, z)


def stick_person(shift=(0.0, 0.0, 0.0), bend=0.3, vs=VS, swing=0.0):
    """A stick person, z up: torso, head, an arm bent down at its elbow (0.3, 0, 1.4) by
    ``bend`` m, an arm straight out to (-0.6, 0, 1.4), two legs from :data:`HIPS` down to
    about z = 0 (swung by ``swing``, see :func:`stick_feet`)."""
    feet = stick_feet(swing)
    parts = [stick((0, 0, 0.9), (0, 0, 1.5), 0.12, vs), stick((0, 0, 1.45), (0, 0, 1.75), 0.08, vs),
             stick((0, 0, 1.4), (0.3, 0, 1.4), 0.04, vs),
             stick((0.3, 0, 1.4), (0.3, 0, 1.4 - bend), 0.04, vs),
             stick((0, 0, 1.4), (-0.6, 0, 1.4), 0.04, vs),
             stick(HIPS[0], feet[0], 0.06, vs),
             stick(HIPS[1], feet[1], 0.06, vs)]
    pts = np.unique(np.round(np.concatenate(parts) / vs).astype(int), axis=0) * vs
    return pts + np.asarray(shift)


@pytest.fixture
def person():
    """The :func:`stick_person` factory."""
    return stick_person


@pytest.fixture
def hips():
    """:data:`HIPS` and the :func:`stick_feet` factory."""
    return HIPS, stick_feet


@pytest.fixture
def sticks():
    """The :func:`stick` factory."""
    return stick
