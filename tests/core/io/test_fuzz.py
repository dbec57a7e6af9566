"""Mutated motion files: every reader ends in a Motion or a one-line FormatError naming the file.

A deterministic corpus (seeded ``random.Random``, so a failure names a case that reproduces)
is made from small valid files: the shipped ``test_mocapbank.bvh`` and CMU 86 ASF/AMC cut to
a few frames, and CSV and NPZ files written from them. Each case mutates one file with a few
byte or token edits (bit flips, deletions, repeats, truncation, non-UTF-8 bytes, unicode
digits, huge, tiny and non-finite numbers, over-long names, keywords without their value) and
reads it through :func:`core.io.load_motion`, as the command line does. Hand-made cases pin
the sites an adversarial run found (issue #17) with their messages, and forged NPZ sizes are
read under ``tracemalloc`` to show that no count from a file allocates more than the file
holds.
"""

from __future__ import annotations

import io
import random
import re
import struct
import traceback
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.errors import FormatError
from core.io import load_motion, read_asf, read_bvh, save_motion
from core.io.npz import skeleton_arrays
from core.motion import Motion

DATA = Path(__file__).resolve().parents[2] / "data"

CASES_PER_SEED = 500
"""Mutated files per seed file: 5,500 over the 11 seeds."""

# Values that have broken parsers: tiny, huge and non-finite numbers, digits int() refuses,
# counts no file holds, names over 255 bytes, structure words out of place.
INTERESTING = ["", "0", "-1", "1", "5e-324", "1e-320", "1e308", "1e999", "-1e999", "nan",
               "inf", "-inf", "²", "١٢", "٣", "0x10", "1_000", "9" * 30, "9" * 5000,
               "99999999999", "QRS", "XXY", "xyz", "{", "}", "{{", "ROOT", "JOINT", "End",
               "Site", "CHANNELS", "OFFSET", "MOTION", "Frames:", "Frame", "Time:", "begin",
               "end", "root", "name", "length", "axis", "dof", "order", ":root", ":bonedata",
               ":hierarchy", ":units", ":DEGREES", "#", ",", '"', '"a,b"', "\ufeff", "\u2028",
               "\x85", "\x0c", "a" * 300, "ß" * 200, "frame", "time", "root.tx", "a.rx",
               "Xposition", "Zrotation", "tx", "rx", "\udcff"]
RAW = [b"\xff", b"\xfe\xff", b"\x80\x81", b"\xc3", b"\xe2\x82", b"\x00", b"\r", b"\n\n",
       "²".encode(), "١".encode(), b"\xef\xbb\xbf", b"PK\x03\x04", b"\x93NUMPY"]


# -- seed files ---------------------------------------------------------------------------
def _bvh_seed() -> bytes:
    lines = (DATA / "bvh" / "test_mocapbank.bvh").read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.strip() == "MOTION")
    return ("\n".join(lines[:i] + ["MOTION", "Frames: 2", "Frame Time: 0.0333333"]
                      + lines[i + 3:i + 5]) + "\n").encode()


def _amc_seed(amc_01: Path) -> bytes:
    lines = amc_01.read_text().splitlines()
    second = lines.index("3")  # header, frames 1 and 2
    return ("\n".join(lines[:second]) + "\n").encode()


def _npz_bytes(arrays: dict[str, np.ndarray], compressed: bool) -> bytes:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


def _motion_arrays(m: Motion, skeleton: bool = True) -> dict[str, np.ndarray]:
    arrays = {"p2v_version": np.array(1), "values": m.values,
              "channels": np.array(m.channels, dtype=str), "fps": np.array(m.fps)}
    if skeleton and m.skeleton is not None:
        arrays.update(skeleton_arrays(m.skeleton))
    return arrays


@pytest.fixture(scope="module")
def seeds(tmp_path_factory, amc_01, asf_path) -> dict[str, tuple[str, bytes]]:
    """Seed name: (suffix, bytes) of small valid files, each read once to show it is."""
    d = tmp_path_factory.mktemp("seeds")
    bvh = _bvh_seed()
    amc = _amc_seed(amc_01)
    (d / "s.bvh").write_bytes(bvh)
    (d / "s.amc").write_bytes(amc)
    from_bvh = read_bvh(d / "s.bvh")
    from_amc = load_motion(d / "s.amc", asf=asf_path)
    save_motion(from_bvh, d / "bvh.csv")
    save_motion(from_amc.frames(0, 2), d / "cmu.csv")
    out = {
        "bvh": (".bvh", bvh),
        "amc": (".amc", amc),
        "asf": (".asf", asf_path.read_bytes()),
        "csv-bvh": (".csv", (d / "bvh.csv").read_bytes()),
        "csv-cmu": (".csv", (d / "cmu.csv").read_bytes()),
        "npz-bvh": (".npz", _npz_bytes(_motion_arrays(from_bvh), True)),
        "npz-bvh-stored": (".npz", _npz_bytes(_motion_arrays(from_bvh), False)),
        "npz-cmu": (".npz", _npz_bytes(_motion_arrays(from_amc.frames(0, 2)), True)),
        "npz-cmu-stored": (".npz", _npz_bytes(_motion_arrays(from_amc.frames(0, 2)), False)),
        "npz-rig": (".npz", _npz_bytes(_motion_arrays(from_amc.frames(0, 2), False), True)),
        "npz-rig-stored": (".npz", _npz_bytes(_motion_arrays(from_amc.frames(0, 2), False),
                                              False)),
    }
    for name, (suffix, data) in out.items():
        p = d / f"{name}{suffix}"
        p.write_bytes(data)
        assert isinstance(_read(p, asf_path, d / "s.amc"), Motion), name
    return out


# -- mutations ----------------------------------------------------------------------------
_TOKEN = re.compile(rb"(\s+)")


def _mutate_tokens(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    parts = _TOKEN.split(data)  # tokens at even indices, the whitespace between at odd
    words = list(range(0, len(parts), 2))
    i = rng.choice(words)
    op = rng.randrange(6)
    if op == 0:
        new = rng.choice(INTERESTING).encode("utf-8", "surrogateescape")
        parts[i] = new
        what = f"token {i // 2} -> {new[:20]!r}"
    elif op == 1:
        parts[i] = b""
        what = f"token {i // 2} deleted"
    elif op == 2:
        parts[i] = parts[i] + b" " + parts[i]
        what = f"token {i // 2} doubled"
    elif op == 3:  # a keyword without its value: drop the rest of the line
        start = sum(len(p) for p in parts[:i + 1])
        end = data.find(b"\n", start)
        return data[:start] + (data[end:] if end >= 0 else b""), f"line cut after token {i // 2}"
    elif op == 4:
        j = rng.choice(words)
        parts[i], parts[j] = parts[j], parts[i]
        what = f"tokens {i // 2} and {j // 2} swapped"
    else:
        parts[i] = parts[i] * rng.choice([2, 50, 1000])
        what = f"token {i // 2} repeated"
    return b"".join(parts), what


def _mutate_lines(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    lines = data.split(b"\n")
    i = rng.randrange(len(lines))
    op = rng.randrange(4)
    if op == 0:
        del lines[i]
        what = f"line {i + 1} deleted"
    elif op == 1:
        lines[i:i] = [lines[i]] * rng.choice([1, 2, 100, 2000])
        what = f"line {i + 1} repeated"
    elif op == 2:
        j = rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
        what = f"lines {i + 1} and {j + 1} swapped"
    else:
        lines = lines[:i]
        what = f"cut before line {i + 1}"
    return b"\n".join(lines), what


def _mutate_bytes(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    b = bytearray(data)
    if not b:
        return bytes(rng.choice(RAW)), "empty -> raw"
    i = rng.randrange(len(b))
    op = rng.randrange(6)
    if op == 0:
        bit = rng.randrange(8)
        b[i] ^= 1 << bit
        what = f"bit {bit} of byte {i} flipped"
    elif op == 1:
        b[i] = rng.choice([0, 1, 0x7F, 0x80, 0xFF, rng.randrange(256)])
        what = f"byte {i} -> {b[i]}"
    elif op == 2:
        raw = rng.choice(RAW)
        b[i:i] = raw
        what = f"{raw!r} inserted at {i}"
    elif op == 3:
        n = rng.choice([1, 4, 64, 1024])
        del b[i:i + n]
        what = f"{n} bytes deleted at {i}"
    elif op == 4:
        n = rng.choice([1, 8, 512])
        b[i:i] = b[i:i + n] * rng.choice([1, 3])
        what = f"{n} bytes repeated at {i}"
    else:
        del b[i:]
        what = f"cut at byte {i}"
    return bytes(b), what


def _mutate_zip_sizes(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """A zip record's declared compressed or uncompressed size rewritten.

    Forged ``.npy`` shapes need a sound CRC to be seen, so :func:`npz_cases` builds those.
    """
    sig = rng.choice([b"PK\x01\x02", b"PK\x03\x04"])
    spots = [m.start() for m in re.finditer(re.escape(sig), data)]
    if not spots:
        return _mutate_bytes(data, rng)
    # Central directory: sizes at +20 and +24; local header: at +18 and +22.
    field = rng.choice(spots) + (20 if sig == b"PK\x01\x02" else 18) + rng.choice([0, 4])
    value = rng.choice([0, 1, 0x7FFFFFFF, 0xFFFFFFFF, 1 << 20])
    b = bytearray(data)
    b[field:field + 4] = struct.pack("<I", value)
    return bytes(b), f"zip size field at {field} -> {value}"


SLOT_VALUES = [b"", b"0", b"-1", b"5e-324", b"1e308", b"1e999", b"nan", b"-inf", "²".encode(),
               "١٢".encode(), b"9" * 30, b"9" * 5000, b"QRS", b"{", b"}", b"a" * 300, b"\xff\xfe",
               b"root", b"end", b"#", b",", b":x", b'"']
"""What each keyword and each keyword's value is replaced by in :func:`slot_mutations`."""

_CELL = re.compile(rb"[^\s,]+")


def slot_mutations(data: bytes, most: int, rng: random.Random) -> list[tuple[bytes, str]]:
    """Every kind of token replaced by each of :data:`SLOT_VALUES`, and each line cut short.

    A token's kind is its line's first word and its place on the line (first, second, last):
    ``Frames: 2`` has the kinds (frames:, 0) and (frames:, 1), a frame row's numbers
    (#, 0), (#, 1) and (#, last). The first, middle and last token of each kind are used,
    ``most`` of them at most, so a rare slot (the frame count) is as sure to be hit as the
    hundreds of numbers in frame rows.
    """
    kinds: dict[tuple[bytes, str], list[tuple[int, int, int]]] = {}
    at = 0
    for line in data.split(b"\n"):
        cells = list(_CELL.finditer(line))
        if cells:
            first = cells[0].group().lower()
            head = first if first[:1].isalpha() or first[:1] in b":{}" else b"#"
            for k, c in enumerate(cells):
                place = "0" if k == 0 else "1" if k == 1 else "last" if k == len(cells) - 1 \
                    else ""
                if place:
                    kinds.setdefault((head, place), []).append((at + c.start(), at + c.end(),
                                                                at + len(line)))
        at += len(line) + 1
    slots = sorted({s for spots in kinds.values()
                    for s in (spots[0], spots[len(spots) // 2], spots[-1])})
    if len(slots) > most:
        slots = sorted(rng.sample(slots, most))
    out = []
    for start, end, line_end in slots:
        for v in SLOT_VALUES:
            out.append((data[:start] + v + data[end:], f"{data[start:end][:20]!r}@{start} -> "
                                                        f"{v[:12]!r}"))
        out.append((data[:start] + data[line_end:], f"line cut before {start}"))
    return out


def mutate(data: bytes, suffix: str, rng: random.Random) -> tuple[bytes, list[str]]:
    """One to three edits; text files get token and line edits, every file byte edits."""
    ops = []
    for _ in range(rng.choice([1, 1, 2, 3])):
        if suffix == ".npz":
            f = rng.choice([_mutate_bytes, _mutate_bytes, _mutate_zip_sizes])
        else:
            f = rng.choice([_mutate_tokens, _mutate_tokens, _mutate_lines, _mutate_bytes])
        data, what = f(data, rng)
        ops.append(what)
    return data, ops


# -- checking -----------------------------------------------------------------------------
def _read(path: Path, asf: Path, amc: Path):
    """Read ``path`` as p2v's command line does; ``asf`` and ``amc`` pair with a mutated one."""
    if path.suffix == ".asf":
        read_asf(path)  # the skeleton alone, then the motion over it
        return load_motion(amc, asf=path)
    if path.suffix == ".amc":
        return load_motion(path, asf=asf)
    return load_motion(path)


def _site(e: BaseException) -> str:
    """The innermost ``core/`` frame of a traceback, ``file:function:line``."""
    site = "?"
    for frame in traceback.extract_tb(e.__traceback__):
        if "/core/" in frame.filename:
            site = f"{frame.filename.split('/core/')[-1]}:{frame.name}:{frame.lineno}"
    return site


def check(path: Path, asf: Path, amc: Path) -> str | None:
    """None when reading ends well; otherwise what went wrong, for the failure report."""
    try:
        result = _read(path, asf, amc)
    except FormatError as e:
        msg = str(e)
        if "\n" in msg or "\r" in msg:
            return f"multi-line message {msg[:300]!r}"
        if e.path not in (str(path), str(asf), str(amc)) or not msg.startswith(e.path):
            return f"message does not start with the file: {msg[:300]!r}"
        return None
    except Exception as e:  # noqa: BLE001 - any other exception is the failure looked for
        return f"{type(e).__name__} at {_site(e)}: {str(e)[:200]}"
    if not isinstance(result, Motion):
        return f"returned {type(result).__name__}"
    return None


SEEDS = ["bvh", "amc", "asf", "csv-bvh", "csv-cmu", "npz-bvh", "npz-bvh-stored", "npz-cmu",
         "npz-cmu-stored", "npz-rig", "npz-rig-stored"]


@pytest.mark.parametrize("seed", SEEDS)
def test_mutated_files_load_or_raise_one_line_format_errors(seed, seeds, tmp_path, asf_path):
    suffix, data = seeds[seed]
    amc = tmp_path / "pair.amc"
    amc.write_bytes(seeds["amc"][1])
    failures = []
    for case in range(CASES_PER_SEED):
        rng = random.Random(f"{seed}-{case}")
        mutated, ops = mutate(data, suffix, rng)
        path = tmp_path / f"m{case}{suffix}"
        path.write_bytes(mutated)
        problem = check(path, asf_path, amc)
        if problem:
            failures.append(f"{seed} case {case} ({'; '.join(ops)}): {problem}")
        path.unlink()
    assert not failures, f"{len(failures)} of {CASES_PER_SEED}:\n" + "\n".join(failures[:20])


SLOTS_PER_SEED = {"bvh": 70, "amc": 40, "asf": 60, "csv-bvh": 40, "csv-cmu": 40}
"""Token slots replaced per text seed, at most (24 files each): 4,056 files in all."""


@pytest.mark.parametrize("seed", list(SLOTS_PER_SEED))
def test_every_keyword_and_value_replaced_loads_or_raises(seed, seeds, tmp_path, asf_path):
    suffix, data = seeds[seed]
    amc = tmp_path / "pair.amc"
    amc.write_bytes(seeds["amc"][1])
    failures = []
    cases = slot_mutations(data, SLOTS_PER_SEED[seed], random.Random(seed))
    for case, (mutated, what) in enumerate(cases):
        path = tmp_path / f"s{case}{suffix}"
        path.write_bytes(mutated)
        problem = check(path, asf_path, amc)
        if problem:
            failures.append(f"{seed} slot case {case} ({what}): {problem}")
        path.unlink()
    assert not failures, f"{len(failures)} of {len(cases)}:\n" + "\n".join(failures[:20])


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.sampled_from(SEEDS), salt=st.integers(0, 2**32 - 1),
       edits=st.lists(st.tuples(st.integers(0, 10**9), st.binary(max_size=8)), max_size=4))
def test_random_splices_load_or_raise_one_line_format_errors(seed, salt, edits, seeds,
                                                             tmp_path, asf_path):
    # Hypothesis picks the corpus's own mutations (through ``salt``) plus raw byte splices,
    # and shrinks a failure to the smallest edit list that shows it.
    suffix, data = seeds[seed]
    data, _ = mutate(data, suffix, random.Random(salt))
    for at, raw in edits:
        i = at % (len(data) + 1)
        data = data[:i] + raw + data[i + len(raw) // 2:]
    amc = tmp_path / "pair.amc"
    amc.write_bytes(seeds["amc"][1])
    path = tmp_path / f"h{suffix}"
    path.write_bytes(data)
    assert check(path, asf_path, amc) is None


# -- NPZ: arrays of the wrong kind, forged sizes --------------------------------------------
def _npy(a: np.ndarray, header_edit: tuple[bytes, bytes] | None = None) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=True)
    raw = buf.getvalue()
    if header_edit is not None:  # same header length: the dict is padded with spaces
        old, new = header_edit
        n = int.from_bytes(raw[8:10], "little")
        header = raw[10:10 + n].replace(old, new)
        header = header.rstrip(b" \n")
        header = header + b" " * (n - 1 - len(header)) + b"\n"
        assert len(header) == n, "the forged header must fit the original's padding"
        raw = raw[:10] + header + raw[10 + n:]
    return raw


def _zip(members: dict[str, bytes], method: int = zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as zf:
        for name, raw in members.items():
            zf.writestr(name, raw)
    return buf.getvalue()


def npz_cases(arrays: dict[str, np.ndarray]) -> list[tuple[bytes, str]]:
    """NPZ files whose zip is sound but whose arrays lie, or whose declared sizes do."""
    d = arrays["values"].shape[1]
    j = len(arrays["skeleton_names"])
    swaps: dict[str, list[object]] = {
        "values": [np.zeros((0, d)), np.zeros((2,)), np.zeros((2, d, 1)),
                   np.zeros((2, d), complex), np.full((2, d), "x"), np.zeros((2, d), bool),
                   np.array([[None] * d] * 2, dtype=object), np.zeros((2, d - 1)),
                   np.zeros((2, d), np.float16), np.zeros((2, 0))],
        "channels": [np.arange(d), np.array(["a"] * d), np.array([["a"] * d]),
                     np.array([b"a"] * d), np.array(["a"]), np.array("a")],
        "fps": [np.array(0.0), np.array(-1.0), np.array(np.nan), np.array(np.inf),
                np.array([1.0, 2.0]), np.array("30"), np.zeros((0,)), np.array(1e-320),
                np.array(30, np.uint8), np.array(1j)],
        "skeleton_names": [np.array(["a"] * j), np.arange(j), np.array(["a"])],
        "skeleton_parents": [np.full(j, 5), np.full(j, -7), np.zeros(j, float),
                             np.full(j, 2**62), np.arange(j)[::-1].copy(),
                             np.zeros(j, np.uint64) - np.uint64(1)],
        "skeleton_offsets": [np.zeros((j, 2)), np.full((j, 3), np.nan), np.zeros(j)],
        "skeleton_axes": [np.zeros((j, 3)), np.full((j, 3, 3), np.inf)],
        "skeleton_channels": [np.array("not json"), np.array("[" * 100_000),
                              np.array('{"a": 1}'), np.array("[[1]]"),
                              np.array('[["qx"]]'), np.array("[]"), np.array(["[]"])],
        "skeleton_rotation_orders": [np.array('["Q"]'), np.array("[]"), np.array("[1]")],
    }
    out = []
    for key, news in swaps.items():
        for k, new in enumerate(news):
            arr = dict(arrays, **{key: new})
            out.append((_zip({f"{n}.npy": _npy(np.asarray(a)) for n, a in arr.items()}),
                        f"{key} -> variant {k}"))
        rest = {f"{n}.npy": _npy(a) for n, a in arrays.items() if n != key}
        out.append((_zip(rest), f"{key} left out"))
        out.append((_zip(dict(rest, **{key: b"raw bytes, not .npy"})), f"{key} not .npy"))
    # Headers that declare far more than the member holds, or what np.load must not parse.
    values = arrays["values"]
    shape = repr(values.shape).encode()
    for new in [b"(99999999999, 99999)", b"(10000000000000000000000,)", b"(-1, 5)",
                b"(0, 0)", b"(1, 1)"]:
        for method in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            members = {f"{n}.npy": _npy(a) for n, a in arrays.items()}
            members["values.npy"] = _npy(values, (shape, new))
            out.append((_zip(members, method), f"values shape {new!r}, method {method}"))
    descr = b"'descr': '<f8'"
    for old, new in [(descr, b"'descr': '|O' "), (descr, b"'descr': '<U0'")]:
        members = {f"{n}.npy": _npy(a) for n, a in arrays.items()}
        members["values.npy"] = _npy(values, (old, new))
        out.append((_zip(members), f"values {new!r}"))
    big = b"\x93NUMPY\x02\x00" + (200_000).to_bytes(4, "little") + b"{" + b" " * 199_998 + b"\n"
    members = {f"{n}.npy": _npy(a) for n, a in arrays.items()}
    out.append((_zip(dict(members, **{"values.npy": big})), "a 200 kB .npy header"))
    out.append((_zip(dict(members, **{"values.npy": b"\x93NUMPY\x03\x00" + big[8:]})),
                "a version 3.0 header"))
    # Zip records that declare sizes the archive cannot hold, and methods numpy never writes.
    sound = _zip(members)
    for sig, field in [(b"PK\x01\x02", 24), (b"PK\x03\x04", 22), (b"PK\x01\x02", 20)]:
        for value in (0x7FFFFFFF, 0xFFFFFFFE, 3):
            b = bytearray(sound)
            for m in re.finditer(re.escape(sig), sound):
                b[m.start() + field:m.start() + field + 4] = struct.pack("<I", value)
            out.append((bytes(b), f"{sig!r} +{field} -> {value}"))
    b = bytearray(sound)
    for m in re.finditer(re.escape(b"PK\x01\x02"), sound):
        b[m.start() + 8] |= 1  # the encrypted flag
    out.append((bytes(b), "every member marked encrypted"))
    for method in (zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA):
        out.append((_zip(members, method), f"compression method {method}"))
    return out


def test_npz_with_lying_arrays_or_sizes_raises_without_allocating(seeds, tmp_path, asf_path):
    """No case allocates more than a few MB: sizes are checked before anything is read."""
    path = tmp_path / "seed.npz"
    path.write_bytes(seeds["npz-bvh"][1])
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    failures = []
    for case, (data, what) in enumerate(npz_cases(arrays)):
        p = tmp_path / f"n{case}.npz"
        p.write_bytes(data)
        tracemalloc.start()
        try:
            problem = check(p, asf_path, asf_path)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        if problem is None and peak > 16 * 2**20:
            problem = f"peak memory {peak / 2**20:.0f} MB"
        if problem:
            failures.append(f"npz case {case} ({what}): {problem}")
    assert not failures, "\n".join(failures)


# -- the sites the adversarial run found, each with its message -----------------------------
BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 4 5 6 7 8 9
1 2 3 4 5 6 7 8 9
"""

ASF = """:units
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     name a
     direction 0 1 0
     length 2
     axis 0 0 20 XYZ
    dof rx ry
  end
  begin
     name b
     direction 1 0 0
     length 1
     axis 0 0 0 XYZ
    dof rz
  end
:hierarchy
  begin
    root a
    a b
  end
"""
AMC = ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 4 5 6\na 1 2\nb 3\n"


@pytest.mark.parametrize("old, new, message", [
    ("Frame Time: 0.5", "Frame Time: 5e-324", r":18: Frame Time must be a positive number of "
                                               r"seconds, found 5e-324$"),
    ("Frame Time: 0.5", "Frame Time: nan", r":18: Frame Time must be .*, found nan$"),
    ("Frame Time: 0.5", "Frame Time: 1e999", r":18: Frame Time must be .*, found inf$"),
    ("Frame Time: 0.5", "Frame Time: 0", r":18: Frame Time must be .*, found 0.0$"),
    ("Frames: 2", "Frames: ²", r":17: expected the frame count, found '²'$"),
    ("Frames: 2", "Frames: ١", r":17: expected the frame count, found '١'$"),
    ("Frames: 2", "Frames: " + "9" * 5000, r":17: the frame count 99999999999999999999\.\.\. is "
                                           r"more than a file of 20 lines can hold$"),
    ("Frames: 2", "Frames: 0", r":17: the file holds no frames \(Frames: 0\); a motion needs at "
                               r"least one$"),
    ("CHANNELS 3", "CHANNELS 7", r":9: a channel count 7 is more than the 6 a joint can have$"),
    ("CHANNELS 3", "CHANNELS ³", r":9: expected a channel count, found '³'$"),
    ("OFFSET 0 10 0\n    CHANNELS", "OFFSET 0 nan 0\n    CHANNELS",
     r":8: expected a finite number in OFFSET of 'Chest', found 'nan'$"),
])
def test_bvh_sites(tmp_path, old, new, message):
    p = tmp_path / "x.bvh"
    p.write_text(BVH.replace(old, new, 1))
    with pytest.raises(FormatError, match=re.escape(str(p)) + message):
        load_motion(p)


@pytest.mark.parametrize("old, new, message", [
    ("  length 0.45\n", "  length\n", r":2: units length needs 1 number, found 0$"),
    ("  angle deg\n", "  angle\n", r":3: units angle needs a value after 'angle'$"),
    ("   axis XYZ\n", "   axis\n", r":6: root axis needs a value after 'axis'$"),
    ("   axis XYZ\n", "   axis QRS\n", r":6: root axis must be an order of X, Y and Z such as "
                                       r"XYZ, found 'QRS'$"),
    ("   axis XYZ\n", "   axis XXY\n", r":6: root axis must be .*, found 'XXY'$"),
    ("     name a\n", "     name\n", r":11: a bone's name needs a value after 'name'$"),
    ("     length 2\n", "     length\n", r":13: length needs 1 number, found 0$"),
    ("   position 0 0 0\n", "   position 0 0\n", r":7: root position needs 3 numbers, found 2$"),
    ("   orientation 0 0 0\n", "   orientation\n", r":8: root orientation needs 3 numbers, "
                                                    r"found 0$"),
    ("     direction 0 1 0\n", "     direction 0 1 inf\n",
     r":12: expected a finite number in direction, found 'inf'$"),
    ("    dof rx ry\n", "    dof rx rx\n", r":15: repeated dof in 'rx rx'$"),
    ("     name b\n", "     name a\n", r":17: bone 'a' is defined twice \(first at line 10\)$"),
    ("     name b\n", "     name root\n", r":18: a bone cannot be named 'root'; the root is the "
                                           r":root section$"),
    ("    a b\n", "    a b\n    b a\n", r": bones not connected to root in :hierarchy \(a "
                                         r"cycle\?\): \['a', 'b'\]$"),
    ("  length 0.45\n", "  length 1e-320\n", r": units length 1e-320 is too small to convert "
                                              r"to metres$"),
    ("     name b\n", "     name a_end\n", r": bone 'a_end' has the name of the end site p2v "
                                            r"gives the leaf bone 'a'; rename it$"),
])
def test_asf_sites(tmp_path, old, new, message):
    asf = tmp_path / "x.asf"
    text = ASF.replace(old, new, 1)
    if "a_end" in new:  # a bone a_end beside the leaf bone a, whose end site is a_end too
        text = text.replace("    a b\n", "    root a_end\n")
    if "cycle" in message:
        text = text.replace("    root a\n", "")
    asf.write_text(text)
    amc = tmp_path / "x.amc"
    amc.write_text(AMC)
    with pytest.raises(FormatError, match=re.escape(str(asf)) + message):
        load_motion(amc, asf=asf)


def test_asf_root_order_without_rotations_loads(tmp_path):
    asf = tmp_path / "x.asf"
    asf.write_text(ASF.replace("order TX TY TZ RX RY RZ", "order TX TY TZ RZ"))
    amc = tmp_path / "x.amc"
    amc.write_text(AMC.replace("root 1 2 3 4 5 6", "root 1 2 3 4"))
    m = load_motion(amc, asf=asf)
    assert m.skeleton.rotation_orders[0] == "z"
    assert m.channels[:4] == ("root.tx", "root.ty", "root.tz", "root.rz")


@pytest.mark.parametrize("name, data, message", [
    ("x.csv", "a.rx," + "9" * 200_000 + "\n1,2\n",
     r":1: not a readable CSV row \(field larger than field limit \(131072\)\)$"),
    ("x.csv", "frame,time\n1,2\n", r":1: no channel columns; the header has only "
                                   r"\['frame', 'time'\]$"),
    ("x.npz", "PK\x03\x04 not really", r": not a readable \.npz file \(File is not a zip "
                                       r"file\)$"),
])
def test_csv_and_npz_sites(tmp_path, name, data, message):
    p = tmp_path / name
    p.write_text(data)
    with pytest.raises(FormatError, match=re.escape(str(p)) + message):
        load_motion(p)


def test_corrupt_deflate_data_is_a_format_error(seeds, tmp_path):
    data = bytearray(seeds["npz-bvh"][1])
    start = data.index(b"values.npy") + len(b"values.npy")
    data[start + 40:start + 48] = b"\xff" * 8  # inside the deflate stream
    p = tmp_path / "x.npz"
    p.write_bytes(bytes(data))
    with pytest.raises(FormatError, match=re.escape(str(p)) + r": array 'values': damaged "
                                                             r"\((error|BadZipFile): "):
        load_motion(p)


@pytest.mark.parametrize("suffix", [".bvh", ".amc", ".csv", ".npz", ".asf"])
def test_a_name_over_255_bytes_is_a_format_error(tmp_path, suffix):
    p = tmp_path / ("n" * 300 + suffix)
    with pytest.raises(FormatError, match=r"n{300}\.\w+: cannot read: File name too long$"):
        read_asf(p) if suffix == ".asf" else load_motion(p, asf=tmp_path / "x.asf")


def test_non_utf8_names_and_long_joint_names_load(tmp_path):
    p = tmp_path / "x.bvh"
    p.write_bytes(BVH.replace("Chest", "Br\xfcst" + "e" * 300).encode("latin-1"))
    m = load_motion(p)
    assert m.skeleton.names[1] == "Br\xfcst" + "e" * 300


def test_repeated_joint_names_get_unique_names(tmp_path):
    # "Chest" twice and a joint already named like the renamed one: all three stay distinct.
    text = BVH.replace("    End Site\n    {\n      OFFSET 0 10 0\n    }\n",
                       "    JOINT Chest\n    {\n      OFFSET 0 1 0\n      CHANNELS 1 Zrotation\n"
                       "      End Site\n      {\n        OFFSET 0 1 0\n      }\n    }\n")
    text = text.replace("ROOT Hips", "ROOT Chest_2").replace("1 2 3 4 5 6 7 8 9",
                                                             "1 2 3 4 5 6 7 8 9 10")
    p = tmp_path / "x.bvh"
    p.write_text(text)
    names = load_motion(p).skeleton.names
    assert len(set(names)) == len(names) == 4 and names[1:3] == ("Chest", "Chest_2_2")
