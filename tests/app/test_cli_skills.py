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


def test_perform_with_physics(motion_01, tmp_path, capsys):
    pytest.importorskip("mujoco")
    from core.vocab.derive import VocabularyLearner

    vocab = VocabularyLearner().fit(motion_01.frames(0, 1500)).vocabulary_
    path = tmp_path / "v.json"
    vocab.save(path)
    out = tmp_path / "p.bvh"
    assert main(["perform", str(path), "P0", "-o", str(out), "--physics"]) == 0
    said = capsys.readouterr().out
    assert "physics: joint RMS" in said and "root supported" in said
    with np.load(tmp_path / "p.physics.npz") as z:
        assert z["qpos"].shape == z["reference"].shape
        assert z["qpos"].shape[1] == 63  # the CMU humanoid: free root (7) and 56 hinges
        assert float(z["fps"]) == 120.0
