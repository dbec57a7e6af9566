import numpy as np
import pytest

from app.cli import main


@pytest.fixture(scope="module")
def cyclic_vocab(tmp_path_factory):
    from core.io import save_motion
    from tests.utils.synthetic import repeated_behaviours

    folder = tmp_path_factory.mktemp("skills")
    motion, _ = repeated_behaviours(blocks=False)
    src = folder / "m.csv"
    save_motion(motion, src)
    vocab = folder / "v.json"
    assert main(["derive", str(src), "--fps", "60", "--method", "zfunction", "-o",
                 str(vocab)]) == 0
    return src, vocab


def test_perform_writes_the_program(cyclic_vocab, tmp_path, capsys):
    from core.io import load_motion

    _, vocab = cyclic_vocab
    capsys.readouterr()
    out = tmp_path / "prog.csv"
    assert main(["perform", str(vocab), "primitive A x2; P1; B0", "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert said.startswith(f"wrote {out}: 3 steps (P0 primitive A x2; P1 primitive B; "
                           "B0 behaviour A), ")
    assert "end regions reached" in said
    m = load_motion(out, fps=60, radians=True)
    assert m.channels == ("a.rx", "a.ry", "b.rx", "c.rz")
    assert m.n_frames > 100 and np.all(np.isfinite(m.values))
    # From a file, with a comment and new lines.
    prog = tmp_path / "walk.txt"
    prog.write_text("# two circles\nP0\nP0\n")
    assert main(["perform", str(vocab), f"@{prog}", "-o", str(tmp_path / "f.csv")]) == 0
    assert "2 steps (P0 primitive A; P0 primitive A)" in capsys.readouterr().out


def test_a_bad_program_exits_2_naming_the_column(cyclic_vocab, tmp_path, capsys):
    _, vocab = cyclic_vocab
    capsys.readouterr()
    out = str(tmp_path / "x.csv")
    assert main(["perform", str(vocab), "P0; kick(at=)", "-o", out]) == 2
    assert capsys.readouterr().err == ("p2v perform: error: column 13: expected a number (an "
                                       "adverb coordinate), got ')'\n")
    # Grammar first: a syntax error is reported without reading the vocabulary.
    assert main(["perform", str(tmp_path / "none.json"), "P0 x3 x2", "-o", out]) == 2
    assert "column 7: expected '(', 'xN' or ';' after a step" in capsys.readouterr().err
    assert main(["perform", str(vocab), "kick", "-o", out]) == 2
    assert "column 1: no primitive or behaviour named 'kick'" in capsys.readouterr().err
    assert main(["perform", str(vocab), "@" + str(tmp_path / "none.txt"), "-o", out]) == 2
    assert "cannot read the program file" in capsys.readouterr().err


def test_synthesize_at_adverbs(cyclic_vocab, tmp_path, capsys):
    from core.io import load_motion

    _, vocab = cyclic_vocab
    capsys.readouterr()
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["synthesize", str(vocab), "--primitive", "0", "--at", "1.5", "-o",
                 str(a)]) == 0
    assert "primitive 0 (primitive A) at 1.5" in capsys.readouterr().out
    assert main(["synthesize", str(vocab), "--primitive", "0", "--at", "-1.5", "-o",
                 str(b)]) == 0
    va, vb = (load_motion(p, fps=60, radians=True).values for p in (a, b))
    n = min(len(va), len(vb))
    assert np.abs(va[:n] - vb[:n]).max() > 1e-3  # the adverb changes the motion
    assert main(["synthesize", str(vocab), "--behavior", "0", "--at", "1", "-o",
                 str(a)]) == 2
    assert "--at sets a primitive's adverbs" in capsys.readouterr().err
    assert main(["synthesize", str(vocab), "--primitive", "0", "--at", "1,2,3,4", "-o",
                 str(a)]) == 2
    assert "adverb axes; got 4 coordinates (1,2,3,4)" in capsys.readouterr().err
    assert main(["synthesize", str(vocab), "--primitive", "0", "--at", "x", "-o",
                 str(a)]) == 2
    assert "numbers separated by commas" in capsys.readouterr().err


@pytest.fixture(scope="module")
def cmu_vocab(motion_01, tmp_path_factory):
    from core.vocab.derive import VocabularyLearner

    vocab = VocabularyLearner().fit(motion_01.frames(0, 1500)).vocabulary_
    path = tmp_path_factory.mktemp("cmu") / "v.json"
    vocab.save(path)
    return path


def test_perform_with_physics(cmu_vocab, tmp_path, capsys):
    pytest.importorskip("mujoco")
    out = tmp_path / "p.bvh"
    assert main(["perform", str(cmu_vocab), "P0", "-o", str(out), "--physics"]) == 0
    said = capsys.readouterr().out
    assert "physics: joint RMS" in said and "root supported" in said
    with np.load(tmp_path / "p.physics.npz") as z:
        assert z["qpos"].shape == z["reference"].shape
        assert z["qpos"].shape[1] == 63  # the CMU humanoid: free root (7) and 56 hinges
        assert float(z["fps"]) == 120.0


def test_export_writes_a_library_with_qpos_for_two_humanoids(cmu_vocab, tmp_path, capsys):
    import json

    pytest.importorskip("mujoco")
    out = tmp_path / "SKILLS"
    assert main(["export", str(cmu_vocab), "-o", str(out), "--robot", "cmu", "--robot",
                 "gymnasium", "--rate", "30", "--map", "right_knee=-0.5*rtibia.rx"]) == 0
    said = capsys.readouterr().out
    assert "qpos for cmu: 56 of 63 qpos entries driven, at 30 Hz" in said
    assert "qpos for gymnasium: 17 of 24 qpos entries driven, at 30 Hz" in said
    doc = json.loads((out / "manifest.json").read_text())
    gym = next(q for q in doc["qpos"] if q["robot"] == "gymnasium")
    assert gym["map"]["right_knee"] == {"channel": "rtibia.rx", "scale": -0.5, "offset": 0.0}
    rows = (out / gym["files"][0]["csv"]).read_text().splitlines()
    assert rows[0].split(",")[:2] == ["time", "root.x"] and len(rows[0].split(",")) == 25
    assert float(rows[2].split(",")[0]) == pytest.approx(1 / 30)  # rows[1] is t = 0
    with np.load(out / gym["files"][0]["npz"], allow_pickle=False) as z:
        assert z["qpos"].shape == (len(rows) - 1, 24)
    assert (out / "runtime.py").is_file()


def test_export_refuses_a_robot_the_channels_do_not_fit(cyclic_vocab, tmp_path, capsys):
    _, vocab = cyclic_vocab
    capsys.readouterr()
    assert main(["export", str(vocab), "-o", str(tmp_path / "S"), "--robot", "gymnasium"]) == 2
    assert "no joint of the model matches a channel by name" in capsys.readouterr().err
    assert main(["export", str(vocab), "-o", str(tmp_path / "S"), "--robot", "nao"]) == 2
    assert "a robot is one of ['cmu', 'gymnasium'] or an MJCF file (.xml); got 'nao'" in \
        capsys.readouterr().err
    assert main(["export", str(vocab), "-o", str(tmp_path / "S")]) == 0
    assert "3 skills" in capsys.readouterr().out
