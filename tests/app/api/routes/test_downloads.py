"""What a session shows of itself, and its downloads: the vocabulary as one .npz, its JSON,
the labels CSV, the motion as BVH, the synthesised motions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api.routes.downloads import download_name
from app.main import create_app
from tests.app.conftest import BASE, DEMO, upload_files, zip_folder

DATA = Path(__file__).resolve().parents[3] / "data"


def test_a_session_says_what_it_is(derived):
    from core.io import load_motion

    c, sid, _ = derived
    s = c.get(f"/api/sessions/{sid}").json()
    m = load_motion(DEMO / "86_01.amc", asf=DEMO / "86.asf")
    assert (s["frames"], s["fps"]) == (m.n_frames, m.fps)
    assert s["duration"] == pytest.approx(m.duration, abs=1e-3)
    v = c.get(f"/api/sessions/{sid}/vocabulary").json()
    assert (s["primitives"], s["behaviors"]) == (len(v["primitives"]), len(v["behaviors"]))
    assert s["has_motion"] and not s["has_capture"] and s["hint"] is None
    api = f"/api/sessions/{sid}"
    assert s["downloads"] == {"motion": f"{api}/motion/download",
                              "vocabulary": f"{api}/vocabulary/download/arrays",
                              "vocabulary_json": f"{api}/vocabulary/download",
                              "labels": f"{api}/vocabulary/download/labels"}
    assert [x["id"] for x in c.get("/api/sessions").json()] == [sid]


def test_the_vocabulary_downloads_as_one_npz_that_loads_alone(derived, tmp_path):
    from core.vocab.vocabulary import load_vocabulary

    c, sid, _ = derived
    r = c.get(f"/api/sessions/{sid}/vocabulary/download/arrays")
    assert r.status_code == 200
    assert r.headers["content-disposition"] == 'attachment; filename="walk-vocabulary.npz"'
    assert int(r.headers["content-length"]) == len(r.content)
    (tmp_path / "walk-vocabulary.npz").write_bytes(r.content)
    v = load_vocabulary(tmp_path / "walk-vocabulary.npz")
    assert v.n_primitives == len(c.get(f"/api/sessions/{sid}/vocabulary").json()["primitives"])
    # The JSON names the .npz it is downloaded beside: saved together they load as they are.
    j = c.get(f"/api/sessions/{sid}/vocabulary/download")
    assert j.headers["content-disposition"] == 'attachment; filename="walk-vocabulary.json"'
    assert j.json()["arrays"] == "walk-vocabulary.npz"
    (tmp_path / "walk-vocabulary.json").write_bytes(j.content)
    assert load_vocabulary(tmp_path / "walk-vocabulary.json").n_segments == v.n_segments


def test_labels_csv_is_what_derive_labels_out_writes(derived, tmp_path):
    from app.cli import write_labels
    from core.vocab.vocabulary import load_vocabulary

    c, sid, settings = derived
    r = c.get(f"/api/sessions/{sid}/vocabulary/download/labels")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"] == 'attachment; filename="walk-labels.csv"'
    v = load_vocabulary(settings.sessions / sid / "vocabulary.json")
    write_labels(v.frame_table(), str(tmp_path / "labels.csv"))
    assert r.text == (tmp_path / "labels.csv").read_text()
    assert r.text.startswith("frame,segment,primitive,behavior\n0,")
    assert len(r.text.splitlines()) == v.n_frames + 1


def test_the_motion_downloads_as_bvh(derived, tmp_path):
    from core.io import load_motion

    c, sid, settings = derived
    r = c.get(f"/api/sessions/{sid}/motion/download")
    assert r.status_code == 200 and r.content.startswith(b"HIERARCHY")
    assert r.headers["content-disposition"] == 'attachment; filename="walk.bvh"'
    (tmp_path / "walk.bvh").write_bytes(r.content)
    back = load_motion(tmp_path / "walk.bvh")
    amc = load_motion(DEMO / "86_01.amc", asf=DEMO / "86.asf")
    assert (back.n_frames, back.fps) == (amc.n_frames, amc.fps)
    # The same joints in the same places: BVH holds the AMC's motion, not an approximation.
    assert set(back.skeleton.names) == set(amc.skeleton.names)
    order = [back.skeleton.names.index(n) for n in amc.skeleton.names]
    a = amc.frames(0, 4579)  # (T, J, 3) below
    err = np.abs(back.positions()[::250][:, order] - a.positions()[::250])
    assert err.max() < 1e-3  # [m]
    # Converted once, then served from exports/.
    assert (settings.sessions / sid / "exports" / "86_01.bvh").is_file()
    assert c.get(f"/api/sessions/{sid}/motion/download").content == r.content


def test_a_bvh_upload_comes_back_as_sent_and_a_csv_has_none(client):
    bvh = DATA / "bvh" / "test_mocapbank.bvh"
    sid = client.post("/api/sessions", files=[("files", (bvh.name, bvh.read_bytes()))]
                      ).json()["id"]
    r = client.get(f"/api/sessions/{sid}/motion/download")
    assert r.status_code == 200 and r.content == bvh.read_bytes()
    assert r.headers["content-disposition"] == 'attachment; filename="test_mocapbank.bvh"'

    csv = "frame_time,a,b\n" + "".join(f"{i / 30},{np.sin(i / 5)},{np.cos(i / 7)}\n"
                                       for i in range(60))
    s = client.post("/api/sessions", files=[("files", ("angles.csv", csv.encode()))]).json()
    assert s["frames"] == 60 and "motion" not in s["downloads"]
    r = client.get(f"/api/sessions/{s['id']}/motion/download")
    assert r.status_code == 409 and "has no skeleton" in r.json()["detail"]


def test_motion_facts_of_an_older_record_are_read_once_and_kept(settings):
    with TestClient(create_app(settings), base_url=BASE) as c:
        sid = c.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
    meta = settings.sessions / sid / "session.json"
    doc = json.loads(meta.read_text())
    frames = doc.pop("info")["frames"]
    meta.write_text(json.dumps(doc))  # as sessions made before the record kept them
    with TestClient(create_app(settings), base_url=BASE) as c:
        assert c.get(f"/api/sessions/{sid}").json()["frames"] == frames
    assert json.loads(meta.read_text())["info"]["frames"] == frames


def test_synthesised_motions_are_listed_and_downloaded(derived):
    c, sid, settings = derived
    voc = c.get(f"/api/sessions/{sid}/vocabulary").json()
    before = c.get(f"/api/sessions/{sid}").json()["synthesized"]
    first = c.post(f"/api/sessions/{sid}/synthesize", json={"primitive": 0}).json()
    second = c.post(f"/api/sessions/{sid}/synthesize", json={"behavior": 0, "seed": 3,
                                                             "frames": 50}).json()
    assert first["name"].startswith("P0-") and second["name"].startswith("B0-")
    items = c.get(f"/api/sessions/{sid}/synthesized").json()
    assert c.get(f"/api/sessions/{sid}").json()["synthesized"] == before + 2 == len(items)
    newest = items[0]
    assert newest["name"] == second["name"] and newest["download"] == second["download"]
    assert (newest["behavior"], newest["primitive"], newest["frames"]) == (0, None, 50)
    assert newest["label"] == voc["behaviors"][0]["name"]
    assert items[1]["label"] == voc["primitives"][0]["name"]
    r = c.get(newest["download"])
    assert r.status_code == 200 and r.content.startswith(b"HIERARCHY")
    assert r.headers["content-disposition"] == \
        f'attachment; filename="walk-{second["name"]}"'
    # A save from before notes were written is still offered, by its file name.
    folder = settings.sessions / sid / "synthesized"
    (folder / "0123abcd.bvh").write_bytes(r.content)
    old = [i for i in c.get(f"/api/sessions/{sid}/synthesized").json()
           if i["name"] == "0123abcd.bvh"]
    assert old and old[0]["label"] is None and old[0]["size"] == len(r.content)
    for bad in ("..%2Fsession.json", f"{second['name']}.json", ".hidden.bvh", "nope.bvh"):
        r = c.get(f"/api/sessions/{sid}/synthesized/{bad}")
        assert r.status_code == 404, bad
    assert r.json()["detail"] == f"no synthesized motion 'nope.bvh' in session {sid}; " \
        f"GET /api/sessions/{sid}/synthesized lists them."


def test_download_names_are_file_names():
    assert download_name("walk", ".bvh") == "walk.bvh"
    assert download_name('a/b\\c: "d"?', ".csv") == "a_b_c_ _d__.csv"
    assert download_name("..", ".bvh") == "session.bvh"
    assert download_name("tänze", "-labels.csv") == "tänze-labels.csv"


def test_a_name_outside_ascii_is_sent_percent_encoded(client):
    sid = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf"),
                      data={"name": "Tänze 1/2"}).json()["id"]
    r = client.get(f"/api/sessions/{sid}/motion/download")
    assert r.headers["content-disposition"] == \
        "attachment; filename*=utf-8''T%C3%A4nze%201_2.bvh"


def test_a_capture_whose_derive_fails_offers_derive_viewer_and_bvh(client, tiny_session,
                                                                   tmp_path):
    from core.io import load_motion

    s = client.post("/api/sessions", files=[("files", ("tiny.zip", zip_folder(tiny_session)))]
                    ).json()
    sid = s["id"]
    assert not s["has_motion"] and s["frames"] is None and s["downloads"] == {}
    r = client.get(f"/api/sessions/{sid}/motion/download")
    assert r.status_code == 409 and "capture it first" in r.json()["detail"]
    job = client.post(f"/api/sessions/{sid}/capture", json={"jobs": 2}).json()["job_id"]
    assert client.app.state.jobs.wait(job)["state"] == "done"
    derive = client.get(f"/api/sessions/{sid}").json()["jobs"][-1]
    assert client.app.state.jobs.wait(derive["id"])["state"] == "failed"  # 4 frames
    s = client.get(f"/api/sessions/{sid}").json()
    assert s["state"] == "failed" and s["has_motion"] and s["has_capture"]
    assert s["frames"] == 4 and not s["has_vocabulary"]
    assert s["hint"].startswith("A vocabulary needs at least 6 segments (movements of 0.2 to "
                                "1.5 s each): a performance of no less than 1.2 s")
    assert list(s["downloads"]) == ["motion"]
    r = client.get(s["downloads"]["motion"])
    assert r.status_code == 200
    assert r.headers["content-disposition"] == 'attachment; filename="tiny.bvh"'
    (tmp_path / "tiny.bvh").write_bytes(r.content)
    assert load_motion(tmp_path / "tiny.bvh").n_frames == 4
