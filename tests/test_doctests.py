"""The Examples sections of core's docstrings run as tests."""

import doctest
import importlib
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def modules_with_examples() -> list[str]:
    out = []
    for path in sorted((ROOT / "core").rglob("*.py")):
        if ">>> " in path.read_text(encoding="utf-8"):
            rel = path.relative_to(ROOT).with_suffix("")
            out.append(".".join(p for p in rel.parts if p != "__init__"))
    return out


def test_some_modules_have_examples():
    assert {"core.params", "core.manifold", "core.evaluate.noise"} <= set(modules_with_examples())


@pytest.mark.parametrize("name", modules_with_examples())
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0, result
