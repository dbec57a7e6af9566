"""API latency under 20 concurrent clients polling job status while derivations run.

Starts ``p2v serve`` on loopback, uploads CMU 86_01, then for each phase runs 20 client
threads that each poll ``GET /api/jobs/{id}`` and ``GET /api/sessions/{id}`` every
``--interval`` seconds (10 Hz by default: 200 requests/s in all): first with nothing
running (baseline), then while derivations run one after another in the worker process.
A last phase polls with no pause at all, to show the server's saturation throughput.
Bounded in time; loopback only.

Run: python bench/api_load.py [--seconds 10] [--clients 20]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import ROOT, table  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def poll(base: str, urls: list[str], stop: threading.Event, out: list[float],
         interval: float, offset: float) -> None:
    with httpx.Client(base_url=base, timeout=10) as c:
        i = 0
        time.sleep(offset)  # clients out of step, as real ones are
        next_t = time.perf_counter()
        while not stop.is_set():
            t = time.perf_counter()
            r = c.get(urls[i % len(urls)])
            out.append(time.perf_counter() - t)
            r.raise_for_status()
            i += 1
            next_t += interval
            time.sleep(max(0.0, next_t - time.perf_counter()))


def _client_process(base: str, urls: list[str], n: int, seconds: float, interval: float,
                    first: int, total: int, out) -> None:
    stop = threading.Event()
    results: list[list[float]] = [[] for _ in range(n)]
    threads = [threading.Thread(target=poll, args=(base, urls, stop, results[i], interval,
                                                   interval * (first + i) / total))
               for i in range(n)]
    for t in threads:
        t.start()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join()
    out.put([x for r in results for x in r])


def phase(base: str, urls: list[str], clients: int, seconds: float, interval: float,
          during=None, processes: int = 4) -> np.ndarray:
    """Clients spread over a few processes, so the load generator's own GIL does not
    show up as server latency."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    per = [clients // processes + (1 if i < clients % processes else 0)
           for i in range(processes)]
    procs, first = [], 0
    for n in per:
        procs.append(ctx.Process(target=_client_process, args=(base, list(urls), n, seconds,
                                                                interval, first, clients, q)))
        first += n
    for p in procs:
        p.start()
    if during is not None:
        during(time.monotonic() + seconds + 1.0)
    lat = [x for _ in procs for x in q.get()]
    for p in procs:
        p.join()
    return np.array(lat)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--interval", type=float, default=0.1, help="seconds between polls")
    args = ap.parse_args()
    port, vport = free_port(), free_port()
    folder = Path(tempfile.mkdtemp()) / "sessions"
    proc = subprocess.Popen([sys.executable, "-m", "app", "serve", "--sessions", str(folder),
                             "--port", str(port), "--viewer-port", str(vport)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(base_url=base, timeout=30) as c:
            for _ in range(200):
                try:
                    c.get("/api/health")
                    break
                except httpx.TransportError:
                    time.sleep(0.1)
            demo = ROOT / "sessions" / "demo"
            files = [("files", (n, (demo / n).read_bytes())) for n in ("86_01.amc", "86.asf")]
            sid = c.post("/api/sessions", files=files).json()["id"]
            job = c.post(f"/api/sessions/{sid}/derive").json()["job_id"]
            while c.get(f"/api/jobs/{job}").json()["state"] not in ("done", "failed"):
                time.sleep(0.1)
            urls = [f"/api/jobs/{job}", f"/api/sessions/{sid}"]
            derivations = []

            def keep_deriving(end: float) -> None:
                def run() -> None:
                    with httpx.Client(base_url=base, timeout=30) as d, \
                            __import__("contextlib").suppress(httpx.HTTPError):
                        while time.monotonic() < end:
                            j = d.post(f"/api/sessions/{sid}/derive").json()["job_id"]
                            urls.append(f"/api/jobs/{j}")
                            while d.get(f"/api/jobs/{j}").json()["state"] not in (
                                    "done", "failed"):
                                time.sleep(0.05)
                            derivations.append(j)
                threading.Thread(target=run, daemon=True).start()

            idle = phase(base, urls[:2], args.clients, args.seconds, args.interval)
            busy = phase(base, urls, args.clients, args.seconds, args.interval, keep_deriving)
            flat = phase(base, urls[:2], args.clients, args.seconds / 2, 0.0)
        rows = []
        for name, lat in (("idle (baseline)", idle), ("while deriving", busy),
                          ("no pause (saturation)", flat)):
            ms = lat * 1000
            secs = args.seconds / 2 if name.startswith("no pause") else args.seconds
            rows.append([name, len(ms), len(ms) / secs, float(np.median(ms)),
                         float(np.percentile(ms, 95)), float(np.percentile(ms, 99)),
                         float(ms.max())])
        print(f"{args.clients} clients polling every {args.interval:g} s for {args.seconds:g} s "
              "each phase; "
              f"{len(derivations)} derivations of 86_01 finished during the busy phase")
        print(table(["phase", "requests", "req/s", "p50 [ms]", "p95 [ms]", "p99 [ms]",
                     "max [ms]"], rows))
        print(f"p99 while deriving / p99 idle: {rows[1][5] / rows[0][5]:.2f}")
    finally:
        proc.terminate()
        proc.wait(timeout=20)


if __name__ == "__main__":
    main()
