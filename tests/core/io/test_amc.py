import numpy as np
import pytest

from core.errors import FormatError
from core.io import load_motion, read_asf


def test_86_01_has_4579_frames_at_120_fps(motion_01):
    assert motion_01.n_frames == 4579
    assert motion_01.fps == 120
    assert motion_01.n_channels == 62


def test_frame_0_is_a_standing_person_with_feet_on_the_ground(motion_01):
    p = motion_01.positions()[0]  # (J, 3), metres, y up
    height = p[:, 1].max() - p[:, 1].min()
    assert 1.5 <= height <= 2.0
    sk = motion_01.skeleton
    feet = [sk.index(n) for n in ("ltoes_end", "rtoes_end", "lfoot", "rfoot")]
    assert np.all(np.abs(p[feet, 1]) < 0.12)
    head = p[sk.index("head_end"), 1]
    assert head == pytest.approx(p[:, 1].max())


def test_asf_lengths_become_metres(asf_path):
    asf = read_asf(asf_path)
    # CMU: length 0.45 means 1/0.45 file units per inch.
    assert asf.metres_per_unit == pytest.approx(0.0254 / 0.45)
    femur = asf.skeleton.offsets[asf.skeleton.index("ltibia")]
    assert np.linalg.norm(femur) == pytest.approx(7.95556 * 0.0254 / 0.45)


def test_the_asf_axis_is_honoured(asf_path):
    asf = read_asf(asf_path)
    # lfemur's axis is 0 0 20 XYZ: a rotation of 20 degrees about z.
    c = asf.skeleton.axes[asf.skeleton.index("lfemur")]
    np.testing.assert_allclose(c[:2, :2], [[np.cos(np.pi / 9), -np.sin(np.pi / 9)],
                                           [np.sin(np.pi / 9), np.cos(np.pi / 9)]], atol=1e-9)


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def first_frames(amc_01, n_lines):
    return "\n".join(amc_01.read_text().splitlines()[:n_lines]) + "\n"


def test_amc_needs_an_asf(tmp_path, amc_01):
    amc = write(tmp_path, "a.amc", first_frames(amc_01, 33))
    with pytest.raises(FormatError, match=r"no \.asf skeleton in .*pass --asf"):
        load_motion(amc)


def test_truncated_amc_names_the_frame(tmp_path, amc_01, asf_path):
    amc = write(tmp_path, "a.amc", first_frames(amc_01, 33 + 10))
    with pytest.raises(FormatError, match=r"a\.amc:\d+: frame 1 .* lacks bones .*truncated"):
        load_motion(amc, asf=asf_path)


def test_wrong_count_on_a_line(tmp_path, amc_01, asf_path):
    text = first_frames(amc_01, 33).replace("rtibia ", "rtibia 1.0 ")
    amc = write(tmp_path, "a.amc", text)
    with pytest.raises(FormatError, match=r"a\.amc:\d+: bone 'rtibia' needs 1 values \(rx\), "
                                          r"found 2"):
        load_motion(amc, asf=asf_path)


def test_text_where_a_number_belongs(tmp_path, amc_01, asf_path):
    text = first_frames(amc_01, 33).replace("lowerback -10.2994", "lowerback abc")
    amc = write(tmp_path, "a.amc", text)
    with pytest.raises(FormatError, match=r"a\.amc:6: expected a number in bone 'lowerback', "
                                          r"found 'abc'"):
        load_motion(amc, asf=asf_path)


def test_unknown_bone(tmp_path, amc_01, asf_path):
    text = first_frames(amc_01, 33).replace("lowerback", "tail")
    amc = write(tmp_path, "a.amc", text)
    with pytest.raises(FormatError, match=r"a\.amc:6: unknown bone 'tail'"):
        load_motion(amc, asf=asf_path)


def test_empty_files(tmp_path, asf_path):
    with pytest.raises(FormatError, match="the file is empty"):
        load_motion(write(tmp_path, "a.amc", ""), asf=asf_path)
    with pytest.raises(FormatError, match="no frames found"):
        load_motion(write(tmp_path, "b.amc", ":FULLY-SPECIFIED\n:DEGREES\n"), asf=asf_path)
    with pytest.raises(FormatError, match="the file is empty"):
        load_motion(write(tmp_path, "c.amc", "1\n"), asf=write(tmp_path, "e.asf", " \n"))


def test_missing_asf_file(tmp_path, amc_01):
    amc = write(tmp_path, "a.amc", first_frames(amc_01, 33))
    with pytest.raises(FormatError, match=r"nope\.asf: file not found"):
        load_motion(amc, asf=tmp_path / "nope.asf")


def chain_asf(n_bones: int) -> str:
    """An ASF whose bones b0..b(n-1) each hang off the one before."""
    out = [":units", "  length 0.45", "  angle deg", ":root", "   order TX TY TZ RX RY RZ",
           "   axis XYZ", "   position 0 0 0", "   orientation 0 0 0", ":bonedata"]
    for i in range(n_bones):
        out += ["  begin", f"     id {i + 1}", f"     name b{i}", "     direction 0 1 0",
                "     length 1", f"     axis 0 0 {i % 90} XYZ", "    dof rx ry rz",
                "    limits (-180 180)", "           (-180 180)", "           (-180 180)",
                "  end"]
    out += [":hierarchy", "  begin", "    root b0"]
    out += [f"    b{i} b{i + 1}" for i in range(n_bones - 1)] + ["  end"]
    return "\n".join(out) + "\n"


def test_an_asf_chain_of_5000_bones_loads_with_its_amc(tmp_path):
    # Linear in the bones (well under a second here; no time limit in tests).
    asf = write(tmp_path, "chain.asf", chain_asf(5_000))
    amc = write(tmp_path, "chain.amc", ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\n"
                + "".join(f"b{i} 1 2 3\n" for i in range(5_000)))
    m = load_motion(amc, asf=asf)
    sk = m.skeleton
    assert sk.n_joints == 5_002 and sk.parents == (-1, *range(5_001))
    assert sk.names[-1] == "b4999_end" and m.n_channels == 6 + 3 * 5_000
    # Each bone's axis is its own: 0 0 (i mod 90) degrees about z.
    c = sk.axes[sk.index("b37")]
    np.testing.assert_allclose(c[:2, :2], [[np.cos(np.radians(37)), -np.sin(np.radians(37))],
                                           [np.sin(np.radians(37)), np.cos(np.radians(37))]],
                               atol=1e-12)
    np.testing.assert_allclose(m.values[0, 6:9], np.radians([1, 2, 3]))
