"""A vocabulary's save is one atomic unit: a crash at any step reads back the old or the new."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import core.io._text as text_io
from core.errors import FormatError
from core.vocab.derive import VocabularyLearner
from core.vocab.vocabulary import DOCUMENT, load_vocabulary
from tests.utils.synthetic import repeated_behaviours

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def vocab():
    motion, _ = repeated_behaviours(blocks=False)
    return VocabularyLearner(method="zfunction").fit(motion).vocabulary_


class Crash(BaseException):
    """Stands for the process dying: nothing after it runs (BaseException skips handlers)."""


@pytest.mark.parametrize("crash_at", [0, 1, 2])
def test_a_save_interrupted_at_any_rename_reads_back_old_or_new(vocab, tmp_path, monkeypatch,
                                                                crash_at):
    path = vocab.save(tmp_path / "v.json")
    new = vocab.rename(0, "swing")
    real, calls = os.replace, []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) > crash_at:
            raise Crash
        real(src, dst)

    monkeypatch.setattr(text_io.os, "replace", replace)
    try:
        new.save(path)
    except Crash:
        pass
    monkeypatch.setattr(text_io.os, "replace", real)
    back = load_vocabulary(path)
    # Crash before the first rename: the old; after the sidecar (whose document wins over
    # the stale JSON) or after both: the new.
    expected = vocab if crash_at == 0 else new
    assert back.primitive_names == expected.primitive_names
    assert [e.description for e in back.history] == [e.description for e in expected.history]
    np.testing.assert_array_equal(back.primitive_labels, expected.primitive_labels)
    assert len(calls) == min(crash_at + 1, 2)


def test_the_arrays_file_alone_is_a_vocabulary(vocab, tmp_path):
    path = vocab.rename(1, "step").save(tmp_path / "v.json")
    alone = tmp_path / "elsewhere" / "copy.npz"
    alone.parent.mkdir()
    alone.write_bytes(path.with_suffix(".npz").read_bytes())
    back = load_vocabulary(alone)
    assert back.primitive_names[1] == "step"
    assert back.to_dict() == load_vocabulary(path).to_dict()


def test_a_hand_edited_json_of_the_same_revision_is_read(vocab, tmp_path):
    path = vocab.save(tmp_path / "v.json")
    doc = json.loads(path.read_text())
    doc["primitives"][0]["name"] = "by hand"
    path.write_text(json.dumps(doc))
    assert load_vocabulary(path).primitive_names[0] == "by hand"


def test_a_vocabulary_saved_before_revisions_still_loads(vocab, tmp_path):
    path = vocab.save(tmp_path / "v.json")
    with np.load(path.with_suffix(".npz")) as f:
        arrays = {k: f[k] for k in f.files if k != DOCUMENT}
    np.savez_compressed(path.with_suffix(".npz"), **arrays)
    assert load_vocabulary(path).to_dict() == vocab.to_dict()
    with pytest.raises(FormatError, match="no vocabulary document"):
        load_vocabulary(path.with_suffix(".npz"))


CHILD = """
import sys
from core.vocab.vocabulary import load_vocabulary
path = sys.argv[1]
v = load_vocabulary(path)
i = 0
while True:
    v = v.rename(0, f"n{i}")
    v.save(path)
    print(i, flush=True)
    i += 1
"""


def test_a_killed_saver_always_leaves_a_readable_vocabulary(vocab, tmp_path):
    path = vocab.save(tmp_path / "v.json")
    rng = np.random.default_rng(0)
    for _ in range(4):
        proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], cwd=ROOT,
                                stdout=subprocess.PIPE, text=True)
        first = proc.stdout.readline()  # it is saving in a loop now
        assert first.strip().isdigit()
        time.sleep(float(rng.uniform(0.0, 0.3)))
        proc.send_signal(signal.SIGKILL)
        done = [int(x) for x in proc.stdout.read().split()]
        proc.wait()
        last = done[-1] if done else int(first)
        back = load_vocabulary(path)
        # The save that was running when it died either landed whole or not at all.
        assert back.primitive_names[0] in (f"n{last}", f"n{last + 1}")
        assert back.history[-1].description == "rename primitive 0"
        np.testing.assert_array_equal(back.primitive_labels, vocab.primitive_labels)
