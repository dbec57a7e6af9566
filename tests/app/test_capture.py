"""Capture from the command line and as a web job, on a tiny rendered session."""

from __future__ import annotations

import numpy as np

from app.cli import main
from tests.app.conftest import zip_folder


def test_capture_command_writes_motion_and_record(tiny_session, tmp_path, capsys):
    from core.capture.record import load_record
    from core.io import load_motion

    out = tmp_path / "cap.bvh"
    assert main(["capture", str(tiny_session), "-o", str(out), "--keep-intermediate"]) == 0
    text = capsys.readouterr().out
    assert "wrote" in text and "common model of" in text
    motion = load_motion(out)
    assert motion.n_frames == 4 and motion.skeleton is not None
    record = load_record(tmp_path / "cap.capture.npz")
    assert record.n_frames == 4 and len(record.joint_names) == motion.skeleton.n_joints
    f = record.frame(0)
    assert f["points"].shape[1] == 3 and len(f["points"]) > 100
    assert f["joints"].shape == (len(record.joint_names), 3)
    assert np.isfinite(f["joints"]).all()
    assert main(["capture", str(tiny_session), "-o", str(out), "--frames", "3:9"]) == 2
    # --smooth 0: the positions as fitted per frame, so the motion differs from the
    # default (low-passed) one; a negative width is one line and exit status 2.
    raw = tmp_path / "raw.bvh"
    assert main(["capture", str(tiny_session), "-o", str(raw), "--smooth", "0"]) == 0
    assert not np.allclose(load_motion(raw).values, motion.values)
    capsys.readouterr()
    assert main(["capture", str(tiny_session), "-o", str(raw), "--smooth", "-1"]) == 2
    assert capsys.readouterr().err == (
        "p2v capture: error: The 'smooth_s' parameter of capture must be a float in "
        "[0, inf). Got -1.0 instead.\n")


def test_capture_job_then_derive(client, settings, tiny_session):
    s = client.post("/api/sessions", files=[("files", ("tiny.zip", zip_folder(tiny_session)))]
                    ).json()
    assert s["kind"] == "capture"
    job = client.post(f"/api/sessions/{s['id']}/capture", json={"jobs": 2}).json()["job_id"]
    done = client.app.state.jobs.wait(job)
    assert done["state"] == "done", done
    assert done["result"]["motion"] == "captured.bvh" and done["result"]["frames"] == 4
    folder = settings.sessions / s["id"]
    assert (folder / "inputs" / "captured.bvh").is_file()
    assert (folder / "capture_out" / "capture.npz").is_file()
    # Derivation follows by itself (four frames are too few to segment: it fails, clearly).
    jobs = client.get(f"/api/sessions/{s['id']}").json()["jobs"]
    assert [j["kind"] for j in jobs] == ["capture", "derive"]
    derive = client.app.state.jobs.wait(jobs[-1]["id"])
    assert derive["state"] in ("done", "failed")
    if derive["state"] == "failed":
        assert "Traceback" not in derive["error"]
