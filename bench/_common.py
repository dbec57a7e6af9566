"""Shared helpers of the benchmarks: the shipped data and a timing loop."""

from __future__ import annotations

import statistics
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ASF = ROOT / "sessions" / "demo" / "86.asf"
TRIALS = {"86_01": ROOT / "sessions" / "demo" / "86_01.amc",
          "86_09": ROOT / "tests" / "data" / "cmu86" / "86_09.amc"}
LABELS = ROOT / "tests" / "data" / "cmu86" / "labels.json"


def load_trial(name: str):
    from core.io import load_motion

    return load_motion(TRIALS[name], asf=ASF)


def median_time(fn: Callable[[], object], runs: int = 3) -> tuple[float, object]:
    """Median wall time in [s] over ``runs`` calls, and the last result."""
    times = []
    out = None
    for _ in range(runs):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t)
    return statistics.median(times), out


def table(headers: list[str], rows: list[list[object]]) -> str:
    """A plain-text table, numbers formatted to 3 decimals."""
    def fmt(v: object) -> str:
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    cells = [headers] + [[fmt(v) for v in r] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(headers))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def unpack_revision(rev: str, dest: Path, paths: tuple[str, ...] = ("core",)) -> Path:
    """``paths`` of revision ``rev`` of this repository unpacked under ``dest`` (made), to run
    a baseline's code in its own process in the same run: ``cwd=dest``."""
    import io
    import subprocess
    import tarfile

    dest.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "archive", rev, *paths], cwd=ROOT, capture_output=True,
                             check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tf:
        tf.extractall(dest, filter="data")
    return dest


def hungarian_agreement(a: np.ndarray, b: np.ndarray) -> float:
    """Share of segments whose labels agree under the best one-to-one matching (unassigned,
    -1, is a label like any other)."""
    from scipy.optimize import linear_sum_assignment

    ia = np.unique(a, return_inverse=True)[1]
    ib = np.unique(b, return_inverse=True)[1]
    c = np.zeros((ia.max() + 1, ib.max() + 1))
    np.add.at(c, (ia, ib), 1)
    r, k = linear_sum_assignment(-c)
    return float(c[r, k].sum() / len(a))
