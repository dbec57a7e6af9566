"""Time of spatio-temporal Isomap against the number of points, and scikit-learn's Isomap.

Points are frames of CMU 86_01 and 86_09 (58 joint-angle channels), subsampled evenly.
Above 3000 points p2v uses landmark MDS (300 landmarks); scikit-learn always solves all
pairs. scikit-learn is a bench-only dependency (``pip install scikit-learn``).

Run: python bench/manifold_scaling.py [--max 8000]
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import load_trial, median_time, table  # noqa: E402
from core.manifold import StIsomap  # noqa: E402
from core.vocab.features import vocabulary_features  # noqa: E402


def frames() -> np.ndarray:
    parts = [vocabulary_features(load_trial(t)).values for t in ("86_01", "86_09")]
    return np.concatenate(parts)  # (9373, 58) radians


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max", type=int, default=8000)
    ap.add_argument("--sklearn-max", type=int, default=4000,
                    help="largest N for scikit-learn (all pairs grows as N^2 log N)")
    args = ap.parse_args()
    try:
        from sklearn.manifold import Isomap as SkIsomap
    except ImportError:  # pragma: no cover - bench-only dependency
        SkIsomap = None
    data = frames()
    rows = []
    for n in (500, 1000, 2000, 4000, 8000):
        if n > args.max:
            break
        x = data[np.linspace(0, len(data) - 1, n).astype(int)]
        lm = None if n <= 3000 else 300
        t1, _ = median_time(lambda x=x, lm=lm: StIsomap(n_neighbors=8, n_components=3,
                                                        landmarks=lm, n_jobs=1).fit(x))
        t2, _ = median_time(lambda x=x, lm=lm: StIsomap(n_neighbors=8, n_components=3,
                                                        landmarks=lm, n_jobs=2).fit(x))
        ts = float("nan")
        if SkIsomap is not None and n <= args.sklearn_max:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ts, _ = median_time(lambda x=x: SkIsomap(n_neighbors=8, n_components=3)
                                    .fit(x), runs=1 if n > 2000 else 3)
        rows.append([n, "landmarks 300" if lm else "all pairs", t1, t2, ts,
                     ts / t2 if not math.isnan(ts) else float("nan")])
    print("ST-Isomap fit time [s], median of 3 runs (k = 8, 3 dimensions)")
    print(table(["N", "p2v geodesics", "p2v 1 proc", "p2v 2 procs", "sklearn Isomap",
                 "sklearn / p2v(2)"], rows))


if __name__ == "__main__":
    main()
