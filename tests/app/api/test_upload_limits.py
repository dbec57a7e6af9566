"""Uploads held to --max-upload while they stream, archives and .npz checked before they
unpack, and uploads checked off the event loop."""

from __future__ import annotations

import io
import struct
import threading
import time
import zipfile
import zlib
from urllib.parse import urlsplit

import anyio
import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api.limits import SLACK, BodyLimit, too_large
from app.config import Settings
from app.main import create_app
from app.services.store import MAX_RATIO, STAGING, SessionStore, UploadRejected
from tests.app.conftest import BASE, upload_files

BOUNDARY = "p2vboundary"


def leftovers(settings: Settings) -> list[str]:
    """Every file under the sessions folder, and every folder in its staging folder."""
    root = settings.sessions
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")
                  if p.is_file() or p.parent.name == STAGING)


def bomb_zip(name: str, head: bytes, zeros: int) -> bytes:
    """A valid zip of one deflated entry, ``head`` then ``zeros`` zero bytes (a multiple
    of 1 MB), about zeros / 1000 bytes long, built in a fraction of a second: after a full
    flush each further MB of zeros deflates to the same bytes, so they are repeated, not
    compressed again."""
    block = bytes(1 << 20)
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    pieces = [c.compress(head) + c.flush(zlib.Z_FULL_FLUSH)]
    while len(pieces) < 3 or pieces[-1] != pieces[-2]:  # until the pieces repeat
        pieces.append(c.compress(block) + c.flush(zlib.Z_FULL_FLUSH))
    n = zeros // len(block)
    data = b"".join(pieces[:n + 1]) + pieces[-1] * (n + 1 - len(pieces)) + c.flush()
    crc = zlib.crc32(head)
    for _ in range(n):
        crc = zlib.crc32(block, crc)
    size, raw = len(head) + zeros, name.encode()
    local = struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0, crc, len(data), size,
                        len(raw), 0) + raw
    central = struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0, crc,
                          len(data), size, len(raw), 0, 0, 0, 0, 0, 0) + raw
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 1, 1, len(central),
                      len(local) + len(data), 0)
    return local + data + central + end


def test_bomb_zip_is_a_valid_zip():
    bomb = bomb_zip("a.bin", b"head", 8 * 2**20)
    with zipfile.ZipFile(io.BytesIO(bomb)) as z:
        assert z.testzip() is None and z.read("a.bin") == b"head" + bytes(8 * 2**20)


def multipart_chunks(filename: str, size: int, chunk: int = 1 << 16):
    """A multipart body of one file of ``size`` bytes, as ``chunk``-byte pieces, and a
    counter of the bytes taken from it so far."""
    taken = [0]

    def gen():
        head = (f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"files\"; "
                f"filename=\"{filename}\"\r\nContent-Type: application/octet-stream\r\n\r\n")
        yield head.encode()
        piece = b"0 " * (chunk // 2)
        for _ in range(size // chunk):
            taken[0] += len(piece)
            yield piece
        yield f"\r\n--{BOUNDARY}--\r\n".encode()

    return gen(), taken


def asgi_post(app, chunks, headers: list[tuple[bytes, bytes]]):
    """POST /api/sessions to the ASGI ``app`` with a body streamed from ``chunks``, one
    message each, as a server receives it; the (status, body) sent back."""
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1",
             "method": "POST", "scheme": "http", "path": "/api/sessions", "raw_path":
             b"/api/sessions", "root_path": "", "query_string": b"", "server":
             ("testserver", 80), "client": ("testclient", 50000),
             "headers": [(b"host", urlsplit(BASE).netloc.encode()), (b"content-type",
                          f"multipart/form-data; boundary={BOUNDARY}".encode()), *headers]}
    sent: list[dict] = []

    async def receive():
        try:
            return {"type": "http.request", "body": next(chunks), "more_body": True}
        except StopIteration:
            return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        sent.append(message)

    anyio.run(app, scope, receive, send)
    start = next(m for m in sent if m["type"] == "http.response.start")
    body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
    return start["status"], body


def test_a_chunked_upload_over_the_limit_is_cut_off_as_it_streams(tmp_path):
    # 312 MB without Content-Length against a 5 MB limit: refused within the limit's bytes.
    settings = Settings(sessions=tmp_path / "s", max_upload=5 * 2**20)
    app = create_app(settings)
    chunks, taken = multipart_chunks("big.bvh", 312 * 2**20)
    status, body = asgi_post(app, chunks, [(b"transfer-encoding", b"chunked")])
    assert status == 413
    assert too_large(5 * 2**20).encode() in body and b"--max-upload" in body
    assert taken[0] <= 5 * 2**20 + SLACK + (1 << 16)
    assert leftovers(settings) == []


def test_a_declared_length_over_the_limit_is_refused_before_reading(tmp_path):
    settings = Settings(sessions=tmp_path / "s", max_upload=5 * 2**20)
    chunks, taken = multipart_chunks("big.bvh", 312 * 2**20)
    status, body = asgi_post(create_app(settings), chunks,
                             [(b"content-length", str(312 * 2**20).encode())])
    assert status == 413 and b"--max-upload" in body
    assert taken[0] == 0


def test_a_body_longer_than_declared_is_counted_too():
    async def reader(scope, receive, send):  # reads everything, answers 200
        while (await receive()).get("more_body"):
            pass
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    chunks, taken = multipart_chunks("x.bvh", 8 * 2**20)
    status, body = asgi_post(BodyLimit(reader, limit=2**20, slack=0), chunks,
                             [(b"content-length", b"100")])
    assert status == 413 and taken[0] <= 2**20 + (1 << 16)
    assert body.decode().count("--max-upload") == 1


def test_chunked_upload_over_the_limit_through_the_client(tmp_path):
    settings = Settings(sessions=tmp_path / "s", max_upload=100_000)
    chunks, _ = multipart_chunks("big.csv", 4 * 2**20)
    with TestClient(create_app(settings), base_url=BASE) as c:
        r = c.post("/api/sessions", content=chunks,
                   headers={"content-type": f"multipart/form-data; boundary={BOUNDARY}"})
        assert r.status_code == 413
        assert r.json()["detail"] == too_large(100_000)
        assert c.get("/api/sessions").json() == []
    assert leftovers(settings) == []


def test_a_zip_bomb_is_refused_without_unpacking(client, settings):
    bomb = bomb_zip("cam1/zeros.bin", b"", 2**30)  # 1 GB of zeros in about 1 MB
    assert len(bomb) < 2 * 2**20
    before = leftovers(settings)
    t = time.perf_counter()
    r = client.post("/api/sessions", files=[("files", ("bomb.zip", bomb))])
    assert r.status_code == 413, r.text
    packed = zipfile.ZipFile(io.BytesIO(bomb)).infolist()[0].compress_size
    assert r.json()["detail"] == (f"bomb.zip: entry 'cam1/zeros.bin' unpacks to {2**30} bytes "
                                  f"from {packed} (more than {MAX_RATIO} to 1); refused as a "
                                  "zip bomb.")
    assert time.perf_counter() - t < 5  # nothing was unpacked (that takes seconds)
    assert leftovers(settings) == before


def test_an_archive_over_the_unpacked_limit_is_refused(tmp_path):
    # 8 x --max-upload: 800 kB here; random bytes, so the ratio is about 1.
    settings = Settings(sessions=tmp_path / "s", max_upload=100_000)
    rng = np.random.default_rng(0)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for i in range(10):
            z.writestr(f"s/cam{i}.bin", rng.bytes(90_000))
    with TestClient(create_app(settings), base_url=BASE) as c:
        r = c.post("/api/sessions", files=[("files", ("s.zip", buf.getvalue()))])
        # The upload itself (900 kB) is over 100 kB: the route refuses it first.
        assert r.status_code == 413 and "--max-upload" in r.json()["detail"]
    store = SessionStore(tmp_path / "s2")
    staged = store.staging_dir()
    (staged / "s.zip").write_bytes(buf.getvalue())
    with pytest.raises(UploadRejected) as e:
        store.create(staged, ["s.zip"], None, max_unpacked=800_000)
    assert e.value.status == 413
    assert str(e.value) == ("s.zip: unpacks to 900000 bytes, more than the 800000 an upload "
                            "may unpack to (8 x --max-upload).")
    assert not staged.exists()


def test_an_entry_yielding_more_than_its_header_says_is_refused(client, settings):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("s/a.bin", bytes(100_000))
    data = bytearray(buf.getvalue())
    # Both headers claim 1000 bytes; the deflated stream holds 100 000.
    struct.pack_into("<I", data, 22, 1000)
    struct.pack_into("<I", data, data.rfind(b"PK\x01\x02") + 24, 1000)
    before = leftovers(settings)
    r = client.post("/api/sessions", files=[("files", ("s.zip", bytes(data)))])
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith("s.zip: not a readable zip archive")
    assert leftovers(settings) == before


def npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def test_an_npz_bomb_is_refused_before_it_is_loaded(client, settings, monkeypatch):
    loaded = []

    def load(*args, **kwargs):
        loaded.append(args)
        raise AssertionError("np.load was reached")

    monkeypatch.setattr(np, "load", load)
    # values: (2**27,) float64 zeros, 1 GB.
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f8", "fortran_order": False,
                                                "shape": (2**27,)})
    bomb = bomb_zip("values.npy", head.getvalue(), 2**30)
    assert len(bomb) < 2 * 2**20
    before = leftovers(settings)
    r = client.post("/api/sessions", files=[("files", ("bomb.npz", bomb))])
    assert r.status_code == 413, r.text
    assert "bomb.npz: entry 'values.npy' unpacks to" in r.json()["detail"]
    assert "refused as a zip bomb" in r.json()["detail"]
    assert loaded == [] and leftovers(settings) == before


def test_an_npz_whose_header_claims_more_than_it_holds_is_refused(client, settings):
    # A 12-byte array whose header says (10**9, 60) float64: np.load would allocate 480 GB.
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z, z.open("values.npy", "w") as f:
        np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False,
                                                 "shape": (10**9, 60)})
        f.write(bytes(12))
    r = client.post("/api/sessions", files=[("files", ("lie.npz", buf.getvalue()))])
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith("lie.npz: array 'values' says (1000000000, 60) of "
                                         "float64 (480000000000 bytes) but holds")
    bare = io.BytesIO()
    np.save(bare, np.zeros(3))
    r = client.post("/api/sessions", files=[("files", ("bare.npz", bare.getvalue()))])
    assert r.status_code == 422 and "not a .npz archive" in r.json()["detail"]
    assert client.get("/api/sessions").json() == []


def test_a_png_bomb_mask_is_refused_on_its_header(client, settings):
    # A 20000 x 20000 PNG (400 MB of pixels, under OpenCV's own limit) in a few kB, as the
    # mask of a 160 x 120 camera: refused on its header (core.capture), never decoded.
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", zlib.crc32(kind + data))

    w = h = 20_000
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(b"\x00" * (w + 1) * 16)) + chunk(b"IEND", b"")
    calibration = ("[cam1]\nname = \"cam1\"\nsize = [160, 120]\nmatrix = [[100, 0, 80], "
                   "[0, 100, 60], [0, 0, 1]]\ndistortions = [0, 0, 0, 0]\n"
                   "rotation = [0, 0, 0]\ntranslation = [0, 0, 3]\n")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("s/calibration.toml", calibration)
        z.writestr("s/cam1_masks/000001.png", png)
    r = client.post("/api/sessions", files=[("files", ("s.zip", buf.getvalue()))])
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert detail.startswith("s.zip: cam1_masks/000001.png: ") and "megapixels" in detail
    assert client.get("/api/sessions").json() == []


def test_a_valid_small_upload_still_works(client, settings):
    r = client.post("/api/sessions", files=upload_files("86_01.amc", "86.asf"))
    assert r.status_code == 201, r.text
    motion = npz_bytes(p2v_version=np.array(1), values=np.zeros((300, 2)),
                       channels=np.array(["a.rx", "a.ry"]), fps=np.array(30.0))
    r = client.post("/api/sessions", files=[("files", ("still.npz", motion))])
    assert r.status_code == 201, r.text
    assert len(client.get("/api/sessions").json()) == 2
    assert not any((settings.sessions / ".staging").iterdir())


def test_other_requests_are_served_while_an_upload_is_checked(client, monkeypatch):
    original = SessionStore._validate

    def slow(self, *args, **kwargs):
        time.sleep(2)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(SessionStore, "_validate", slow)
    result = {}
    upload = threading.Thread(target=lambda: result.setdefault("r", client.post(
        "/api/sessions", files=upload_files("86_01.amc", "86.asf"))))
    upload.start()
    time.sleep(0.5)  # the upload is being checked
    t = time.perf_counter()
    health = client.get("/api/health")
    waited = time.perf_counter() - t
    still_checking = upload.is_alive()
    upload.join()
    assert health.status_code == 200 and still_checking
    assert waited < 0.5
    assert result["r"].status_code == 201
