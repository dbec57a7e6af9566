def test_perform_a_program_and_download_it(derived):
    c, sid, _ = derived
    names = [p["name"] for p in c.get(f"/api/sessions/{sid}/vocabulary").json()["primitives"]]
    program = f"{names[0]} x2; P1(at=0.5); B0"
    r = c.post(f"/api/sessions/{sid}/perform", json={"program": program})
    assert r.status_code == 200, r.text
    doc = r.json()
    assert doc["labels"][0] == f"P0 {names[0]} x2"
    assert doc["labels"][1] == f"P1 {names[1]}(at=0.5)"
    n = len(doc["values"])
    assert n > 100 and len(doc["values"][0]) == len(doc["channels"])
    assert len(doc["steps"]) == len(doc["transition"]) == len(doc["primitives"]) == n
    assert doc["steps"][0] == 0 and doc["steps"][-1] == 2
    bvh = c.get(doc["download"])
    assert bvh.status_code == 200 and bvh.text.startswith("HIERARCHY")
    listed = {s["name"]: s for s in c.get(f"/api/sessions/{sid}/synthesized").json()}
    assert listed[doc["name"]]["label"] == "; ".join(doc["labels"])
    assert listed[doc["name"]]["frames"] == n


def test_a_bad_program_is_422_naming_the_column(derived):
    c, sid, _ = derived
    url = f"/api/sessions/{sid}/perform"
    r = c.post(url, json={"program": "P0; P1(at=)"})
    assert r.status_code == 422
    assert r.json()["detail"] == "column 11: expected a number (an adverb coordinate), got ')'"
    r = c.post(url, json={"program": "moonwalk"})
    assert r.status_code == 422 and r.json()["detail"].startswith(
        "column 1: no primitive or behaviour named 'moonwalk'. Names and ids: P0 ")
    r = c.post(url, json={"program": "P0", "start_frame": 10**7})
    assert r.status_code == 422 and "start_frame must be 0 to" in r.json()["detail"]
    r = c.post(url, json={"program": ""})
    assert r.status_code == 422
    assert c.post("/api/sessions/nope/perform", json={"program": "P0"}).status_code == 404
