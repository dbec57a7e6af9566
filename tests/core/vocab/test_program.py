import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import DataError
from core.vocab.derive import VocabularyLearner
from core.vocab.forward import ForwardModels
from core.vocab.program import (
    ProgramError,
    ProgramSyntaxError,
    StepSpec,
    UnreachableStep,
    parse_program,
    perform,
    resolve_program,
)
from tests.utils.synthetic import repeated_behaviours


def test_the_issue_example_parses():
    prog = parse_program("walk x3; kick(at=0.8,0); punch")
    assert prog.steps == (StepSpec("walk", False, None, 3, 1),
                          StepSpec("kick", False, (0.8, 0.0), 1, 10),
                          StepSpec("punch", False, None, 1, 26))


def test_names_ids_quotes_repeats_and_comments():
    prog = parse_program('primitive A *2\n"x2 walk" (at=-1e-1) x4 # done\nP3;b1;;')
    assert prog.steps == (StepSpec("primitive A", False, None, 2, 1, 1),
                          StepSpec("x2 walk", False, (-0.1,), 4, 1, 2),
                          StepSpec("P3", True, None, 1, 1, 3),
                          StepSpec("b1", True, None, 1, 4, 3))
    with pytest.raises(ProgramSyntaxError, match=r"^line 2, column 9: expected a number"):
        parse_program("walk\nkick(at=)")


@pytest.mark.parametrize("text, column, expected", [
    ("walk x3; kick(at=); punch", 18, "a number (an adverb coordinate)"),
    ("kick(speed=2)", 6, "'at=' (the adverb coordinates) or ')'"),
    ("kick(at 1)", 9, "'=' after 'at'"),
    ("kick(at=1 2)", 11, "',' or ')' after the coordinates"),
    ("walk x3 x2", 9, "'(', 'xN' or ';' after a step"),
    ("walk; x3", 7, "a primitive or behaviour: a name, or an id such as P3 or B1"),
    ("walk @", 6, "a name, an id (P3, B1), '(', 'xN' or ';'"),
    ("walk x0", 6, "1 to 1000 repetitions"),
    ("walk * two", 8, "a whole number of repetitions after '*'"),
    (" ; ", 1, "a primitive or behaviour: a name, or an id such as P3 or B1"),
    ('""', 1, "a name between the quotes"),
])
def test_a_syntax_error_names_the_column_and_the_expected_token(text, column, expected):
    with pytest.raises(ProgramSyntaxError) as info:
        parse_program(text)
    assert info.value.column == column
    assert info.value.expected == expected
    assert str(info.value).startswith(f"column {column}: ")
    assert isinstance(info.value, DataError)  # the CLI exits 2, HTTP answers 422


def test_the_message_says_what_came():
    with pytest.raises(ProgramSyntaxError, match=r"^column 18: expected a number \(an adverb "
                                                 r"coordinate\), got '\)'$"):
        parse_program("walk x3; kick(at=); punch")
    with pytest.raises(ProgramSyntaxError, match="got the end of the program$"):
        parse_program("kick(at=1,")


_word = st.text(alphabet="abcdefghijklmnopqrstuvwz", min_size=1, max_size=6)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.lists(_word, min_size=1, max_size=3),
                          st.none() | st.lists(st.floats(-5, 5, allow_nan=False), min_size=1,
                                               max_size=3),
                          st.integers(1, 20)), min_size=1, max_size=6),
       st.sampled_from(["; ", ";", " ;  "]))
def test_written_programs_parse_back(steps, sep):
    parts, columns, pos = [], [], 1
    for words, at, rep in steps:
        text = " ".join(words)
        if at is not None:
            text += "(at=" + ",".join(repr(float(a)) for a in at) + ")"
        if rep > 1:
            text += f" x{rep}"
        columns.append(pos)
        parts.append(text)
        pos += len(text) + len(sep)
    prog = parse_program(sep.join(parts))
    assert [s.name for s in prog.steps] == [" ".join(w) for w, _, _ in steps]
    assert [s.at for s in prog.steps] == [None if a is None else tuple(a) for _, a, _ in steps]
    assert [s.repeat for s in prog.steps] == [r for _, _, r in steps]
    assert [s.column for s in prog.steps] == columns


@pytest.fixture(scope="module")
def cyclic():
    motion, _ = repeated_behaviours(blocks=False)
    vocab = VocabularyLearner(method="zfunction").fit(motion).vocabulary_
    vocab = vocab.rename(0, "circle").rename(2, "eight")
    return vocab, ForwardModels().fit(vocab)


def test_names_and_ids_resolve(cyclic):
    vocab, _ = cyclic
    steps = resolve_program("circle x2; CIRCLE; P1; eight(at=0.5); B0", vocab)
    assert [(s.kind, s.id, s.repeat) for s in steps] == [
        ("primitive", 0, 2), ("primitive", 0, 1), ("primitive", 1, 1), ("primitive", 2, 1),
        ("behavior", 0, 1)]
    assert steps[3].at == (0.5,)
    assert steps[2].label == "P1 primitive B"
    with pytest.raises(ProgramError, match=r"^column 7: no primitive or behaviour named "
                                           r"'kick'\. Names and ids: P0 'circle', P1 "
                                           r"'primitive B', P2 'eight', B0 'behaviour A'\.$"):
        resolve_program("P0 x2;kick", vocab)
    with pytest.raises(ProgramError, match=r"^column 1: no primitive P7; the vocabulary has "
                                           r"P0 to P2\."):
        resolve_program("P7", vocab)
    with pytest.raises(ProgramError, match="'at=' sets a primitive's adverbs; 'B0' is "
                                           "behaviour B0"):
        resolve_program("B0(at=1)", vocab)


def test_a_name_given_to_a_primitive_and_a_behaviour_must_be_an_id(cyclic):
    vocab, _ = cyclic
    both = vocab.rename_behavior(0, "circle")
    with pytest.raises(ProgramError, match=r"'circle' names more than one skill; write P0 or "
                                           r"B0 instead"):
        resolve_program("circle", both)


def _steps(values):
    return np.linalg.norm(np.diff(values, axis=0), axis=1)


def test_a_program_runs_its_steps_in_order_to_the_end(cyclic):
    vocab, models = cyclic
    perf = perform("circle; P1 x2; eight", models)
    assert perf.reached_end
    assert perf.labels == ("P0 circle", "P1 primitive B x2", "P2 eight")
    runs = perf.primitives[np.r_[True, np.diff(perf.primitives) != 0]]
    assert list(runs) == [0, 1, 2]
    assert sorted(set(perf.steps.tolist())) == [0, 1, 2]
    assert len(perf.switches) == 3  # circle -> B, B -> B, B -> eight
    # Each primitive runs about its typical length; the program is their sum plus the
    # transitions.
    lengths = [m.length for m in models.models_]
    moving = int(perf.transition.sum())
    assert len(perf.values) - moving == pytest.approx(lengths[0] + 2 * lengths[1] + lengths[2],
                                                      rel=0.15)
    # No jump where one hands over: at most 3 median steps.
    st_ = _steps(perf.values)
    for k in perf.switches:
        j = k
        while j < len(perf.transition) and perf.transition[j]:
            j += 1
        assert st_[k - 1:j].max() <= 3 * np.median(st_)


def test_a_transition_is_the_flow_pulling_towards_the_next_start(cyclic):
    vocab, models = cyclic
    # From halfway through B (channels 2 and 3 away from 0) to the start of the circle
    # (every channel 0): the posture glides over, nearer the circle's starts every frame.
    start = _halfway_through_b(vocab)
    perf = perform("circle", models, start=start)
    np.testing.assert_array_equal(perf.values[0], start)  # the first frame is the start
    assert len(perf.switches) == 0  # from a start posture: no hand-over between primitives
    moving = np.flatnonzero(perf.transition)
    assert len(moving) > 1 and moving[0] == 0
    starts = models.models_[0].flow.postures[models.models_[0].flow.starts]
    gap = np.array([np.min(np.linalg.norm(starts - perf.values[i], axis=1)) for i in moving])
    assert np.all(np.diff(gap) < 0)


def _halfway_through_b(vocab):
    a, b = vocab.bounds[vocab.primitives[1].segments[0]]
    return vocab.features[(a + b) // 2]


def test_an_unreachable_step_is_named(cyclic):
    vocab, models = cyclic
    with pytest.raises(UnreachableStep, match=r"^step 1 \(P0 circle, column 1\): its start is "
                                              r"unreachable from the start posture: after 2 "
                                              r"frames of transition the posture is still "
                                              r"[0-9.]+ rad from primitive P0's starts") as info:
        perform("circle; eight", models, start=_halfway_through_b(vocab), max_transition=2)
    assert info.value.step == 0


def test_a_behaviour_step_performs_its_primitives(cyclic):
    vocab, models = cyclic
    perf = perform("B0 x2", models)
    seq = list(vocab.behaviors[0].primitives)
    runs = perf.primitives[np.r_[True, np.diff(perf.primitives) != 0]]
    assert list(runs) == seq * 2
    assert perf.reached_end


def test_adverbs_in_a_program_change_the_motion(cyclic):
    vocab, models = cyclic
    plain = perform("circle", models).values
    wide = perform("circle(at=1.5)", models).values
    assert np.abs(wide[: len(plain)] - plain[: len(wide)]).max() > 1e-3
    with pytest.raises(ProgramError, match=r"^step 2 \(P0 circle, column 10\): primitive 0 has "
                                           r"\d adverb axes; got 4 coordinates \(1,0,0,1\)"):
        perform("eight x1;circle(at=1,0,0,1)", models)
    with pytest.raises(DataError, match="start posture has the vocabulary's 4 channels"):
        perform("circle", models, start=np.zeros(3))


def test_a_primitive_is_entered_at_the_speed_the_motion_arrived_with(cyclic):
    import copy
    import dataclasses

    from core.vocab.program import APPROACH_ACCEL, _speed

    vocab, models = cyclic
    # "eight" made to start fast, as 86_01's C does: its samples' first three steps 6x.
    m = models.models_[2]
    steps = m.flow.steps.copy()
    for i in range(3):
        steps[m.flow.starts + i] *= 6
    fast = copy.copy(models)
    fast.models_ = [*models.models_[:2],
                    dataclasses.replace(m, flow=dataclasses.replace(m.flow, steps=steps))]
    perf = perform("circle; eight; P1; eight x2", fast)
    assert perf.reached_end
    st_ = _steps(perf.values)
    assert len(perf.switches) == 4
    for k in perf.switches:
        j = k  # the next primitive's first frame of its own
        while j < len(perf.transition) and perf.transition[j]:
            j += 1
        pace = _speed(fast.models_[int(perf.primitives[j])].flow)
        # Its first step is at most one acceleration faster than the step that arrived,
        # and no step there is a jump.
        assert st_[j - 1] <= st_[j - 2] + APPROACH_ACCEL * pace + 1e-9
        assert st_[k - 1:j + 1].max() <= 3 * np.median(st_)
