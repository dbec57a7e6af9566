"""A session of several motions: one vocabulary of them all (a collection)."""

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app
from tests.app.conftest import BASE, DEMO, upload_files

ROOT = DEMO.parents[1]


def amc_bytes(name: str, frames: slice, tmp: Path) -> bytes:
    """Frames of a CMU 86 trial of tests/data as an AMC file's bytes."""
    from core.io import load_motion, read_asf, write_amc

    m = load_motion(ROOT / "tests" / "data" / "cmu86" / name, asf=DEMO / "86.asf")
    write_amc(m.frames(frames.start, frames.stop), tmp / name, read_asf(DEMO / "86.asf"))
    return (tmp / name).read_bytes()


@pytest.fixture(scope="module")
def collection(tmp_path_factory):
    """The demo clip (86_01) and the first 1500 frames of 86_09, derived as one."""
    settings = Settings(sessions=tmp_path_factory.mktemp("collection") / "sessions")
    files = upload_files("86_01.amc", "86.asf") + [
        ("files", ("86_09.amc", amc_bytes("86_09.amc", slice(0, 1500),
                                          tmp_path_factory.mktemp("amc"))))]
    with TestClient(create_app(settings), base_url=BASE) as c:
        r = c.post("/api/sessions", files=files, data={"name": "two trials"})
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        job = c.post(f"/api/sessions/{sid}/derive").json()["job_id"]
        assert c.app.state.jobs.wait(job)["state"] == "done"
        yield c, sid, r.json()


def test_a_session_of_several_motions_lists_them(collection):
    c, sid, created = collection
    assert [m["name"] for m in created["motions"]] == ["86_01.amc", "86_09.amc"]
    assert [m["frames"] for m in created["motions"]] == [4579, 1500]
    assert [m["start"] for m in created["motions"]] == [0, 4579]
    assert created["frames"] == 6079
    s = c.get(f"/api/sessions/{sid}").json()
    assert s["state"] == "derived" and s["motions"] == created["motions"]


def test_its_vocabulary_says_where_each_segment_came_from(collection):
    c, sid, _ = collection
    v = c.get(f"/api/sessions/{sid}/vocabulary").json()
    assert [f["name"] for f in v["files"]] == ["86_01.amc", "86_09.amc"]
    assert v["frames"] == 6079
    files = {g["file"] for g in v["segments"]}
    assert files == {0, 1}
    for g in v["segments"]:
        f = v["files"][g["file"]]
        assert 0 <= g["file_start"] < g["file_end"] <= f["frames"]
        assert g["start"] == f["start"] + g["file_start"]


def test_labels_download_per_motion(collection):
    c, sid, _ = collection
    url = f"/api/sessions/{sid}/vocabulary/download/labels"
    one = c.get(url, params={"file": "86_09.amc"})
    assert one.status_code == 200
    assert 'filename="86_09.labels.csv"' in one.headers["content-disposition"]
    rows = one.text.splitlines()
    assert rows[0] == "frame,segment,primitive,behavior" and len(rows) == 1501
    assert rows[1].startswith("0,")
    assert len(c.get(url).text.splitlines()) == 6080  # the collection's frames
    bad = c.get(url, params={"file": "86_02.amc"})
    assert bad.status_code == 422 and "its files are" in bad.json()["detail"]


def test_a_segment_edit_of_a_collection_derives_it_again(collection):
    c, sid, _ = collection
    url = f"/api/sessions/{sid}/vocabulary"
    before = c.get(url).json()
    last_of_first = max(g["id"] for g in before["segments"] if g["file"] == 0)
    joined = c.post(f"{url}/segments/join", json={"segment": last_of_first})
    assert joined.status_code == 422
    assert "runs from 86_01.amc into 86_09.amc" in joined.json()["detail"]
    ok = c.post(f"{url}/segments/join", json={"segment": last_of_first + 1})
    assert ok.status_code == 200
    assert len(ok.json()["segments"]) == len(before["segments"]) - 1
    assert c.post(f"{url}/undo").json()["segments"] == before["segments"]


def test_motions_of_different_skeletons_are_refused(client):
    bvh = (ROOT / "tests" / "data" / "bvh" / "test_freebvh.bvh").read_bytes()
    files = upload_files("86_01.amc", "86.asf") + [("files", ("free.bvh", bvh))]
    r = client.post("/api/sessions", files=files)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail.startswith("these motions cannot make one vocabulary: the motions' "
                             "channels cannot be matched: 86_01.amc lacks ")
    assert "free.bvh lacks 62 channels of joints head" in detail
    assert client.get("/api/sessions").json() == []
