import numpy as np
import pytest

from core.errors import FormatError
from core.io import load_motion, read_csv, save_motion


def test_csv_degrees_and_translations(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("frame,root.tx,root.rx\n0,1.5,90\n1,2.5,180\n")
    m = read_csv(p, fps=60)
    assert m.channels == ("root.tx", "root.rx") and m.fps == 60
    np.testing.assert_allclose(m.values, [[1.5, np.pi / 2], [2.5, np.pi]])
    r = read_csv(p, radians=True)
    assert r.values[0, 1] == 90 and r.fps == 120


def test_csv_round_trip(tmp_path, motion_01):
    m = motion_01.frames(0, 50)
    out = tmp_path / "m.csv"
    save_motion(m, out)
    back = load_motion(out, fps=120)
    assert back.channels == m.channels
    np.testing.assert_allclose(back.values, m.values, atol=1e-7)


def test_npz_round_trip_keeps_the_skeleton(tmp_path, motion_01):
    m = motion_01.frames(0, 20)
    out = tmp_path / "m.npz"
    save_motion(m, out)
    back = load_motion(out)
    assert back == m
    np.testing.assert_allclose(back.positions(), m.positions())


@pytest.mark.parametrize("text, message", [
    ("", "the file is empty"),
    ("a.rx,b.rx\n", "no data rows after the header"),
    ("1,2\n3,4\n", "expected a header row"),
    ("a.rx,b.rx\n1,2\n3\n", r"m\.csv:3: row has 1 values; the header has 2 columns"),
    ("a.rx,b.rx\n1,2\n3,q\n", r"m\.csv:3: expected a number in row, found 'q'"),
    ("a.rx,a.rx\n1,2\n", r"m\.csv:1: .*repeated"),
])
def test_bad_csv(tmp_path, text, message):
    p = tmp_path / "m.csv"
    p.write_text(text)
    with pytest.raises(FormatError, match=message):
        load_motion(p)


def test_bad_npz_and_unknown_suffix(tmp_path):
    p = tmp_path / "m.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(FormatError, match=r"m\.npz: not a readable \.npz"):
        load_motion(p)
    np.savez(p, values=np.zeros((2, 2)))
    with pytest.raises(FormatError, match=r"missing arrays \['channels', 'fps'\]"):
        load_motion(p)
    q = tmp_path / "m.fbx"
    q.write_text("x")
    with pytest.raises(FormatError, match=r"unknown motion format '\.fbx'; expected one of "
                                          r"\.amc \.bvh \.csv \.npz"):
        load_motion(q)


def test_no_half_written_files(tmp_path, motion_01):
    out = tmp_path / "m.bvh"
    out.write_text("precious")
    from core.motion import Motion

    with pytest.raises(FormatError, match="BVH needs a skeleton"):
        save_motion(Motion(np.zeros((2, 1)), ("a.rx",), 10), out)
    assert out.read_text() == "precious"
    assert [p.name for p in tmp_path.iterdir()] == ["m.bvh"]
