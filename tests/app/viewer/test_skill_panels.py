from types import SimpleNamespace

import numpy as np
import pytest


@pytest.fixture(scope="module")
def viewer_state(derived):
    import viser

    from app.viewer.adverb_panel import fill_adverb_choices, populate_adverb_tab
    from app.viewer.program_panel import populate_program_tab
    from app.viewer.state import ClientState
    from app.viewer.viewer import Viewer

    c, sid, _ = derived
    viewer = Viewer(port=0)
    viewer.attach(c.app.state.store, c.app.state.vocab, c.app.state.synthesis)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    state = ClientState(client=SimpleNamespace(scene=server.scene, gui=server.gui),
                        session=sid)
    actions = []
    populate_program_tab(state, lambda a, s, kw: actions.append((a, kw)))
    populate_adverb_tab(state, lambda a, s, kw: actions.append((a, kw)))
    fill_adverb_choices(state, c.app.state.vocab.get(sid))
    try:
        yield viewer, state, actions
    finally:
        server.stop()
        viewer.stop()


def test_the_program_panel_performs_and_shows_the_program(viewer_state):
    from app.viewer.program_panel import run_program

    viewer, state, actions = viewer_state
    state.program.text.value = "P0 x2; P1"
    run_program(viewer, state, {"program": state.program.text.value})
    info = state.program.info.content
    assert info.startswith("Performed P0 ")
    assert "as the stick figure" in info and "end regions reached" in info
    frames = state.playback.synth_figure.frames
    assert frames.ndim == 3 and frames.shape[2] == 3 and len(frames) > 50
    run_program(viewer, state, {"program": "P0; P1(at="})
    said = state.program.info.content
    assert said.startswith("**Not done:** column 11") and "expected a number" in said


def _settle(actions, n, timeout=3.0):
    """Wait for viser's update callbacks (they run on its thread pool)."""
    import time

    end = time.monotonic() + timeout
    while len(actions) < n and time.monotonic() < end:
        time.sleep(0.02)
    time.sleep(0.1)  # and for any that should not have come


def test_the_adverb_sliders_queue_one_job_while_dragged(viewer_state):
    from app.viewer.adverb_panel import run_adverbs

    viewer, state, actions = viewer_state
    assert state.adverbs.choice.value.startswith("P0 ")
    # Filling the choices (a new vocabulary) starts nothing.
    _settle(actions, 1, timeout=0.3)
    assert actions == []
    for v in (0.5, 1.0, 1.5):  # a drag: three updates before the worker runs
        state.adverbs.sliders[0].value = v
    _settle(actions, 1)
    assert actions == [("adverbs", {})]
    run_adverbs(viewer, state, {})
    info = state.adverbs.info.content
    assert info.startswith(r"P0 at (1\.5,0,0) as the stick figure") and "Axes move 1: " in info
    first = state.playback.synth_figure.frames.copy()
    state.adverbs.sliders[0].value = -1.5  # the next drag queues again
    _settle(actions, 2)
    assert actions == [("adverbs", {})] * 2
    run_adverbs(viewer, state, {})
    other = state.playback.synth_figure.frames
    n = min(len(first), len(other))
    assert np.abs(first[:n] - other[:n]).max() > 0.01  # metres: the figure moves otherwise
