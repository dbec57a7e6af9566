import pytest
from hypothesis import given
from hypothesis import strategies as st

from core.errors import ParameterError
from core.horizon import MAX_FRAMES, Horizon


@pytest.mark.parametrize("text, unit, value", [
    (10, "frames", 10), ("10", "frames", 10), (" 12 frames", "frames", 12),
    ("0.5s", "s", 0.5), ("0.25 s", "s", 0.25), ("1S", "s", 1.0), (".1sec", "s", 0.1),
])
def test_frames_and_seconds_are_read(text, unit, value):
    h = Horizon.parse(text)
    assert (h.unit, h.value) == (unit, value)


def test_seconds_count_frames_at_the_motions_rate():
    assert Horizon.parse("0.5s").frames(120.0) == 60
    assert Horizon.parse("0.5s").frames(30.0) == 15
    assert Horizon.parse("0.25s").frames(30.0) == 8  # 7.5 rounds to even: 8
    assert Horizon.parse("0.001s").frames(30.0) == 1  # at least one frame
    assert Horizon.parse("10").frames(30.0) == Horizon.parse(10).frames(120.0) == 10
    assert str(Horizon.parse("0.5s")) == "0.5s" and str(Horizon.parse(10)) == "10"


@pytest.mark.parametrize("bad, says", [
    ("abc", "a horizon is frames (e.g. 10) or seconds with an s (e.g. 0.5s); got 'abc'."),
    ("-1s", "a horizon is frames (e.g. 10) or seconds with an s (e.g. 0.5s), longer than 0; "
            "got '-1s'."),
    ("0", "longer than 0; got '0'."),
    (-3, "longer than 0; got -3."),
    ("2.5", "a horizon in frames is a whole number from 1 to 10000 (for seconds write 2.5s); "
            "got 2.5."),
    (MAX_FRAMES + 1, "a whole number from 1 to 10000; got 10001."),
    ("601s", "a horizon in seconds is at most 600 s; got 601s."),
    (True, "got True."),
    ("1 m", "got '1 m'."),
])
def test_anything_else_is_refused_saying_what_a_horizon_is(bad, says):
    with pytest.raises(ParameterError) as e:
        Horizon.parse(bad)
    assert str(e.value).endswith(says)


@given(st.floats(0.01, 600.0), st.sampled_from([24.0, 30.0, 60.0, 120.0]))
def test_seconds_round_to_the_nearest_frame_and_read_back(seconds, fps):
    h = Horizon.parse(f"{seconds!r}s")
    assert h.frames(fps) == max(1, round(seconds * fps))
    assert abs(h.frames(fps) / fps - seconds) <= max(0.5 / fps, 1 / fps - seconds) + 1e-12
    assert Horizon.parse(str(h)) == h
