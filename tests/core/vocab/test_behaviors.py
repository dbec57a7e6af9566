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


def test_a_change_seen_twice_does_not_join_two_behaviours():
    from core.vocab.behaviors import meta_level, rare_transitions

    # A A A A B B B B, twice: the change A -> B happens twice, B -> A once. Internal
    # repetitions (A -> A) are many. Two behaviours, not one.
    labels = np.array(([0] * 6 + [1] * 6) * 2)
    rare = rare_transitions(labels)
    assert rare.tolist() == [i in (5, 11, 17) for i in range(24)]
    emb = np.random.default_rng(0).standard_normal((24, 3))
    out, _ = meta_level(labels, emb, c_ctn=10.0, c_atn=50.0, c_offset=1.0, n_components=4)
    assert len(np.unique(out)) == 2
    np.testing.assert_array_equal(out, labels)
    # A recurring alternation (punch = left, right, left, ...) is one behaviour.
    alt = np.array([0, 1] * 8)
    out, _ = meta_level(alt, np.zeros((16, 3)), c_ctn=10.0, c_atn=50.0, c_offset=1.0,
                        n_components=4)
    assert len(np.unique(out)) == 1
