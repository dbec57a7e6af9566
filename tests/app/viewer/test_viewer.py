import socket

import numpy as np
from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app
from app.viewer import Viewer
from app.viewer.embedding_panel import embedding_positions
from app.viewer.state import EMBEDDING_CENTRE, EMBEDDING_SIZE, palette


def port_is_free(port: int) -> bool:
    with socket.socket() as s:
        # As servers bind (viser too): a closed connection's TIME_WAIT does not hold the port.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def test_viewer_serves_redirects_and_frees_its_port(tmp_path):
    viewer = Viewer(port=0)
    port = viewer.port
    try:
        assert not port_is_free(port)
        assert viewer.url == f"http://127.0.0.1:{port}"
        app = create_app(Settings(sessions=tmp_path / "s"), viewer=viewer)
        with TestClient(app, base_url="http://127.0.0.1:8000") as c:
            from tests.app.conftest import upload_files

            sid = c.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
            r = c.get(f"/api/sessions/{sid}/viewer", follow_redirects=False)
            assert r.status_code == 307 and r.headers["location"] == viewer.url
            assert viewer._preferred == sid
            assert c.get("/api/health").json()["viewer"] == viewer.url
    finally:
        viewer.stop()
    assert port_is_free(port)


def test_viewer_redirect_without_a_viewer_is_409(client):
    from tests.app.conftest import upload_files

    sid = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
    r = client.get(f"/api/sessions/{sid}/viewer", follow_redirects=False)
    assert r.status_code == 409 and "viewer is not running" in r.json()["detail"]


def test_embedding_fits_the_viewer_cube(derived):
    c, sid, _ = derived
    vocab = c.app.state.vocab.get(sid)
    pos = embedding_positions(vocab)
    assert pos.shape == (vocab.n_segments, 3)
    assert abs(pos - EMBEDDING_CENTRE).max() <= EMBEDDING_SIZE / 2 + 1e-9


def test_palette_colours_are_distinct():
    colours = palette(12)
    assert colours.shape == (12, 3)
    assert len({tuple(c) for c in colours}) == 12


def test_humanoid_geometry_poses_every_body():
    import numpy as np

    from app.viewer.humanoid_panel import HumanoidGeometry, segment_qpos
    from core.sim import load_humanoid

    geo = HumanoidGeometry(load_humanoid())
    assert len(geo.meshes) >= 40 and len(geo.bodies) == geo.model.nbody - 1
    pos, quat = geo.poses(geo.model.qpos0)
    assert pos.shape == (len(geo.bodies), 3) and np.allclose(np.linalg.norm(quat, axis=1), 1)
    q = np.tile(geo.model.qpos0, (5, 1))
    q[:, 0] += np.arange(5)
    moved = segment_qpos(q, 1, 4)
    assert moved.shape == (3, geo.model.nq) and moved[0, 0] == 0 and moved[2, 0] == 2


def test_capture_panel_draws_a_recorded_frame(tiny_session, tmp_path):
    from types import SimpleNamespace

    import viser

    from app.viewer.capture_panel import draw_capture_frame, populate_capture_tab
    from app.viewer.state import ClientState
    from core.capture.pipeline import capture
    from core.capture.record import load_record, record_capture, save_record
    from core.capture.session import open_session

    result = capture(open_session(tiny_session), keep_intermediate=True)
    record = load_record(save_record(record_capture(result), tmp_path / "c.npz"))
    assert record.n_frames == 4 and record.status == tuple(result.status)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        state = ClientState(client=SimpleNamespace(scene=server.scene, gui=server.gui))
        actions = []
        populate_capture_tab(state, record, lambda a, s, kw: actions.append((a, kw)))
        assert "4 frames captured" in state.capture.info.content
        draw_capture_frame(state, record, 2)
        assert state.capture.status.content.startswith(f"Frame {int(record.frames[2])}:")
    finally:
        server.stop()


def test_points_shrink_with_their_number_and_the_flat_view_faces_the_camera():
    from app.viewer.embedding_panel import point_radius

    assert point_radius(50) == 0.035 and point_radius(10) == 0.035
    assert point_radius(200) == 0.0175 and point_radius(5000) == 0.012
    from core.vocab.derive import VocabularyLearner
    from tests.utils.synthetic import repeated_behaviours

    vocab = VocabularyLearner(method="zfunction").fit(repeated_behaviours(blocks=False)[0]
                                                      ).vocabulary_
    flat = embedding_positions(vocab, flat=True)
    assert np.allclose(flat[:, 1], EMBEDDING_CENTRE[1])
    assert np.allclose(flat[:, [0, 2]], embedding_positions(vocab)[:, [0, 2]])


def test_the_legend_shows_each_colour_with_its_name_as_text():
    from app.viewer.embedding_panel import legend
    from core.vocab.derive import VocabularyLearner
    from tests.utils.synthetic import repeated_behaviours

    vocab = VocabularyLearner(method="zfunction").fit(repeated_behaviours(blocks=False)[0]
                                                      ).vocabulary_.rename(0, "<b>x</b>")
    rows = legend(vocab, "primitive").split("  \n")
    assert len(rows) == vocab.n_primitives + (1 if len(vocab.unassigned) else 0)
    for i, row in enumerate(rows[:vocab.n_primitives]):
        r, g, b = palette(vocab.n_primitives)[i]
        assert row.startswith(f'<span style="color: rgb({r}, {g}, {b})">■</span> P{i} ')
    assert "&lt;b&gt;x&lt;/b&gt;" in rows[0] and "<b>" not in rows[0]
    assert legend(vocab, "behaviour").split("  \n")[0].startswith('<span style="color: rgb(')


def test_every_action_a_panel_queues_has_a_handler():
    """The panels queue actions by name; the viewer's table has a handler for each, and
    refuses a name it does not know instead of doing nothing."""
    import pathlib
    import re

    import pytest

    from app.viewer.viewer import Viewer, ViewerError

    root = pathlib.Path(__file__).resolve().parents[3] / "app" / "viewer"
    queued = set()
    for path in root.glob("*.py"):
        queued |= set(re.findall(r'(?:act|_do)\(\s*"([a-z_]+)"', path.read_text()))
    assert {"seek_global", "capture_seek", "pick"} <= queued
    assert queued <= set(Viewer._HANDLERS), queued - set(Viewer._HANDLERS)

    class _State:
        session = None

    with pytest.raises(ViewerError, match="unknown viewer action 'dance'"):
        Viewer._do(object.__new__(Viewer), "dance", _State(), {})
