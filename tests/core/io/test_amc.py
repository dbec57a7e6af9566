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
