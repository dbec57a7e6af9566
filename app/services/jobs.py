"""Jobs in worker processes: one at a time per session, at most ``workers`` at once."""

from __future__ import annotations

import multiprocessing as mp
import queue as queue_mod
import secrets
import threading
import time
from collections.abc import Callable
from typing import Any

from app.services.store import SessionStore
from app.services.tasks import run_job
from core.errors import CoreError

__all__ = ["JobRunner", "JobNotFound", "JobConflict"]


class JobNotFound(CoreError):
    """No job with that id."""


class JobConflict(CoreError):
    """The session already has a job queued or running."""


class JobRunner:
    """Starts jobs in spawned processes and collects their progress.

    Spawned, not forked: the server has threads (uvicorn, viser), and a fork would copy
    their locks mid-flight.
    """

    def __init__(self, store: SessionStore, workers: int = 1,
                 on_finish: Callable[[str, dict[str, Any]], None] | None = None,
                 poll_s: float = 0.05) -> None:
        self.store = store
        self.workers = max(1, int(workers))
        self.on_finish = on_finish
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()
        self._jobs: dict[str, dict[str, Any]] = {}
        self._pending: list[str] = []
        self._running: dict[str, tuple[Any, Any]] = {}
        self._stop = threading.Event()
        self._poll_s = poll_s
        for s in store.list():  # finished jobs of earlier runs stay visible
            for j in s.jobs:
                self._jobs[j["id"]] = dict(j)
        self._thread = threading.Thread(target=self._loop, name="p2v-jobs", daemon=True)
        self._thread.start()

    # -- API -------------------------------------------------------------------------------
    def submit(self, session_id: str, kind: str, options: dict[str, Any]) -> dict[str, Any]:
        self.store.get(session_id)
        with self._lock:
            busy = [j for j in self._jobs.values() if j["session"] == session_id
                    and j["state"] in ("queued", "running")]
            if busy:
                raise JobConflict(f"session {session_id} already has job {busy[0]['id']} "
                                  f"{busy[0]['state']}; wait for it to finish.")
            job = {"id": secrets.token_hex(6), "session": session_id, "kind": kind,
                   "options": dict(options), "state": "queued", "progress": 0.0,
                   "message": "waiting for a worker", "error": None, "result": None,
                   "created": time.time(), "started": None, "finished": None}
            self._jobs[job["id"]] = job
            self._pending.append(job["id"])
        self.store.update_job(session_id, job)
        self.store.update(session_id, state="deriving", error=None)
        return dict(job)

    def get(self, job_id: str) -> dict[str, Any]:
        with self._lock:
            job = self._jobs.get(job_id)
            if job is None:
                raise JobNotFound(f"no job {job_id!r}.")
            return dict(job)

    def jobs_of(self, session_id: str) -> list[dict[str, Any]]:
        with self._lock:
            return [dict(j) for j in self._jobs.values() if j["session"] == session_id]

    def wait(self, job_id: str, timeout: float = 120.0) -> dict[str, Any]:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            job = self.get(job_id)
            if job["state"] in ("done", "failed"):
                return job
            time.sleep(0.05)
        raise TimeoutError(f"job {job_id} still {self.get(job_id)['state']}")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        with self._lock:
            for proc, _ in self._running.values():
                proc.terminate()
            for proc, _ in self._running.values():
                proc.join(timeout=5)

    # -- the loop --------------------------------------------------------------------------
    def _update(self, job_id: str, persist: bool = False, **changes: Any) -> dict[str, Any]:
        with self._lock:
            job = self._jobs[job_id]
            job.update(changes)
            snapshot = dict(job)
        if persist:
            self.store.update_job(snapshot["session"], snapshot)
        return snapshot

    def _start_ready(self) -> None:
        with self._lock:
            while self._pending and len(self._running) < self.workers:
                job_id = self._pending.pop(0)
                job = self._jobs[job_id]
                q = self._ctx.Queue()
                folder = str(self.store.folder(job["session"]))
                proc = self._ctx.Process(target=run_job, args=(job["kind"], folder,
                                                               job["options"], q),
                                         name=f"p2v-job-{job_id}", daemon=True)
                proc.start()
                self._running[job_id] = (proc, q)
                job.update(state="running", started=time.time(), message="starting")
                snapshot = dict(job)
            else:
                snapshot = None
        if snapshot is not None:
            self.store.update_job(snapshot["session"], snapshot)

    def _finish(self, job_id: str, ok: bool, **changes: Any) -> None:
        with self._lock:
            proc, q = self._running.pop(job_id)
        proc.join(timeout=5)
        job = self._update(job_id, persist=True, finished=time.time(),
                           state="done" if ok else "failed", **changes)
        self.store.update(job["session"], state="derived" if ok else "failed",
                          error=None if ok else job.get("error"))
        if self.on_finish is not None:
            try:
                self.on_finish(job["session"], job)
            except Exception:  # a listener's failure must not stop the job loop
                pass

    def _drain(self) -> None:
        with self._lock:
            running = list(self._running.items())
        for job_id, (proc, q) in running:
            finished = False
            while True:
                try:
                    msg = q.get_nowait()
                except queue_mod.Empty:
                    break
                if msg[0] == "progress":
                    self._update(job_id, progress=float(msg[1]), message=str(msg[2]))
                elif msg[0] == "done":
                    self._finish(job_id, True, progress=1.0, message="done", result=msg[1])
                    finished = True
                    break
                elif msg[0] == "error":
                    self._finish(job_id, False, message="failed", error=msg[1])
                    finished = True
                    break
            if not finished and not proc.is_alive():
                # Died without a word: killed, out of memory, a crash in native code.
                time.sleep(0.05)
                try:
                    msg = q.get_nowait()
                    if msg[0] == "done":
                        self._finish(job_id, True, progress=1.0, message="done", result=msg[1])
                        continue
                except queue_mod.Empty:
                    pass
                self._finish(job_id, False, message="failed",
                             error=f"the worker process ended unexpectedly (exit code "
                                   f"{proc.exitcode}); run the job again.")

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._start_ready()
                self._drain()
            except Exception:  # keep serving; the next turn retries
                pass
            self._stop.wait(self._poll_s)
