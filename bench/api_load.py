"""API read latency under 50 polling clients, with and without 2 derivations running.

Issue #17 item 10. Starts ``p2v serve --workers 2`` on loopback with a temporary sessions
folder, uploads CMU 86_01 four times and derives each once (which also starts both
worker processes). Session A is the one the clients read; B, C and D are re-derived.

The load generator runs in a process of its own (this file with ``--generate``), not in
the server's and not in this orchestrating one: ``--clients`` asyncio clients (50), each
on a keep-alive connection and each polling every ``--interval`` seconds (0.5: twice a
second), alternately ``GET /api/jobs/{id}`` (A's finished derive job) and
``GET /api/sessions/{A}/vocabulary`` (the vocabulary JSON) -- 100 requests/s in all.

Phases, ``--seconds`` each:

1. idle: no derivation running;
2. deriving: B, C and D each re-submitted as soon as done; with 2 workers, 2 derivations
   run at once throughout, the third waiting (the share of the phase with 2 running, from
   the server's job records, is printed);
3. saturation (``--seconds`` / 4, no derivation): the same clients with no pause, for the
   server's throughput. Not held to the target.

Target (done-criterion of the item): p99 < 100 ms for both reads and no errors, in
phases 1 and 2. The load average (/proc/loadavg) is printed at start and end: the machine
may be shared, and on 2 cores 2 derivations already fill it.

Run: python bench/api_load.py [--seconds 50] [--clients 50] [--interval 0.5]
Bounded (about 2 minutes by default); loopback only.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import ASF, ROOT, TRIALS, table  # noqa: E402

TARGET_P99_MS = 100.0
KINDS = ("job status", "vocabulary")


# -- the load generator (its own process) ----------------------------------------------------
async def _client(host: str, port: int, urls: list[tuple[str, str]], interval: float,
                  offset: float, start: float, until: float, timeout: float,
                  out: dict[str, list], errors: dict[str, list]) -> None:
    """One client: a keep-alive connection, a GET every ``interval`` seconds, the kinds in
    turn. A failed request (status, connection, timeout) is counted and the client carries
    on with a new connection."""
    import asyncio

    loop = asyncio.get_running_loop()
    conn = None
    await asyncio.sleep(max(0.0, start - loop.time()) + offset)  # out of step, as real ones
    next_t = loop.time()
    i = 0
    while loop.time() < until:
        kind, url = urls[i % len(urls)]
        i += 1
        t = time.perf_counter()
        try:
            if conn is None:
                conn = await asyncio.wait_for(asyncio.open_connection(host, port), timeout)
            reader, writer = conn
            writer.write(f"GET {url} HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())

            async def response(reader=reader) -> bytes:
                head = await reader.readuntil(b"\r\n\r\n")
                length = next((int(line.split(b":", 1)[1]) for line in head.split(b"\r\n")
                               if line.lower().startswith(b"content-length:")), None)
                if length is None:
                    raise RuntimeError("no content-length")
                await reader.readexactly(length)
                return head

            head = await asyncio.wait_for(response(), timeout)
            dt = time.perf_counter() - t
            if head.startswith(b"HTTP/1.1 200"):
                out[kind].append(dt)
            else:
                errors[kind].append(head.split(b"\r\n", 1)[0].decode(errors="replace"))
        except Exception as e:  # noqa: BLE001 - every failure is an error of the run
            errors[kind].append(f"{type(e).__name__}: {e}"[:120])
            if conn is not None:
                conn[1].close()
            conn = None
        if interval:
            next_t += interval
            await asyncio.sleep(max(0.0, next_t - loop.time()))
    if conn is not None:
        conn[1].close()


def generate(args: argparse.Namespace) -> None:
    """``--generate``: run the clients for ``--seconds`` and print one JSON line: the
    latencies [s] and errors of each read kind, the seconds the clients ran (the last
    requests end after ``--seconds``) and ``--seconds`` (the span the rates are of)."""
    import asyncio

    urls = [("job status", f"/api/jobs/{args.job}"),
            ("vocabulary", f"/api/sessions/{args.session}/vocabulary")]
    out: dict[str, list] = {k: [] for k in KINDS}
    errors: dict[str, list] = {k: [] for k in KINDS}

    async def run() -> float:
        loop = asyncio.get_running_loop()
        start = loop.time() + 0.2
        until = start + args.seconds
        n = args.clients
        # Client i starts with the kind i % 2, so both reads are asked for evenly at once.
        await asyncio.gather(*[
            _client("127.0.0.1", args.port, urls[i % 2:] + urls[:i % 2], args.interval,
                    args.interval * i / n if args.interval else 0.0, start, until,
                    args.timeout, out, errors) for i in range(n)])
        return loop.time() - start

    seconds = asyncio.run(run())
    sys.stdout.write(json.dumps({"seconds": seconds, "span": args.seconds, "latency": out,
                                 "errors": errors}) + "\n")


# -- the orchestrator ------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def loadavg() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def cpu_seconds(pid: int) -> float:
    """User + system CPU [s] of a process so far (0 if it is gone)."""
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def children(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if int((p / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(p.name))
            except (OSError, ValueError, IndexError):
                pass
    return out


def run_generator(args: argparse.Namespace, port: int, sid: str, job: str, seconds: float,
                  interval: float) -> dict:
    """The load generator in a new process; its JSON result."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--generate", "--port", str(port),
           "--session", sid, "--job", job, "--clients", str(args.clients),
           "--interval", str(interval), "--seconds", str(seconds),
           "--timeout", str(args.timeout)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                          timeout=seconds + 60, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


class Deriving:
    """Keeps a derivation of each given session queued or running: re-submitted as soon as
    it is seen finished. Given one session more than the server's 2 workers, a queued job
    takes a worker the moment one frees, so 2 derivations run throughout without polling
    the server hard (each session's job is looked at every ``poll`` seconds)."""

    def __init__(self, base: str, sessions: list[str], poll: float = 0.25) -> None:
        self.base, self.sessions, self.poll = base, sessions, poll
        self.stop = threading.Event()
        self.failed: list[str] = []
        self.threads = [threading.Thread(target=self._run, args=(s,), daemon=True)
                        for s in sessions]

    def _run(self, sid: str) -> None:
        import httpx

        with httpx.Client(base_url=self.base, timeout=30) as c:
            while not self.stop.is_set():
                r = c.post(f"/api/sessions/{sid}/derive")
                if r.status_code != 202:
                    self.failed.append(f"derive {sid}: {r.status_code} {r.text[:100]}")
                    time.sleep(self.poll)
                    continue
                job = r.json()["job_id"]
                while (state := c.get(f"/api/jobs/{job}").json())["state"] not in (
                        "done", "failed"):
                    time.sleep(self.poll)
                if state["state"] == "failed":
                    self.failed.append(f"job {job}: {state.get('error')}"[:200])

    def start(self) -> None:
        for t in self.threads:
            t.start()
        time.sleep(1.0)  # both workers busy before the clients start

    def finish(self) -> None:
        """Stop re-submitting and wait for the jobs in flight."""
        self.stop.set()
        for t in self.threads:
            t.join(120)


def running_spans(folder: Path) -> list[tuple[float, float]]:
    """(started, finished) in time.time() of every derive job of the sessions folder, from
    the server's own records (session.json)."""
    spans = []
    for meta in folder.glob("*/session.json"):
        for j in json.loads(meta.read_text(encoding="utf-8")).get("jobs", []):
            if j.get("kind") == "derive" and j.get("started"):
                spans.append((j["started"], j.get("finished") or time.time()))
    return spans


def concurrency(spans: list[tuple[float, float]], a: float, b: float) -> tuple[float, int]:
    """Share of [a, b] with 2 or more jobs running, and the jobs that finished in it."""
    grid = [a + (b - a) * (i + 0.5) / 2000 for i in range(2000)]
    two = sum(1 for t in grid if sum(1 for s, e in spans if s <= t < e) >= 2)
    return two / len(grid), sum(1 for _s, e in spans if a <= e <= b)


def percentile(xs: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(xs, q)) if xs else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=50.0, help="length of phases 1 and 2")
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--interval", type=float, default=0.5,
                    help="seconds between one client's polls (0.5: twice a second)")
    ap.add_argument("--timeout", type=float, default=5.0, help="a request slower is an error")
    ap.add_argument("--no-saturation", action="store_true", help="skip phase 3")
    ap.add_argument("--generate", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--session", help=argparse.SUPPRESS)
    ap.add_argument("--job", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.generate:
        generate(args)
        return

    import httpx

    load_start = loadavg()
    port, vport = free_port(), free_port()
    folder = Path(tempfile.mkdtemp()) / "sessions"
    cmd = [sys.executable, "-m", "app", "serve", "--sessions", str(folder), "--port",
           str(port), "--viewer-port", str(vport), "--workers", "2"]
    if os.environ.get("P2V_BENCH_SERVER"):  # another server: FOLDER PORT, 2 workers
        cmd = [sys.executable, os.environ["P2V_BENCH_SERVER"], str(folder), str(port)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    results: list[tuple[str, dict, dict]] = []
    deriving = None
    try:
        with httpx.Client(base_url=base, timeout=30) as c:
            for _ in range(300):
                try:
                    c.get("/api/health")
                    break
                except httpx.TransportError:
                    time.sleep(0.1)
            files = [("files", (p.name, p.read_bytes())) for p in (TRIALS["86_01"], ASF)]
            sids = [c.post("/api/sessions", files=files, data={"name": f"86_01 {n}"}
                           ).json()["id"] for n in "ABCD"]
            # A is read; B, C and D are re-derived. Deriving all once also starts both
            # worker processes, so phase 2 measures derivations, not Python starting.
            jobs = [c.post(f"/api/sessions/{s}/derive").json()["job_id"] for s in sids]
            for j in jobs:
                while c.get(f"/api/jobs/{j}").json()["state"] not in ("done", "failed"):
                    time.sleep(0.1)
                if c.get(f"/api/jobs/{j}").json()["state"] != "done":
                    raise RuntimeError(f"derive job {j} failed")
            reader, job = sids[0], jobs[0]
            vocab_bytes = len(c.get(f"/api/sessions/{reader}/vocabulary").content)

        def measured(name: str, seconds: float, interval: float) -> None:
            kids = children(proc.pid)
            cpu0 = cpu_seconds(proc.pid), sum(cpu_seconds(k) for k in kids)
            t0 = time.time()
            res = run_generator(args, port, reader, job, seconds, interval)
            t1 = time.time()
            cpu1 = cpu_seconds(proc.pid), sum(cpu_seconds(k) for k in kids)
            info = {"server_cpu": (cpu1[0] - cpu0[0]) / (t1 - t0),
                    "workers_cpu": (cpu1[1] - cpu0[1]) / (t1 - t0),
                    "wall": (t0, t1), "load": loadavg()}
            results.append((name, res, info))

        measured("1 idle", args.seconds, args.interval)
        deriving = Deriving(base, sids[1:])
        deriving.start()
        measured("2 deriving x2", args.seconds, args.interval)
        deriving.finish()
        info = results[-1][2]
        info["both"], info["derivations"] = concurrency(running_spans(folder), *info["wall"])
        if not args.no_saturation:
            measured("3 saturation", args.seconds / 4, 0.0)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()

    rows = []
    verdicts = []
    for name, res, _info in results:
        for kind in KINDS:
            ms = [x * 1000 for x in res["latency"][kind]]
            errs = res["errors"][kind]
            p99 = percentile(ms, 99)
            held = not name.startswith("3")
            ok = bool(ms) and p99 < TARGET_P99_MS and not errs
            if held:
                verdicts.append(ok)
            rows.append([name, kind, len(ms) + len(errs), (len(ms) + len(errs)) / res["span"],
                         len(errs), percentile(ms, 50), percentile(ms, 95), p99,
                         max(ms) if ms else float("nan"),
                         ("yes" if ok else "NO") if held else "n/a"])
    print(f"p2v serve --workers 2 on loopback; load generator in its own process: "
          f"{args.clients} clients, each polling every {args.interval:g} s alternately "
          f"GET /api/jobs/{{id}} and GET /api/sessions/{{id}}/vocabulary ({vocab_bytes} "
          f"bytes) of a derived CMU 86_01 session; {args.seconds:g} s per phase")
    print(f"target: p99 < {TARGET_P99_MS:g} ms and no errors for both reads, phases 1 and 2 "
          f"(request timeout {args.timeout:g} s counts as an error)")
    print(f"load average (1, 5, 15 min) at start: {load_start}; at end: {loadavg()}; "
          f"{os.cpu_count()} cores")
    for name, _res, info in results:
        extra = ""
        if "both" in info:
            extra = (f"; {info['derivations']} derivations finished, 2 running "
                     f"{info['both'] * 100:.0f}% of the phase")
        print(f"  phase {name}: server process {info['server_cpu'] * 100:.0f}% of a core, "
              f"worker processes {info['workers_cpu'] * 100:.0f}%, load at end "
              f"{info['load']}{extra}")
    print(table(["phase", "read", "requests", "req/s", "errors", "p50 [ms]", "p95 [ms]",
                 "p99 [ms]", "max [ms]", "meets target"], rows))
    for name, res, _info in results:
        for kind in KINDS:
            if res["errors"][kind]:
                print(f"  errors, {name}, {kind}: {sorted(set(res['errors'][kind]))[:3]}")
    if deriving is not None and deriving.failed:
        print(f"  derivation problems: {deriving.failed[:3]}")
    print("target met in phases 1 and 2" if all(verdicts) else
          "target MISSED in phases 1 and 2 (see the rows marked NO)")


if __name__ == "__main__":
    main()
