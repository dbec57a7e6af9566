"""Each parameter table's bounds, refused with the same message at both doors: the command
line (one line, exit status 2) and HTTP (422)."""

from __future__ import annotations

import pytest

from app.cli import main
from app.parameters import flag
from core._validation import Interval, Options
from core.errors import ParameterError
from core.params import (
    CaptureParams,
    CarveParams,
    ClassifyParams,
    DeriveParams,
    ParamTable,
    PredictParams,
    Spec,
    SynthesisParams,
)
from tests.app.conftest import upload_files


def bad_values(spec: Spec) -> list[object]:
    """Values just outside what ``spec`` accepts."""
    out: list[object] = []
    for c in spec.constraints:
        if isinstance(c, Options) and spec.kind == "choice":
            out.append("nonsense")
        if not isinstance(c, Interval):
            continue
        one = 1 if c.kind == "int" else 0.5
        if c.low is not None:
            out.append(c.low if c.open_low else c.low - one)
        if c.high is not None:
            out.append(c.high + (c.step or one) if c.kind == "int" else c.high + one)
        if c.step:
            out.append((c.low or 0) + c.step + 1)
    if spec.kind in ("int", "float"):  # as both doors read them
        out = [(int if spec.kind == "int" else float)(v) for v in out]
    if spec.kind == "parsed":  # text its value type does not read
        out += ["abc", "-1s", "0", "2.5", "0s"]
    return [v for v in out if not any(_ok(k, v) for k in spec.constraints)]


def _ok(constraint, value) -> bool:
    return value is None if constraint is None else (
        isinstance(value, constraint) if isinstance(constraint, type)
        else constraint.accepts(value))


def message(table: type[ParamTable], name: str, value: object) -> str:
    with pytest.raises(ParameterError) as e:
        table(**{name: value})
    return str(e.value)


def cases(table: type[ParamTable], door: str) -> list[tuple[str, object]]:
    return [(s.name, v) for s in table.specs() if door in s.doors for v in bad_values(s)]


CLI = {
    # command line before the flag, per table; the table is checked before any file is read
    DeriveParams: ["derive", "missing.bvh", "-o", "v.json"],
    CaptureParams: ["capture", "missing", "-o", "m.bvh"],
    CarveParams: ["carve", "missing", "-o", "v.npz"],
    SynthesisParams: ["synthesize", "missing.json", "--primitive", "0", "-o", "s.bvh"],
    PredictParams: ["predict", "missing.json", "m.bvh", "--frame", "1"],
    ClassifyParams: ["classify", "missing.json", "m.bvh", "-o", "l.csv"],
}


@pytest.mark.parametrize("table", list(CLI), ids=lambda t: t.__name__)
def test_the_command_line_refuses_each_bound_in_one_line(table, capsys, tmp_path):
    found = cases(table, "cli")
    numeric = [s for s in table.specs() if s.kind in ("int", "float", "parsed")]
    assert found or not numeric  # every numeric parameter has a bound tested
    for name, value in found:
        argv = [*CLI[table], f"{flag(name)}={value}"]  # "-1s" is a value, not a flag
        assert main(argv) == 2, (name, value)
        cmd = CLI[table][0]
        err = capsys.readouterr().err
        assert err == f"p2v {cmd}: error: {message(table, name, value)}\n", (name, value)


@pytest.fixture(scope="module")
def session_client(tmp_path_factory):
    from fastapi.testclient import TestClient

    from app.config import Settings
    from app.main import create_app
    from tests.app.conftest import BASE

    settings = Settings(sessions=tmp_path_factory.mktemp("params") / "sessions")
    with TestClient(create_app(settings), base_url=BASE) as c:
        sid = c.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
        yield c, sid


HTTP = {DeriveParams: "derive", CaptureParams: "capture", SynthesisParams: "synthesize"}


@pytest.mark.parametrize("table", list(HTTP), ids=lambda t: t.__name__)
def test_http_refuses_each_bound_with_the_command_lines_message(table, session_client):
    client, sid = session_client
    found = cases(table, "http")
    assert found
    for name, value in found:
        body = {name: value, "primitive": 0} if table is SynthesisParams else {name: value}
        r = client.post(f"/api/sessions/{sid}/{HTTP[table]}", json=body)
        assert r.status_code == 422, (name, value, r.text)
        assert r.json()["detail"] == message(table, name, value), (name, value)
    # A capture's derivation parameters are checked at the door too.
    r = client.post(f"/api/sessions/{sid}/capture", json={"derive": {"n_neighbors": 0}})
    assert r.status_code == 422
    assert r.json()["detail"] == message(DeriveParams, "n_neighbors", 0)


def test_a_capture_request_with_resolution_130_is_refused_at_the_door(session_client):
    client, sid = session_client
    r = client.post(f"/api/sessions/{sid}/capture", json={"resolution": 130})
    assert r.status_code == 422
    assert r.json()["detail"] == ("The 'resolution' parameter of capture must be an int in "
                                  "[16, 512], a multiple of 4. Got 130 instead.")
    assert main(["capture", "missing", "-o", "m.bvh", "--resolution", "130"]) == 2


def test_older_names_work_at_both_doors(session_client, capsys):
    client, sid = session_client
    r = client.post(f"/api/sessions/{sid}/derive", json={"k": 0})
    assert r.json()["detail"] == message(DeriveParams, "n_neighbors", 0)
    assert main(["derive", "missing.bvh", "-o", "v.json", "--k", "0"]) == 2
    assert message(DeriveParams, "n_neighbors", 0) in capsys.readouterr().err
    assert main(["capture", "missing", "-o", "m.bvh", "--smooth", "-1"]) == 2
    assert message(CaptureParams, "smooth_s", -1.0) in capsys.readouterr().err


def test_docs_show_the_tables_names_defaults_and_help(session_client):
    client, _ = session_client
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    derive = schemas["DeriveRequest"]["properties"]
    for spec in DeriveParams.specs():
        if "http" not in spec.doors:
            assert spec.name not in derive
            continue
        assert derive[spec.name]["description"] == spec.describe()
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        assert derive[spec.name].get("default") == default, spec.name
    assert schemas["CaptureRequest"]["properties"]["resolution"]["default"] == 128
    assert schemas["CaptureRequest"]["properties"]["jobs"]["default"] == \
        CaptureParams().jobs


def test_a_new_parameter_is_one_field_and_appears_at_every_door():
    """What adding a derivation option takes: one field in the table. The flag, its help
    and default, and the request model's field follow from it."""
    import argparse
    import dataclasses

    from app.parameters import add_options, from_args, request_model
    from core.params import param

    @dataclasses.dataclass(frozen=True)
    class Wider(DeriveParams):
        min_gap_s: float = param(0.25, Interval("real", 0, None), unit="s",
                                 help="shortest pause between two movements")

    parser = argparse.ArgumentParser()
    add_options(parser, Wider)
    assert "--min-gap-s" in parser.format_help()
    assert "shortest pause between two movements [s] (default 0.25)" in \
        " ".join(parser.format_help().split())
    assert from_args(Wider, parser.parse_args(["--min-gap-s", "0.5"])).min_gap_s == 0.5
    model = request_model(Wider, "WiderRequest", "doc")
    assert model().model_dump()["min_gap_s"] == 0.25
    assert model.model_json_schema()["properties"]["min_gap_s"]["description"] == \
        "shortest pause between two movements [s] (default 0.25)"
    with pytest.raises(ParameterError, match="'min_gap_s' parameter of VocabularyLearner"):
        Wider.from_options(model(min_gap_s=-1.0).model_dump())


def test_the_learner_takes_the_tables_parameters_and_no_others():
    from core.vocab.derive import VocabularyLearner

    assert VocabularyLearner(n_samples=30).get_params() == {**DeriveParams.defaults(),
                                                            "n_samples": 30}
    with pytest.raises(TypeError, match=r"unexpected parameters \['colour'\]"):
        VocabularyLearner(colour="red")


def test_a_horizon_is_frames_or_seconds_at_both_doors(capsys):
    from app.parameters import request_model
    from core.horizon import Horizon

    assert PredictParams().horizon == Horizon(10, "frames")
    assert PredictParams(horizon="0.5s").horizon == Horizon(0.5, "s")
    model = request_model(PredictParams, "PredictRequest", "A prediction.")
    for body, want in (({"horizon": "0.5s"}, Horizon(0.5, "s")),
                       ({"horizon": 12}, Horizon(12, "frames")), ({}, Horizon(10, "frames"))):
        got = PredictParams.from_options(model(**body).model_dump(), door="http")
        assert got.horizon == want, body
    with pytest.raises(ParameterError) as e:
        PredictParams.from_options(model(horizon="-1s").model_dump(), door="http")
    assert str(e.value) == message(PredictParams, "horizon", "-1s")
    assert main([*CLI[PredictParams], "--horizon=-1s"]) == 2
    assert capsys.readouterr().err == f"p2v predict: error: {str(e.value)}\n"
    assert "--horizon N|SECONDSs" in _help(["predict", "--help"], capsys)


def _help(argv, capsys) -> str:
    with pytest.raises(SystemExit):
        main(argv)
    return capsys.readouterr().out
