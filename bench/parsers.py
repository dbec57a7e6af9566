"""How parsing time grows with the skeleton: BVH chains and bushes, ASF chains with an AMC.

Each file is parsed by this checkout and, for the baseline, by the ``core`` of another
revision (``--baseline``, default the one before #17's parser work) unpacked with
``git archive`` and run in its own process, in the same run. Prints the median of
``--runs`` parses per size, the ratio to the baseline, and the growth exponent fitted over
the sizes (1 is linear). The baseline skips sizes it would take minutes on (``--cap``).

Run: python bench/parsers.py [--runs 3] [--baseline 84beb2a] [--cap 30]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import ROOT, table, unpack_revision  # noqa: E402
from tests.core.io.test_amc import chain_asf  # noqa: E402
from tests.core.io.test_bvh import chain_bvh, wide_bvh  # noqa: E402

SIZES = {"bvh chain": (1_000, 3_000, 10_000, 30_000),
         "bvh bush": (1_001, 3_001, 10_001, 30_001),
         "asf chain + amc": (500, 1_500, 5_000, 15_000)}

TIMER = """
import json, statistics, sys, time, warnings
warnings.simplefilter("ignore")
from core.io import load_motion
kind, path, asf = sys.argv[1], sys.argv[2], sys.argv[3] or None
runs, cap = int(sys.argv[4]), float(sys.argv[5])
times = []
for _ in range(runs):
    t = time.perf_counter()
    try:
        m = load_motion(path, asf=asf) if asf else load_motion(path)
    except RecursionError:
        print(json.dumps({"error": "RecursionError"})); sys.exit()
    times.append(time.perf_counter() - t)
    if times[-1] > cap:
        break
print(json.dumps({"s": statistics.median(times), "joints": m.skeleton.n_joints}))
"""


def write_inputs(folder: Path) -> list[tuple[str, int, Path, Path | None]]:
    out = []
    for kind, sizes in SIZES.items():
        for n in sizes:
            if kind.startswith("asf"):
                asf = folder / f"chain{n}.asf"
                asf.write_text(chain_asf(n))
                amc = folder / f"chain{n}.amc"
                amc.write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\n"
                               + "".join(f"b{i} 1 2 3\n" for i in range(n)))
                out.append((kind, n, amc, asf))
            else:
                p = folder / f"{kind.split()[1]}{n}.bvh"
                p.write_text((chain_bvh if "chain" in kind else wide_bvh)(n))
                out.append((kind, n, p, None))
    return out


def time_parse(code_root: Path, kind: str, path: Path, asf: Path | None, runs: int,
               cap: float, timeout: float) -> dict:
    try:
        r = subprocess.run([sys.executable, "-c", TIMER, kind, str(path), str(asf or ""),
                            str(runs), str(cap)], cwd=code_root, capture_output=True, check=False,
                           text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"> {timeout:.0f} s"}
    if r.returncode != 0:
        return {"error": (r.stderr.strip().splitlines() or ["failed"])[-1][:60]}
    return json.loads(r.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--baseline", default="84beb2a", help="revision to compare with")
    ap.add_argument("--cap", type=float, default=30.0,
                    help="baseline: seconds after which a size's larger ones are skipped")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        old = unpack_revision(args.baseline, tmp / "baseline")
        rows, fits = [], {}
        slow: set[str] = set()
        for kind, n, path, asf in write_inputs(tmp):
            now = time_parse(ROOT, kind, path, asf, args.runs, 1e9, 600)
            if kind in slow:
                base = {"error": "skipped"}
            else:
                base = time_parse(old, kind, path, asf, args.runs, args.cap, 4 * args.cap)
                if "error" in base or base["s"] > args.cap / 3:
                    slow.add(kind)  # the next size would take ~3x or more
            size_mb = (path.stat().st_size + (asf.stat().st_size if asf else 0)) / 2**20
            ratio = base["s"] / now["s"] if "s" in base and "s" in now else "n/a"
            rows.append([kind, now.get("joints", n), round(size_mb, 2),
                         now.get("s", now.get("error")), base.get("s", base.get("error")),
                         ratio])
            if "s" in now:
                fits.setdefault(kind, []).append((now["joints"], now["s"]))
            if "s" in base:
                fits.setdefault(kind + " (baseline)", []).append((now["joints"], base["s"]))
    print(f"parse time of generated skeletons: median of {args.runs}; baseline = core at "
          f"{args.baseline}, same machine, same run")
    print(table(["input", "joints", "MB", "p2v [s]", "baseline [s]", "speed-up"], rows))
    print("\ngrowth exponent (slope of log time against log joints; 1 = linear):")
    for kind, pts in fits.items():
        if len(pts) >= 2:
            x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
            print(f"  {kind:28s} {np.polyfit(x, y, 1)[0]:.2f}  over {len(pts)} sizes")
    print(f"\nfinished {time.strftime('%H:%M:%S')}")


if __name__ == "__main__":
    main()
