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
                          capture_output=True, text=True, check=False)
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
    # A horizon in seconds counts frames at the motion's rate: 0.25 s at 60 fps.
    assert main(["predict", str(vocab), str(other), "--fps", "60", "--frame", "30",
                 "--horizon", "0.25s"]) == 0
    assert "15-frame (0.25s) prediction from frame 30" in capsys.readouterr().out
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
    """The command line and the API (which leaves unset options to the table) derive
    with the same parameters: the flags are made from the table the learner takes its
    defaults from."""
    from app.cli import build_parser
    from app.parameters import from_args
    from core.params import DeriveParams
    from core.vocab.derive import VocabularyLearner

    args = build_parser().parse_args(["derive", "x.csv", "-o", "v.json"])
    assert from_args(DeriveParams, args) == DeriveParams()
    assert DeriveParams().to_dict() == VocabularyLearner().get_params()
    # Older spellings still work, hidden from --help.
    args = build_parser().parse_args(["derive", "x.csv", "-o", "v.json", "--n", "30", "--k",
                                      "7", "--max-shift", "0", "--min-run", "1.5"])
    assert from_args(DeriveParams, args).changed() == {
        "n_samples": 30, "n_neighbors": 7, "max_shift_s": 0.0, "min_run_s": 1.5}


def test_every_option_has_help():
    """``p2v COMMAND -h`` explains every option and argument of every command."""
    import argparse

    from app.cli import build_parser

    missing = []

    def walk(parser: argparse.ArgumentParser, name: str) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if getattr(action, "alias_of", None):  # an older spelling, hidden on purpose
                continue
            if not action.help or action.help == argparse.SUPPRESS:
                missing.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
            if isinstance(action, argparse._SubParsersAction):
                for sub, p in action.choices.items():
                    walk(p, f"{name} {sub}")

    walk(build_parser(), "p2v")
    assert missing == []


class _Terminal:
    """A stream that says it is a terminal and keeps what is written."""

    def __init__(self) -> None:
        self.text = ""

    def isatty(self) -> bool:
        return True

    def write(self, s: str) -> int:
        self.text += s
        return len(s)

    def flush(self) -> None:
        pass


def test_progress_redraws_one_line_on_a_terminal():
    from app.progress import Progress

    now = [100.0]
    term = _Terminal()
    with Progress("derive", stream=term, clock=lambda: now[0]) as bar:
        bar(0.0, "segmenting")
        now[0] += 0.05
        bar(0.1, "too soon: not drawn")
        now[0] += 10.0
        bar(0.5, "embedding")
        now[0] += 10.0
        bar(1.0, "done")
    lines = term.text.split("\r")[1:]
    assert len(lines) == 3 and term.text.startswith("\r") and term.text.endswith("\n")
    assert "\n" not in "".join(lines)[:-1]  # one line, redrawn in place
    assert lines[0].startswith("derive [....................]   0% segmenting")
    assert "[##########..........]  50% embedding" in lines[1]
    assert lines[1].rstrip().endswith("0:10 elapsed, 0:10 left")
    assert lines[2].startswith("derive [####################] 100% done")
    assert lines[2].rstrip().endswith("0:20 elapsed")
    assert len(lines[1]) == len(lines[2].rstrip("\n"))  # padded over the longer line


def test_progress_is_silent_when_not_a_terminal():
    import io

    from app.progress import Progress

    piped = io.StringIO()
    with Progress("capture", stream=piped) as bar:
        bar(0.5, "frame 1 of 2")
        bar(1.0, "done")
    assert piped.getvalue() == ""


def _make_session_cmd(amc_01, out) -> list[str]:
    return [sys.executable, "-m", "app", "make-session", str(amc_01), "-o", str(out),
            "--cameras", "2", "--size", "64x48", "--frames", "0:2", "--jobs", "1"]


def test_make_session_piped_prints_no_bar(amc_01, tmp_path):
    """Piped (a log, CI), a long command's stderr holds no progress bar."""
    import os

    proc = subprocess.run(_make_session_cmd(amc_01, tmp_path / "s"), capture_output=True,
                          text=True, env={**os.environ, "MUJOCO_GL": "egl"}, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stderr and "%" not in proc.stderr
    assert proc.stdout.startswith(f"wrote {tmp_path / 's'}: 2 cameras, frames 0:2")


def test_make_session_on_a_terminal_shows_what_it_does(amc_01, tmp_path):
    import os
    import pty
    import select

    master, slave = pty.openpty()
    proc = subprocess.Popen(_make_session_cmd(amc_01, tmp_path / "s"), stdout=subprocess.PIPE,
                            stderr=slave, env={**os.environ, "MUJOCO_GL": "egl"})
    os.close(slave)
    seen = b""
    while True:
        ready, _, _ = select.select([master], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # the child closed the terminal
                chunk = b""
            if not chunk:
                break
            seen += chunk
        elif proc.poll() is not None:
            break
    os.close(master)
    assert proc.wait(timeout=60) == 0
    text = seen.decode()
    assert "\rmake-session [" in text and "100%" in text and "elapsed" in text
    assert "building the humanoid" in text or "rendering" in text


def test_is_vocabulary_by_suffix_and_by_the_document_member(tmp_path):
    import numpy as np

    from app.cli import is_vocabulary
    from core.io import save_motion
    from core.motion import Motion

    np.savez(tmp_path / "v.npz", document=np.frombuffer(b"{}", dtype=np.uint8),
             features=np.zeros((2, 2)))
    save_motion(Motion(np.zeros((3, 1)), ["a.rx"], 30.0), tmp_path / "m.npz")
    (tmp_path / "broken.npz").write_text("not a zip")
    assert is_vocabulary(str(tmp_path / "v.npz"))
    assert is_vocabulary(str(tmp_path / "V.JSON"))  # by its suffix: load_vocabulary checks
    assert not is_vocabulary(str(tmp_path / "m.npz"))
    assert not is_vocabulary(str(tmp_path / "broken.npz"))  # the motion reader says why
    assert not is_vocabulary(str(tmp_path / "walk.bvh"))


def test_a_vocabulary_npz_alone_works_wherever_a_vocabulary_goes(tmp_path, capsys):
    """The sidecar .npz holds the whole vocabulary: synthesize, predict, classify and
    render take it alone; a motion given as the vocabulary is refused in one line."""
    import shutil

    from core.io import save_motion
    from tests.utils.synthetic import repeated_behaviours

    motion, _ = repeated_behaviours(blocks=False)
    src = tmp_path / "m.csv"
    save_motion(motion, src)
    assert main(["derive", str(src), "--fps", "60", "-o", str(tmp_path / "v.json")]) == 0
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(tmp_path / "v.npz", alone / "v.npz")
    vocab = str(alone / "v.npz")
    capsys.readouterr()
    assert main(["synthesize", vocab, "--primitive", "0", "-o", str(tmp_path / "p.csv")]) == 0
    assert "end region reached" in capsys.readouterr().out
    assert main(["predict", vocab, str(src), "--fps", "60", "--frame", "30"]) == 0
    assert "constant velocity" in capsys.readouterr().out
    assert main(["classify", vocab, str(src), "--fps", "60", "-o",
                 str(tmp_path / "l.csv")]) == 0
    assert main(["render", vocab, "-o", str(tmp_path / "x.mp4")]) == 2
    assert "is a vocabulary: give --primitive ID or --behavior ID" in capsys.readouterr().err
    motion_npz = tmp_path / "m.npz"
    save_motion(motion, motion_npz)
    assert main(["classify", str(motion_npz), str(src), "-o", str(tmp_path / "l.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "m.npz is not a vocabulary" in err


def test_derive_a_folder_of_motions_writes_one_labels_file_each(tmp_path, capsys):
    import numpy as np

    from core.io import save_motion
    from core.motion import Motion
    from core.vocab.vocabulary import load_vocabulary
    from tests.utils.synthetic import repeated_behaviours

    motion, _ = repeated_behaviours(blocks=False)
    rng = np.random.default_rng(0)
    folder = tmp_path / "takes"
    folder.mkdir()
    save_motion(motion, folder / "take1.csv")
    save_motion(Motion(motion.values + 1e-6 * rng.standard_normal(motion.values.shape),
                       motion.channels, motion.fps), folder / "take2.csv")
    out = folder / "v.json"  # the vocabulary in the folder is no motion of it next time
    assert main(["derive", str(folder), "--fps", "60", "-o", str(out), "--method",
                 "zfunction", "--labels-out", str(tmp_path / "labels")]) == 0
    text = capsys.readouterr().out
    assert "take1.csv: 1170 frames, 18 segments" in text
    assert "2 motion(s): 2340 frames, 36 segments (zfunction)" in text
    assert "(take1.csv 6, take2.csv 6)" in text  # a primitive of both takes
    for name in ("take1", "take2"):
        rows = (tmp_path / "labels" / f"{name}.labels.csv").read_text().splitlines()
        assert rows[0] == "frame,segment,primitive,behavior" and len(rows) == 1171
        assert rows[1].startswith("0,")
    v = load_vocabulary(out)
    assert [f.name for f in v.files] == ["take1.csv", "take2.csv"]
    # Again, over the files by name and with a pattern; the folder now holds v.npz too.
    assert main(["derive", str(folder), "--fps", "60", "-o", str(tmp_path / "w.json"),
                 "--method", "zfunction", "--labels-out", str(tmp_path / "{name}.csv")]) == 0
    assert (tmp_path / "take2.csv").read_text().count("\n") == 1171


def test_derive_several_motions_refuses_one_labels_csv(tmp_path, capsys):
    from core.io import save_motion
    from tests.utils.synthetic import repeated_behaviours

    motion, _ = repeated_behaviours(blocks=False)
    for n in ("a", "b"):
        save_motion(motion, tmp_path / f"{n}.csv")
    code = main(["derive", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "-o",
                 str(tmp_path / "v.json"), "--labels-out", str(tmp_path / "l.csv")])
    assert code == 2
    err = capsys.readouterr().err
    assert "a collection writes one labels file per motion; give a folder" in err
    assert not (tmp_path / "v.json").exists()
