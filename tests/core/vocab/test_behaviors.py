"""Meta-level helpers: run absorption and boundary refinement, with known answers."""

import numpy as np

from core.vocab.behaviors import absorb_short_runs, refine_boundaries


def test_short_run_joins_the_longer_neighbour():
    labels = [0, 0, 0, 1, 2, 2]
    durations = [1.0, 1.0, 1.0, 0.3, 0.8, 0.8]
    out = absorb_short_runs(labels, durations, min_run_s=1.0)
    np.testing.assert_array_equal(out, [0, 0, 0, 0, 1, 1])


def test_boundary_moves_to_where_the_first_behaviour_is_left():
    # Still posture X until frame 300, a one-second ramp to posture Y, then Y. The coarse
    # labels switch at frame 350; the refined boundary goes back to the ramp's onset.
    fps = 100.0
    rng = np.random.default_rng(0)
    t = np.arange(800)
    level = np.clip((t - 300) / 100.0, 0.0, 1.0)
    feats = np.stack([level, 1 - level], axis=1) + 0.01 * rng.standard_normal((800, 2))
    coarse = np.where(t < 350, 0, 1)
    out = refine_boundaries(coarse, feats, fps, window_s=1.0)
    cut = int(np.flatnonzero(np.diff(out))[0]) + 1
    assert 295 <= cut <= 340, cut  # the ramp's midpoint is 350
    assert set(np.unique(out)) == {0, 1}
