"""Sessions on disk: one folder each, ``session.json`` written atomically, inputs, vocabulary."""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
import threading
import time
import zipfile
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import P2V_ERRORS, AppError
from core.io import MOTION_SUFFIXES, atomic_write_text, load_motion, save_motion
from core.motion import Motion
from core.vocab.collection import Collection, collect

__all__ = ["SessionStore", "SessionNotFound", "UploadRejected", "Session", "STAGING", "MAX_NAME",
           "session_name", "CAPTURE_RECORD", "SYNTHESIZED"]

STAGING = ".staging"
"""Folder under the sessions folder where uploads wait until they are validated."""
ACCEPTED = (".amc", ".asf", ".bvh", ".csv", ".npz", ".zip")
MAX_ZIP_MEMBERS = 200_000
VOCAB_FILE = "vocabulary.json"
CAPTURE_RECORD = "capture_out/capture.npz"
"""What a capture job records (voxels, skeleton curves, models per frame) for the viewer."""
EXPORTS = "exports"
"""Folder of a session's motion converted for download (its inputs never change)."""
SYNTHESIZED = "synthesized"
"""Folder of the motions synthesised from a session's vocabulary."""
UNPACKED_PER_UPLOAD = 8
"""A ``.zip`` or ``.npz`` upload may unpack to this many times ``--max-upload``."""
MAX_UNPACKED = UNPACKED_PER_UPLOAD * 128 * 2**20
"""What an archive may unpack to when the caller gives no limit [bytes] (8 x 128 MB)."""
MAX_RATIO = 500
"""Largest ratio of unpacked to packed bytes of an archive, or of one of its members, over
:data:`RATIO_FREE`: deflated zeros reach 1030, BMP masks with a silhouette 260, PNG and JPEG
frames 1 to 2."""
RATIO_FREE = 16 * 2**20
"""Unpacked size [bytes] up to which the ratio is not checked: an empty 4K BMP mask (8 MB)
deflates like zeros, and a few of them are harmless."""
CHUNK = 1 << 20
"""Bytes copied at a time while unpacking."""


class SessionNotFound(AppError):
    """No session with that id."""


class UploadRejected(AppError):
    """An upload that cannot become a session (bad file, wrong kind, too large)."""

    def __init__(self, message: str, status: int = 422) -> None:
        super().__init__(message)
        self.status = status


@dataclass
class Session:
    """A session's record, as in its ``session.json``."""

    id: str
    name: str
    created: float
    inputs: list[str]
    state: str = "created"
    """created | deriving | derived | failed"""
    jobs: list[dict[str, Any]] = field(default_factory=list)
    motion: str | None = None
    """The input derivation reads (a motion file, not a skeleton); the first of
    :attr:`motions`."""
    motions: list[str] = field(default_factory=list)
    """Every motion file of the session, in upload order, when it has several: a
    collection, one vocabulary derived from them all
    (:func:`core.vocab.collection.derive_collection`). Empty for one motion."""
    asf: str | None = None
    error: str | None = None
    kind: str = "motion"
    """motion (motion files) or capture (a multi-camera session folder in ``capture/``)"""
    info: dict[str, Any] | None = None
    """What :meth:`SessionStore.motion_info` read of ``motion`` (frames, rate, skeleton),
    kept so a listing does not read every motion again."""

    @property
    def motion_files(self) -> list[str]:
        """The session's motion files: :attr:`motions`, or the one :attr:`motion` (a
        session saved before collections, or a captured motion)."""
        return list(self.motions) if self.motions else \
            ([self.motion] if self.motion else [])

    @property
    def is_collection(self) -> bool:
        return len(self.motion_files) > 1

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "name": self.name, "created": self.created,
                "inputs": list(self.inputs), "state": self.state, "jobs": list(self.jobs),
                "motion": self.motion, "motions": list(self.motions),
                "asf": self.asf, "error": self.error,
                "kind": self.kind, "info": self.info}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Session:
        return cls(id=d["id"], name=d["name"], created=float(d["created"]),
                   inputs=list(d.get("inputs", [])), state=d.get("state", "created"),
                   jobs=list(d.get("jobs", [])), motion=d.get("motion"),
                   motions=[str(m) for m in d.get("motions") or []], asf=d.get("asf"),
                   error=d.get("error"), kind=d.get("kind", "motion"),
                   info=d.get("info") if isinstance(d.get("info"), dict) else None)


MAX_NAME = 200
"""Longest session name, in characters."""


def session_name(name: str | None) -> str:
    """A session's display name: control characters dropped, runs of white space one space.

    Raises:
        UploadRejected: 422 when it is longer than :data:`MAX_NAME`.
    """
    clean = " ".join("".join(c for c in (name or "") if c.isprintable() or c.isspace()).split())
    if len(clean) > MAX_NAME:
        raise UploadRejected(f"a session name has at most {MAX_NAME} characters; this one has "
                             f"{len(clean)}.")
    return clean


def _stamp(path: Path) -> list[int]:
    """Size and modification time [ns] of ``path``: what tells a rewritten file (a list, as
    it reads back from JSON)."""
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


def _motion_info(name: str, path: Path, motion: Motion) -> dict[str, Any]:
    """What a session shows of its motion ``name`` read from ``path``."""
    return {"motion": name, "stamp": _stamp(path), "frames": int(motion.n_frames),
            "fps": float(motion.fps), "duration": round(float(motion.duration), 3),
            "skeleton": motion.skeleton is not None}


def _collection_info(names: list[str], motions: list[Motion], first: dict[str, Any]
                     ) -> dict[str, Any]:
    """What a session shows of its collection: the total (frames at the first motion's
    rate), and ``motions``: each file's name, frames, rate, duration and first frame in
    the collection. Refused (422) when the motions cannot be one collection."""
    import warnings

    try:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            col = collect(motions, names)
    except P2V_ERRORS as e:
        raise UploadRejected(f"these motions cannot make one vocabulary: {e}") from None
    return {**first, "frames": int(col.motion.n_frames),
            "duration": round(float(col.motion.duration), 3), "notes": list(col.notes),
            "motions": [{"name": f.name, "start": f.start, "frames": f.n_frames,
                         "fps": m.fps, "duration": round(float(m.duration), 3)}
                        for f, m in zip(col.files, motions, strict=True)]}


def _short(text: str, n: int = 40) -> str:
    """``text`` quoted for a message, cut to ``n`` characters (ids come from clients)."""
    return repr(text if len(text) <= n else text[:n] + "...")


class SessionStore:
    """Thread-safe access to the sessions folder."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._write_lock = threading.Lock()
        self._versions: dict[str, int] = {}
        self._written: dict[str, int] = {}
        self._sessions: dict[str, Session] = {}
        self._unreadable: set[tuple[str, str, tuple[int, ...]]] = set()
        self._load_all()

    # -- persistence -----------------------------------------------------------------------
    def _load_all(self) -> None:
        shutil.rmtree(self.root / STAGING, ignore_errors=True)  # half-done uploads
        for meta in sorted(self.root.glob("*/session.json")):
            try:
                s = Session.from_dict(json.loads(meta.read_text(encoding="utf-8")))
            except (OSError, ValueError, KeyError, TypeError, AttributeError):
                continue  # not ours, or damaged: left alone on disk
            if s.id != meta.parent.name:
                continue
            self._sessions[s.id] = s

    def _snapshot(self, s: Session) -> tuple[str, int, str]:
        """Under ``_lock``: the record as text, with a version number."""
        v = self._versions.get(s.id, 0) + 1
        self._versions[s.id] = v
        return s.id, v, json.dumps(s.to_dict(), indent=1) + "\n"

    def _write(self, snap: tuple[str, int, str]) -> None:
        """Outside ``_lock``: readers never wait for the disk (an fsync can take a while).
        Writes are serialised, and an older snapshot never overwrites a newer one."""
        sid, version, text = snap
        with self._write_lock:
            if self._written.get(sid, 0) >= version or sid not in self._sessions:
                return
            atomic_write_text(self.folder(sid) / "session.json", text)
            self._written[sid] = version

    def _save(self, s: Session) -> None:
        with self._lock:
            snap = self._snapshot(s)
        self._write(snap)

    def folder(self, sid: str) -> Path:
        return self.root / sid

    # -- queries ---------------------------------------------------------------------------
    def list(self) -> list[Session]:
        with self._lock:
            return sorted(self._sessions.values(), key=lambda s: s.created)

    def get(self, sid: str) -> Session:
        with self._lock:
            s = self._sessions.get(sid)
            if s is None:
                raise SessionNotFound(f"no session {_short(sid)}; GET /api/sessions lists "
                                      "them.")
            return s

    def vocabulary_path(self, sid: str) -> Path:
        return self.folder(sid) / VOCAB_FILE

    def input_path(self, sid: str, name: str) -> Path:
        return self.folder(sid) / "inputs" / name

    def capture_record_path(self, sid: str) -> Path:
        return self.folder(sid) / CAPTURE_RECORD

    def load_motion(self, sid: str) -> Motion:
        """The session's motion; of a collection, its motions one after another
        (:func:`core.vocab.collection.collect`), as its vocabulary's frames count them."""
        s = self.get(sid)
        if s.motion is None:
            raise UploadRejected("this session has no motion file")
        if s.is_collection:
            return self.load_collection(sid).motion
        asf = self.input_path(sid, s.asf) if s.asf else None
        return load_motion(self.input_path(sid, s.motion), asf=asf)

    def load_motions(self, sid: str) -> list[Motion]:
        """Each of the session's motion files, read."""
        s = self.get(sid)
        asf = self.input_path(sid, s.asf) if s.asf else None
        return [load_motion(self.input_path(sid, f), asf=asf) for f in s.motion_files]

    def load_collection(self, sid: str) -> Collection:
        """The session's motions made one (:func:`core.vocab.collection.collect`)."""
        import warnings

        s = self.get(sid)
        with warnings.catch_warnings():  # the notes were shown when the session was made
            warnings.simplefilter("ignore")
            return collect(self.load_motions(sid), s.motion_files)

    def motion_info(self, sid: str) -> dict[str, Any] | None:
        """``frames``, ``fps``, ``duration`` [s] and ``skeleton`` (bool) of the session's
        motion; None before a capture has made one, or when it cannot be read.

        Read once per motion file and kept in ``session.json``: a capture writes its motion
        after the session was made (and again when run again), so the record names the file
        and its size and time, and a changed file is read again.
        """
        s = self.get(sid)
        if s.motion is None:
            return None
        path = self.input_path(sid, s.motion)
        try:
            stamp = _stamp(path)
        except OSError:
            return None
        # A collection's info was written when the session was made (its inputs stay).
        if s.info is not None and (s.is_collection or (s.info.get("motion") == s.motion
                                                       and s.info.get("stamp") == stamp)):
            return s.info
        if (sid, s.motion, tuple(stamp)) in self._unreadable:
            return None  # a listing every few seconds must not read a bad file every time
        try:
            info = _motion_info(s.motion, path, self.load_motion(sid))
        except (*P2V_ERRORS, OSError):
            self._unreadable.add((sid, s.motion, tuple(stamp)))
            return None
        self.update(sid, info=info)
        return info

    def motion_bvh(self, sid: str) -> Path:
        """The session's motion as a BVH file: the uploaded or captured ``.bvh`` itself, or
        the motion written as BVH (metres) under ``exports/`` once, on the first request.

        Raises:
            UploadRejected: 409 before a capture, while one runs, or for a motion without
                a skeleton.
        """
        s = self.get(sid)
        if s.state == "capturing":
            raise UploadRejected("a capture of this session is running and rewrites its "
                                 "motion; download it when the capture is done.", 409)
        if s.motion is None:
            raise UploadRejected("this multi-camera session has no motion yet: capture it "
                                 f"first (POST /api/sessions/{sid}/capture).", 409)
        src = self.input_path(sid, s.motion)
        if src.suffix.lower() == ".bvh" and not s.is_collection:
            return src
        # A collection's motion is its files one after another, as its vocabulary sees it.
        stem = "collection" if s.is_collection else Path(s.motion).stem
        out = self.folder(sid) / EXPORTS / f"{stem}.bvh"
        if out.is_file() and out.stat().st_mtime_ns >= src.stat().st_mtime_ns:
            return out
        motion = self.load_motion(sid)
        if motion.skeleton is None:
            raise UploadRejected(f"the motion {s.motion} has no skeleton, so it cannot be "
                                 "written as BVH (a BVH file is a skeleton and its joint "
                                 "angles); upload it as .bvh or .amc with its .asf to have "
                                 "one.", 409)
        out.parent.mkdir(exist_ok=True)
        # Written under a hidden name and renamed: two first requests at once, or one cut
        # off, never leave a half-written file to serve.
        part = out.with_name(f".{secrets.token_hex(4)}.bvh")
        try:
            save_motion(motion, part)
            os.replace(part, out)
        finally:
            part.unlink(missing_ok=True)
        return out

    # -- changes ---------------------------------------------------------------------------
    def update(self, sid: str, **changes: Any) -> Session:
        with self._lock:
            s = self.get(sid)
            for k, v in changes.items():
                setattr(s, k, v)
            snap = self._snapshot(s)
        self._write(snap)
        return s

    def update_job(self, sid: str, job: dict[str, Any]) -> None:
        with self._lock:
            s = self._sessions.get(sid)
            if s is None:
                return
            s.jobs = [j for j in s.jobs if j["id"] != job["id"]] + [dict(job)]
            snap = self._snapshot(s)
        self._write(snap)

    def staging_dir(self) -> Path:
        d = self.root / STAGING / secrets.token_hex(8)
        d.mkdir(parents=True)
        return d

    def create(self, staged: Path, files: Iterable[str], name: str | None,
               sid: str | None = None, *, max_unpacked: int = MAX_UNPACKED) -> Session:
        """Validate staged uploads and turn them into a session; on failure remove them.

        Args:
            staged: the staging folder holding ``files``.
            files: the uploaded file names.
            name: the session's name (the motion's stem when empty).
            sid: the session id (a random one when None).
            max_unpacked: what a ``.zip`` or ``.npz`` may unpack to [bytes], checked on its
                headers before anything is unpacked and counted while unpacking.

        Raises:
            UploadRejected: 422 for a file that cannot become a session, 413 for an archive
                that unpacks to more than ``max_unpacked`` or more than :data:`MAX_RATIO`
                times its size.
        """
        try:
            files = list(files)
            if any(f.lower().endswith(".zip") for f in files):
                return self._create_capture(staged, files, name, sid, max_unpacked)
            motions, asf, info = self._validate(staged, files, max_unpacked)
            sid = sid or secrets.token_hex(6)
            s = Session(id=sid, name=session_name(name) or Path(motions[0]).stem,
                        created=time.time(), inputs=files, motion=motions[0],
                        motions=motions if len(motions) > 1 else [], asf=asf, info=info)
            final = self.folder(sid)
            (staged / "session.json").write_text(json.dumps(s.to_dict(), indent=1) + "\n")
            inputs = staged / "inputs"
            inputs.mkdir()
            for f in files:
                os.replace(staged / f, inputs / f)
            with self._lock:
                os.replace(staged, final)  # one rename: the session appears whole or not
                self._sessions[sid] = s
            return s
        finally:
            shutil.rmtree(staged, ignore_errors=True)

    def _create_capture(self, staged: Path, files: list[str], name: str | None,
                        sid: str | None, max_unpacked: int) -> Session:
        """A multi-camera session uploaded as one ``.zip``: unpacked safely, then opened."""
        from core.capture.session import open_session

        if len(files) != 1:
            raise UploadRejected("upload a capture session as one .zip on its own.")
        archive = staged / files[0]
        target = staged / "capture"
        try:
            with zipfile.ZipFile(archive) as z:
                members = z.infolist()
                if len(members) > MAX_ZIP_MEMBERS:
                    raise UploadRejected(f"{files[0]}: more than {MAX_ZIP_MEMBERS} entries.")
                for m in members:
                    parts = Path(m.filename).parts
                    if m.filename.startswith(("/", "\\")) or ".." in parts or \
                            (len(m.filename) > 1 and m.filename[1] == ":"):
                        raise UploadRejected(f"{files[0]}: entry {m.filename!r} points outside "
                                             "the archive; refused.")
                    if (m.external_attr >> 16) & 0o170000 == 0o120000:
                        raise UploadRejected(f"{files[0]}: entry {m.filename!r} is a link; "
                                             "links are refused.")
                _check_unpacked(files[0], members, archive.stat().st_size, max_unpacked)
                _unpack(files[0], z, members, target, max_unpacked)
        except (zipfile.BadZipFile, zlib.error, EOFError):
            raise UploadRejected(f"{files[0]}: not a readable zip archive (damaged, or an "
                                 "entry is not what its header says).") from None
        except (RuntimeError, NotImplementedError) as e:  # encrypted; deflate64, lzma, ...
            raise UploadRejected(f"{files[0]}: an entry cannot be unpacked ({e}); zip the "
                                 "session again without a password, stored or deflated.") \
                from None
        # A session zipped as one top folder is opened inside it.
        entries = [p for p in target.iterdir() if not p.name.startswith("__MACOSX")]
        root = entries[0] if len(entries) == 1 and entries[0].is_dir() else target
        try:
            cap = open_session(root)
            cap.masks(0)  # the first frame must load: sizes, images, calibration agree
        except P2V_ERRORS as e:
            raise UploadRejected(f"{files[0]}: {str(e).replace(str(root) + os.sep, '')}") \
                from None
        if root != target:
            for item in root.iterdir():
                os.replace(item, target / item.name)
            root.rmdir()
        archive.unlink()
        sid = sid or secrets.token_hex(6)
        s = Session(id=sid, name=session_name(name) or Path(files[0]).stem,
                    created=time.time(), inputs=files, kind="capture")
        (staged / "session.json").write_text(json.dumps(s.to_dict(), indent=1) + "\n")
        with self._lock:
            os.replace(staged, self.folder(sid))
            self._sessions[sid] = s
        return s

    def _validate(self, staged: Path, files: list[str], max_unpacked: int = MAX_UNPACKED
                  ) -> tuple[list[str], str | None, dict[str, Any]]:
        """The session's motions, its skeleton file, and :func:`_motion_info` of the motion
        (read here anyway, so a listing never reads it again). Several motions must make
        a collection (:func:`core.vocab.collection.collect`: one skeleton); the info then
        gives their total and each one's frames (``motions``)."""
        if not files:
            raise UploadRejected("no files uploaded; send one or more motion files in the "
                                 "'files' field (.bvh, .amc with its .asf, .csv, .npz).")
        bad = [f for f in files if Path(f).suffix.lower() not in ACCEPTED]
        if bad:
            raise UploadRejected(f"{bad[0]}: not a motion file; expected one of "
                                 f"{' '.join(ACCEPTED)}.")
        if len(set(files)) != len(files):
            raise UploadRejected("two uploaded files have the same name.")
        asfs = [f for f in files if f.lower().endswith(".asf")]
        motions = [f for f in files if Path(f).suffix.lower() in MOTION_SUFFIXES]
        if not motions:
            raise UploadRejected("no motion among the uploads (an .asf is a skeleton only); "
                                 "add the .amc, .bvh, .csv or .npz.")
        if any(f.lower().endswith(".amc") for f in motions) and len(asfs) != 1:
            raise UploadRejected("an .amc file needs exactly one .asf skeleton uploaded with "
                                 f"it; got {len(asfs)}.")
        asf = asfs[0] if asfs else None
        info: dict[str, Any] = {}
        read: list[Motion] = []
        for f in motions:
            if f.lower().endswith(".npz"):
                _check_npz(staged / f, f, max_unpacked)
            try:
                m = load_motion(staged / f, asf=(staged / asf) if asf else None)
            except P2V_ERRORS as e:
                msg = str(e).replace(str(staged) + os.sep, "")
                raise UploadRejected(msg) from None
            if f == motions[0]:
                info = _motion_info(f, staged / f, m)
            read.append(m)
        if len(motions) > 1:
            info = _collection_info(motions, read, info)
        return motions, asf, info

    def delete(self, sid: str) -> None:
        with self._lock:
            self.get(sid)
            del self._sessions[sid]
            trash = self.root / STAGING / f"deleted-{sid}"
            trash.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.folder(sid), trash)  # gone at once, removed at leisure
        shutil.rmtree(trash, ignore_errors=True)

    def mark_interrupted_jobs(self) -> None:
        """After a restart: jobs that were running are failed, with the reason."""
        with self._lock:
            for s in self._sessions.values():
                changed = False
                for j in s.jobs:
                    if j.get("state") in ("queued", "running"):
                        j.update(state="failed", error="the server stopped while this job "
                                 "was running; run it again.", message="interrupted")
                        changed = True
                if changed:
                    if s.state == "deriving":
                        s.state = "failed"
                        s.error = "derivation interrupted by a server restart"
                    self._save(s)


def _check_unpacked(shown: str, members: list[zipfile.ZipInfo], packed: int,
                    max_unpacked: int) -> None:
    """Refuse an archive whose headers say it unpacks to more than ``max_unpacked`` [bytes],
    or to more than :data:`MAX_RATIO` times its ``packed`` size (a zip bomb), before any of
    it is unpacked. :func:`_unpack` then holds the entries to what the headers say."""
    unpacked = 0
    for m in members:
        if m.file_size > max(RATIO_FREE, MAX_RATIO * m.compress_size):
            raise UploadRejected(
                f"{shown}: entry {m.filename!r} unpacks to {m.file_size} bytes from "
                f"{m.compress_size} (more than {MAX_RATIO} to 1); refused as a zip bomb.", 413)
        unpacked += m.file_size
    if unpacked > max_unpacked:
        raise UploadRejected(
            f"{shown}: unpacks to {unpacked} bytes, more than the {max_unpacked} an upload may "
            f"unpack to ({UNPACKED_PER_UPLOAD} x --max-upload).", 413)
    if unpacked > max(RATIO_FREE, MAX_RATIO * packed):
        raise UploadRejected(f"{shown}: unpacks to {unpacked} bytes from {packed} (more than "
                             f"{MAX_RATIO} to 1); refused as a zip bomb.", 413)


def _unpack(shown: str, z: zipfile.ZipFile, members: list[zipfile.ZipInfo], target: Path,
            max_unpacked: int) -> None:
    """Unpack checked ``members`` of ``z`` into ``target``, counting the bytes: an entry that
    yields more than its header's size, or all of them more than ``max_unpacked`` [bytes],
    stops the unpacking (headers are not trusted alone)."""
    target.mkdir()
    real = os.path.realpath(target)
    total = 0
    for m in members:
        dest = target / m.filename
        inside = os.path.realpath(dest)
        if inside == real:  # "./"
            continue
        if not inside.startswith(real + os.sep):
            raise UploadRejected(f"{shown}: entry {m.filename!r} points outside the archive; "
                                 "refused.")
        try:
            if m.is_dir():
                dest.mkdir(parents=True, exist_ok=True)
                continue
            dest.parent.mkdir(parents=True, exist_ok=True)
            with z.open(m) as src, open(dest, "wb") as out:
                written = 0
                while chunk := src.read(CHUNK):
                    written += len(chunk)
                    total += len(chunk)
                    if written > m.file_size:
                        raise UploadRejected(f"{shown}: entry {m.filename!r} unpacks to more "
                                             f"than the {m.file_size} bytes its header says; "
                                             "refused.", 422)
                    if total > max_unpacked:
                        raise UploadRejected(f"{shown}: unpacks to more than the "
                                             f"{max_unpacked} bytes an upload may unpack to "
                                             f"({UNPACKED_PER_UPLOAD} x --max-upload).", 413)
                    out.write(chunk)
        except (IsADirectoryError, NotADirectoryError, FileExistsError):
            raise UploadRejected(f"{shown}: entry {m.filename!r} clashes with another entry "
                                 "(a file and a folder of the same name).") from None


def _check_npz(path: Path, shown: str, max_unpacked: int) -> None:
    """Refuse a ``.npz`` whose arrays would take more than ``max_unpacked`` [bytes] before
    NumPy allocates them: the zip entries' sizes and ratio (:func:`_check_unpacked`), and
    each ``.npy`` header's shape x itemsize, which must fit in its entry. A file these
    headers cannot be read from is left to the reader to report. As each array fits its
    entry, the entries' sizes bound the arrays' together."""
    with open(path, "rb") as f:
        magic = f.read(len(np.lib.format.MAGIC_PREFIX))
    if magic == np.lib.format.MAGIC_PREFIX:  # a bare .npy: np.load would allocate it
        raise UploadRejected(f"{shown}: a single .npy array, not a .npz archive; save the "
                             "motion with p2v convert (values, channels, fps).")
    try:
        with zipfile.ZipFile(path) as z:
            members = z.infolist()
            _check_unpacked(shown, members, path.stat().st_size, max_unpacked)
            for m in members:
                if not m.filename.endswith(".npy"):
                    continue
                with z.open(m) as f:
                    version = np.lib.format.read_magic(f)
                    read = np.lib.format.read_array_header_1_0 if version == (1, 0) else \
                        np.lib.format.read_array_header_2_0  # 2.0, and 3.0 (UTF-8 names)
                    shape, _, dtype = read(f)
                nbytes = math.prod(shape) * dtype.itemsize
                if nbytes > m.file_size:
                    raise UploadRejected(f"{shown}: array {m.filename[:-4]!r} says {shape} of "
                                         f"{dtype} ({nbytes} bytes) but holds {m.file_size} "
                                         "bytes; refused.")
    except UploadRejected:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, RuntimeError,
            NotImplementedError):
        return  # np.load fails on it the same way, before allocating
