import numpy as np
import pytest

from core.sim import retarget_direct
from core.sim.errors import SimError
from core.sim.joint_map import (
    GYMNASIUM_MAP,
    joint_map,
    parse_map,
    qpos_names,
    resample,
    robot_model,
    to_qpos,
)


def test_map_entries_parse():
    assert parse_map(["right_knee=-rtibia.rx", "abdomen_y=0.5*lowerback.rx+0.1",
                      "a=b.rx-0.25", "c = d.rz"]) == {
        "right_knee": ("rtibia.rx", -1.0, 0.0), "abdomen_y": ("lowerback.rx", 0.5, 0.1),
        "a": ("b.rx", 1.0, -0.25), "c": ("d.rz", 1.0, 0.0)}
    with pytest.raises(SimError, match=r"JOINT=CHANNEL, JOINT=-CHANNEL or "
                                       r"JOINT=SCALE\*CHANNEL\+OFFSET \(radians\); got 'knee'"):
        parse_map(["knee"])
    with pytest.raises(SimError, match="scale and offset are numbers"):
        parse_map(["knee=two*x.rx"])


def test_the_cmu_humanoid_by_name_matches_direct_retargeting(model, motion_01):
    # The name map drives the same hinges with the same angles as core.sim's direct
    # retargeting of the ASF motion (the root aside: a vocabulary has none).
    m = motion_01.frames(0, 120)
    jmap = joint_map(model, m.channels)
    assert len(jmap.joints) == 56 and jmap.joints[0] == "lfemurrz"
    assert jmap.channels[0] == "lfemur.rz"
    t, q, clipped = to_qpos(model, m.values, m.channels, jmap, m.fps, m.fps)
    ref = retarget_direct(model, m)
    assert q.shape == ref.qpos.shape and len(t) == 120
    np.testing.assert_allclose(q[:, 7:], ref.qpos[:, 7:], atol=1e-12)
    assert clipped >= ref.n_clipped > 0  # (it does not count values a hair outside)


def test_the_gymnasium_humanoid_gets_every_hinge_at_the_chosen_rate(motion_01):
    name, gym = robot_model("gymnasium")
    assert name == "gymnasium" and gym.nq == 24
    m = motion_01.frames(0, 121)  # 1 s at 120 fps
    jmap = joint_map(gym, m.channels, robot="gymnasium")
    assert set(jmap.joints) == set(GYMNASIUM_MAP)
    t, q, _ = to_qpos(gym, m.values, m.channels, jmap, m.fps, 50.0)
    assert len(t) == 51 and t[-1] == pytest.approx(1.0)
    knee = gym.joint("right_knee")
    col = m.channels.index("rtibia.rx")
    lo, hi = gym.jnt_range[knee.id]
    want = np.clip(-np.interp(t, np.arange(121) / 120, m.values[:, col]), lo, hi)
    np.testing.assert_allclose(q[:, gym.jnt_qposadr[knee.id]], want, atol=1e-12)
    np.testing.assert_allclose(q[:, :7], np.tile(gym.qpos0[:7], (51, 1)))  # root as default
    assert qpos_names(gym)[:8] == ("root.x", "root.y", "root.z", "root.qw", "root.qx",
                                   "root.qy", "root.qz", "abdomen_z")
    # A map entry overrides; one naming what is not there says what is.
    jmap = joint_map(gym, m.channels, {"right_knee": ("rtibia.rx", 0.5, 0.1)},
                     robot="gymnasium")
    i = jmap.joints.index("right_knee")
    assert (jmap.scales[i], jmap.offsets[i]) == (0.5, 0.1)
    with pytest.raises(SimError, match=r"joints \['knee'\] are not hinge or slide joints"):
        joint_map(gym, m.channels, {"knee": ("rtibia.rx", 1.0, 0.0)})
    with pytest.raises(SimError, match=r"channels \['tibia.rx'\] are not the vocabulary's"):
        joint_map(gym, m.channels, {"right_knee": ("tibia.rx", 1.0, 0.0)})


def test_resampling_is_linear_between_frames():
    v = np.arange(11, dtype=float)[:, None] * np.array([[1.0, -2.0]])  # 10 Hz ramp
    t, r = resample(v, 10.0, 25.0)
    assert len(t) == 26
    np.testing.assert_allclose(r[:, 0], 10 * t)
    np.testing.assert_allclose(r[:, 1], -20 * t)
    with pytest.raises(SimError, match="a rate is a positive number of Hz; got 0"):
        resample(v, 10.0, 0.0)
