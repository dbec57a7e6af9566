"""Jobs in worker processes: one at a time per session, at most ``workers`` at once; a
job's frames or blocks run on a Dask cluster when the runner has one (``cluster``)."""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import secrets
import threading
import time
from collections.abc import Callable
from typing import Any

from app.errors import AppError
from app.services.store import SessionStore
from app.services.tasks import worker_main

__all__ = ["JobRunner", "JobNotFound", "JobConflict"]


class JobNotFound(AppError):
    """No job with that id."""


RUNNING_STATE = {"derive": "deriving", "capture": "capturing"}
"""The session's state while a job of each kind runs."""


class JobConflict(AppError):
    """The session already has a job queued or running."""


class _Worker:
    """A persistent worker process and its two queues."""

    def __init__(self, ctx) -> None:
        self.inbox = ctx.Queue()
        self.outbox = ctx.Queue()
        # Not a daemon: a capture job runs its frames in a process pool of its own, which
        # daemonic processes may not have. The worker leaves by itself when the server goes
        # (it watches its parent), and stop() ends it on a clean shutdown.
        self.proc = ctx.Process(target=worker_main, args=(self.inbox, self.outbox,
                                                          os.getpid()), name="p2v-worker")
        self.proc.start()
        self.job: str | None = None

    def stop(self) -> None:
        if self.job is None and self.proc.is_alive():
            self.inbox.put(None)
            self.proc.join(timeout=3)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout=5)


class JobRunner:
    """Runs jobs in persistent worker processes and collects their progress.

    Spawned, not forked: the server has threads (uvicorn, viser), and a fork would copy
    their locks mid-flight. A worker that dies fails its job and is replaced.
    """

    def __init__(self, store: SessionStore, workers: int = 1,
                 on_finish: Callable[[str, dict[str, Any]], None] | None = None,
                 poll_s: float = 0.05, cluster: str | None = None) -> None:
        self.store = store
        self.workers = max(1, int(workers))
        self.cluster = cluster
        """Where jobs run their frames and blocks: a Dask scheduler's address (or local:N,
        a cluster per job); None: in the worker process (:mod:`app.cluster`)."""
        self.on_finish = on_finish
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()
        self._jobs: dict[str, dict[str, Any]] = {}
        self._pending: list[str] = []
        self._running: dict[str, _Worker] = {}
        self._idle: list[_Worker] = []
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
            job = self._enqueue(session_id, kind, options)
        self.store.update_job(session_id, job)
        self.store.update(session_id, state=RUNNING_STATE.get(kind, "deriving"), error=None)
        return dict(job)

    def _enqueue(self, session_id: str, kind: str, options: dict[str, Any]) -> dict[str, Any]:
        """Queue a job (under ``_lock``); one queued or running job per session."""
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
        return dict(job)

    def get(self, job_id: str) -> dict[str, Any]:
        with self._lock:
            job = self._jobs.get(job_id)
            if job is None:
                raise JobNotFound(f"no job {job_id[:40]!r}.")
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
            workers = self._idle + list(self._running.values())
            self._idle, self._running = [], {}
        for w in workers:
            w.stop()

    # -- the loop --------------------------------------------------------------------------
    def _update(self, job_id: str, persist: bool = False, **changes: Any) -> dict[str, Any]:
        with self._lock:
            job = self._jobs[job_id]
            job.update(changes)
            snapshot = dict(job)
        if persist:
            self.store.update_job(snapshot["session"], snapshot)
        return snapshot

    def _worker(self) -> _Worker:
        """An idle worker process, started if there is none (under ``_lock``)."""
        while self._idle:
            w = self._idle.pop()
            if w.proc.is_alive():
                return w
        return _Worker(self._ctx)

    def _start_ready(self) -> None:
        started = []
        with self._lock:
            while self._pending and len(self._running) < self.workers:
                job_id = self._pending.pop(0)
                job = self._jobs[job_id]
                w = self._worker()
                w.inbox.put((job_id, job["kind"], str(self.store.folder(job["session"])),
                             job["options"], self.cluster))
                w.job = job_id
                self._running[job_id] = w
                job.update(state="running", started=time.time(), message="starting")
                started.append(dict(job))
        for snapshot in started:
            self.store.update_job(snapshot["session"], snapshot)

    def _finish(self, job_id: str, ok: bool, **changes: Any) -> None:
        with self._lock:
            w = self._running.pop(job_id)
            w.job = None
            if w.proc.is_alive() and not self._stop.is_set():
                self._idle.append(w)  # kept for the next job
            job = {**self._jobs[job_id], "finished": time.time(),
                   "state": "done" if ok else "failed", **changes}
        capture = ok and job["kind"] == "capture"
        # The session's record is written before the job shows as finished, so whoever
        # sees the job finished reads the session's outcome, not its running state.
        if capture:  # the captured motion becomes the session's motion
            self.store.update(job["session"], state="captured", error=None,
                              motion=job["result"]["motion"], asf=None)
        else:
            self.store.update(job["session"], state="derived" if ok else "failed",
                              error=None if ok else job.get("error"))
        self.store.update_job(job["session"], job)
        follow = None
        with self._lock:
            self._jobs[job_id].update(job)
            if capture:
                # Derivation follows a capture; it is queued in the same step that marks the
                # capture done, so whoever sees the capture done also sees the derive.
                try:
                    follow = self._enqueue(job["session"], "derive",
                                           job["options"].get("derive", {}))
                except Exception as e:  # the capture stands; derive can be started by hand
                    follow = e
        if capture:
            if isinstance(follow, Exception):
                self.store.update(job["session"], error=f"derive did not start: {follow}")
            else:
                self.store.update_job(job["session"], follow)
                self.store.update(job["session"], state=RUNNING_STATE["derive"])
        if self.on_finish is not None:
            try:
                self.on_finish(job["session"], job)
            except Exception:  # a listener's failure must not stop the job loop
                pass

    def _drain(self) -> None:
        with self._lock:
            running = list(self._running.items())
        for job_id, w in running:
            finished = False
            while True:
                try:
                    msg = w.outbox.get_nowait()
                except queue_mod.Empty:
                    break
                tag, kind, *rest = msg
                if tag != job_id:
                    continue  # "ready" and the like
                if kind == "progress":
                    self._update(job_id, progress=float(rest[0]), message=str(rest[1]))
                elif kind == "done":
                    self._finish(job_id, True, progress=1.0, message="done", result=rest[0])
                    finished = True
                    break
                elif kind == "error":
                    self._finish(job_id, False, message="failed", error=rest[0])
                    finished = True
                    break
            if not finished and not w.proc.is_alive():
                # Died without a word: killed, out of memory, a crash in native code.
                self._finish(job_id, False, message="failed",
                             error=f"the worker process ended unexpectedly (exit code "
                                   f"{w.proc.exitcode}); run the job again.")

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._start_ready()
                self._drain()
            except Exception:  # keep serving; the next turn retries
                pass
            self._stop.wait(self._poll_s)
