import dataclasses

import pytest

from core._validation import Interval
from core.errors import ParameterError
from core.params import CaptureParams, CarveParams, DeriveParams, ParamTable, SynthesisParams

TABLES = [DeriveParams, CaptureParams, CarveParams, SynthesisParams]


@pytest.mark.parametrize("table", TABLES)
def test_every_parameter_has_help_and_a_valid_default(table):
    for spec in table.specs():
        assert spec.help and spec.constraints, spec.name
    assert table() == table(**table.defaults())  # the defaults pass their own checks


def test_the_learner_takes_its_defaults_and_checks_from_the_table():
    from core.vocab.derive import VocabularyLearner

    assert VocabularyLearner().get_params() == DeriveParams().to_dict()
    assert VocabularyLearner._constraints == DeriveParams.constraints()


def test_capture_smoothing_default_is_the_pipelines():
    from core.capture.reapply import SMOOTH_S

    assert CaptureParams().smooth_s == SMOOTH_S


def test_a_table_is_frozen_and_refuses_bad_values_with_the_house_message():
    p = DeriveParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.n_samples = 3  # type: ignore[misc]
    with pytest.raises(ParameterError, match=r"^The 'n_neighbors' parameter of "
                       r"VocabularyLearner must be an int in \[1, inf\)\. Got 0 instead\.$"):
        DeriveParams(n_neighbors=0)
    with pytest.raises(ParameterError, match=r"^The 'resolution' parameter of capture must be "
                       r"an int in \[16, 512\], a multiple of 4\. Got 130 instead\.$"):
        CaptureParams(resolution=130)
    with pytest.raises(ParameterError, match="'method' parameter of VocabularyLearner must be "
                       "one of 'auto', 'kcs', 'angles', 'zfunction'. Got 'x' instead."):
        DeriveParams(method="x")


def test_from_options_takes_older_names_defaults_for_none_and_refuses_unknown_ones():
    p = DeriveParams.from_options({"n": 30, "k": 7, "max_shift": 0, "gap": None})
    assert p.changed() == {"n_samples": 30, "n_neighbors": 7, "max_shift_s": 0}
    with pytest.raises(ParameterError, match=r"VocabularyLearner has no parameter 'colour'\. "
                       r"Parameters: \['behaviors', "):
        DeriveParams.from_options({"colour": "red"})
    # n_jobs is the command line's alone: the server decides how many processes a job takes.
    with pytest.raises(ParameterError, match="no parameter 'n_jobs'"):
        DeriveParams.from_options({"n_jobs": 2}, door="http")
    assert DeriveParams.from_options({"n_jobs": 2}, door="cli").n_jobs == 2


def test_channels_given_as_one_string_or_a_list_become_a_tuple():
    assert DeriveParams(channels="lhumerus.rx, rhumerus.*,").channels == ("lhumerus.rx",
                                                                          "rhumerus.*")
    assert DeriveParams(channels=["a", "b"]).channels == ("a", "b")
    assert DeriveParams().channels is None


def test_spec_kinds_and_descriptions():
    specs = {s.name: s for s in DeriveParams.specs()}
    assert specs["n_samples"].kind == "int" and specs["gap"].kind == "float"
    assert specs["method"].kind == "choice" and specs["method"].choices[0] == "auto"
    assert specs["channels"].kind == "names"
    assert {s.name: s for s in CaptureParams.specs()}["track"].kind == "bool"
    assert specs["min_run_s"].describe() == "shortest behaviour run [s] (default 2)"
    assert specs["threshold"].describe().endswith("overrides gap)")  # None: no default shown


def test_an_interval_with_a_step_accepts_only_multiples():
    iv = Interval("int", 16, 512, step=4)
    assert iv.accepts(128) and iv.accepts(16) and not iv.accepts(130) and not iv.accepts(12)
    assert str(iv) == "an int in [16, 512], a multiple of 4"


def test_a_new_table_needs_nothing_but_its_fields():
    from core.params import param

    @dataclasses.dataclass(frozen=True)
    class Tiny(ParamTable):
        OWNER = "tiny"
        width: int = param(3, Interval("int", 1, 9), help="how wide")

    assert Tiny.from_options({"width": 4}).width == 4
    with pytest.raises(ParameterError, match="'width' parameter of tiny must be an int in "
                       r"\[1, 9\]. Got 10 instead."):
        Tiny(width=10)
