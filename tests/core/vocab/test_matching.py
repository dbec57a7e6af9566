import numpy as np
import pytest

from core.errors import DataError
from core.vocab.matching import InstanceMatcher, limb_channels

T = 600


def two_limbs(shift: float, n: int = T) -> np.ndarray:
    """(n, 4): limb A (channels 0, 1) circles once per 60 frames, limb B (2, 3) once per
    45 frames, B starting ``shift`` radians ahead."""
    t = np.arange(n)
    a, b = 2 * np.pi * t / 60, 2 * np.pi * t / 45 + shift
    return np.stack([np.cos(a), np.sin(a), 0.5 * np.cos(b), 0.5 * np.sin(b)], axis=1)


def matcher(values, limbs, allowed=None, candidates=None) -> InstanceMatcher:
    ok = np.ones(len(values), bool) if allowed is None else allowed
    cand = np.ones(len(values), bool) if candidates is None else candidates
    return InstanceMatcher.build(values, cand, ok, limbs, velocity_scale=10.0,
                                 n_neighbors=1)


def test_limb_by_limb_matching_predicts_a_combination_never_recorded():
    # Recorded: 180 frames, the limbs in one phase relation. Observed: the same movements,
    # the limbs combined differently. Each limb's own future is in the recording; the
    # whole body's is not.
    recorded = two_limbs(0.0, 190)
    observed = two_limbs(1.05)  # halfway between the relations the recording has
    limbs = (np.array([0, 1]), np.array([2, 3]))
    instance = np.arange(190) < 180  # the last 10 frames only continue it
    by_limb = matcher(recorded, limbs, candidates=instance)
    whole = matcher(recorded, (np.arange(4),), candidates=instance)
    err = {"limb": [], "whole": []}
    for t in range(100, 500, 7):
        truth = observed[t + 1:t + 11] - observed[t]
        err["limb"].append(np.abs(by_limb(observed[t], observed[t - 1], 10) - truth).max())
        err["whole"].append(np.abs(whole(observed[t], observed[t - 1], 10) - truth).max())
    assert max(err["limb"]) < 0.06  # at most a sample's spacing off
    assert np.mean(err["whole"]) > 5 * np.mean(err["limb"])


def test_a_continuation_never_reads_a_frame_it_was_not_given():
    values = two_limbs(0.0, 200)
    allowed = np.ones(200, bool)
    allowed[100:] = False  # held out
    m = matcher(values, (np.arange(4),), allowed)
    assert m.frames.max() == 99 and (m.stop == 99).all()
    disp = m(values[98], values[97], 10)
    np.testing.assert_allclose(disp[0], values[99] - values[98], atol=1e-12)
    np.testing.assert_allclose(disp[1:], disp[:1].repeat(9, axis=0))  # held at frame 99


def test_limb_channels_cover_every_channel_once(motion_01):
    channels = [c for c in motion_01.channels if not c.startswith("root.t")]
    channels += ["root.pitch", "nosuchjoint.rx"]
    groups = limb_channels(channels, motion_01.skeleton)
    assert sorted(np.concatenate(groups).tolist()) == list(range(len(channels)))
    assert len(groups) == 6  # the trunk, two legs, two arms, the neck and head
    trunk = {channels[c] for c in groups[0]}
    assert {"root.pitch", "nosuchjoint.rx", "lowerback.rx", "thorax.rz"} <= trunk
    left_arm = next({channels[c] for c in g} for g in groups if channels.index("lhumerus.rx") in g)
    assert {"lclavicle.ry", "lradius.rx", "lhand.rx", "lthumb.rx"} <= left_arm
    assert not any(c.startswith(("r", "lfemur", "head")) for c in left_arm)
    assert len(limb_channels(channels, None)) == 1


def test_a_matcher_refuses_bad_input():
    v = two_limbs(0.0, 20)
    with pytest.raises(DataError, match="cover each of the 4 channels once"):
        matcher(v, (np.array([0, 1]), np.array([1, 2, 3])))
    with pytest.raises(DataError, match="masks"):
        InstanceMatcher.build(v, np.ones(5, bool), np.ones(20, bool), (np.arange(4),), 1, 1)
    with pytest.raises(DataError, match="no recorded frames"):
        InstanceMatcher.build(v, np.zeros(20, bool), np.ones(20, bool), (np.arange(4),), 1, 1)


def test_a_continuation_goes_on_where_its_jump_says():
    values = two_limbs(0.0, 200)
    allowed = np.ones(200, bool)
    allowed[100:] = False  # held out
    jump = np.full(200, -1)
    jump[99] = 10  # after frame 99, on as from frame 10
    m = InstanceMatcher.build(values, np.ones(200, bool), allowed, (np.arange(4),), 10.0, 1,
                              jump)
    disp = m(values[98], values[97], 4)
    np.testing.assert_allclose(disp[0], values[99] - values[98], atol=1e-12)
    np.testing.assert_allclose(disp[1:] - disp[0], values[11:14] - values[10], atol=1e-12)
    jump[50] = 10  # not the end of a run
    with pytest.raises(DataError, match="-1 except at the end of a run"):
        InstanceMatcher.build(values, np.ones(200, bool), allowed, (np.arange(4),), 10.0, 1,
                              jump)


def test_a_continuation_branches_into_its_jumps_by_their_weights():
    values = two_limbs(0.0, 200)
    allowed = np.ones(200, bool)
    allowed[100:] = False
    jump = np.full((200, 2), -1)
    jump[99] = (10, 40)
    weight = np.zeros((200, 2))
    weight[99] = (3.0, 1.0)  # counts: three quarters go on from frame 10
    m = InstanceMatcher.build(values, np.ones(200, bool), allowed, (np.arange(4),), 10.0, 1,
                              jump, weight)
    disp = m(values[98], values[97], 4)
    expect = 0.75 * (values[11:14] - values[10]) + 0.25 * (values[41:44] - values[40])
    np.testing.assert_allclose(disp[1:] - disp[0], expect, atol=1e-12)
