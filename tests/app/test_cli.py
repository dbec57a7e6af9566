import json
import subprocess
import sys

from app.cli import main


def test_info_json(amc_01, capsys):
    assert main(["info", str(amc_01), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 4579 and out["fps"] == 120
    assert len(out["channels"]) == 62 and out["joints"][0] == "root"


def test_info_text(bvh_files, capsys):
    assert main(["info", str(bvh_files[0])]) == 0
    out = capsys.readouterr().out
    assert "frames    69" in out and "fps       30" in out


def test_convert_amc_to_bvh_and_csv(amc_01, tmp_path, capsys):
    bvh = tmp_path / "a.bvh"
    assert main(["convert", str(amc_01), str(bvh)]) == 0
    assert main(["info", str(bvh), "--json"]) == 0
    capsys.readouterr()
    csv = tmp_path / "a.csv"
    assert main(["convert", str(bvh), str(csv)]) == 0
    assert csv.read_text().startswith("root.tx,root.ty,root.tz,root.rz")


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0\n")
    proc = subprocess.run([sys.executable, "-m", "app", "info", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.bvh:4" in lines[0] and "Traceback" not in proc.stderr


def test_derive_writes_vocabulary_and_labels(tmp_path, capsys):
    from core.io import save_motion
    from tests.utils.synthetic import repeated_behaviours

    motion, _ = repeated_behaviours(blocks=False)
    src = tmp_path / "m.csv"
    save_motion(motion, src)
    out = tmp_path / "v.json"
    labels = tmp_path / "labels.csv"
    assert main(["derive", str(src), "--fps", "60", "-o", str(out), "--method", "zfunction",
                 "--labels-out", str(labels)]) == 0
    text = capsys.readouterr().out
    assert "3 primitives" in text and "behaviours" in text
    doc = json.loads(out.read_text())
    assert [p["id"] for p in doc["primitives"]] == [0, 1, 2]
    assert {"id", "name"} <= set(doc["behaviors"][0])
    rows = labels.read_text().splitlines()
    assert rows[0] == "frame,segment,primitive,behavior"
    assert len(rows) == motion.n_frames + 1


def test_synthesize_predict_classify(tmp_path, capsys):
    from core.io import save_motion
    from tests.utils.synthetic import repeated_behaviours

    motion, _ = repeated_behaviours(blocks=False)
    src = tmp_path / "m.csv"
    save_motion(motion, src)
    vocab = tmp_path / "v.json"
    assert main(["derive", str(src), "--fps", "60", "-o", str(vocab)]) == 0
    out = tmp_path / "p0.csv"
    assert main(["synthesize", str(vocab), "--primitive", "0", "-o", str(out)]) == 0
    assert "end region reached" in capsys.readouterr().out
    assert out.read_text().startswith("a.rx,a.ry,b.rx,c.rz")
    assert main(["synthesize", str(vocab), "--behavior", "0", "--from", f"{src}:10",
                 "--fps", "60", "--frames", "120", "-o", str(tmp_path / "b.npz")]) == 0
    assert main(["predict", str(vocab), str(src), "--fps", "60", "--frame", "30"]) == 0
    text = capsys.readouterr().out
    assert "constant velocity" in text
    # The vocabulary's own motion: predicted by models that did not see the frame.
    assert "own motion: models built without segment" in text
    other = tmp_path / "other.csv"
    save_motion(motion.frames(0, motion.n_frames - 1), other)
    assert main(["predict", str(vocab), str(other), "--fps", "60", "--frame", "30"]) == 0
    assert "own motion" not in capsys.readouterr().out
    labels = tmp_path / "labels.csv"
    assert main(["classify", str(vocab), str(src), "--fps", "60", "-o", str(labels)]) == 0
    rows = labels.read_text().splitlines()
    assert rows[0] == "frame,primitive,behavior" and len(rows) == motion.n_frames + 1
    assert main(["synthesize", str(vocab), "--primitive", "0", "--from", "nope", "-o",
                 str(out)]) == 2


def test_render_writes_a_playable_mp4(amc_09, asf_path, tmp_path, capsys):
    import cv2

    out = tmp_path / "walk.mp4"
    assert main(["render", str(amc_09), "--asf", str(asf_path), "--frames", "0:60",
                 "--size", "160x120", "-o", str(out)]) == 0
    assert "15 frames at 30 fps" in capsys.readouterr().out
    video = cv2.VideoCapture(str(out))
    n = 0
    while True:
        ok, frame = video.read()
        if not ok:
            break
        n += 1
        assert frame.shape == (120, 160, 3)
    assert n == 15
    assert not list(tmp_path.glob(".*partial*"))  # no half-written file left


def test_render_refuses_a_vocabulary_without_a_skill(tmp_path, capsys):
    vocab = tmp_path / "v.json"
    vocab.write_text("{}")
    assert main(["render", str(vocab), "-o", str(tmp_path / "x.mp4")]) == 2
    assert "--primitive ID or --behavior ID" in capsys.readouterr().err
    assert main(["render", str(vocab), "--size", "big", "--primitive", "0",
                 "-o", str(tmp_path / "x.mp4")]) == 2
    assert "WIDTHxHEIGHT" in capsys.readouterr().err


def test_derive_flags_default_to_the_learners_defaults():
    """The command line and the API (which leaves unset options to the learner) derive
    with the same parameters."""
    from app.cli import build_parser
    from app.services.tasks import DERIVE_OPTIONS
    from core.vocab.derive import VocabularyLearner

    args = build_parser().parse_args(["derive", "x.csv", "-o", "v.json"])
    defaults = VocabularyLearner().get_params()
    differ = {flag: (getattr(args, flag), defaults[param])
              for flag, param in DERIVE_OPTIONS.items() if getattr(args, flag) != defaults[param]}
    assert differ == {}
