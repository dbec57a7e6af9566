"""Physics preview: PD tracking with and without the root support."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from core.errors import ParameterError  # noqa: E402
from core.sim import SimError, load_humanoid, retarget_direct, track  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


@pytest.fixture(scope="module")
def walk(model, motion_01):
    """The first 2 s of 86_01, walking, on the humanoid."""
    return retarget_direct(model, motion_01.frames(0, 240)).qpos


def test_supported_pd_tracks_walking_within_a_tenth_of_a_radian(model, walk):
    out = track(model, walk, 120.0, support=True)
    assert out.qpos.shape == walk.shape
    assert out.rms_total < 0.1
    assert out.root_error.max() < 0.05
    assert out.fall_time is None and out.supported
    names = [n for n, _ in out.worst(5)]
    assert len(names) == 5 and out.worst(1)[0][1] == pytest.approx(out.rms.max())


def test_without_support_the_humanoid_falls(model, walk):
    out = track(model, walk, 120.0, support=False)
    assert out.fall_time is not None and 0 < out.fall_time <= 2.0
    assert np.all(np.isfinite(out.qpos))


def test_the_model_is_left_alone(model, walk):
    before = (model.opt.timestep, model.actuator_biastype.copy(), model.dof_damping.copy())
    track(model, walk[:10], 120.0)
    assert model.opt.timestep == before[0]
    np.testing.assert_array_equal(model.actuator_biastype, before[1])
    np.testing.assert_array_equal(model.dof_damping, before[2])


def test_bad_input_is_refused(model, walk):
    with pytest.raises(SimError, match=r"qpos_ref must have shape \(T, 63\) with T >= 2; "
                                       r"got \(240, 10\)\."):
        track(model, walk[:, :10], 120.0)
    with pytest.raises(ParameterError, match=r"The 'kp_per_gear' parameter of track must be "
                                             r"a float in \(0, inf\)\. Got 0 instead\."):
        track(model, walk, 120.0, kp_per_gear=0)
