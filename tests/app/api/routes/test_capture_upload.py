import io
import zipfile
from pathlib import Path

from tests.app.api.routes.test_sessions import leftovers

DINO = Path(__file__).resolve().parents[3] / "data" / "middlebury_dino"


def zipped(entries: dict[str, bytes], links: dict[str, str] | None = None) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
        for name, target in (links or {}).items():
            info = zipfile.ZipInfo(name)
            info.external_attr = (0o120777 << 16)
            z.writestr(info, target)
    return buf.getvalue()


def dino_zip(prefix: str = "dino/") -> bytes:
    return zipped({prefix + p.name: p.read_bytes() for p in DINO.iterdir()})


def test_a_zipped_capture_session_is_accepted(client, settings):
    r = client.post("/api/sessions", files=[("files", ("dino.zip", dino_zip()))])
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["kind"] == "capture"
    folder = settings.sessions / s["id"] / "capture"
    assert (folder / "dinoSR_par.txt").is_file()
    d = client.post(f"/api/sessions/{s['id']}/derive")
    assert d.status_code == 409 and "capture" in d.json()["detail"]


def test_bad_zips_are_refused_and_leave_nothing(client, settings):
    before = leftovers(settings)
    cases = [
        (zipped({"../evil.txt": b"x"}), "points outside the archive"),
        (zipped({"/abs.txt": b"x"}), "points outside the archive"),
        (zipped({"a.txt": b"x"}, links={"link": "/etc/passwd"}), "is a link"),
        (b"not a zip at all", "not a readable zip"),
        (zipped({"s/calibration.toml": b"[cam_0]\nname = 'c'\n"}), "has no 'size'"),
    ]
    for data, words in cases:
        r = client.post("/api/sessions", files=[("files", ("s.zip", data))])
        assert r.status_code == 422, r.text
        assert words in r.json()["detail"]
    assert leftovers(settings) == before
    assert client.get("/api/sessions").json() == []


def test_capture_is_refused_for_a_motion_session(client):
    from tests.app.conftest import upload_files

    sid = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf")).json()["id"]
    r = client.post(f"/api/sessions/{sid}/capture")
    assert r.status_code == 409 and "derive it instead" in r.json()["detail"]
    r = client.post(f"/api/sessions/{sid}/capture", json={"resolution": 4})
    assert r.status_code == 422
