import importlib

import pytest


@pytest.mark.parametrize("name", ["core", "core.io", "core.capture", "app.viewer"])
def test_all_names_exist(name):
    mod = importlib.import_module(name)
    assert set(mod.__all__) <= set(dir(mod))


def test_core_never_imports_app():
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1] / "core"
    for path in root.rglob("*.py"):
        text = path.read_text()
        assert "import app" not in text and "from app" not in text, path
