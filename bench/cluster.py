"""A Dask LocalCluster of 1 worker against 2 (issue #21, item 3): wall time of a capture of
300 frames and of a derivation, median over runs, the two interleaved run by run so load
from elsewhere falls on both alike; and whether each result is bit for bit the one this
process gives without a cluster.

- capture: 86_01 rendered by :func:`core.capture.synth.make_session` (8 cameras, 640x480,
  every 3rd frame, 40 fps; cached in ``bench/.cache/cluster/``), 300 frames at 128^3;
- derive: a collection derivation (one vocabulary over several files, as
  bench/collection.py builds it): 86_01, 86_09 and the first ``--routines`` generated AMC
  routines of bench/suite, default parameters. Each file's features and windowed
  behaviours are tasks of their own, as are blocks of frames of KCS's limb centroids and
  blocks of segment distances (their exemplars sent to the workers once); the files'
  behaviours run beside the primitives.

Workers have one thread each (and one BLAS thread, Dask's default); this process is held
to one BLAS thread too, so "local" is the same work on one core. The machine's load
average is printed before and after: on a shared machine the ratio is only as good as
the quiet it had, and the "busy" columns (CPU seconds per wall second) say how many cores
the runs actually got.

Run: MUJOCO_GL=egl python bench/cluster.py [--runs 3] [--frames 300] [--routines 2]
     [--only capture,derive]
     (needs pip install -e '.[cluster]')
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy: one core per process, as the workers
os.environ.setdefault("MUJOCO_GL", "egl")

import argparse
import importlib
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import ROOT, load_trial, table

CACHE = ROOT / "bench" / ".cache" / "cluster"
TARGET = 1.6
"""Issue #21: 2 workers at least this much faster than 1."""


def session_dir(frames: int) -> Path:
    from bench.capture import render

    return render(CACHE / f"86_01x{frames}", frames, step=3)


def capture_task(frames: int) -> Callable[[object], object]:
    from core.capture.pipeline import capture
    from core.capture.session import open_session

    folder = session_dir(frames)

    def run(executor: object) -> object:
        return capture(open_session(folder), resolution=128, executor=executor)

    return run


def collection(routines: int) -> tuple[list[object], list[str]]:
    """The motions and names of the collection: 86_01, 86_09 and generated routines."""
    names = ["86_01", "86_09"]
    motions = [load_trial(n) for n in names]
    if routines:
        from bench.suite import build_suite

        for trial in build_suite(groups=["routines-amc"])[:routines]:
            names.append(trial.name)
            motions.append(trial.motion())
    return motions, names


def derive_task(routines: int) -> Callable[[object], object]:
    from core.vocab.collection import derive_collection

    motions, names = collection(routines)

    def run(executor: object) -> object:
        return derive_collection(motions, names=names, executor=executor)

    return run


def same(kind: str, a: object, b: object) -> bool:
    """Whether two results are equal bit for bit (every array the result is read by)."""
    if kind == "capture":
        return bool(np.array_equal(a.motion.values, b.motion.values)
                    and np.array_equal(a.positions, b.positions) and a.status == b.status
                    and np.array_equal(a.fitted, b.fitted))
    va, vb = a.vocabulary, b.vocabulary
    return bool(va.files == vb.files and np.array_equal(va.bounds, vb.bounds)
                and np.array_equal(va.embedding, vb.embedding)
                and np.array_equal(va.primitive_labels, vb.primitive_labels)
                and np.array_equal(va.behavior_labels, vb.behavior_labels)
                and np.array_equal(va.frame_behaviors, vb.frame_behaviors)
                and np.array_equal(va.behavior_embedding, vb.behavior_embedding))


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter()
        out = fn()
        return time.perf_counter() - t, out


def _cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def cpu_now(cluster) -> float:
    """CPU seconds (user + system) used so far by this process and the cluster's workers."""
    return time.process_time() + sum(cluster.client.run(_cpu).values())


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="runs per cluster size (median)")
    ap.add_argument("--frames", type=int, default=300, help="frames of the capture")
    ap.add_argument("--routines", type=int, default=2,
                    help="generated AMC routines of bench/suite in the collection")
    ap.add_argument("--only", default="capture,derive", help="capture, derive or both")
    args = ap.parse_args()
    from app.cluster import Cluster

    kinds = [k for k in args.only.split(",") if k]
    tasks = {"capture": lambda: capture_task(args.frames),
             "derive": lambda: derive_task(args.routines)}
    print(f"load average before: {load()} (1, 5, 15 min) on {os.cpu_count()} cores",
          flush=True)
    rows = []
    with Cluster("local:1") as one, Cluster("local:2") as two:
        for c in (one, two):  # workers import p2v before the clock starts
            c.client.run(importlib.import_module, "core.capture.pipeline")
            c.client.run(importlib.import_module, "core.vocab.collection")
        for kind in kinds:
            run = tasks[kind]()
            t_local, ref = timed(lambda run=run: run(None))
            stages = ", ".join(f"{k} {v:.1f}" for k, v in ref.timings.items())
            print(f"{kind}: local {t_local:.1f} s ({stages})", flush=True)
            times: dict[int, list[float]] = {1: [], 2: []}
            busy: dict[int, list[float]] = {1: [], 2: []}
            ok = {1: True, 2: True}
            for r in range(args.runs):
                for n, c in ((1, one), (2, two)) if r % 2 == 0 else ((2, two), (1, one)):
                    cpu = cpu_now(c)
                    t, out = timed(lambda run=run, c=c: run(c.executor))
                    busy[n].append((cpu_now(c) - cpu) / t)
                    times[n].append(t)
                    ok[n] = ok[n] and same(kind, ref, out)
                    steps = ", ".join(f"{k} {v:.1f}" for k, v in out.timings.items()
                                      if k != "total")
                    print(f"{kind}: run {r + 1}, {n} worker(s) {t:.1f} s, "
                          f"{busy[n][-1]:.2f} cores busy ({steps})", flush=True)
            m1, m2 = statistics.median(times[1]), statistics.median(times[2])
            what = f"capture {args.frames} frames" if kind == "capture" else \
                f"collection 86_01+86_09+{args.routines} routines"
            rows.append([what, t_local, m1, m2, m1 / m2, f">= {TARGET}",
                         statistics.median(busy[1]), statistics.median(busy[2]),
                         "yes" if ok[1] and ok[2] else "NO"])
    print(f"load average after: {load()}\n")
    print(table(["workload", "local [s]", "1 worker [s]", "2 workers [s]", "ratio 1/2",
                 "target", "busy 1w", "busy 2w", "identical"], rows))
    print(f"\nmedian of {args.runs} runs per cluster size, interleaved; busy: CPU seconds "
          "of this process and the workers per wall second (2 workers on 2 free cores "
          "approach 2; less means the cores were taken, or serial work); identical: every "
          "run's result equals the local one bit for bit")


if __name__ == "__main__":
    main()
