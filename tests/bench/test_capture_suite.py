"""The capture suite's posture generator (bench/suite/postures.py) and trial list: pure
Python, no rendering."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from bench.suite.exercises import _neutral_values
from bench.suite.postures import GROUPS, POSTURES, lowest_point, make_posture
from core.sim.humanoid import HUMANOID_XML


def _ranges() -> dict[str, tuple[float, float]]:
    """Hinge ranges of the humanoid [rad] by AMC channel (``lfemur.rx``)."""
    out = {}
    for j in ET.parse(HUMANOID_XML).getroot().iter("joint"):
        name, rng = j.get("name", ""), j.get("range")
        if rng and name[-2:] in ("rx", "ry", "rz"):
            lo, hi = (float(x) for x in rng.split())
            out[f"{name[:-2]}.{name[-2:]}"] = (np.radians(lo), np.radians(hi))
    return out

def _at(m, joint: str) -> np.ndarray:
    return m.positions()[:, m.skeleton.index(joint)]

@pytest.mark.parametrize("name", list(POSTURES))
def test_posture_on_the_floor_and_inside_joint_ranges(name):
    m = make_posture(name, noise=0.0)
    assert (m.n_frames, m.fps) == (90, 30.0)
    assert np.isfinite(m.values).all()
    sk = m.skeleton
    low = lowest_point(m.positions(), sk.names, sk.parents)
    assert low.min() == pytest.approx(0.0, abs=1e-6)
    if POSTURES[name].ground == "body":
        np.testing.assert_allclose(low, 0.0, atol=1e-6)
    ranges = _ranges()
    neutral = _neutral_values(m.channels)
    for c, (lo, hi) in ranges.items():
        k = m.index(c)
        moved = np.abs(m.values[:, k] - neutral[k]) > np.radians(1)
        v = m.values[moved, k]
        assert ((v >= lo - 0.01) & (v <= hi + 0.01)).all(), (c, np.degrees(v).min(),
                                                            np.degrees(v).max())

def test_postures_do_what_they_say():
    y = 1
    tt = make_posture("toe_touch")
    reach = min(np.linalg.norm(_at(tt, f"{s}fingers_end") - _at(tt, f"{s}toes"), axis=1).min()
                for s in "lr")
    assert reach < 0.2  # fingertips at the ankles, beside the toes
    k1 = make_posture("kneel_one")
    assert _at(k1, "rtibia")[45, y] < 0.08 and _at(k1, "lfoot")[45, y] < 0.1
    assert _at(k1, "rtibia")[0, y] > 0.4  # standing at the start
    k2 = make_posture("kneel_both")
    assert max(_at(k2, f"{s}tibia")[:, y].max() for s in "lr") < 0.09
    sit = make_posture("sit_floor")
    assert _at(sit, "root")[:, y].max() < 0.25 and _at(sit, "head_end")[:, y].min() > 0.45
    for name in ("lie_back", "lie_side"):
        m = make_posture(name)
        assert _at(m, "head_end")[:, y].max() < 0.4 and _at(m, "root")[:, y].max() < 0.25
    jump = make_posture("jump_tuck")
    root = _at(jump, "root")[:, y]
    assert root.max() - root[0] > 0.15
    sk = jump.skeleton
    low = lowest_point(jump.positions(), sk.names, sk.parents)
    assert low.max() > 0.3  # the body in the air, legs tucked
    sp = make_posture("spin")
    d = _at(sp, "lhumerus") - _at(sp, "rhumerus")
    turn = np.degrees(np.unwrap(np.arctan2(d[:, 2], d[:, 0])))
    assert abs(abs(turn[-1] - turn[0]) - 360) < 5

def test_same_arguments_same_motion_and_every_group():
    a, b = make_posture("lie_side", seed=3), make_posture("lie_side", seed=3)
    np.testing.assert_array_equal(a.values, b.values)
    assert not np.array_equal(a.values, make_posture("lie_side", seed=4).values)
    assert set(GROUPS) == {"bend", "arms", "kneel", "sit", "lie", "jump", "spin"}
    with pytest.raises(ValueError, match="unknown posture 'handstand'; choose from"):
        make_posture("handstand")

def test_suite_trial_list():
    from bench import capture_suite as cs

    groups = {t.group for t in cs.trials()}
    assert {"bend", "arms", "kneel", "sit", "lie", "jump", "spin", "exercises", "reference",
            "scale", "thickness", "amputee", "holding"} <= groups
    assert [t.name for t in cs.select(quick=True)] == [
        t.name for t in cs.trials() if t.name in cs.QUICK]
    for t in cs.select(["exercises"]):
        assert t.motion().n_frames >= cs.N_FRAMES
    assert cs.missing_options({"no_such_option": 1}) == ["no_such_option"]
