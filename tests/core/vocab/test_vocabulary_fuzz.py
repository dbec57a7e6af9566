"""A damaged vocabulary file reads back whole or gives one FormatError line, nothing else."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.errors import FormatError
from core.vocab.derive import VocabularyLearner
from core.vocab.vocabulary import Vocabulary, load_vocabulary
from tests.utils.synthetic import repeated_behaviours


class Saved:
    """The files of one saved vocabulary (an object, so hypothesis does not print them)."""

    def __init__(self, folder):
        motion, _ = repeated_behaviours(blocks=False)
        vocab = VocabularyLearner(method="zfunction").fit(motion).vocabulary_.rename(0, "a")
        path = vocab.save(folder / "v.json")
        self.doc, self.arrays = path.read_bytes(), path.with_suffix(".npz").read_bytes()

    def __repr__(self) -> str:
        return "Saved()"


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    return Saved(tmp_path_factory.mktemp("v"))


def outcome(path) -> str:
    try:
        v = load_vocabulary(path)
    except FormatError as e:
        assert "\n" not in str(e) and str(path.name) in str(e), str(e)
        return "refused"
    assert isinstance(v, Vocabulary)
    v.to_dict()  # what every caller does next must work too
    return "loaded"


edits = st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255),
                           st.sampled_from(["set", "cut", "insert"])), min_size=1, max_size=4)


def mutate(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for where, value, how in ops:
        i = int(where * len(b)) if b else 0
        if how == "set" and b:
            b[i] = value
        elif how == "cut":
            del b[i:i + value]
        else:
            b[i:i] = bytes([value]) * (value % 7 + 1)
    return bytes(b)


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=edits, which=st.sampled_from(["json", "npz", "both"]))
def test_damaged_files_load_or_are_refused_in_one_line(saved, tmp_path, ops, which):
    doc, arrays = saved.doc, saved.arrays
    (tmp_path / "v.json").write_bytes(mutate(doc, ops) if which != "npz" else doc)
    (tmp_path / "v.npz").write_bytes(mutate(arrays, ops) if which != "json" else arrays)
    outcome(tmp_path / "v.json")


JUNK = [None, 0, -1, 10**30, 1e308, float("nan"), "x", "", [], {}, [[1]], True]


@pytest.mark.parametrize("key", ["fps", "frames", "channels", "primitives", "behaviors",
                                 "history", "redo", "meta_levels", "arrays", "root_position",
                                 "parameters", "source", "version"])
def test_every_field_with_a_wrong_type_is_refused_or_harmless(saved, tmp_path, key):
    doc, arrays = saved.doc, saved.arrays
    (tmp_path / "v.npz").write_bytes(arrays)
    for junk in JUNK:
        d = json.loads(doc)
        d[key] = junk
        d["revision"] = "hand edited"  # the JSON is read, not the sidecar's copy
        (tmp_path / "v.json").write_text(json.dumps(d))
        outcome(tmp_path / "v.json")


def test_a_sidecar_with_a_forged_shape_is_refused(saved, tmp_path):
    (tmp_path / "v.json").write_bytes(saved.doc)
    np.savez(tmp_path / "v.npz", bounds=np.zeros((3, 2), dtype=np.int64))
    assert outcome(tmp_path / "v.json") == "refused"
