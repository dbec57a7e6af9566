"""Time per rendered image of ``make_session``: this checkout against an earlier revision's
renderer, in the same run, and check that they write the same session.

Each run renders two sessions of CMU 86_01 (``--frames`` frames and three times as many,
from ``--cameras`` cameras at ``--size``) in their own processes: with the baseline's
``core`` (``--baseline``, default the revision before the renderer was reworked, unpacked
with ``git archive``), then with this checkout in one process, in one process per core, and
in one process per core with ``antialias=False``. Runs alternate so that a change in the
machine's load falls on every path alike. Prints medians over ``--runs`` of the wall and CPU
time (this process and its workers, GL threads included) per image (a frame and its mask):
for the longer session, start-up included, and per further image (the difference between
the two sessions over the images it adds: what a long session costs an image). Then how the
sessions differ from the baseline's: masks must be identical, frames may differ by rounding
where only a window of the view is rendered (and at every edge without antialiasing).

Run: MUJOCO_GL=egl python bench/make_session.py [--runs 3] [--frames 4] [--cameras 4]
     [--size 640x480] [--light fixed] [--baseline 37013c8]   (about 2-3 minutes)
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
if antialias == "0":
    kw["antialias"] = False
wall, cpu = time.perf_counter(), time.process_time()
make_session(motion, out, cameras=int(cams), size=(int(w), int(h)), frames=(int(a), int(b)),
             light=light, **kw)
wall = time.perf_counter() - wall
child = resource.getrusage(resource.RUSAGE_CHILDREN)
cpu = time.process_time() - cpu + child.ru_utime + child.ru_stime
print(json.dumps({"wall": wall, "cpu": cpu}))
"""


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
    """How two sessions' images differ: mask pixels, and frame pixels by how much."""
    import cv2

    masks = frames = big = total = 0
    worst = 0
    for f in sorted(old.rglob("*.png")):
        a = cv2.imread(str(f)).astype(np.int16)
        b = cv2.imread(str(new / f.relative_to(old))).astype(np.int16)
        d = np.abs(a - b).max(axis=2)
        if f.parent.name.endswith("_masks"):
            masks += int((d > 0).sum())
        else:
            frames += int((d > 0).sum())
            big += int((d > 8).sum())
            worst = max(worst, int(d.max()))
            total += d.size
    return {"mask_px": masks, "frame_px": frames / total, "frame_px_over_8": big / total,
            "max": worst}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--frames", type=int, default=4,
                    help="frames of the shorter session (the longer has three times as many)")
    ap.add_argument("--start", type=int, default=600, help="first frame of 86_01")
    ap.add_argument("--cameras", type=int, default=4)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--light", default="fixed", choices=("fixed", "tracking", "shadowless"))
    ap.add_argument("--baseline", default="37013c8", help="revision to compare with")
    args = ap.parse_args()
    lengths = (args.frames, 3 * args.frames)
    images = [n * args.cameras for n in lengths]
    cores = str(min(os.cpu_count() or 1, args.cameras))
    paths = [("baseline", "1", "", "1"), ("this checkout", "1", "1", "1"),
             ("this checkout", cores, cores, "1"),
             ("this checkout, antialias=False", cores, cores, "0")]
    times: dict[tuple[int, int], list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = unpack_revision(args.baseline, tmp / "baseline")
        for r in range(args.runs):
            for k, n in enumerate(lengths):
                for i, (_, _, jobs, antialias) in enumerate(paths):
                    out = tmp / f"s{i}_{k}_{r}"
                    times.setdefault((i, k), []).append(
                        run(old if i == 0 else ROOT, out, args, n, jobs, antialias))
        last = f"1_{args.runs - 1}"
        diffs = [compare(tmp / f"s0_{last}", tmp / f"s{i}_{last}") for i in (1, 2, 3)]

    def med(i: int, k: int, key: str) -> float:
        return statistics.median(t[key] for t in times[(i, k)])

    def per_image(i: int, key: str) -> tuple[float, float]:
        whole = med(i, 1, key) / images[1]
        further = (med(i, 1, key) - med(i, 0, key)) / (images[1] - images[0])
        return whole, further

    base = {key: per_image(0, key) for key in ("wall", "cpu")}
    rows = []
    for i, (name, procs, _, _) in enumerate(paths):
        (wall, wall_more), (cpu, cpu_more) = per_image(i, "wall"), per_image(i, "cpu")
        rows.append([name, procs, wall, wall_more, cpu, cpu_more,
                     f"{base['wall'][0] / wall:.2f}x", f"{base['wall'][1] / wall_more:.2f}x",
                     f"{base['cpu'][1] / cpu_more:.2f}x"])
    print(f"make_session: 86_01 frames {args.start}+{lengths[0]} and +{lengths[1]} x "
          f"{args.cameras} cameras = {images[0]} and {images[1]} images at {args.size}, light "
          f"{args.light}; median of {args.runs} runs; baseline = core at {args.baseline}, same "
          "machine, same run. 'per image': the longer session's time over its images, "
          "start-up included; 'further': per image it adds to the shorter one")
    print(table(["renderer", "processes", "wall/image [s]", "wall/further [s]",
                 "CPU/image [s]", "CPU/further [s]", "speed-up wall", "wall further",
                 "CPU further"], rows))
    print("\nthe same session as the baseline's?")
    for (name, procs, _, _), diff in zip(paths[1:], diffs, strict=True):
        print(f"  {name}, {procs} process(es): mask pixels that differ: {diff['mask_px']}; "
              f"frame pixels that differ: {diff['frame_px']:.4%} (by more than 8 grey "
              f"levels: {diff['frame_px_over_8']:.4%}, at most {diff['max']})")
    print(f"\nfinished {time.strftime('%H:%M:%S')}")


if __name__ == "__main__":
    main()
