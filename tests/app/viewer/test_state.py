"""A tab's state is written only under its lock, and each panel keeps every control it
builds in its frozen dataclass of handles."""

import dataclasses
import threading
from types import SimpleNamespace

import numpy as np
import pytest

from app.viewer.state import ClientState, Playback, StateLock, UnlockedWriteError


def test_a_write_without_the_lock_is_refused_with_how_to_fix_it():
    state = ClientState(client=None)
    with pytest.raises(UnlockedWriteError,
                       match=r"^ClientState\.session was written without the tab's lock .*"
                             r"inside `with state\.lock:`"):
        state.session = "s1"
    with pytest.raises(UnlockedWriteError, match=r"^Playback\.frame was written"):
        state.playback.frame = 3
    assert state.session is None and state.playback.frame == 0  # nothing was written
    with state.lock:
        state.session = "s1"
        state.playback.frame = 3  # the same lock guards the playback state
    state.playback.update(clock=2.5, speed=2.0)
    assert (state.session, state.playback.frame, state.playback.clock,
            state.playback.speed) == ("s1", 3, 2.5, 2.0)


def test_the_lock_held_by_another_thread_does_not_let_this_one_write():
    state = ClientState(client=None)
    taken, release = threading.Event(), threading.Event()

    def hold():
        with state.lock:
            taken.set()
            release.wait(5)

    t = threading.Thread(target=hold)
    t.start()
    taken.wait(5)
    try:
        assert not state.lock.held()
        with pytest.raises(UnlockedWriteError):
            state.playback.clock = 1.0
    finally:
        release.set()
        t.join()
    with state.lock, state.lock:  # re-entrant: a handler may call a helper that takes it
        state.playback.clock = 1.0
        assert state.lock.held()
    assert not state.lock.held()


def test_collections_change_only_by_assignment():
    state = ClientState(client=None)
    assert isinstance(state.selected, frozenset) and isinstance(state.checked, frozenset)
    with pytest.raises(AttributeError):
        state.selected.add(1)  # type: ignore[attr-defined]
    with state.lock:
        state.selected |= {1, 2}
    assert state.selected == {1, 2}


def test_a_snapshot_is_a_copy_that_refuses_writes():
    lock = StateLock()
    pb = Playback(lock)
    pb.update(playing=4, frame=7, clock=7.5)
    snap = pb.snapshot()
    assert (snap.playing, snap.frame, snap.clock) == (4, 7, 7.5)
    pb.update(frame=8)
    assert snap.frame == 7
    with lock, pytest.raises(UnlockedWriteError, match="or on a snapshot"):
        snap.frame = 9


class _Recorder:
    """A GUI api that remembers every control it makes (folders included)."""

    def __init__(self, gui):
        self._gui, self.made = gui, []

    def __getattr__(self, name):
        attr = getattr(self._gui, name)
        if not name.startswith("add_"):
            return attr

        def add(*args, **kwargs):
            handle = attr(*args, **kwargs)
            self.made.append(handle)
            return handle
        return add


def _values(handles):
    out = []
    for f in dataclasses.fields(handles):
        v = getattr(handles, f.name)
        out.extend(v if isinstance(v, tuple) else [v])
    return out


@pytest.fixture(scope="module")
def server():
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


def _panels():
    from app.viewer.adverb_panel import populate_adverb_tab
    from app.viewer.clusters_panel import populate_clusters_tab
    from app.viewer.curves_panel import populate_curves_tab
    from app.viewer.humanoid_panel import populate_humanoid_tab
    from app.viewer.program_panel import populate_program_tab
    from app.viewer.synthesis_panel import populate_synthesis_tab
    from app.viewer.timeline_panel import populate_timeline_tab

    return {"clusters": lambda st, act: populate_clusters_tab(st, [("s1", "walk")], act),
            "timeline": populate_timeline_tab, "curves": populate_curves_tab,
            "synthesis": populate_synthesis_tab, "program": populate_program_tab,
            "adverbs": populate_adverb_tab, "humanoid": populate_humanoid_tab}


@pytest.mark.parametrize("panel", sorted(_panels()))
def test_a_panel_keeps_every_control_it_builds_in_its_frozen_handles(server, panel):
    from viser._gui_handles import CommandHandle, _GuiHandle

    gui = _Recorder(server.gui)
    state = ClientState(client=SimpleNamespace(gui=gui, scene=server.scene), session="s1")
    handles = _panels()[panel](state, lambda *a: None)
    assert getattr(state, panel) is handles  # the state holds the panel's handles
    values = _values(handles)
    kept = {id(v) for v in values}
    # The timeline's frame slider is remade with each vocabulary: the state holds it.
    extra = {id(state.timeline_slider)} if panel == "timeline" else set()
    assert gui.made and {id(h) for h in gui.made} == kept - {id(getattr(handles, "act", None))
                                                             } | extra
    for f in dataclasses.fields(handles):
        if f.name != "act":
            v = getattr(handles, f.name)
            assert all(isinstance(x, _GuiHandle | CommandHandle)
                       for x in (v if isinstance(v, tuple) else [v])), f.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(handles, dataclasses.fields(handles)[0].name, None)


def test_the_capture_panel_keeps_every_control_it_builds(server, tiny_session, tmp_path):
    from viser._gui_handles import _GuiHandle

    from app.viewer.capture_panel import populate_capture_tab
    from core.capture.pipeline import capture
    from core.capture.record import load_record, record_capture, save_record
    from core.capture.session import open_session

    record = load_record(save_record(record_capture(capture(open_session(tiny_session),
                                                            keep_intermediate=True)),
                                     tmp_path / "c.npz"))
    gui = _Recorder(server.gui)
    state = ClientState(client=SimpleNamespace(gui=gui, scene=server.scene))
    handles = populate_capture_tab(state, record, lambda *a: None)
    assert state.capture is handles
    assert {id(h) for h in gui.made} == {id(v) for v in _values(handles)}
    assert all(isinstance(v, _GuiHandle) for v in _values(handles))


@pytest.fixture(scope="module")
def tab(derived, server):
    """A viewer and one tab with every panel, as a browser's connection builds it."""
    from app.viewer.viewer import Viewer

    c, sid, _ = derived
    viewer = Viewer(port=0)
    viewer.attach(c.app.state.store, c.app.state.vocab, c.app.state.synthesis)
    camera = SimpleNamespace(position=None, look_at=None)
    state = ClientState(client=SimpleNamespace(gui=server.gui, scene=server.scene,
                                               camera=camera), session=sid)
    for populate in _panels().values():
        populate(state, viewer._act)
    state.humanoid.on.value = False  # the stick figure: no retargeting, quick
    try:
        yield viewer, state, c.app.state.vocab.get(sid)
    finally:
        viewer.stop()


def test_the_handlers_and_the_player_write_under_the_lock(tab):
    """Every action and tick runs on a state that refuses unlocked writes: any that
    forgot the lock would raise here instead of passing."""
    viewer, state, vocab = tab
    viewer.redraw(state)
    assert "segments" in state.clusters.status.content
    viewer._do("pick", state, {"segment": 1})
    assert state.selected == {1} and state.playback.playing == 1
    assert state.playback.figure is not None
    viewer._do("speed", state, {"value": "2x"})
    viewer._do("loop", state, {"value": False})
    assert state.playback.speed == 2.0 and state.playback.loop is False
    before = state.playback.clock
    for tick in range(1, 6):
        viewer._tick(state, tick)  # the player's work for this tab
    assert state.playback.clock > before
    a = int(vocab.bounds[2][0])
    viewer._do("seek_global", state, {"frame": a + 1})
    assert state.playback.playing == 2 and state.playback.frame == 1
    viewer._do("transport", state, {"key": "▶"})
    assert state.playback.frame == 2 and state.clusters.play.value is False
    viewer._do("tick", state, {"primitive": 0, "value": True})
    assert state.checked == {0}
    viewer._do("tick", state, {"primitive": 0, "value": False})
    assert state.checked == frozenset()
    viewer._do("color", state, {"value": "behaviour"})
    assert state.color_by == "behaviour"
    viewer._do("synthesize", state, {"choice": state.synthesis.choice.value})
    assert state.playback.synth_figure is not None
    frame = state.playback.synth_frame
    viewer._tick(state, 1)
    assert state.playback.synth_frame == (frame + 1) % len(state.playback.synth_figure.frames)
    viewer._do("clear_synthesis", state, {})
    viewer._do("clear", state, {})
    assert state.selected == frozenset() and state.playback.playing is None
    assert np.isfinite(state.playback.clock)
