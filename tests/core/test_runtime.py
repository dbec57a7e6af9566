import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core import runtime
from core.vocab.derive import VocabularyLearner
from core.vocab.forward import ForwardModels
from core.vocab.skill_library import export_skills
from tests.utils.synthetic import repeated_behaviours

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    motion, _ = repeated_behaviours(blocks=False)
    vocab = VocabularyLearner(method="zfunction").fit(motion).vocabulary_
    models = ForwardModels().fit(vocab)
    folder = tmp_path_factory.mktemp("skills") / "SKILLS"
    export_skills(models, folder)
    return vocab, models, folder


def test_the_runtime_imports_only_numpy_scipy_and_the_standard_library():
    tree = ast.parse((ROOT / "core" / "runtime.py").read_text())
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            roots.add((node.module or "").split(".")[0])
    assert roots - set(sys.stdlib_module_names) == {"numpy", "scipy"}


def test_a_round_trip_gives_the_synthesis(library):
    vocab, models, folder = library
    lib = runtime.SkillLibrary.load(folder)
    assert lib.channels == vocab.channels and lib.fps == vocab.fps
    assert [s.name for s in lib.skills] == list(vocab.primitive_names)
    for p in range(vocab.n_primitives):
        want = models.synthesize(p).values
        got = lib.skill(p).run()
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert lib.skill("P1") is lib.skill(1) is lib.skill(vocab.primitive_names[1])
    with pytest.raises(runtime.RuntimeError_, match=r"no skill 'kick'; the library has P0 "):
        lib.skill("kick")


def test_the_library_is_plain_arrays_and_json(library):
    vocab, _, folder = library
    doc = json.loads((folder / "manifest.json").read_text())
    assert doc["schema"] == "p2v.skills" and doc["version"] == 1
    assert doc["units"]["angles"] == "rad" and doc["fps"] == vocab.fps
    assert doc["channels"] == list(vocab.channels)
    assert [b["primitives"] for b in doc["behaviors"]] == \
        [list(b.primitives) for b in vocab.behaviors]
    for path in folder.rglob("*.npz"):
        with np.load(path, allow_pickle=False) as z:
            assert all(z[k].dtype != object for k in z.files)
    assert (folder / "runtime.py").read_bytes() == (ROOT / "core" / "runtime.py").read_bytes()
    assert not list(folder.rglob(".*"))  # no temporary file left


def test_the_library_runs_in_a_fresh_interpreter_without_p2v(library, tmp_path):
    vocab, models, folder = library
    np.save(tmp_path / "want.npy", models.synthesize(0).values)
    # -I: no PYTHONPATH, no current folder; and p2v itself refused (it may be installed
    # in this interpreter's site-packages, which has numpy and scipy).
    script = (
        "import sys, importlib.abc\n"
        "class NoP2v(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] in ('core', 'app', 'bench', 'tests'):\n"
        "            raise ImportError(f'{name} is p2v: the runtime must not need it')\n"
        "sys.meta_path.insert(0, NoP2v())\n"
        f"sys.path.insert(0, {str(folder)!r})\n"
        "import numpy as np\n"
        "from runtime import SkillLibrary\n"
        f"lib = SkillLibrary.load({str(folder)!r})\n"
        "got = lib.skill(0).run()\n"
        f"want = np.load({str(tmp_path / 'want.npy')!r})\n"
        "mods = sorted({m.split('.')[0] for m in sys.modules})\n"
        "assert 'core' not in mods and 'app' not in mods, mods\n"
        "print(float(np.abs(got - want).max()))\n")
    out = subprocess.run([sys.executable, "-I", "-c", script], capture_output=True,
                         text=True, cwd=tmp_path, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout) <= 1e-9


def test_a_controller_ticks_at_any_rate(library):
    _, _, folder = library
    skill = runtime.SkillLibrary.load(folder).skill(0)
    frames = skill.run()
    same = skill.controller(skill.fps)
    ticks = np.array([same.tick() for _ in range(len(frames) - 1)])
    np.testing.assert_allclose(ticks, frames[1:], atol=1e-12)
    fast = skill.controller(4 * skill.fps)
    ticks = np.array([fast.tick() for _ in range(4 * (len(frames) - 1))])
    np.testing.assert_allclose(ticks[3::4], frames[1:], atol=1e-12)  # every 4th: a step
    np.testing.assert_allclose(ticks[1::4], 0.5 * (frames[:-1] + frames[1:]), atol=1e-12)
    assert fast.done and np.allclose(fast.tick(), frames[-1])
    with pytest.raises(runtime.RuntimeError_, match="positive number of Hz; got -1"):
        skill.controller(-1)


def test_a_folder_that_is_not_a_library_says_so(tmp_path):
    with pytest.raises(runtime.RuntimeError_, match="give the folder p2v export wrote"):
        runtime.SkillLibrary.load(tmp_path)
    (tmp_path / "manifest.json").write_text('{"schema": "other"}')
    with pytest.raises(runtime.RuntimeError_, match="is not a p2v.skills version 1 manifest"):
        runtime.SkillLibrary.load(tmp_path)
