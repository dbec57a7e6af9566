"""Time of spatio-temporal Isomap against the number of points, and scikit-learn's Isomap;
time, memory and agreement of the primitives of 1k to 50k segments.

Points are frames of CMU 86_01 and 86_09 (58 joint-angle channels), subsampled evenly.
Above 3000 points p2v uses landmark MDS (300 landmarks); scikit-learn always solves all
pairs. scikit-learn is a bench-only dependency (``pip install scikit-learn``).

The segment table derives the primitives of 1k, 5k, 20k and 50k segments (runs of
segments of ``bench/long_motion.py`` at 30 fps, resampled and noisy) with landmark MDS
(:mod:`core.vocab.landmarks`, the path above ``memory_mb``; ``--landmarks`` the counts),
with ``--index`` also with the candidate-pair index (:mod:`core.vocab.neighbours`), and at
1k and 5k also with all-pairs distances, as the points of their classical MDS ("exact":
the path below ``memory_mb``) and given to ST-Isomap as they are ("exact D"), each in a
process of its own for its peak memory.

``--perturb 1e-4 1e-3 1e-2`` (with ``--segments 1000``, after a ``--keep-cache`` run):
how far the exact method's own primitives move when its distances are perturbed by that
relative noise, the agreement an approximation of that accuracy can reach.

Run: python bench/manifold_scaling.py [--max 8000] [--segments 1000 5000 20000 50000]
     [--landmarks 400] [--index] [--keep-cache] [--skip-frames] [--perturb 1e-3 ...]
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import hungarian_agreement, load_trial, median_time, table  # noqa: E402
from core.manifold import StIsomap  # noqa: E402
from core.vocab.features import vocabulary_features  # noqa: E402
from core.vocab.landmarks import N_LANDMARKS  # noqa: E402


def frames() -> np.ndarray:
    parts = [vocabulary_features(load_trial(t)).values for t in ("86_01", "86_09")]
    return np.concatenate(parts)  # (9373, 58) radians



# -- segments ------------------------------------------------------------------------------

FPS_SEGMENTS = 30.0
"""The segment bench works at 30 fps (a quarter of the frames of 120 fps, the same number
of re-cuts per segment), so that 50k segments fit in memory as one motion."""


def segment_source() -> tuple[np.ndarray, np.ndarray]:
    """(T, d) channels and (S, 2) KCS bounds of ten minutes of ``bench/long_motion.py`` at
    30 fps: the pieces the bench's motions are made of."""
    from bench.long_motion import long_motion
    from core.vocab.segment import Segmenter

    path = CACHE / "source.npz"
    if path.exists():
        with np.load(path) as f:
            return f["values"], f["bounds"]
    motion = long_motion(10.0).resample(fps=FPS_SEGMENTS)
    values = vocabulary_features(motion).values
    bounds = Segmenter().fit(motion).segmentation_.bounds
    CACHE.mkdir(parents=True, exist_ok=True)
    tmp = CACHE / "source.tmp.npz"
    np.savez(tmp, values=values, bounds=bounds)
    tmp.replace(path)  # atomic: a run stopped half way leaves no half file
    return values, bounds


def make_segments(n_segments: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(T, d) channels and (n_segments, 2) bounds: runs of 20-60 consecutive source segments
    in random order, each run played 0.9-1.1 times as fast (linear resampling) with 0.01
    rad of noise, one after another."""
    values, bounds = segment_source()
    rng = np.random.default_rng(seed)
    parts, out, have, t = [], [], 0, 0
    while have < n_segments:
        count = int(rng.integers(20, 61))
        s0 = int(rng.integers(0, len(bounds) - count))
        a, e = bounds[s0, 0], bounds[s0 + count - 1, 1]
        speed = rng.uniform(0.9, 1.1)
        n_new = int(round((e - a) / speed))
        src = np.linspace(a, e - 1, n_new)
        run = np.stack([np.interp(src, np.arange(a, e), values[a:e, c])
                        for c in range(values.shape[1])], axis=1)
        run += rng.normal(0, 0.01, run.shape)
        cuts = np.round((bounds[s0:s0 + count] - a) / speed).astype(np.int64)
        cuts = np.clip(cuts, 0, n_new)
        ok = cuts[:, 1] - cuts[:, 0] >= 4
        parts.append(run)
        out.append(cuts[ok] + t)
        t += n_new
        have += int(ok.sum())
    return np.concatenate(parts), np.concatenate(out)[:n_segments]


def all_pair_distances(values: np.ndarray, bounds: np.ndarray, n_samples: int,
                       shifts: np.ndarray, block: int = 128) -> np.ndarray:
    """(S, S) :func:`core.vocab.distance.segment_distances` in blocks of rows (the same
    arithmetic, bounded memory), for the exact method beyond what one matrix holds."""
    from core.vocab.distance import shifted_exemplars
    from core.vocab.normalize import time_normalise

    n = len(bounds)
    base = time_normalise(values, bounds, n_samples).reshape(n, -1)
    bsq = np.einsum("if,if->i", base, base)
    d = np.empty((n, n))
    for a in range(0, n, block):  # columns j: the re-cuts of a block of segments
        var = shifted_exemplars(values, bounds[a:a + block], n_samples, shifts)
        flat = var.reshape(-1, var.shape[2])  # (B V^2, F)
        d2 = bsq[:, None] + np.einsum("kf,kf->k", flat, flat)[None] - 2.0 * base @ flat.T
        d[:, a:a + block] = np.sqrt(np.maximum(d2.reshape(n, len(var), -1).min(axis=2), 0.0))
    d = np.minimum(d, d.T)
    np.fill_diagonal(d, 0.0)
    return d


def segment_child(n_segments: int, mode: str) -> None:
    """One size, one method, in a process of its own: prints a JSON line."""
    import json
    import resource
    import time

    import scipy.sparse as sp

    from core.params import DeriveParams
    from core.vocab.distance import boundary_shifts, distance_points
    from core.vocab.landmarks import landmark_points
    from core.vocab.neighbours import segment_neighbours
    from core.vocab.primitives import cluster_primitives, unassign_rare

    p = DeriveParams()
    values, bounds = make_segments(n_segments)
    shifts = boundary_shifts(p.max_shift_s, FPS_SEGMENTS)
    data_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t = time.perf_counter()
    if mode == "index":
        points = segment_neighbours(values, bounds, p.n_samples, shifts)
    elif mode.startswith("landmarks"):
        points = landmark_points(values, bounds, p.n_samples, shifts,
                                 n_landmarks=int(mode.split()[1]))
    else:
        # Both exact rows share one all-pairs matrix (a quarter of an hour at 5k segments):
        # the second row reads it back and counts the time the first took to make it.
        cached = CACHE / f"distances_{n_segments}.npy"
        if cached.exists():
            d = np.load(cached)
            t_made = json.loads(cached.with_suffix(".json").read_text())["seconds"]
        else:
            d = all_pair_distances(values, bounds, p.n_samples, shifts)
            t_made = time.perf_counter() - t
            tmp = CACHE / f"distances_{n_segments}.tmp.npy"
            np.save(tmp, d)
            tmp.replace(cached)
            cached.with_suffix(".json").write_text(json.dumps({"seconds": t_made}))
        t = time.perf_counter() - t_made
        points = sp.csr_matrix(np.where(np.eye(len(d), dtype=bool), 0.0,
                                        np.maximum(d, 1e-12))) if mode == "exact D" \
            else distance_points(d)
        del d
    t_dist = time.perf_counter() - t
    prim, st, _ = cluster_primitives(points, n_neighbors=p.n_neighbors, c_ctn=p.c_ctn,
                                     c_offset=p.c_offset, ctn_support=p.ctn_support,
                                     n_components=p.n_components, gap=p.gap,
                                     threshold=p.threshold)
    prim = unassign_rare(prim, points, min_instances=p.min_instances)
    total = time.perf_counter() - t
    np.save(CACHE / f"prim_{n_segments}_{mode.replace(' ', '_')}.npy", prim)
    sizes = np.bincount(prim[prim >= 0]) if (prim >= 0).any() else np.zeros(1)
    print(json.dumps({"distances": t_dist, "total": total, "primitives": int(prim.max()) + 1,
                      "largest": float(sizes.max() / len(prim)),
                      "landmarks": hasattr(st, "landmarks_"), "frames": len(values),
                      "data_mb": data_mb,
                      "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


CACHE = Path(__file__).resolve().parent / ".cache" / "manifold_scaling"


def segments_table(sizes: list[int], exact_max: int, landmarks: list[int],
                   index: bool, keep: bool) -> None:
    import json
    import os
    import subprocess

    CACHE.mkdir(parents=True, exist_ok=True)
    if not keep:
        for old in CACHE.glob("distances_*"):  # made by an earlier version, perhaps
            old.unlink()
    rows, fit = [], {}
    for n in sizes:
        approx = [f"landmarks {k}" for k in landmarks] + (["index"] if index else [])
        exact = ["exact", "exact D"] if n <= exact_max else []
        if keep:  # the exact rows' primitives of an earlier run
            exact = [m for m in exact
                     if not (CACHE / f"prim_{n}_{m.replace(' ', '_')}.npy").exists()]
        modes = approx + exact
        res = {}
        for mode in modes:
            load = os.getloadavg()[0]
            out = subprocess.run([sys.executable, __file__, "--segment-child", str(n), mode],
                                 capture_output=True, text=True, check=True)
            res[mode] = json.loads(out.stdout.strip().splitlines()[-1])
            res[mode]["load"] = (load + os.getloadavg()[0]) / 2
        prim = {m: np.load(f) for m in ["exact", "exact D", *approx]
                if (f := CACHE / f"prim_{n}_{m.replace(' ', '_')}.npy").exists()}
        for mode in modes:
            r = res[mode]
            agree = [hungarian_agreement(prim[mode], prim[ref])
                     if mode in approx and ref in prim else float("nan")
                     for ref in ("exact", "exact D")]
            rows.append([n, mode, r["frames"], r["primitives"], r["largest"], r["distances"],
                         r["total"],
                         r["rss_mb"] / 1024, (r["rss_mb"] - r["data_mb"]) / 1024, *agree,
                         r["load"]])
            if mode in approx:
                fit.setdefault(mode, []).append((n, r["total"]))
        print(table(HEAD, rows[-len(modes):]), flush=True)
    print("\nPrimitives of N segments (30 fps pieces of CMU 86 and generated routines, "
          "bench/long_motion.py), one process per row: seconds for the distances and in all "
          "(distances, ST-Isomap, sweep-and-prune, rare primitives), peak resident memory and "
          "that above the data's making; agreement of the approximations' primitives with "
          "the exact method (all-pairs distances as MDS points, the path below memory_mb) "
          "and with ST-Isomap on the exact distances themselves (Hungarian matching, "
          "unassigned a label); largest: share of the segments in the largest primitive; load "
          "average of the shared 2 cores")
    print(table(HEAD, rows))
    for mode, f in fit.items():
        if len(f) >= 2:
            slope = float(np.polyfit(np.log([a for a, _ in f]), np.log([b for _, b in f]),
                                     1)[0])
            print(f"fitted growth exponent of the total time, {mode}, {f[0][0]}-{f[-1][0]} "
                  f"segments: {slope:.2f}")


def perturbation_table(n: int, scales: list[float], seeds: int = 2) -> None:
    """How far the exact method's primitives move when its distances do: each distance
    times 1 + e, e normal (symmetric) of the given relative scale; the agreement an
    approximation can hope for at that accuracy."""
    import os

    from core.params import DeriveParams
    from core.vocab.distance import distance_points
    from core.vocab.primitives import cluster_primitives, unassign_rare

    cached = CACHE / f"distances_{n}.npy"
    if not cached.exists():
        print(f"no all-pairs distances of {n} segments cached: run the segment table with "
              f"--segments {n} --keep-cache first")
        return
    d = np.load(cached)
    p = DeriveParams()

    def prims(dist: np.ndarray) -> np.ndarray:
        pts = distance_points(dist)
        lab, _, _ = cluster_primitives(pts, n_neighbors=p.n_neighbors, c_ctn=p.c_ctn,
                                       c_offset=p.c_offset, ctn_support=p.ctn_support,
                                       n_components=p.n_components, gap=p.gap,
                                       threshold=p.threshold)
        return unassign_rare(lab, pts, min_instances=p.min_instances)

    ref = prims(d)
    rows = []
    for scale in scales:
        for seed in range(seeds):
            e = np.random.default_rng(seed).normal(0, scale, d.shape)
            noisy = d * (1 + (e + e.T) / 2)
            np.fill_diagonal(noisy, 0.0)
            lab = prims(noisy)
            rows.append([n, f"{scale:g}", seed, int(lab.max()) + 1, int(ref.max()) + 1,
                         int(np.bincount(lab[lab >= 0]).max()), hungarian_agreement(lab, ref),
                         os.getloadavg()[0]])
    print(f"\nThe exact method's primitives of {n} segments with their distances perturbed "
          "(relative normal noise), agreement with the unperturbed (Hungarian, unassigned a "
          "label)")
    print(table(["N", "noise", "seed", "prim", "prim unperturbed", "largest", "agree",
                 "load"], rows))


HEAD = ["N", "method", "frames", "prim", "largest", "distances [s]", "total [s]", "peak GB",
        "above data GB", "agree exact", "agree exact D", "load"]

def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max", type=int, default=8000)
    ap.add_argument("--sklearn-max", type=int, default=4000,
                    help="largest N for scikit-learn (all pairs grows as N^2 log N)")
    ap.add_argument("--segments", type=int, nargs="*", default=[1000, 5000, 20000, 50000],
                    help="numbers of segments of the segment table (none: skip it)")
    ap.add_argument("--exact-max", type=int, default=5000,
                    help="largest number of segments the exact method runs on")
    ap.add_argument("--landmarks", type=int, nargs="*", default=[N_LANDMARKS],
                    help="numbers of landmarks of the landmark-MDS rows")
    ap.add_argument("--index", action="store_true",
                    help="also the candidate-pair index (metric='precomputed') rows")
    ap.add_argument("--keep-cache", action="store_true",
                    help="reuse the exact rows' distances and primitives of an earlier run")
    ap.add_argument("--perturb", type=float, nargs="*", default=[],
                    help="relative noise scales of the perturbation table (cached distances "
                    "of the first --segments size)")
    ap.add_argument("--skip-frames", action="store_true", help="only the segment table")
    ap.add_argument("--segment-child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.segment_child:
        segment_child(int(args.segment_child[0]), args.segment_child[1])
        return
    if args.perturb:
        perturbation_table(args.segments[0], args.perturb)
        return
    if args.segments:
        segments_table(args.segments, args.exact_max, args.landmarks, args.index,
                       args.keep_cache)
    if args.skip_frames:
        return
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
