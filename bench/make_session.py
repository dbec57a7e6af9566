"""Time per rendered image of ``make_session``: this checkout against an earlier revision's
renderer, in the same run, and how their sessions differ.

Each run renders two sessions of CMU 86_01 (``--frames`` frames and three times as many,
from ``--cameras`` cameras at ``--size``) in their own processes: with the baseline's
``core`` (``--baseline``, default the renderer before session 10's rework, "0.47 s per
image", unpacked with ``git archive``) in one process, then with this checkout's defaults
in one process, with its defaults and the default ``jobs=-1`` (the CLI's: one process per
core, at most one per ``IMAGES_PER_PROCESS`` images; the processes it picks are in the
table), and with ``antialias=True`` (the previous look: 4 samples a pixel) and ``jobs=-1``.
Runs alternate so that a change in the machine's load falls on every path alike. Prints
medians over ``--runs`` of the wall and CPU time (this process and its workers, GL threads
included) per image (a frame and its mask): for the longer session, start-up included, and
per further image (the difference between the two sessions over the images it adds: what a
long session costs an image; only where both sessions ran in as many processes), the
speed-up over the baseline, and the machine's load average. Then how the sessions differ
from the baseline's: mask IoU (the round geoms are drawn with fewer triangles) and the
frame pixels that differ by more than 8 grey levels (edges without antialiasing).

Run: MUJOCO_GL=egl python bench/make_session.py [--runs 3] [--frames 8] [--cameras 8]
     [--size 640x480] [--light fixed] [--baseline 37013c8]   (8 to 10 minutes)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from bench._common import ASF, ROOT, TRIALS, table, unpack_revision  # noqa: E402

TIMER = """
import json, os, resource, sys, time, warnings
warnings.simplefilter("ignore")
from core.capture.synth import make_session
from core.io import load_motion
amc, asf, out, a, b, cams, w, h, light, jobs, antialias = sys.argv[1:]
motion = load_motion(amc, asf=asf)
kw = {} if jobs == "" else {"jobs": int(jobs)}
if antialias != "":
    kw["antialias"] = antialias == "1"
wall, cpu = time.perf_counter(), time.process_time()
said = []
make_session(motion, out, cameras=int(cams), size=(int(w), int(h)), frames=(int(a), int(b)),
             light=light, progress=lambda f, m: said.append(m), **kw)
wall = time.perf_counter() - wall
child = resource.getrusage(resource.RUSAGE_CHILDREN)
cpu = time.process_time() - cpu + child.ru_utime + child.ru_stime
procs = next((int(m.split(" in ")[1].split()[0]) for m in said if " processes" in m), 1)
print(json.dumps({"wall": wall, "cpu": cpu, "processes": procs}))
"""

PATHS = [("baseline (1 process)", "", ""),
         ("this checkout, defaults, jobs=1", "1", ""),
         ("this checkout, defaults (jobs=-1)", "-1", ""),
         ("this checkout, antialias=True, jobs=-1", "-1", "1")]
"""(name, jobs, antialias) of each path; '' leaves the keyword out (the default)."""


def run(code_root: Path, out: Path, args: argparse.Namespace, frames: int, jobs: str,
        antialias: str) -> dict:
    w, h = args.size.lower().split("x")
    r = subprocess.run([sys.executable, "-c", TIMER, str(TRIALS["86_01"]), str(ASF), str(out),
                        str(args.start), str(args.start + frames), str(args.cameras), w, h,
                        args.light, jobs, antialias], cwd=code_root, capture_output=True,
                       text=True, env={**os.environ, "PYTHONPATH": str(code_root)})
    if r.returncode != 0:
        raise SystemExit(f"{code_root.name}: {r.stderr.strip()[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def compare(old: Path, new: Path) -> dict:
    """How two sessions' images differ: mask IoU, and frame pixels by how much."""
    import cv2

    ious, big, total = [], 0, 0
    for f in sorted(old.rglob("*.png")):
        a = cv2.imread(str(f)).astype(np.int16)
        b = cv2.imread(str(new / f.relative_to(old))).astype(np.int16)
        if f.parent.name.endswith("_masks"):
            ma, mb = a[:, :, 0] > 127, b[:, :, 0] > 127
            ious.append((ma & mb).sum() / max(int((ma | mb).sum()), 1))
        else:
            big += int((np.abs(a - b).max(axis=2) > 8).sum())
            total += a.shape[0] * a.shape[1]
    return {"iou_min": float(min(ious)), "iou_median": float(np.median(ious)),
            "frame_px_over_8": big / total}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--frames", type=int, default=8,
                    help="frames of the shorter session (the longer has three times as many)")
    ap.add_argument("--start", type=int, default=600, help="first frame of 86_01")
    ap.add_argument("--cameras", type=int, default=8)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--light", default="fixed", choices=("fixed", "tracking", "shadowless"))
    ap.add_argument("--baseline", default="37013c8", help="revision to compare with")
    args = ap.parse_args()
    lengths = (args.frames, 3 * args.frames)
    images = [n * args.cameras for n in lengths]
    times: dict[tuple[int, int], list[dict]] = {}
    loads = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = unpack_revision(args.baseline, tmp / "baseline")
        for r in range(args.runs):
            for k, n in enumerate(lengths):
                for i, (_, jobs, antialias) in enumerate(PATHS):
                    out = tmp / f"s{i}_{k}_{r}"
                    times.setdefault((i, k), []).append(
                        run(old if i == 0 else ROOT, out, args, n, jobs, antialias))
                    loads.append(os.getloadavg()[0])
        last = f"1_{args.runs - 1}"
        diffs = [compare(tmp / f"s0_{last}", tmp / f"s{i}_{last}") for i in (1, 2, 3)]

    def med(i: int, k: int, key: str) -> float:
        return statistics.median(t[key] for t in times[(i, k)])

    def per_image(i: int, key: str) -> tuple[float, float | None]:
        whole = med(i, 1, key) / images[1]
        if {t["processes"] for t in times[(i, 0)]} != {t["processes"] for t in times[(i, 1)]}:
            return whole, None
        return whole, (med(i, 1, key) - med(i, 0, key)) / (images[1] - images[0])

    base = {key: per_image(0, key) for key in ("wall", "cpu")}
    rows = []
    for i, (name, _, _) in enumerate(PATHS):
        (wall, wall_more), (cpu, cpu_more) = per_image(i, "wall"), per_image(i, "cpu")
        procs = "/".join(str(p) for p in sorted({t["processes"] for k in (0, 1)
                                                 for t in times[(i, k)]}))
        rows.append([name, procs, wall, "-" if wall_more is None else wall_more, cpu,
                     "-" if cpu_more is None else cpu_more, f"{base['wall'][0] / wall:.2f}x",
                     "-" if wall_more is None else f"{base['wall'][1] / wall_more:.2f}x",
                     f"{base['cpu'][0] / cpu:.2f}x"])
    print(f"make_session: 86_01 frames {args.start}+{lengths[0]} and +{lengths[1]} x "
          f"{args.cameras} cameras = {images[0]} and {images[1]} images at {args.size}, light "
          f"{args.light}; median of {args.runs} runs; baseline = core at {args.baseline}, same "
          "machine, same run. 'per image': the longer session's time over its images, "
          "start-up included; 'further': per image it adds to the shorter one; processes: "
          "shorter/longer session if they differ")
    print(table(["renderer", "processes", "wall/image [s]", "wall/further [s]",
                 "CPU/image [s]", "CPU/further [s]", "speed-up wall", "wall further",
                 "speed-up CPU"], rows))
    print(f"load average (1 min) during the runs: median {statistics.median(loads):.1f}, "
          f"{min(loads):.1f} to {max(loads):.1f}, on {os.cpu_count()} cores")
    print("\nhow the sessions differ from the baseline's (last run, longer session):")
    for (name, _, _), diff in zip(PATHS[1:], diffs, strict=True):
        print(f"  {name}: mask IoU median {diff['iou_median']:.4f}, min {diff['iou_min']:.4f}; "
              f"frame pixels that differ by more than 8 grey levels: "
              f"{diff['frame_px_over_8']:.3%}")
    print(f"\nfinished {time.strftime('%H:%M:%S')}")


if __name__ == "__main__":
    main()
