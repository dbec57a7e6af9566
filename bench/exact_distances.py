"""Primitives from the segment distances themselves or from MDS points of them, scored.

Below ``memory_mb`` the derivation computes all pairs of boundary-tolerant segment
distances (:func:`core.vocab.distance.segment_distances`). ST-Isomap takes them as the
points of their classical MDS (``"MDS points"``, :func:`core.vocab.distance.distance_points`,
the default), which drops the negative eigenvalues and moves neighbours, or as they are
(``"exact D"``, :func:`core.vocab.distance.stored_distances`, the index path's method above
``memory_mb``).

On the development suite (``bench/suite``, generated groups) and CMU 86_01/86_09 (the
visible group, ``cmu-86``), per trial: behaviour accuracy with the defaults (the windowed
behaviours, which read the primitives only through ``share`` < 1), with ``share=0.85`` and
with the published meta level (both read the primitives); the primitives' homogeneity
(1 - H(behaviour | primitive) / H(behaviour) over the assigned segments, each labelled by
the behaviour most of its frames carry; and over all segments with the unassigned ones as
one more primitive, so that leaving a mixed segment out does not count as homogeneous),
their number and the share of segments left unassigned; and how often the two variants
give a segment the same primitive (Hungarian matching). Per-group means of both variants
side by side, then leave-one-group-out.

Run: python bench/exact_distances.py [--groups routines-amc,...] [--jobs 2]
[--defaults-only]   (18 minutes for every group on 2 shared cores at a load of 10, with
OPENBLAS_NUM_THREADS=1; 4 minutes with --defaults-only at a load of 6)
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import hungarian_agreement, table  # noqa: E402

VARIANTS = ("MDS points", "exact D")
SETTINGS = {"defaults": {}, "share 0.85": {"share": 0.85},
            "meta level": {"behaviors": "meta", "min_run_s": 1.0, "extent_weight": 0.0}}
"""Derivations per trial; the last two read the primitives."""


def _use(variant: str) -> None:
    """Point the derivation at one variant (in this process)."""
    import core.vocab.derive as derive_module
    from core.vocab import distance

    derive_module.distance_points = (distance.distance_points  # type: ignore[assignment]
                                     if variant == "MDS points" else distance.stored_distances)


def homogeneity(truth: np.ndarray, labels: np.ndarray) -> float:
    """1 - H(truth | labels) / H(truth) (1: every label holds one truth)."""
    _, t = np.unique(truth, return_inverse=True)
    _, k = np.unique(labels, return_inverse=True)
    c = np.zeros((t.max() + 1, k.max() + 1))
    np.add.at(c, (t, k), 1)
    p = c / c.sum()
    pt = p.sum(axis=1)
    h_t = -float(np.sum(pt[pt > 0] * np.log(pt[pt > 0])))
    pk = p.sum(axis=0)
    nz = p > 0
    h_tk = -float(np.sum(p[nz] * np.log((p / pk[None, :])[nz])))
    return 1.0 - h_tk / h_t if h_t > 0 else 1.0


def _segment_truth(bounds: np.ndarray, labels: Any) -> np.ndarray:
    out = []
    for a, b in bounds:
        lab = labels.frame_labels[a:b][~labels.in_transition[a:b]]
        lab = labels.frame_labels[a:b] if len(lab) == 0 else lab
        out.append(np.bincount(lab).argmax())
    return np.asarray(out)


def _one(args: tuple[Any, str]) -> dict[str, Any]:
    from core.errors import CoreError
    from core.evaluate.score import score_trial
    from core.vocab.derive import VocabularyLearner

    trial, variant = args
    _use(variant)
    motion = trial.motion()
    row: dict[str, Any] = {"trial": trial.name, "group": trial.group, "variant": variant}
    for name, params in SETTINGS.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = time.perf_counter()
            try:
                v = VocabularyLearner(**params).fit(motion).vocabulary_
                frames = np.asarray(v.frame_behaviors)
            except CoreError:
                v, frames = None, np.zeros(motion.n_frames, dtype=np.int64)
            row[name + " s"] = time.perf_counter() - t
        s = score_trial(frames, trial.labels, motion.fps)
        row[name] = s["accuracy"]
        if name == "defaults":
            row["bnd F1"] = s["boundary_f1"]
            if v is not None:
                prim = np.asarray(v.primitive_labels)
                on = prim >= 0
                truth = _segment_truth(np.asarray(v.bounds), trial.labels)
                row["homogeneity"] = homogeneity(truth[on], prim[on]) if on.any() else 0.0
                row["hom. all"] = homogeneity(truth, prim)
                row["primitives"] = v.n_primitives
                row["unassigned"] = float(np.mean(~on))
                row["prim"] = prim
    return row


def _cmu_trials() -> list[Any]:
    from bench._common import LABELS, load_trial
    from bench.suite import SuiteTrial
    from core.evaluate.score import load_labels

    return [SuiteTrial(t, "cmu-86", Path(), {}, load_labels(LABELS, t), "", load_trial(t))
            for t in ("86_01", "86_09")]


def main() -> None:
    from bench.suite import GROUPS, build_suite
    from bench.suite.heldout import leave_one_group_out

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", default=",".join(GROUPS) + ",cmu-86",
                    help="suite groups (and cmu-86), comma-separated")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--defaults-only", action="store_true",
                    help="derive with the defaults only (the primitives' figures)")
    a = ap.parse_args()
    if a.defaults_only:
        for k in list(SETTINGS)[1:]:
            del SETTINGS[k]
    wanted = a.groups.split(",")
    trials = build_suite(groups=[g for g in wanted if g != "cmu-86"]) + \
        (_cmu_trials() if "cmu-86" in wanted else [])
    t0 = time.perf_counter()
    args = [(t, v) for t in trials for v in VARIANTS]
    with ProcessPoolExecutor(max(1, a.jobs)) as ex:
        rows = list(ex.map(_one, args))
    print(f"[{len(rows)} derivations x {len(SETTINGS)}: {time.perf_counter() - t0:.0f} s]",
          file=sys.stderr)
    groups = list(dict.fromkeys(t.group for t in trials))
    by = {(r["trial"], r["variant"]): r for r in rows}
    for r in rows:
        other = by[(r["trial"], VARIANTS[0])]
        r["same primitive"] = hungarian_agreement(r["prim"], other["prim"]) \
            if "prim" in r and "prim" in other else float("nan")
    keys = [k for k in ["defaults", "bnd F1", "share 0.85", "meta level", "homogeneity",
                        "hom. all", "primitives", "unassigned", "same primitive", "defaults s"]
            if k in SETTINGS or k not in ("share 0.85", "meta level")]

    def mean(g: str, v: str, k: str) -> float:
        vals = [r[k] for r in rows if r["variant"] == v and k in r
                and (r["group"] == g or (g == "generated" and r["group"] != "cmu-86"))]
        return float(np.mean(vals)) if vals else float("nan")

    summary = [g for g in groups if g != "cmu-86"]
    names = summary + (["generated"] if len(summary) > 1 else []) + \
        (["cmu-86"] if "cmu-86" in groups else [])
    print("Per group, means per trial: behaviour accuracy (defaults, share 0.85, meta level), "
          "boundary F1 (defaults), primitives' homogeneity, count, unassigned share, segments "
          "given the MDS variant's primitive, derive time [s]")
    print(table(["group", "variant", *keys],
                [[g, v, *[mean(g, v, k) for k in keys]] for g in names for v in VARIANTS]))
    for k in [k for k in keys if k in ("defaults", "share 0.85", "meta level", "homogeneity",
                                       "hom. all")]:
        scores = {v: {g: mean(g, v, k) for g in groups} for v in VARIANTS}
        logo = leave_one_group_out(scores)
        print(f"\nLeave-one-group-out on {k}: each group scored with the variant best on "
              "the others")
        print(table(["group", *VARIANTS, "exact - MDS", "chosen without it", "held-out"],
                    [[g, *[scores[v][g] for v in VARIANTS],
                      scores["exact D"][g] - scores["MDS points"][g], *logo[g]]
                     for g in groups]))
    print("\nPer trial: meta level and share 0.85 accuracy, homogeneity over the assigned "
          "and over all segments (MDS | exact), same primitive")
    print(table(["trial", "meta MDS", "meta exact", "share MDS", "share exact", "hom MDS",
                 "hom exact", "all MDS", "all exact", "same primitive"],
                [[t.name, *[by[(t.name, v)].get(k, float("nan"))
                            for k in ("meta level", "share 0.85", "homogeneity", "hom. all")
                            for v in VARIANTS],
                  by[(t.name, "exact D")]["same primitive"]] for t in trials]))


if __name__ == "__main__":
    main()
