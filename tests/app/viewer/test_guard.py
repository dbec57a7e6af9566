"""The viewer is behind the API's token and refuses other hosts and origins."""

import httpx
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from app.viewer import Viewer
from app.viewer.guard import COOKIE, ViewerGuard

PROTOCOL = [f"viser-v{viser.__version__}"]


def open_socket(port: int, **headers: str):
    return connect(f"ws://127.0.0.1:{port}", subprotocols=PROTOCOL,
                   additional_headers=headers, open_timeout=5)


def refused(port: int, **headers: str) -> int:
    with pytest.raises(InvalidStatus) as e:
        open_socket(port, **headers).close()
    return e.value.response.status_code


@pytest.fixture(scope="module")
def locked():
    viewer = Viewer(port=0, token="s3cret")
    yield viewer
    viewer.stop()


def test_without_the_token_a_second_client_cannot_connect(locked):
    port = locked.port
    assert refused(port) == 401
    assert refused(port, Cookie=f"{COOKIE}=guess") == 401
    page = httpx.get(f"http://127.0.0.1:{port}/")
    assert page.status_code == 401 and "token" in page.text


def test_the_token_once_gives_a_cookie_that_opens_the_viewer(locked):
    port = locked.port
    assert locked.url == f"http://127.0.0.1:{port}/?token=s3cret"
    r = httpx.get(locked.url, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/"
    assert "HttpOnly" in r.headers["set-cookie"] and "s3cret" not in r.headers["set-cookie"]
    cookie = r.headers["set-cookie"].split(";")[0]
    assert httpx.get(f"http://127.0.0.1:{port}/", headers={"Cookie": cookie}).status_code == 200
    with open_socket(port, Cookie=cookie) as ws:
        assert ws.recv(timeout=10)  # the scene starts streaming
    assert httpx.get(f"http://127.0.0.1:{port}/?token=wrong").status_code == 401


@pytest.fixture(scope="module")
def open_viewer():
    viewer = Viewer(port=0)
    yield viewer
    viewer.stop()


def test_without_a_token_other_origins_and_hosts_are_refused(open_viewer):
    port = open_viewer.port
    assert refused(port, Origin="https://evil.example") == 403
    assert refused(port, Origin="null") == 403
    assert refused(port, Origin=f"http://127.0.0.1:{port + 1}") == 403
    assert httpx.get(f"http://127.0.0.1:{port}/", headers={"Host": "evil.example"}
                     ).status_code == 421
    with open_socket(port, Origin=f"http://localhost:{port}") as ws:
        assert ws.recv(timeout=10)
    with open_socket(port) as ws:  # a script, not a browser page
        assert ws.recv(timeout=10)


def test_the_guard_decides_from_host_origin_and_cookie():
    g = ViewerGuard("127.0.0.1", 8080, token="t")
    ok = {"Host": "127.0.0.1:8080", "Cookie": f"a=b; {COOKIE}={g.cookie}"}
    assert g.check("/", ok) is None
    assert g.check("/", {**ok, "Upgrade": "websocket", "Origin": "http://127.0.0.1:8080"}) is None
    assert g.check("/", {**ok, "Upgrade": "websocket", "Origin": "http://a.b"})[0] == 403
    assert g.check("/", {"Host": "[::1]:8080"})[0] == 401
    assert g.check("/?token=t", {"Host": "localhost:8080"})[0] == 303
    assert g.check("/?token=t", {"Host": "localhost:8080", "Upgrade": "websocket"})[0] == 401
    assert g.check("/?token=\u00e9", {"Host": "localhost:8080"})[0] == 401
    anywhere = ViewerGuard("0.0.0.0", 8080)
    assert anywhere.check("/", {"Host": "10.0.0.7:8080"}) is None
    assert anywhere.check("/", {"Host": "10.0.0.7:8080", "Upgrade": "websocket",
                                "Origin": "http://10.0.0.7:8080"}) is None
    assert anywhere.check("/", {"Host": "10.0.0.7:8080", "Upgrade": "websocket",
                                "Origin": "http://evil:8080"})[0] == 403


def test_the_viewer_checks_that_its_guard_is_in_the_path(open_viewer):
    # A guard that requests do not pass (as with a viser whose internals moved) is noticed.
    from app.viewer import guard

    port = open_viewer.port
    assert guard.verify("127.0.0.1", port, guard._GUARDS[port])
    assert not guard.verify("127.0.0.1", port, ViewerGuard("127.0.0.1", port))
