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
import os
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


async def _client(host: str, port: int, urls: list[str], interval: float, offset: float,
                  until: float, out: list[float]) -> None:
    """One client: a keep-alive connection, a GET every ``interval`` seconds."""
    import asyncio

    reader, writer = await asyncio.open_connection(host, port)
    await asyncio.sleep(offset)  # clients out of step, as real ones are
    loop = asyncio.get_running_loop()
    next_t = loop.time()
    i = 0
    try:
        while loop.time() < until:
            url = urls[i % len(urls)]
            t = time.perf_counter()
            writer.write(f"GET {url} HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
            head = await reader.readuntil(b"\r\n\r\n")
            length = int(next(line.split(b":")[1] for line in head.split(b"\r\n")
                              if line.lower().startswith(b"content-length")))
            await reader.readexactly(length)
            out.append(time.perf_counter() - t)
            if not head.startswith(b"HTTP/1.1 200"):
                raise RuntimeError(f"{url}: {head.splitlines()[0]!r}")
            i += 1
            next_t += interval
            await asyncio.sleep(max(0.0, next_t - loop.time()))
    finally:
        writer.close()


def phase(base: str, urls: list[str], clients: int, seconds: float, interval: float,
          during=None) -> np.ndarray:
    """All clients as coroutines of one event loop in this process: the load generator
    costs little CPU and no thread switching, so what it measures is the server."""
    import asyncio
    from urllib.parse import urlparse

    u = urlparse(base)
    out: list[float] = []

    async def run() -> None:
        loop = asyncio.get_running_loop()
        until = loop.time() + seconds
        await asyncio.gather(*[_client(u.hostname, u.port, urls, interval,
                                       interval * i / clients if interval else 0.0, until,
                                       out) for i in range(clients)])

    if during is not None:
        during(time.monotonic() + seconds + 1.0)
    asyncio.run(run())
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--interval", type=float, default=0.1, help="seconds between polls")
    args = ap.parse_args()
    port, vport = free_port(), free_port()
    folder = Path(tempfile.mkdtemp()) / "sessions"
    cmd = [sys.executable, "-m", "app", "serve", "--sessions", str(folder), "--port",
           str(port), "--viewer-port", str(vport)]
    if os.environ.get("P2V_BENCH_SERVER"):
        cmd = [sys.executable, os.environ["P2V_BENCH_SERVER"], str(folder), str(port)]
    proc = subprocess.Popen(cmd, cwd=ROOT,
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
