import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import FormatError
from core.io import load_motion, read_bvh, write_bvh
from core.motion import Motion
from core.skeleton import Skeleton


def numbers(path):
    """Every number after MOTION, and the OFFSET numbers, as floats."""
    lines = path.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.strip() == "MOTION")
    offsets = [float(x) for line in lines[:i] if line.strip().startswith("OFFSET")
               for x in line.split()[1:]]
    frames = [[float(x) for x in line.split()] for line in lines[i + 3:] if line.strip()]
    return np.array(offsets), np.array(frames)


def test_shipped_bvh_files_read(bvh_files):
    assert len(bvh_files) == 2
    for path in bvh_files:
        m = read_bvh(path)
        p = m.positions()
        assert p.shape == (m.n_frames, m.skeleton.n_joints, 3)
        assert 1.4 < p[0, :, 1].max() - p[0, :, 1].min() < 2.0  # centimetres guessed right
        assert m.fps == 30


def test_shipped_bvh_files_write_back_identically(bvh_files, tmp_path):
    for path in bvh_files:
        m = read_bvh(path)
        out = tmp_path / path.name
        write_bvh(m, out, units="cm")
        o1, f1 = numbers(path)
        o2, f2 = numbers(out)
        np.testing.assert_allclose(o2, o1, atol=1e-6)
        np.testing.assert_allclose(f2, f1, atol=1e-6)
        assert read_bvh(out).skeleton.names == m.skeleton.names


def test_amc_to_bvh_keeps_joint_positions_within_1mm(motion_01, tmp_path):
    out = tmp_path / "86_01.bvh"
    write_bvh(motion_01, out)
    back = read_bvh(out)
    assert back.n_frames == motion_01.n_frames and back.fps == 120
    a = motion_01.positions()
    b = back.positions()
    order = [back.skeleton.index(n) for n in motion_01.skeleton.names]
    err = np.linalg.norm(a - b[:, order], axis=-1)
    assert err.max() < 1e-3


_orders = st.sampled_from(["ZXY", "ZYX", "XYZ", "YXZ"])


@st.composite
def motions(draw):
    n_joints = draw(st.integers(2, 6))
    parents = [-1] + [draw(st.integers(0, j - 1)) for j in range(1, n_joints)]
    names = [f"j{j}" for j in range(n_joints)]
    chans, orders = [], []
    for j in range(n_joints):
        order = draw(_orders)
        rot = tuple(f"r{a.lower()}" for a in order)
        chans.append((("tx", "ty", "tz") if j == 0 else ()) + rot)
        orders.append(order)
    # End sites on every leaf so the hierarchy is a proper BVH one.
    for j in range(n_joints):
        if j not in parents[1:]:
            names.append(f"{names[j]}_end")
            parents.append(j)
            chans.append(())
            orders.append("")
    offsets = draw(st.lists(st.tuples(*[st.floats(-1, 1)] * 3), min_size=len(names),
                            max_size=len(names)))
    sk = Skeleton(tuple(names), tuple(parents), np.array(offsets), tuple(chans), tuple(orders))
    n_frames = draw(st.integers(1, 5))
    d = len(sk.channel_names())
    vals = draw(st.lists(st.floats(-3.1, 3.1), min_size=n_frames * d, max_size=n_frames * d))
    fps = draw(st.sampled_from([24.0, 30.0, 60.0, 120.0]))
    return Motion(np.array(vals).reshape(n_frames, d), sk.channel_names(), fps, sk)


@settings(max_examples=60, deadline=None)
@given(motions(), st.sampled_from(["m", "cm"]))
def test_bvh_round_trip_is_exact_to_1e6(tmp_path_factory, m, units):
    out = tmp_path_factory.mktemp("bvh") / "m.bvh"
    write_bvh(m, out, units=units)
    back = read_bvh(out, units=units)
    # The file lists joints depth first, so compare by name.
    assert sorted(back.channels) == sorted(m.channels)
    assert back.fps == m.fps
    np.testing.assert_allclose(back.select(m.channels).values, m.values, atol=1e-6)
    order = [back.skeleton.index(n) for n in m.skeleton.names]
    np.testing.assert_allclose(back.skeleton.offsets[order], m.skeleton.offsets, atol=1e-6)


HEADER = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  End Site
  {
    OFFSET 0 10 0
  }
}
MOTION
Frames: 2
Frame Time: 0.5
"""


def write(tmp_path, text):
    p = tmp_path / "bad.bvh"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, message", [
    ("", r"bad\.bvh: the file is empty"),
    (HEADER + "1 2 3 4 5 6\n", r"bad\.bvh:\d+: header says 2 frames but 1 follow; the file may "
                               "be truncated"),
    (HEADER + "1 2 3 4 5 6\n1 2 3 4 5\n", r"bad\.bvh:15: frame 1 has 5 values; the hierarchy "
                                          "has 6 channels"),
    (HEADER + "1 2 3 4 5 6\n1 2 x 4 5 6\n", r"bad\.bvh:15: expected a number in frame 1, "
                                            "found 'x'"),
    (HEADER.replace("Zrotation", "Wrotation"), r"bad\.bvh:5: unknown channel 'Wrotation'"),
    (HEADER.split("MOTION", maxsplit=1)[0][:60], r"bad\.bvh:\d+: file ends early"),
    ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 a 0\n", r"bad\.bvh:4: expected a number in OFFSET"),
])
def test_bad_bvh_names_file_line_and_problem(tmp_path, text, message):
    with pytest.raises(FormatError, match=message):
        load_motion(write(tmp_path, text))


def chain_bvh(n_joints: int, n_frames: int = 2) -> str:
    """A chain: the root, n_joints - 2 joints each the child of the one before, an End Site."""
    out = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0",
           "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    for i in range(1, n_joints - 1):
        out += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    out += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * (n_joints - 1)
    width = 6 + 3 * (n_joints - 2)
    out += ["MOTION", f"Frames: {n_frames}", "Frame Time: 0.0333333"]
    out += [" ".join(["0"] * width)] * n_frames
    return "\n".join(out) + "\n"


def wide_bvh(n_joints: int, n_frames: int = 2) -> str:
    """A bush: the root with (n_joints - 1) / 2 children, each ending in an End Site."""
    out = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0",
           "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    kids = (n_joints - 1) // 2
    for i in range(1, kids + 1):
        out += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation",
                "End Site", "{", "OFFSET 0 1 0", "}", "}"]
    out += ["}", "MOTION", f"Frames: {n_frames}", "Frame Time: 0.0333333"]
    out += [" ".join(["0"] * (6 + 3 * kids))] * n_frames
    return "\n".join(out) + "\n"


def test_a_30000_joint_chain_and_bush_load(tmp_path):
    # Parsing is linear in the file (about a second each here); a deep chain needs no
    # recursion. Timed in the issue, not here: no time limits in tests.
    chain = tmp_path / "chain.bvh"
    chain.write_text(chain_bvh(30_000))
    m = read_bvh(chain)
    assert m.skeleton.n_joints == 30_000
    assert m.skeleton.parents == (-1, *range(29_999))
    assert m.skeleton.names[-1] == "j29998_end" and m.n_channels == 6 + 3 * 29_998
    bush = tmp_path / "bush.bvh"
    bush.write_text(wide_bvh(30_001))
    sk = read_bvh(bush).skeleton
    assert sk.n_joints == 30_001 and len(sk.children(0)) == 15_000
    assert sk.children(sk.index("j15000")) == [sk.index("j15000_end")]


def test_a_5000_deep_chain_reads_writes_and_reads_back(tmp_path):
    p = tmp_path / "deep.bvh"
    p.write_text(chain_bvh(5_000, n_frames=3))
    m = read_bvh(p)
    assert m.skeleton.n_joints == 5_000 and m.n_frames == 3
    out = tmp_path / "back.bvh"
    write_bvh(m, out, units="m")
    back = read_bvh(out, units="m")
    assert back.skeleton == m.skeleton and back == m
