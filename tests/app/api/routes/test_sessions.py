import time

from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app
from tests.app.conftest import BASE, upload_files


def test_health(client):
    r = client.get("/api/health")
    assert r.status_code == 200 and r.json()["status"] == "ok"


def test_upload_list_get_delete(client, settings):
    r = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf"),
                    data={"name": "walking"})
    assert r.status_code == 201
    s = r.json()
    assert s["name"] == "walking" and s["state"] == "created"
    assert sorted(s["inputs"]) == ["86.asf", "86_01.amc"]
    assert s["viewer_url"].endswith(f"/api/sessions/{s['id']}/viewer")
    assert (settings.sessions / s["id"] / "session.json").is_file()
    assert [x["id"] for x in client.get("/api/sessions").json()] == [s["id"]]
    assert client.get(f"/api/sessions/{s['id']}").json()["id"] == s["id"]
    assert client.delete(f"/api/sessions/{s['id']}").status_code == 204
    assert client.get(f"/api/sessions/{s['id']}").status_code == 404
    assert not (settings.sessions / s["id"]).exists()


def leftovers(settings):
    """Every file under the sessions folder."""
    root = settings.sessions
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def test_refused_uploads_leave_nothing_behind(client, settings, tmp_path):
    before = leftovers(settings)
    cases = [
        (upload_files("86_01.amc"), 422, "needs exactly one .asf"),
        ([("files", ("notes.txt", b"hello"))], 422, "notes.txt: not a motion file"),
        ([("files", ("bad.bvh", b"HIERARCHY\nROOT a\n{\n OFFSET 0 0\n"))], 422, "bad.bvh:"),
        ([("files", ("empty.bvh", b""))], 422, "empty.bvh: the file is empty"),
        ([("files", (".hidden.bvh", b"x"))], 422, "unusable file name"),
    ]
    for files, status, words in cases:
        r = client.post("/api/sessions", files=files)
        assert r.status_code == status, r.text
        assert words in r.json()["detail"]
    r = client.post("/api/sessions", data={"name": "x"})
    assert r.status_code == 422 and "files" in r.json()["detail"]
    assert leftovers(settings) == before
    assert client.get("/api/sessions").json() == []


def test_upload_over_the_limit_is_413(tmp_path):
    settings = Settings(sessions=tmp_path / "s", max_upload=10_000)
    with TestClient(create_app(settings), base_url=BASE) as c:
        r = c.post("/api/sessions", files=upload_files("86_01.amc", "86.asf"))
        assert r.status_code == 413 and "--max-upload" in r.json()["detail"]
        assert c.get("/api/sessions").json() == []
    assert not any((settings.sessions / ".staging").glob("*/*"))


def test_unknown_ids_are_404(client):
    for url in ("/api/sessions/nope", "/api/jobs/nope", "/api/sessions/nope/vocabulary"):
        r = client.get(url)
        assert r.status_code == 404 and "nope" in r.json()["detail"]
    assert client.post("/api/sessions/nope/derive").status_code == 404


def test_derive_job_progress_and_events(client):
    sid = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
    r = client.post(f"/api/sessions/{sid}/derive", json={"k": 5, "method": "kcs"})
    assert r.status_code == 202
    job_id = r.json()["job_id"]
    again = client.post(f"/api/sessions/{sid}/derive")
    assert again.status_code == 409 and "already has job" in again.json()["detail"]
    body = client.get(f"/api/jobs/{job_id}/events").text  # streams until done
    events = [line for line in body.splitlines() if line.startswith("data: ")]
    assert len(events) >= 2 and '"state": "done"' in events[-1]
    job = client.get(f"/api/jobs/{job_id}").json()
    assert job["state"] == "done" and job["progress"] == 1.0 and job["error"] is None
    s = client.get(f"/api/sessions/{sid}").json()
    assert s["state"] == "derived" and s["has_vocabulary"]


def test_bad_derive_parameters_are_422(client):
    sid = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
    r = client.post(f"/api/sessions/{sid}/derive", json={"k": 0})
    assert r.status_code == 422
    assert r.json()["detail"] == ("The 'n_neighbors' parameter of VocabularyLearner must be an "
                                  "int in [1, inf). Got 0 instead.")
    r = client.post(f"/api/sessions/{sid}/derive", json={"colour": "red"})
    assert r.status_code == 422 and "colour" in r.json()["detail"]


def test_a_failing_job_is_reported(client, settings):
    sid = client.post("/api/sessions", files=[("files", ("still.csv",
                      b"a.rx,a.ry\n" + b"0,0\n" * 300))]).json()["id"]
    job_id = client.post(f"/api/sessions/{sid}/derive").json()["job_id"]
    job = client.app.state.jobs.wait(job_id)
    assert job["state"] == "failed" and "constant" in job["error"]
    assert client.get(f"/api/sessions/{sid}").json()["state"] == "failed"


def test_restart_finds_every_session_and_fails_interrupted_jobs(settings):
    with TestClient(create_app(settings), base_url=BASE) as c:
        ids = [c.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
               for _ in range(2)]
        job_id = c.post(f"/api/sessions/{ids[0]}/derive").json()["job_id"]
        # Stop the server while the job runs (the worker is killed with it).
        time.sleep(0.2)
    with TestClient(create_app(settings), base_url=BASE) as c:
        listed = {s["id"]: s for s in c.get("/api/sessions").json()}
        assert set(listed) == set(ids)
        job = c.get(f"/api/jobs/{job_id}").json()
        if job["state"] == "failed":  # it did not finish before the stop
            assert "server stopped" in job["error"]
            assert listed[ids[0]]["state"] == "failed"
        # It can be run again.
        again = c.post(f"/api/sessions/{ids[0]}/derive")
        assert again.status_code == 202
        assert c.app.state.jobs.wait(again.json()["job_id"])["state"] == "done"


def test_token_is_required_when_configured(tmp_path):
    settings = Settings(sessions=tmp_path / "s", token="s3cret")
    with TestClient(create_app(settings), base_url=BASE) as c:
        assert c.get("/api/sessions").status_code == 401
        assert c.get("/api/sessions", headers={"Authorization": "Bearer wrong"}).status_code == 401
        ok = c.get("/api/sessions", headers={"Authorization": "Bearer s3cret"})
        assert ok.status_code == 200
        assert c.get("/api/health?token=s3cret").status_code == 200


def test_index_page_is_served(client):
    r = client.get("/")
    assert r.status_code == 200 and "<title>p2v" in r.text
    assert client.get("/static/app.js").status_code == 200
    assert "/api/sessions" in client.get("/openapi.json").text


def test_a_crashed_worker_fails_its_job_and_is_replaced(client):
    import os
    import signal

    sid = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
    runner = client.app.state.jobs
    job_id = client.post(f"/api/sessions/{sid}/derive").json()["job_id"]
    deadline = time.monotonic() + 30
    while job_id not in runner._running and time.monotonic() < deadline:
        time.sleep(0.01)
    os.kill(runner._running[job_id].proc.pid, signal.SIGKILL)
    job = runner.wait(job_id)
    assert job["state"] == "failed" and "ended unexpectedly" in job["error"]
    assert client.get("/api/health").status_code == 200  # the API goes on
    again = client.post(f"/api/sessions/{sid}/derive").json()["job_id"]
    assert runner.wait(again)["state"] == "done"
