"""A capture session reads only its own files, and every bad file is a one-line CoreError.

Sessions come from uploads: a camera name or a Middlebury entry that is a server path must
be refused the same way whether that path exists or not, and no message may name the
server's absolute paths.
"""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.capture import _files
from core.capture._files import MAX_PIXELS, SessionFolder, image_size, plain_name
from core.capture.cameras import read_calibration
from core.capture.errors import CalibrationError, CaptureError
from core.capture.middlebury import read_par
from core.capture.session import open_session
from core.errors import CoreError
from tests.core.capture.test_cameras_sessions import make_mask_session


def refusal(tmp_path: Path, call) -> CoreError:
    """The CoreError ``call()`` raises, checked to be one line naming no path of the server."""
    with pytest.raises(CoreError) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg
    assert str(tmp_path) not in msg and os.path.realpath(tmp_path) not in msg
    return info.value


def rename_camera(root: Path, old: str, new: str) -> None:
    cal = root / "calibration.toml"
    cal.write_text(cal.read_text().replace(f'name = "{old}"', f'name = "{new}"'))


@pytest.fixture
def sessions(tmp_path):
    """A mask session ``s`` and, beside it, another one ``other`` whose cameras' files a
    crafted name in ``s`` could reach."""
    (tmp_path / "s").mkdir()
    (tmp_path / "other").mkdir()
    make_mask_session(tmp_path / "s")
    make_mask_session(tmp_path / "other")
    return tmp_path / "s", tmp_path / "other"


NAME_REFUSED = ("calibration.toml: the name of camera 1 (in file order) is a path, not a "
                "plain name; its files are <name>/, <name>_masks/ and <name>.mp4 in the "
                "session folder, so name it like 'cam1' (no '/', '\\', ':' or '..').")


@pytest.mark.parametrize("name", [
    "{other}/c0",            # absolute, existing: it used to open (201 over HTTP)
    "{other}/nothing-here",  # absolute, missing: must answer the same
    "../other/c0",
    "../other/nothing-here",
    "c0/../../other/c0",
])
def test_a_camera_name_that_is_a_path_is_refused_like_a_missing_camera(tmp_path, sessions,
                                                                         name):
    s, other = sessions
    rename_camera(s, "c0", name.format(other=other))
    e = refusal(tmp_path, lambda: open_session(s))
    assert str(e) == NAME_REFUSED
    # A camera whose files are missing is refused with the same class.
    rename_camera(s, name.format(other=other), "c9")
    missing = refusal(tmp_path, lambda: open_session(s))
    assert type(missing) is type(e) is CaptureError
    assert str(missing) == ("camera 'c9' has no frames: expected c9_masks/, c9/000001.png or "
                            "c9.mp4 in the session folder.")


def test_a_camera_folder_linked_out_of_the_session_is_refused(tmp_path, sessions):
    s, other = sessions
    for p in (s / "c0_masks").iterdir():
        p.unlink()
    (s / "c0_masks").rmdir()
    expected = ("c0_masks: this camera folder is a link leading out of the session folder; "
                "put the file itself in the folder.")
    (s / "c0_masks").symlink_to(other / "c0_masks")
    assert str(refusal(tmp_path, lambda: open_session(s))) == expected
    # A dangling link out gets the same answer: no oracle on what exists outside.
    (s / "c0_masks").unlink()
    (s / "c0_masks").symlink_to(other / "nothing-here")
    assert str(refusal(tmp_path, lambda: open_session(s))) == expected


def test_an_image_linked_out_of_the_session_is_refused(tmp_path, sessions):
    s, other = sessions
    (s / "c3_masks" / "000002.png").unlink()
    (s / "c3_masks" / "000002.png").symlink_to(other / "c3_masks" / "000002.png")
    e = refusal(tmp_path, lambda: open_session(s))
    assert str(e) == ("c3_masks/000002.png: this image is a link leading out of the session "
                      "folder; put the file itself in the folder.")


def par_line(image: str, k: str = "100 0 20 0 100 15 0 0 1", r: str = "1 0 0 0 1 0 0 0 1",
             t: str = "0 0 2") -> str:
    return f"{image} {k} {r} {t}"


def make_middlebury(root: Path, *entries: str) -> Path:
    """A Middlebury folder ``root`` with a 40x30 ``a.png`` and a par file of ``entries``."""
    root.mkdir(parents=True, exist_ok=True)
    img = np.zeros((30, 40, 3), np.uint8)
    img[10:20, 15:25] = 255
    cv2.imwrite(str(root / "a.png"), img)
    lines = [str(len(entries))] + list(entries)
    (root / "x_par.txt").write_text("\n".join(lines) + "\n")
    return root


def test_a_middlebury_folder_of_one_image_opens(tmp_path):
    s = open_session(make_middlebury(tmp_path / "m", par_line("a.png")))
    assert s.kind == "middlebury" and [c.size for c in s.cameras] == [(40, 30)]
    assert s.masks(0)[0].sum() > 0


@pytest.mark.parametrize("entry", [
    "{outside}/b.png",        # absolute, existing
    "{outside}/missing.png",  # absolute, missing
    "../outside/b.png",
    "../outside/missing.png",
    "sub/../../outside/b.png",
])
def test_a_par_entry_that_is_a_path_is_refused_like_a_missing_image(tmp_path, entry):
    make_middlebury(tmp_path / "outside")
    cv2.imwrite(str(tmp_path / "outside" / "b.png"), np.zeros((30, 40), np.uint8))
    m = make_middlebury(tmp_path / "m", par_line("a.png"),
                        par_line(entry.format(outside=tmp_path / "outside")))
    expected = ("x_par.txt:3: the image name is an absolute path or has '..'; give a path "
                "inside the session folder, relative to it.")
    e = refusal(tmp_path, lambda: open_session(m))
    assert str(e) == expected
    # read_par on its own confines entries to the par file's folder just the same.
    assert str(refusal(tmp_path, lambda: read_par(m / "x_par.txt"))) == expected
    make_middlebury(m, par_line("a.png"), par_line("missing.png"))
    missing = refusal(tmp_path, lambda: open_session(m))
    assert type(missing) is type(e) is CalibrationError
    assert str(missing) == "x_par.txt:3: image missing.png is missing"


@pytest.mark.parametrize("line, message", [
    (par_line("a.png", t="0 inf 2"), "x_par.txt:2: a value is not finite (inf or nan); K, R "
     "and t must be numbers"),
    (par_line("a.png", k="nan 0 20 0 100 15 0 0 1"), "x_par.txt:2: a value is not finite "
     "(inf or nan); K, R and t must be numbers"),
    (par_line("a.png", k="0 0 0 0 0 0 0 0 0"), "x_par.txt:2: camera 'a': matrix is not "
     "invertible; expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy non-zero"),
    (par_line("a.png", r="2 0 0 0 1 0 0 0 1"), "x_par.txt:2: R is not a rotation (R R^T is "
     "3 from the identity, det R must be +1)"),
    (par_line("a.png", r="-1 0 0 0 1 0 0 0 1"), "x_par.txt:2: R is not a rotation (R R^T is "
     "0 from the identity, det R must be +1)"),
])
def test_bad_middlebury_values_are_one_line_errors(tmp_path, line, message):
    m = make_middlebury(tmp_path / "m", line)
    with pytest.raises(CalibrationError) as info:
        open_session(m)
    assert str(info.value) == message


def png_header(width: int, height: int) -> bytes:
    """A PNG whose header claims ``width`` x ``height`` grey pixels, with one tiny IDAT
    (a decoder would allocate the claimed size before finding the data short)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + \
        chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


@pytest.fixture
def no_decoding(monkeypatch):
    """Fail the test if an image is decoded (refusals must come from the header)."""
    def imread(*args, **kwargs):
        raise AssertionError("an image was decoded")
    monkeypatch.setattr(_files.cv2, "imread", imread)


def test_a_png_claiming_100000_squared_pixels_is_refused_from_its_header(tmp_path, sessions,
                                                                          no_decoding):
    s, _ = sessions
    (s / "c0_masks" / "000001.png").write_bytes(png_header(100_000, 100_000))
    session = open_session(s)  # listing does not read images
    e = refusal(tmp_path, lambda: session.masks(0))
    assert type(e) is CaptureError
    assert str(e) == ("c0_masks/000001.png: the image header says more than 178 megapixels; "
                      "at most 50 megapixels are read (core.capture._files.MAX_PIXELS), so "
                      "scale the images down.")


def test_a_real_png_bomb_is_refused_before_decoding(tmp_path, no_decoding):
    # 8000 x 8000 black: 64 MB of pixels in a PNG of about 60 kB, above MAX_PIXELS.
    ok, data = cv2.imencode(".png", np.zeros((8000, 8000), np.uint8))
    assert ok and len(data) < 200_000 and 8000 * 8000 > MAX_PIXELS
    path = tmp_path / "bomb.png"
    path.write_bytes(data.tobytes())
    with pytest.raises(CaptureError) as info:
        image_size(path, "c0_masks/bomb.png", CaptureError)
    assert str(info.value) == ("c0_masks/bomb.png: the image header says 8000x8000 pixels; at "
                               "most 50 megapixels are read (core.capture._files.MAX_PIXELS), "
                               "so scale the images down.")


def test_an_oversized_par_image_is_refused_from_its_header(tmp_path, no_decoding):
    m = make_middlebury(tmp_path / "m", par_line("a.png"))
    (m / "a.png").write_bytes(png_header(60_000, 1_000))
    with pytest.raises(CalibrationError, match=r"^a\.png: the image header says 60000x1000 "
                                               r"pixels; at most 50 megapixels"):
        open_session(m)


@pytest.mark.parametrize("data", [
    b"not an image at all",
    png_header(60, 60)[:40],                        # cut inside its data
    png_header(60, 60).replace(b"IDAT", b"IDAX"),   # no image data
])
def test_a_corrupt_mask_is_a_one_line_error_naming_it(tmp_path, sessions, data):
    s, _ = sessions
    (s / "c0_masks" / "000001.png").write_bytes(data)
    session = open_session(s)
    e = refusal(tmp_path, lambda: session.masks(0))
    assert str(e) == ("c0_masks/000001.png: not a readable image (corrupt, or not PNG, JPEG, "
                      "BMP or TIFF).")
    assert session.masks(1)[0].shape == (300, 300)  # the other frame still loads


def test_a_corrupt_background_plate_is_refused_when_opening(tmp_path, sessions):
    s, _ = sessions
    (s / "c1_background.png").write_bytes(b"\x89PNG\r\n\x1a\ngarbage")
    assert str(refusal(tmp_path, lambda: open_session(s))) == (
        "c1_background.png: not a readable image (corrupt, or not PNG, JPEG, BMP or TIFF).")


def test_a_video_that_is_not_its_container_is_refused(tmp_path, sessions):
    s, _ = sessions
    for p in (s / "c0_masks").iterdir():
        p.unlink()
    (s / "c0_masks").rmdir()
    # An HLS playlist under a video's name: FFmpeg would follow it to other files.
    (s / "c0.mp4").write_text("#EXTM3U\n#EXTINF:1,\nfile:///etc/passwd\n")
    assert str(refusal(tmp_path, lambda: open_session(s))) == (
        "c0.mp4: not an MP4 file (its first bytes say otherwise); convert it, or give the "
        "frames as images.")


def test_non_utf8_session_toml_is_a_one_line_error(tmp_path, sessions):
    s, _ = sessions
    (s / "session.toml").write_bytes(b"fps = 30\nnotes = \"caf\xe9\"\n")
    e = refusal(tmp_path, lambda: open_session(s))
    assert type(e) is CaptureError
    assert str(e) == "session.toml:2: not UTF-8 text (byte 0xe9); save it as UTF-8."


def test_non_utf8_calibration_is_a_one_line_error(tmp_path, sessions):
    s, _ = sessions
    (s / "calibration.toml").write_bytes(b"\xff\xfeunit = 'm'\n")
    e = refusal(tmp_path, lambda: open_session(s))
    assert type(e) is CalibrationError
    assert str(e) == "calibration.toml:1: not UTF-8 text (byte 0xff); save it as UTF-8."


@pytest.mark.parametrize("old, new, message", [
    ("translation = [", "translation = [inf, ", "[cam_0] camera 'c0': translation must have "
     "shape (3,); got (4,)"),
    ("rotation = [", "rotation = [nan, 0, 0] #", "[cam_0] camera 'c0': rotation has a value "
     "that is not finite (inf or nan); every value must be a number"),
    ("matrix = [[", "matrix = [[inf, 0, 0], [0, 1, 0], [0, 0, 1]] #", "[cam_0] camera 'c0': "
     "matrix has a value that is not finite (inf or nan); every value must be a number"),
    ("matrix = [[", "matrix = [[1, 0, 0], [0, 0, 0], [0, 0, 1]] #", "[cam_0] camera 'c0': "
     "matrix is not invertible; expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy "
     "non-zero"),
    ("size = [", "size = [inf, 60] #", "[cam_0] has a value of the wrong kind (cannot convert "
     "float infinity to integer)"),
    ("size = [", "size = [100000, 100000] #", "[cam_0] size [100000, 100000] is more than 50 "
     "megapixels, the most p2v reads"),
])
def test_bad_calibration_values_are_one_line_errors(tmp_path, sessions, old, new, message):
    s, _ = sessions
    cal = s / "calibration.toml"
    text = cal.read_text()
    head, tail = text.split("[cam_1]", 1)
    cal.write_text(head.replace(old, new, 1) + "[cam_1]" + tail)
    e = refusal(tmp_path, lambda: open_session(s))
    assert type(e) is CalibrationError
    assert str(e) == "calibration.toml: " + message
    # Read on its own, the file is named as given.
    with pytest.raises(CalibrationError, match=r"^" + str(cal).replace(".", r"\.")):
        read_calibration(cal)


@pytest.mark.parametrize("text, message", [
    ("fps = 'fast'", "session.toml: fps must be a positive number of frames per second; got "
     "'fast'."),
    ("fps = nan", "session.toml: fps must be a positive number of frames per second; got nan."),
    ("fps = true", "session.toml: fps must be a positive number of frames per second; got "
     "True."),
    ("bounds = [[0, 0], [1, 1, 1]]", "session.toml: bounds must be [[xmin, ymin, zmin], [xmax, "
     "ymax, zmax]] in metres; got [[0, 0], [1, 1, 1]]."),
    ("bounds = [[0, 0, 0], [1, inf, 1]]", "session.toml: bounds must be [[xmin, ymin, zmin], "
     "[xmax, ymax, zmax]] in metres, finite, each min below its max; got [[0.0, 0.0, 0.0], "
     "[1.0, inf, 1.0]]."),
    ("fps = ", "session.toml: not valid TOML (Invalid value (at line 1, column 7))."),
])
def test_bad_session_toml_values_are_one_line_errors(tmp_path, sessions, text, message):
    s, _ = sessions
    (s / "session.toml").write_text(text + "\n")
    assert str(refusal(tmp_path, lambda: open_session(s))) == message


def test_a_folder_that_is_not_a_session_is_named_by_its_name(tmp_path):
    (tmp_path / "empty").mkdir()
    assert str(refusal(tmp_path, lambda: open_session(tmp_path / "empty"))) == (
        "empty: no calibration.toml (nor a Middlebury *_par.txt).")
    assert str(refusal(tmp_path, lambda: open_session(tmp_path / "nope"))) == (
        "nope: not a folder; a session is a folder with calibration.toml (or a Middlebury "
        "*_par.txt).")


@given(st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12) |
       st.sampled_from(["/etc/passwd", "..", ".", "a/../../b", "C:\\x", "\\\\srv\\x", "a/b"]))
def test_an_entry_resolves_inside_the_folder_or_is_refused(tmp_path_factory, entry):
    root = tmp_path_factory.getbasetemp() / "prop"
    root.mkdir(exist_ok=True)
    folder = SessionFolder.of(root)
    try:
        path = folder.path(entry, CaptureError)
    except CaptureError as e:
        assert "\n" not in str(e) and str(root) not in str(e)
    else:
        assert path.is_relative_to(folder.real)
    if not plain_name(entry):
        return
    assert folder.path(entry, CaptureError) == folder.real / entry


@pytest.mark.parametrize("suffix, fourcc", [(".mp4", "mp4v"), (".avi", "MJPG")])
def test_a_video_session_opens_and_reads_its_frames(tmp_path, sessions, suffix, fourcc):
    s, _ = sessions
    for p in (s / "c0_masks").iterdir():
        p.unlink()
    (s / "c0_masks").rmdir()
    w = cv2.VideoWriter(str(s / f"c0{suffix}"), cv2.VideoWriter_fourcc(*fourcc), 10, (300, 300))
    for i in range(2):
        w.write(np.full((300, 300, 3), 40 + 80 * i, np.uint8))
    w.release()
    session = open_session(s)
    assert session.n_frames == 2
    assert session.image(0, 1).shape == (300, 300, 3)
    assert abs(float(session.image(0, 1).mean()) - 120) < 10
    assert [m.shape for m in session.masks(1)] == [(300, 300)] * 6


def _loads_or_refuses(root: Path) -> None:
    try:
        open_session(root).masks(0)
    except CoreError as e:
        assert "\n" not in str(e) and str(root) not in str(e)


@settings(max_examples=60, deadline=None)
@given(target=st.sampled_from(["calibration.toml", "session.toml", "x_par.txt"]),
       cut=st.integers(0, 400), junk=st.binary(max_size=12))
def test_any_damage_to_a_description_loads_or_is_a_one_line_core_error(tmp_path_factory,
                                                                         target, cut, junk):
    root = tmp_path_factory.mktemp("damaged")
    if target == "x_par.txt":
        make_middlebury(root, par_line("a.png"))
    else:
        make_mask_session(root, size=(300, 300))
        (root / "session.toml").write_text("fps = 30\nbounds = [[-1, -1, -1], [1, 1, 1]]\n")
    data = (root / target).read_bytes()
    cut = min(cut, len(data))
    (root / target).write_bytes(data[:cut] + junk + data[cut + len(junk):])
    _loads_or_refuses(root)


def test_a_video_too_large_to_hold_is_refused_before_decoding(tmp_path, sessions, monkeypatch):
    import core.capture.session as session_module

    s, _ = sessions
    for p in (s / "c0_masks").iterdir():
        p.unlink()
    (s / "c0_masks").rmdir()
    w = cv2.VideoWriter(str(s / "c0.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, (300, 300))
    for _ in range(2):
        w.write(np.zeros((300, 300, 3), np.uint8))
    w.release()
    # Two 300x300 frames take 540 kB; a bound below that stands for hours of 4K video.
    monkeypatch.setattr(session_module, "MAX_VIDEO_BYTES", 500_000)
    with pytest.raises(CaptureError, match=r"c0\.avi: 2 frames .* more than the") as e:
        open_session(s).image(0, 0)
    assert "\n" not in str(e.value)
