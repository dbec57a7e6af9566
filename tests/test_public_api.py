import importlib

import pytest


@pytest.mark.parametrize("name", ["core", "core.io", "core.capture", "core.vocab",
                                  "app.viewer"])
def test_all_names_exist(name):
    mod = importlib.import_module(name)
    assert set(mod.__all__) <= set(dir(mod))


def test_core_never_imports_app():
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1] / "core"
    for path in root.rglob("*.py"):
        text = path.read_text()
        assert "import app" not in text and "from app" not in text, path


@pytest.mark.parametrize("name", ["core.params", "core.capturing", "core.parallel",
                                  "core.vocab.usecases",
                                  "core.vocab.synthesis", "core.vocab.prediction",
                                  "core.vocab.classification"])
def test_new_modules_declare_what_they_export(name):
    mod = importlib.import_module(name)
    assert mod.__all__ and set(mod.__all__) <= set(dir(mod))


def test_app_imports_no_private_core_module():
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[1] / "app"
    private = re.compile(r"(from|import) core(\.\w+)*\._\w+")
    for path in root.rglob("*.py"):
        assert not private.search(path.read_text()), path


def test_app_errors_are_not_core_errors():
    """The core library's hierarchy is its own; the app's errors sit beside it."""
    from app.cluster import ClusterError
    from app.errors import P2V_ERRORS, AppError
    from app.server import ServeError
    from app.services.jobs import JobConflict, JobNotFound
    from app.services.store import SessionNotFound, UploadRejected
    from app.services.vocab_service import NoVocabulary
    from app.viewer.viewer import ViewerError
    from core.errors import CoreError

    for err in (ServeError, JobConflict, JobNotFound, SessionNotFound, UploadRejected,
                NoVocabulary, ViewerError, ClusterError):
        assert issubclass(err, AppError) and not issubclass(err, CoreError), err
    assert set(P2V_ERRORS) == {CoreError, AppError}
