"""Host and origin checks, the token on reads and changes, and what errors reveal."""

import pytest
from fastapi.testclient import TestClient

from app.api.security import allowed_hosts, host_allowed, origin_allowed
from app.config import Settings
from app.main import create_app
from tests.app.conftest import BASE, upload_files


def test_another_host_name_is_refused(client):
    # DNS rebinding: a name that resolves to 127.0.0.1 but is not the server's.
    r = client.get("/api/sessions", headers={"Host": "evil.example:8000"})
    assert r.status_code == 421 and "host name" in r.json()["detail"]
    assert client.get("/api/sessions", headers={"Host": "localhost:8000"}).status_code == 200
    assert client.get("/api/sessions", headers={"Host": "[::1]:8000"}).status_code == 200


def test_changes_from_another_site_are_refused(client):
    url = "/api/sessions"
    files = upload_files("86_01.amc", "86.asf")
    for headers in ({"Origin": "https://evil.example"}, {"Origin": "null"},
                    {"Sec-Fetch-Site": "cross-site"}, {"Sec-Fetch-Site": "same-site"},
                    {"Origin": "http://127.0.0.1:8001"}):
        r = client.post(url, files=files, headers=headers)
        assert r.status_code == 403 and "p2v's own pages" in r.json()["detail"], headers
    assert client.get(url).json() == []  # nothing was planted
    # Reads from elsewhere are answered (the browser keeps the answer from the other site).
    assert client.get(url, headers={"Origin": "https://evil.example"}).status_code == 200
    own = client.post(url, files=files, headers={"Origin": BASE,
                                                 "Sec-Fetch-Site": "same-origin"})
    assert own.status_code == 201
    assert client.post(url, files=files).status_code == 201  # a script sends neither


@pytest.fixture
def locked(tmp_path):
    with TestClient(create_app(Settings(sessions=tmp_path / "s", token="s3cret")),
                    base_url=BASE) as c:
        yield c


def test_the_token_in_the_query_opens_reads_only(locked):
    assert locked.get("/api/sessions?token=s3cret").status_code == 200
    r = locked.post("/api/sessions?token=s3cret", files=upload_files("86_01.amc", "86.asf"))
    assert r.status_code == 401
    ok = locked.post("/api/sessions", files=upload_files("86_01.amc", "86.asf"),
                     headers={"Authorization": "Bearer s3cret"})
    assert ok.status_code == 201


def test_a_token_with_any_characters_is_just_wrong(locked):
    assert locked.get("/api/sessions?token=%C3%A9t%C3%A9").status_code == 401
    bad = "Bearer \xe9t\xe9".encode("latin-1")
    assert locked.get("/api/sessions", headers={"Authorization": bad}).status_code == 401


def test_the_api_description_is_behind_the_token(locked, client):
    assert locked.get("/openapi.json").status_code == 401
    assert locked.get("/docs").status_code == 401
    assert locked.get("/openapi.json?token=s3cret").json()["info"]["title"] == "p2v"
    assert "openapi.json?token=s3cret" in locked.get("/docs?token=s3cret").text
    assert client.get("/openapi.json").status_code == 200  # no token: open, as before


def test_errors_do_not_show_where_the_server_keeps_files(client, settings):
    sid = client.post("/api/sessions", files=[("files", ("a.bvh", b"HIERARCHY\nROOT x\n"))])
    assert sid.status_code == 422
    root = str(settings.sessions.resolve())
    assert root not in sid.json()["detail"] and "a.bvh" in sid.json()["detail"]


def test_nonsense_numbers_are_refused_up_front(derived):
    c, sid, _ = derived
    base = f"/api/sessions/{sid}"
    r = c.post(f"{base}/vocabulary/split", json={"primitive": 0, "segments": [1e20]})
    assert r.status_code == 422, r.text
    assert c.post(f"{base}/synthesize", json={"primitive": 0, "seed": -1}).status_code == 422
    assert c.post(f"{base}/synthesize", json={"primitive": 0, "frames": 10**9}
                  ).status_code == 422
    assert c.post(f"{base}/derive", json={"n": 10**12}).status_code == 422


def test_host_and_origin_rules():
    local = allowed_hosts("127.0.0.1", (8000,))
    assert host_allowed("127.0.0.1:8000", local) and host_allowed("LOCALHOST", local)
    assert not host_allowed("127.0.0.1.nip.io:8000", local) and not host_allowed(None, local)
    assert not host_allowed("127.0.0.1:9999", local)
    assert origin_allowed("http://localhost:8000", local, "localhost:8000")
    assert not origin_allowed("http://localhost:8000.evil", local, "x")
    public = allowed_hosts("127.0.0.1", (8000,), ("https://p2v.lab.example",))
    assert host_allowed("p2v.lab.example", public)
    assert origin_allowed("https://p2v.lab.example", public, "p2v.lab.example")
    anywhere = allowed_hosts("0.0.0.0", (8000,))
    assert host_allowed("10.1.2.3:8000", anywhere)
    assert origin_allowed("http://10.1.2.3:8000", anywhere, "10.1.2.3:8000")
    assert not origin_allowed("http://10.1.2.4:8000", anywhere, "10.1.2.3:8000")


def test_names_are_bounded_and_printable(client):
    files = upload_files("86_01.amc", "86.asf")
    r = client.post("/api/sessions", files=files, data={"name": "x" * 201})
    assert r.status_code == 422 and "at most 200 characters" in r.json()["detail"]
    r = client.post("/api/sessions", files=[("files", ("a" * 300 + ".bvh", b"HIERARCHY"))])
    assert r.status_code == 422 and "longer than 255 bytes" in r.json()["detail"]
    assert len(r.json()["detail"]) < 200
    r = client.post("/api/sessions", files=files, data={"name": " walk\x00\x1b[31m  twice\n"})
    assert r.status_code == 201 and r.json()["name"] == "walk[31m twice"
    r = client.get("/api/sessions/" + "x" * 5000)
    assert r.status_code == 404 and len(r.json()["detail"]) < 120
