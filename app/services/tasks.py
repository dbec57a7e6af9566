"""What a worker process runs: one job, its progress sent back on a queue."""

from __future__ import annotations

import json
import os
import traceback
from pathlib import Path
from typing import Any

__all__ = ["run_job", "worker_main", "capture_options", "CAPTURED"]

CAPTURE_INPUTS = ("frames", "derive")
"""Options of a capture job that are not capture parameters: which frames, and the
derivation that follows."""


def capture_options(options: dict[str, Any]) -> dict[str, Any]:
    """The :class:`~core.params.CaptureParams` options of a capture job's ``options``."""
    return {k: v for k, v in options.items() if k not in CAPTURE_INPUTS}


def _derive(folder: Path, options: dict[str, Any], send, executor=None) -> dict[str, Any]:
    import warnings

    from core.io import load_motion
    from core.params import DeriveParams
    from core.vocab.collection import derive_collection
    from core.vocab.derive import derive

    params = DeriveParams.from_options(options)
    meta = json.loads((folder / "session.json").read_text(encoding="utf-8"))
    inputs = folder / "inputs"
    asf = inputs / meta["asf"] if meta.get("asf") else None
    names = list(meta.get("motions") or [meta["motion"]])
    send("progress", 0.01, f"reading the motion{'s' if len(names) > 1 else ''}")
    motions = [load_motion(inputs / n, asf=asf) for n in names]

    def report(f: float, m: str) -> None:
        send("progress", 0.02 + 0.93 * f, m)

    if len(motions) == 1:
        result = derive(motions[0], params, progress=report, source={"file": names[0]},
                        executor=executor)
    else:
        with warnings.catch_warnings():  # the notes are kept in the vocabulary's source
            warnings.simplefilter("ignore")
            result = derive_collection(motions, params, names=names, progress=report,
                                       executor=executor)
    send("progress", 0.96, "saving the vocabulary")
    v = result.vocabulary
    v.save(folder / "vocabulary.json")
    return {"segments": v.n_segments, "primitives": v.n_primitives, "behaviors": v.n_behaviors,
            "seconds": round(result.timings["total"], 3)}


CAPTURED = "captured.bvh"
"""The motion a capture job writes into the session's inputs."""


def _capture(folder: Path, options: dict[str, Any], send, executor=None) -> dict[str, Any]:
    from core.capture.record import record_capture, save_record
    from core.capture.session import open_session
    from core.capturing import capture
    from core.io import save_motion
    from core.params import CaptureParams

    params = CaptureParams.from_options(capture_options(options))
    session = open_session(folder / "capture")
    frames = options.get("frames")
    result = capture(session, params, frames=range(*frames) if frames else None,
                     progress=lambda f, m: send("progress", 0.95 * f, m),
                     keep_intermediate=True, executor=executor)
    send("progress", 0.96, "saving the captured motion")
    save_record(record_capture(result), folder / "capture_out" / "capture.npz")
    save_motion(result.motion, folder / "inputs" / CAPTURED)
    return {"motion": CAPTURED, "frames": int(result.motion.n_frames),
            "bad_frames": [int(f) for f in result.bad_frames],
            "joints": len(result.model.names)}


def _be_a_background_process() -> None:
    # Jobs yield the CPU to the API: a lower priority, and one BLAS thread (set before
    # numpy loads) so a job takes one core, not all of them.
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        os.nice(10)
    except OSError:
        pass


class _Tagged:
    """A queue whose messages carry the job they belong to."""

    def __init__(self, queue, job_id: str) -> None:
        self.queue = queue
        self.job_id = job_id

    def put(self, msg: tuple) -> None:
        self.queue.put((self.job_id, *msg))


def worker_main(inbox, outbox, parent: int | None = None) -> None:
    """A persistent worker process: jobs from ``inbox`` one at a time, until ``None``, or
    until its ``parent`` process (the server) is gone.

    Started once and kept, so a job starts at once and the API does not pay for starting
    Python and importing numpy every time.
    """
    import queue

    _be_a_background_process()
    import core.vocab.derive  # noqa: F401 - warm: the first job starts without imports

    outbox.put(("", "ready"))
    while True:
        try:
            item = inbox.get(timeout=1.0)
        except queue.Empty:
            if parent is not None and os.getppid() != parent:
                return  # the server died without stopping us
            continue
        if item is None:
            return
        job_id, kind, folder, options, cluster = item
        run_job(kind, folder, options, _Tagged(outbox, job_id), background=False,
                cluster=cluster)


def run_job(kind: str, folder: str, options: dict[str, Any], queue, *,
            background: bool = True, cluster: str | None = None) -> None:
    """Run one job, sending ("progress", f, msg), ("done", result) or ("error", msg, tb).

    ``cluster``: a Dask scheduler's address (or ``local:N``) the job's frames and blocks
    run on (:mod:`app.cluster`); None runs them here. On a cluster the progress message
    says how many of the step's tasks are done ("segmenting: 3/4 tasks")."""
    if background:
        _be_a_background_process()

    last: list[Any] = [0.0, "starting"]  # the step's progress, which tasks counts add to

    def send(*msg: Any) -> None:
        if msg[0] == "progress":
            last[:] = msg[1:3]
        queue.put(msg)

    def ticks(done: int, total: int) -> None:
        queue.put(("progress", last[0], f"{last[1]}: {done}/{total} tasks"))

    try:
        from app.cluster import cluster_executor
        from core.parallel import counting

        if kind not in ("derive", "capture"):
            raise ValueError(f"unknown job kind {kind!r}")
        with cluster_executor(cluster) as executor, \
                counting(ticks if executor is not None else None):
            run = _derive if kind == "derive" else _capture
            result = run(Path(folder), options, send, executor)
        send("done", result)
    except Exception as e:  # every failure goes back to the server as a message
        from app.errors import P2V_ERRORS

        message = str(e) if isinstance(e, P2V_ERRORS) else f"{type(e).__name__}: {e}"
        send("error", message, traceback.format_exc(limit=5))
