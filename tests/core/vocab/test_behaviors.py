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
    # The split and the back-off alone (a ramp this long is also an entry, tested below).
    out = refine_boundaries(coarse, feats, fps, window_s=1.0, entry_s=0.0)
    cut = int(np.flatnonzero(np.diff(out))[0]) + 1
    assert 295 <= cut <= 340, cut  # the ramp's midpoint is 350
    assert set(np.unique(out)) == {0, 1}


def _ramp(n_ramp: int, fps: float = 100.0, seed: int = 0):
    """Still posture X for 4 s, a ramp of ``n_ramp`` frames to posture Y (a movement of its
    own: sitting down, standing up), then Y for 4 s; coarse labels that switch at the
    ramp's end, where a window classifier puts the change of a long ramp."""
    rng = np.random.default_rng(seed)
    t = np.arange(800 + n_ramp)
    level = np.clip((t - 400) / n_ramp, 0.0, 1.0)
    feats = np.stack([level, 1 - level, level ** 2], axis=1)
    feats = feats + 0.01 * rng.standard_normal(feats.shape)
    coarse = np.where(t < 400 + n_ramp, 0, 1)
    return feats, coarse, fps


def test_a_long_movement_between_two_behaviours_joins_the_next_one():
    # A 1.5 s ramp: the refinement window (0.5 s) sees only its end, and the split keeps
    # most of the ramp in X. The ramp resembles neither X nor Y for longer than entry_s:
    # it is the entry into Y, and the boundary goes back to its onset (frame 400).
    feats, coarse, fps = _ramp(150)
    split = refine_boundaries(coarse, feats, fps, window_s=0.5, entry_s=0.0)
    cut_split = int(np.flatnonzero(np.diff(split))[0]) + 1
    assert cut_split > 450, cut_split
    out = refine_boundaries(coarse, feats, fps, window_s=0.5, entry_s=1.0)
    cut = int(np.flatnonzero(np.diff(out))[0]) + 1
    assert abs(cut - 400) <= 15, cut  # within the quarter-second smoothing of the onset
    assert set(np.unique(out)) == {0, 1}


def test_a_short_hand_over_keeps_the_split():
    # A 0.4 s ramp is a hand-over, shorter than entry_s: the entry rule leaves it alone.
    feats, coarse, fps = _ramp(40)
    np.testing.assert_array_equal(
        refine_boundaries(coarse, feats, fps, window_s=0.5, entry_s=1.0),
        refine_boundaries(coarse, feats, fps, window_s=0.5, entry_s=0.0))


def test_entries_stop_at_gaps_between_segments():
    # Frames outside every segment (-1, bounds edited by hand) end the stretch: the
    # boundary does not move across them.
    feats, coarse, fps = _ramp(150)
    labels = coarse.copy()
    labels[420:430] = -1
    out = refine_boundaries(labels, feats, fps, window_s=0.5, entry_s=1.0)
    assert (out[420:430] == -1).all()
    assert (out[:420] == 0).all(), np.flatnonzero(out[:420] != 0)[:5]
    assert (out[430:] == 1).all(), np.flatnonzero(out[430:] != 1)[:5]  # joined from the gap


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
