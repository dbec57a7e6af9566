def test_vocabulary_shape(derived):
    c, sid, _ = derived
    v = c.get(f"/api/sessions/{sid}/vocabulary").json()
    assert {"primitives", "behaviors", "transitions", "segments"} <= set(v)
    p = len(v["primitives"])
    assert p >= 2 and len(v["transitions"]) == p
    assert all({"id", "name", "segments"} <= set(x) for x in v["primitives"])
    # Every segment is in one primitive or unassigned.
    assert sum(len(x["segments"]) for x in v["primitives"]) + len(v["unassigned"]) == \
        len(v["segments"])
    assert sorted(v["unassigned"]) == [s["id"] for s in v["segments"] if s["primitive"] == -1]


def test_edits_undo_redo(derived):
    c, sid, _ = derived
    base = c.get(f"/api/sessions/{sid}/vocabulary").json()
    n = len(base["primitives"])
    merged = c.post(f"/api/sessions/{sid}/vocabulary/merge", json={"primitives": [0, 1]})
    assert merged.status_code == 200 and len(merged.json()["primitives"]) == n - 1
    seg = merged.json()["primitives"][0]["segments"][:2]
    split = c.post(f"/api/sessions/{sid}/vocabulary/split", json={"primitive": 0,
                                                                  "segments": seg})
    assert split.status_code == 200 and len(split.json()["primitives"]) == n
    assert split.json()["primitives"][-1]["segments"] == seg
    auto = c.post(f"/api/sessions/{sid}/vocabulary/split", json={"primitive": 0})
    assert len(auto.json()["primitives"]) == n + 1
    named = c.post(f"/api/sessions/{sid}/vocabulary/rename", json={"primitive": 1, "name": "step"})
    assert named.json()["primitives"][1]["name"] == "step"
    beh = c.post(f"/api/sessions/{sid}/vocabulary/rename", json={"behavior": 0, "name": "walk"})
    assert beh.json()["behaviors"][0]["name"] == "walk"
    for _ in range(5):
        assert c.post(f"/api/sessions/{sid}/vocabulary/undo").status_code == 200
    back = c.get(f"/api/sessions/{sid}/vocabulary").json()
    assert back["primitives"] == base["primitives"]
    assert c.post(f"/api/sessions/{sid}/vocabulary/undo").status_code == 422
    redo = c.post(f"/api/sessions/{sid}/vocabulary/redo").json()
    assert len(redo["primitives"]) == n - 1
    c.post(f"/api/sessions/{sid}/vocabulary/undo")


def test_refused_edits(derived):
    c, sid, _ = derived
    r = c.post(f"/api/sessions/{sid}/vocabulary/merge", json={"primitives": [0, 999]})
    assert r.status_code == 422 and "no primitive 999" in r.json()["detail"]
    r = c.post(f"/api/sessions/{sid}/vocabulary/merge", json={"primitives": [0]})
    assert r.status_code == 422
    r = c.post(f"/api/sessions/{sid}/vocabulary/split", json={"primitive": 0,
                                                              "segments": [10**6]})
    assert r.status_code == 422 and "segments are 0 to" in r.json()["detail"]
    r = c.post(f"/api/sessions/{sid}/vocabulary/rename", json={"name": "x"})
    assert r.status_code == 422 and "exactly one" in r.json()["detail"]
    c.post(f"/api/sessions/{sid}/vocabulary/rename", json={"primitive": 0, "name": "a"})
    r = c.post(f"/api/sessions/{sid}/vocabulary/redo")  # a new edit clears the redo stack
    assert r.status_code == 422 and "nothing to redo" in r.json()["detail"]


def test_no_vocabulary_before_derive(client):
    from tests.app.conftest import upload_files

    sid = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
    r = client.get(f"/api/sessions/{sid}/vocabulary")
    assert r.status_code == 409 and "derive first" in r.json()["detail"]


def test_download(derived, tmp_path):
    c, sid, _ = derived
    r = c.get(f"/api/sessions/{sid}/vocabulary/download")
    assert r.status_code == 200 and r.json()["schema"] == "p2v.vocabulary"
    assert "attachment" in r.headers["content-disposition"]
    arrays = c.get(f"/api/sessions/{sid}/vocabulary/download/arrays")
    assert arrays.status_code == 200 and arrays.content[:2] == b"PK"
    # The two files together load as a vocabulary.
    (tmp_path / "v.json").write_bytes(r.content)
    (tmp_path / "v.npz").write_bytes(arrays.content)
    from core.vocab.vocabulary import load_vocabulary

    doc = r.json()
    doc["arrays"] = "v.npz"
    import json

    (tmp_path / "v.json").write_text(json.dumps(doc))
    assert load_vocabulary(tmp_path / "v.json").n_segments == len(doc["segments"])


def test_synthesize_returns_a_motion_and_a_bvh(derived):
    c, sid, _ = derived
    r = c.post(f"/api/sessions/{sid}/synthesize", json={"primitive": 0})
    assert r.status_code == 200, r.text
    doc = r.json()
    assert len(doc["values"]) >= 3 and len(doc["values"][0]) == len(doc["channels"])
    bvh = c.get(doc["download"])
    assert bvh.status_code == 200 and bvh.text.startswith("HIERARCHY")
    r = c.post(f"/api/sessions/{sid}/synthesize", json={"behavior": 0, "start_frame": 100,
                                                        "frames": 90, "seed": 1})
    assert r.status_code == 200 and len(r.json()["values"]) == 90
    bad = c.post(f"/api/sessions/{sid}/synthesize", json={"primitive": 99})
    assert bad.status_code == 422 and "no primitive 99" in bad.json()["detail"]
    both = c.post(f"/api/sessions/{sid}/synthesize", json={})
    assert both.status_code == 422 and "exactly one" in both.json()["detail"]
    assert c.get(f"/api/sessions/{sid}/synthesized/nope.bvh").status_code == 404


def test_a_bvh_with_knees_near_gimbal_lock_derives_and_synthesises(client):
    from pathlib import Path

    bvh = Path(__file__).resolve().parents[3] / "data" / "bvh" / "test_mocapbank.bvh"
    sid = client.post("/api/sessions", files=[("files", (bvh.name, bvh.read_bytes()))]
                      ).json()["id"]
    job = client.app.state.jobs.wait(client.post(f"/api/sessions/{sid}/derive").json()["job_id"])
    assert job["state"] == "done", job["error"]
    channels = client.get(f"/api/sessions/{sid}/vocabulary").json()["channels"]
    assert "LeftKnee.vx" in channels  # seen as a rotation vector
    r = client.post(f"/api/sessions/{sid}/synthesize", json={"primitive": 0})
    assert r.status_code == 200, r.text
    text = client.get(r.json()["download"]).text
    assert text.startswith("HIERARCHY") and "JOINT LeftKnee" in text


def test_segment_edits_rederive_and_undo(derived):
    c, sid, _ = derived
    url = f"/api/sessions/{sid}/vocabulary"
    before = c.get(url).json()
    a, b = before["segments"][3]["start"], before["segments"][3]["end"]
    mid = (a + b) // 2
    split = c.post(f"{url}/segments/split", json={"segment": 3, "frame": mid})
    if split.status_code == 422:  # segment 3 too short to cut in two here
        assert "frame" in split.json()["detail"]
    else:
        assert split.status_code == 200
        segs = split.json()["segments"]
        assert len(segs) == len(before["segments"]) + 1 and segs[3]["end"] == mid
        assert split.json()["history"][-1]["resegmented"] is True
        assert c.post(f"{url}/undo").json()["segments"] == before["segments"]
    joined = c.post(f"{url}/segments/join", json={"segment": 3})
    assert joined.status_code == 200
    assert joined.json()["segments"][3] == {**joined.json()["segments"][3], "start": a}
    assert len(joined.json()["segments"]) == len(before["segments"]) - 1
    assert c.post(f"{url}/undo").json()["segments"] == before["segments"]
    r = c.post(f"{url}/segments/move", json={"segment": 3})
    assert r.status_code == 422 and "needs a 'frame'" in r.json()["detail"]
    r = c.post(f"{url}/segments/twist", json={"segment": 3})
    assert r.status_code == 422 and "no segment edit" in r.json()["detail"]
