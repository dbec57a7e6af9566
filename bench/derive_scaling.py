"""Time and peak memory of a derivation against the length of the motion.

One long 120 fps motion (``bench/long_motion.py``: CMU 86_01 / 86_09 played 0.9-1.1 times
as fast with 0.01 rad of noise, in turn with generated exercise routines) of 10, 20, 30
and 60 minutes, derived with the defaults, each size in a process of its own so its peak
resident memory (``ru_maxrss``, the motion's making included) is its own. Ten minutes is
derived twice: with the defaults (1 GB holds its all-pairs distances) and with
``memory_mb=16``, which takes the path above memory_mb (landmark MDS,
:mod:`core.vocab.landmarks`) as every longer
motion does; the growth exponents are fitted to those rows, log time against log
minutes, and to the defaults' rows (all pairs at ten minutes). The machine may be shared:
the load average is printed beside each row, and the CPU time of the derivation (the
process's and its children's) beside the wall time, since on a loaded machine the wall
time measures the other processes too.

``--collection``: the same lengths as many files (``bench/long_motion.py``'s
:func:`long_collection`: the suite's 120 fps AMC routines and recombined performances
with CMU 86_01 and 86_09, then varied CMU trials and new routines), derived together by
:func:`core.vocab.collection.derive_collection` with the defaults (each file segmented
and its behaviours found on its own).

Run: python bench/derive_scaling.py [--minutes 10 20 30 60] [--jobs 1] [--collection]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench._common import table  # noqa: E402

STEPS = ("features", "segmentation", "normalisation", "primitives", "behaviors", "total")


def child(minutes: float, memory_mb: float, jobs: int, collection: bool) -> None:
    import resource
    import time
    import warnings

    from bench.long_motion import long_collection, long_motion
    from core.params import DeriveParams
    from core.vocab.collection import derive_collection
    from core.vocab.derive import derive
    from core.vocab.distance import boundary_shifts, exact_distance_bytes

    params = DeriveParams(memory_mb=memory_mb, n_jobs=jobs)
    files = 1
    if collection:
        motions, names = long_collection(minutes)
        files = len(motions)
        t, cpu = time.perf_counter(), time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the notes of a collection
            d = derive_collection(motions, params, names=names)
    else:
        motion = long_motion(minutes)
        t, cpu = time.perf_counter(), time.process_time()
        d = derive(motion, params)
    wall = time.perf_counter() - t
    child = resource.getrusage(resource.RUSAGE_CHILDREN)  # geodesic processes, n_jobs > 1
    cpu = time.process_time() - cpu + child.ru_utime + child.ru_stime
    v = d.vocabulary
    p = DeriveParams(memory_mb=memory_mb)
    exact = exact_distance_bytes(len(v.bounds), len(boundary_shifts(p.max_shift_s, v.fps)),
                                 v.exemplars[0].size) <= memory_mb * 2**20
    print(json.dumps({"timings": d.timings, "path": "all pairs" if exact else p.large,
                      "wall": wall, "cpu": cpu, "segments": len(v.bounds), "files": files,
                      "primitives": v.n_primitives, "behaviours": v.n_behaviors,
                      "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def run(minutes: float, memory_mb: float, jobs: int, collection: bool = False) -> dict:
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, __file__, "--child", str(minutes), str(memory_mb),
                          str(jobs), str(int(collection))], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["load"] = (load + os.getloadavg()[0]) / 2
    return res


HEAD = ["min", "files", "distances", "segments", "prim", "behav", *STEPS, "CPU [s]", "peak GB",
        "load"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, nargs="+", default=[10, 20, 30, 60])
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--collection", action="store_true",
                    help="many files (long_collection) derived together, not one motion")
    ap.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(float(args.child[0]), float(args.child[1]), int(args.child[2]),
              bool(int(args.child[3])))
        return
    rows: list[list[object]] = []
    fits: dict[str, list[tuple[float, float, float]]] = {"above memory_mb": [], "the defaults": []}
    for i, minutes in enumerate(args.minutes):
        # The defaults, and at the first size also the path above memory_mb whatever the size.
        for mem in [1024.0, 16.0] if i == 0 else [1024.0]:
            r = run(minutes, mem, args.jobs, args.collection)
            t = r["timings"]
            path = r["path"]
            rows.append([f"{minutes:g}", r["files"], path, r["segments"], r["primitives"],
                         r["behaviours"], *[t[s] for s in STEPS], r["cpu"],
                         r["rss_mb"] / 1024, r["load"]])
            if path != "all pairs":
                fits["above memory_mb"].append((minutes, t["total"], r["cpu"]))
            if mem == 1024.0:
                fits["the defaults"].append((minutes, t["total"], r["cpu"]))
            print(table(HEAD, rows[-1:]), flush=True)
    what = "a collection of 120 fps files" if args.collection else "one long 120 fps motion"
    print(f"\nDerivation of {what}, wall seconds per step (timings_), CPU "
          f"seconds of the derivation, peak resident memory of the process, load average "
          f"(2 cores, shared), {args.jobs} process(es) for geodesics")
    print(table(HEAD, rows))
    for name, fit in fits.items():
        if len(fit) < 2:
            continue
        x = np.log([m for m, _, _ in fit])
        for k, what in ((1, "wall time (timings_ total)"), (2, "CPU time")):
            y = np.log([r[k] for r in fit])
            slope = float(np.polyfit(x, y, 1)[0])
            first, last = fit[0], fit[-1]
            pairwise = math.log(last[k] / first[k]) / math.log(last[0] / first[0])
            print(f"growth exponent of the {what} with {name}, {first[0]:g}-{last[0]:g} "
                  f"min: fitted {slope:.2f}, end to end {pairwise:.2f}")

if __name__ == "__main__":
    main()
