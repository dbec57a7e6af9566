"""The CMU humanoid: loading, names, kinematics and the public names of core.sim."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from core.sim import SimError, body_positions, load_humanoid  # noqa: E402
from core.sim.humanoid import ground_offset, hinge_joints, root_joint  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return load_humanoid()


def test_all_names_exist():
    import core.sim

    assert set(core.sim.__all__) <= set(dir(core.sim))


def test_the_cmu_humanoid_has_a_free_root_and_56_actuated_hinges(model):
    assert model.nq == 63 and model.nu == 56
    assert root_joint(model) == 0
    assert len(hinge_joints(model)) == 56
    assert model.joint(hinge_joints(model)[0]).name == "lfemurrz"


def test_body_positions_of_the_rest_pose(model):
    pos = body_positions(model, model.qpos0, ["root", "lfemur", "head"])
    assert pos.shape == (1, 3, 3)
    np.testing.assert_allclose(pos[0, 0], [0, 0, 1])
    assert pos[0, 2, 2] > pos[0, 0, 2] > pos[0, 1, 2]  # head above root above hip


def test_missing_bodies_and_files_are_named():
    with pytest.raises(SimError, match=r"Bodies \['nose'\] not in the model\. Available: "
                                       r"\['root', 'lhipjoint'"):
        body_positions(load_humanoid(), np.zeros(63), ["root", "nose"])
    with pytest.raises(SimError, match="MJCF file '/nowhere.xml' not found"):
        load_humanoid("/nowhere.xml")


def test_qpos_of_the_wrong_width_is_refused(model):
    with pytest.raises(SimError, match=r"qpos must have shape \(T, 63\); got \(2, 5\)\."):
        body_positions(model, np.zeros((2, 5)))


def test_ground_offset_puts_the_lowest_point_on_the_floor(model):
    q = model.qpos0.copy()
    q[2] -= ground_offset(model, q, clearance=0.01)
    assert ground_offset(model, q) == pytest.approx(0.01)
