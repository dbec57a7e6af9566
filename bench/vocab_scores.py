"""Behaviour vocabulary of CMU 86_01 and 86_09 against the human labels, with a baseline.

Also the robustness to noise: each trial at 30 fps with 0.01 rad of white noise on every
angle (about a capture's jitter), six seeds, with the defaults and with the published
relations (no centroid smoothing to speak of, CTN pairs without shared neighbours); and
the same with 0.02 rad of noise correlated over a frame, as a capture's error is.

Run: python bench/vocab_scores.py   (prints tables; about a minute)

``--suite``: the development suite (``bench/suite``: generated routines and recombined CMU
performances, in the file formats users bring) and CMU 86 as one more group; p2v with its
defaults beside the peers with the true number of behaviours (``bench/peers.py``); the
defaults' candidates scored by leave-one-group-out; derivation time on a 5000-frame routine
and a 4-minute one at 30 fps. About 15 minutes on 2 cores (``--jobs``).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench._common import LABELS, load_trial, median_time, table  # noqa: E402
from core.evaluate.noise import noisy  # noqa: E402
from core.evaluate.score import kmeans_baseline, load_labels, score_trial  # noqa: E402
from core.motion import Motion  # noqa: E402
from core.params import DeriveParams  # noqa: E402
from core.vocab.derive import derive  # noqa: E402

PUBLISHED = {  # Krüger et al. 2017, strict / tolerant coverage
    "86_01": {"Vögele 2014": (0.87, 0.94), "ACA": (0.82, 0.95), "HACA": (0.78, 0.91)},
    "86_09": {"Vögele 2014": (0.91, 1.00), "ACA": (0.87, 0.98), "HACA": (0.87, 0.98)},
}


CORRELATED = (0.02, 1.0)
"""Noise [rad] and its correlation [frames] of the second robustness table: a capture's
angle error persists over a few frames (on the captured 86_01 its autocorrelation is about
0.7 one frame apart), which white noise does not show."""

PUBLISHED_RELATIONS = {"smooth_s": 1 / 60, "ctn_support": 0, "max_shift_s": 0.0}
"""The settings before the robustness departures (KCS smoothing, CTN support)."""


def robustness_rows(trial: str, motion: Motion, labels, seeds: int = 6, step: int = 4,
                    **noise: float) -> list[list[object]]:
    rows = []
    for name, params in (("p2v defaults", {}), ("published relations", PUBLISHED_RELATIONS)):
        acc = []
        for seed in range(seeds):
            vocab = derive(noisy(motion, seed, step, **noise), DeriveParams(**params)
                           ).vocabulary
            frames = np.repeat(vocab.frame_behaviors, step)[:labels.frames]
            frames = np.concatenate([frames, np.full(labels.frames - len(frames), frames[-1])])
            acc.append(score_trial(frames, labels, motion.fps)["accuracy"])
        rows.append([trial, name, " ".join(f"{a:.2f}" for a in acc), float(np.mean(acc)),
                     float(np.min(acc))])
    return rows


def main() -> None:
    rows, cover, timing, robust, correlated = [], [], [], [], []
    for trial in ("86_01", "86_09"):
        motion = load_trial(trial)
        labels = load_labels(LABELS, trial)
        t_derive, result = median_time(lambda m=motion: derive(m))
        vocab = result.vocabulary
        ours = score_trial(vocab.frame_behaviors, labels, motion.fps)
        # The baseline of the issue: every angle channel of the file, standardised.
        feats = motion.values[:, motion.rotation_mask()]
        n_true = len(labels.labels)
        t_base, base_labels = median_time(
            lambda f=feats, k=n_true, fps=motion.fps: kmeans_baseline(f, k, fps, seed=0))
        base = score_trial(base_labels, labels, motion.fps)
        for name, s, n in (("p2v", ours, vocab.n_behaviors),
                           ("k-means baseline", base, len(labels.labels))):
            rows.append([trial, name, n, s["accuracy"], s["nmi"], s["boundary_precision"],
                         s["boundary_recall"], s["boundary_f1"]])
        cover.append([trial, "p2v", ours["strict"], ours["tolerant"]])
        cover.append([trial, "k-means baseline", base["strict"], base["tolerant"]])
        for name, (a, b) in PUBLISHED[trial].items():
            cover.append([trial, name + " (published)", a, b])
        timing.append([trial, motion.n_frames, vocab.n_segments, vocab.n_primitives,
                       vocab.n_behaviors, t_derive, t_base, t_derive / t_base])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robust += robustness_rows(trial, motion, labels)
            correlated += robustness_rows(trial, motion, labels, sigma=CORRELATED[0],
                                          correlated=CORRELATED[1])
    print("Behaviour labels against the human labels (transition windows left out)")
    print(table(["trial", "method", "behaviours", "accuracy", "NMI", "bnd P", "bnd R",
                 "bnd F1"], rows))
    print("\nKrüger et al. coverage scores (strict counts transition windows)")
    print(table(["trial", "method", "strict", "tolerant"], cover))
    print("\nTime to derive (median of 3 runs, 1 process)")
    print(table(["trial", "frames", "segments", "primitives", "behaviours", "derive [s]",
                 "k-means [s]", "ratio"], timing))
    print("\nRobustness: 30 fps, 0.01 rad white noise on every angle, behaviour accuracy per "
          "seed (0-5)")
    print(table(["trial", "settings", "accuracy per seed", "mean", "min"], robust))
    print(f"\nRobustness to a capture-like error: 30 fps, {CORRELATED[0]} rad of noise on every "
          f"angle, correlated over {CORRELATED[1]:g} frame (Gaussian), accuracy per seed (0-5)")
    print(table(["trial", "settings", "accuracy per seed", "mean", "min"], correlated))
    print("\nDefaults (one parameter set for both trials):",
          {k: v for k, v in DeriveParams().to_dict().items() if v is not None})


CANDIDATES = {
    "defaults": {},
    "unweighted": {"extent_weight": 0.0},
    "extent 1.0": {"extent_weight": 1.0},
    "extent 2.0": {"extent_weight": 2.0},
    "share 0.85": {"share": 0.85},
    "unweighted, share 0.85": {"extent_weight": 0.0, "share": 0.85},
    "runs of 1 s": {"min_run_s": 1.0},
    "no entries": {"entry_s": 0.0},
    "entries from 0.5 s": {"entry_s": 0.5},
    "entries from 2 s": {"entry_s": 2.0},
    "published meta level": {"behaviors": "meta", "min_run_s": 1.0, "extent_weight": 0.0},
}
"""Settings the defaults were chosen from (the first is the chosen one)."""


def _cmu_trials():
    from bench.suite import SuiteTrial

    out = []
    for trial in ("86_01", "86_09"):
        out.append(SuiteTrial(trial, "cmu-86", Path(), {}, load_labels(LABELS, trial), "",
                              load_trial(trial)))
    return out


def cross_routine_rows(pairs: int = 6) -> list[list[object]]:
    """Derive on one routine, classify another of the same exercises (same body)."""
    from bench.suite.exercises import make_routine, to_trial_labels
    from core.vocab.features import rotation_vector_joints, vocabulary_features

    rows = []
    for k in range(pairs):
        a = make_routine(500 + k)
        names = tuple(dict.fromkeys(a.names))
        b = make_routine(600 + k, library=names, n_exercises=len(names), repeat_prob=0.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            vocab = derive(a.motion).vocabulary
        own = score_trial(vocab.frame_behaviors, to_trial_labels(a, "a"), a.motion.fps)
        obs = vocabulary_features(b.motion, rotation_vectors=rotation_vector_joints(
            vocab.channels)).select(vocab.channels)
        pred = vocab.classify_behaviors(obs.values, obs.fps)
        got = score_trial(pred, to_trial_labels(b, "b"), b.motion.fps)
        rows.append([f"{500 + k} -> {600 + k}", len(names), own["accuracy"], got["accuracy"]])
    return rows


SEGMENT_TOL_S = 0.1
"""Two segmentations agree on a boundary when they cut within this many seconds."""


def _segment_agreement(trials, method: str) -> float:
    """Mean F1 of ``method``'s segment starts against KCS's on the same files (one-to-one
    matches within ``SEGMENT_TOL_S``)."""
    from core.evaluate.score import boundary_agreement
    from core.vocab.segment import Segmenter

    f1 = []
    for t in trials:
        motion = t.motion()
        ref, got = (Segmenter(method=m).fit(motion).segmentation_.bounds[1:, 0]
                    for m in ("kcs", method))
        f1.append(boundary_agreement(got, ref, SEGMENT_TOL_S * motion.fps))
    return float(np.mean(f1))


GLITCHES = ("rtoes.rx", "ltoes.rx", "rfingers.rx", "lthumb.rx")
"""Channels of small joints a capture glitches on (CMU names)."""


def glitched(trial, seed: int, size: float = 1.4):
    """``trial`` with one of :data:`GLITCHES` offset by ``size`` [rad] from a random frame of
    its middle third to the end, as 86_01's right toe drifts (about 80 degrees at frame
    2800 of 4579); None when the trial has none of those channels."""
    from bench.suite import SuiteTrial

    motion = trial.motion()
    have = [c for c in GLITCHES if c in motion.channels]
    if not have:
        return None
    rng = np.random.default_rng(seed)
    ch = have[int(rng.integers(len(have)))]
    start = int(rng.integers(motion.n_frames // 3, 2 * motion.n_frames // 3))
    vals = motion.values.copy()
    vals[start:, motion.index(ch)] += size
    return SuiteTrial(f"{trial.name}+{ch}", trial.group, Path(), {}, trial.labels,
                      f"{ch} +{size} rad from frame {start}",
                      Motion(vals, motion.channels, motion.fps, motion.skeleton))


def glitch_rows(trials, jobs: int) -> list[list[object]]:
    """Accuracy with and without the extent weights, clean and with a small joint's glitch,
    per group of trials with CMU channel names (none of them was tuned on)."""
    from bench.suite.run import run

    out = []
    for g in ("routines-amc", "routines-csv", "bodies-bvh"):
        clean = [t for t in trials if t.group == g]
        bad = [x for k, t in enumerate(clean) if (x := glitched(t, k)) is not None]
        keep = {t.name.split("+")[0] for t in bad}
        clean = [t for t in clean if t.name in keep]
        if not bad:
            continue
        row: list[object] = [g, len(bad)]
        for params in ({}, {"extent_weight": 0.0}):
            for ts in (clean, bad):
                row.append(float(np.mean([r["p2v"]["accuracy"]
                                          for r in run(ts, params, jobs=jobs)])))
        out.append(row)
    return out


def _above(row: dict) -> bool:
    return row["p2v"]["accuracy"] > max(v["accuracy"] for v in row["peers"].values())


def suite_main(jobs: int) -> None:
    import time

    from bench.peers import PEERS
    from bench.suite import build_suite
    from bench.suite.exercises import make_routine
    from bench.suite.heldout import leave_one_group_out
    from bench.suite.run import run

    trials = build_suite() + _cmu_trials()
    groups = list(dict.fromkeys(t.group for t in trials))
    per: dict[str, list] = {}
    for name, params in CANDIDATES.items():
        t0 = time.perf_counter()
        per[name] = run(trials, params, peers=(name == "defaults"), jobs=jobs)
        print(f"[{name}: {time.perf_counter() - t0:.0f} s]", file=sys.stderr)
    rows = per["defaults"]

    def mean(rs, key, peer=None):
        vals = [r["p2v"][key] if peer is None else r["peers"][peer][key] for r in rs]
        return float(np.mean(vals))

    table_rows = []
    for g in groups + ["suite (all but cmu-86)"]:
        rs = [r for r in rows if (r["group"] == g if g in groups else r["group"] != "cmu-86")]
        peers = {p: mean(rs, "accuracy", peer=p) for p in PEERS}
        best = max(peers.values())
        table_rows.append([g, len(rs), mean(rs, "accuracy"), mean(rs, "nmi"),
                           mean(rs, "boundary_f1"),
                           *[peers[p] for p in PEERS], mean(rs, "accuracy") - best,
                           f"{sum(_above(r) for r in rs)}/{len(rs)}"])
    print("Suite: behaviour accuracy (Hungarian) / NMI / boundary F1 of p2v's defaults, and "
          "the peers' accuracy with the true number of behaviours")
    print(table(["group", "trials", "p2v acc", "p2v NMI", "p2v bnd F1",
                 *[p + " acc" for p in PEERS], "p2v - best peer", "trials above every peer"],
                table_rows))
    scores = {c: {g: mean([r for r in per[c] if r["group"] == g], "accuracy") for g in groups}
              for c in CANDIDATES}
    logo = leave_one_group_out(scores)
    print("\nLeave-one-group-out: each group scored with the candidate best on the others")
    print(table(["group", *CANDIDATES, "chosen without it", "held-out acc"],
                [[g, *[scores[c][g] for c in CANDIDATES], logo[g][0], logo[g][1]]
                 for g in groups]))
    f1 = {c: {g: mean([r for r in per[c] if r["group"] == g], "boundary_f1") for g in groups}
          for c in CANDIDATES}
    logo_f1 = leave_one_group_out(f1)
    print("\nLeave-one-group-out on behaviour boundary F1 (where the entry movements count)")
    print(table(["group", *CANDIDATES, "chosen without it", "held-out F1"],
                [[g, *[f1[c][g] for c in CANDIDATES], logo_f1[g][0], logo_f1[g][1]]
                 for g in groups]))
    print("\nPer trial (defaults): truth k, p2v behaviours, accuracy, peers' accuracy")
    print(table(["trial", "k", "p2v k", "segments", "primitives", "p2v acc",
                 *[p for p in PEERS]],
                [[r["trial"], r["p2v"]["true_k"], r["p2v"]["behaviours"], r["p2v"]["segments"],
                  r["p2v"]["primitives"], r["p2v"]["accuracy"],
                  *[r["peers"][p]["accuracy"] for p in PEERS]] for r in rows]))
    size_rows = []
    for g in groups:
        rs = [r["p2v"] for r in rows if r["group"] == g]
        size_rows.append([g, float(np.mean([r["segments"] for r in rs])),
                          float(np.mean([r["primitives"] for r in rs])),
                          float(np.mean([r["unassigned"] / max(r["segments"], 1) for r in rs])),
                          float(np.mean([r["in_frequent"] for r in rs])),
                          float(np.mean([r["behaviours"] for r in rs])),
                          float(np.mean([r["true_k"] for r in rs]))])
    print("\nVocabulary sizes (defaults, means per trial): share of segments unassigned and in "
          "primitives of 3 or more instances; behaviours found against the truth")
    print(table(["group", "segments", "primitives", "unassigned", "in primitives >= 3",
                 "behaviours", "true behaviours"], size_rows))
    skel = [t for t in trials if t.group in ("routines-amc", "recombined-amc", "cmu-86")]
    kc = {r["trial"]: r for r in rows}
    by_method = {m: run(skel, {"method": m}, jobs=jobs) for m in ("angles", "zfunction")}
    seg_rows = []
    for g in ("routines-amc", "recombined-amc", "cmu-86"):
        ref = float(np.mean([kc[r["trial"]]["p2v"]["accuracy"] for r in by_method["angles"]
                             if r["group"] == g]))
        row: list[object] = [g, ref]
        for m in ("angles", "zfunction"):
            acc = float(np.mean([r["p2v"]["accuracy"] for r in by_method[m] if r["group"] == g]))
            row += [acc, acc - ref]
        seg_rows.append(row)
    for row, g in zip(seg_rows, ("routines-amc", "recombined-amc", "cmu-86"), strict=True):
        row += [_segment_agreement([t for t in skel if t.group == g], m)
                for m in ("angles", "zfunction")]
    print("\nSegmentation from angles alone: the same files derived with KCS (skeleton), with "
          "KCS on groups of channels that move together (angles, the default without a "
          "skeleton) and with the z-function; behaviour accuracy (the windowed behaviours "
          "do not depend on the segments), and the segment boundaries' F1 against KCS's "
          f"within {SEGMENT_TOL_S} s")
    print(table(["group", "KCS", "angles", "angles - KCS", "z-function", "z-function - KCS",
                 "angles bnd F1", "z-function bnd F1"], seg_rows))
    glitch = glitch_rows(trials, jobs)
    print("\nA small joint's glitch (a toe, finger or thumb channel offset by 1.4 rad from a "
          "random frame of the middle third on): behaviour accuracy with the defaults and "
          "with every channel weighed alike")
    print(table(["group", "trials", "defaults, clean", "defaults, glitch",
                 "unweighted, clean", "unweighted, glitch"], glitch))
    cross = cross_routine_rows()
    print("\nCross-routine classification: a vocabulary derived on routine A labels routine B "
          "(B performs A's exercises in another order, seed, tempo and noise)")
    print(table(["pair", "exercises", "A: own accuracy", "B: classified accuracy"], cross))
    print(f"mean classified accuracy {np.mean([r[3] for r in cross]):.3f}")
    timing = []
    for label, kw in (("routine, 120 fps", {"n_exercises": 6}),
                      ("4-minute routine, 30 fps", {"n_exercises": 26, "fps": 30.0})):
        r = make_routine(7, **kw)
        m = r.motion
        if label.startswith("routine"):
            m = m.frames(0, 5000)
        t, v = median_time(lambda m=m: derive(m))
        timing.append([label, m.n_frames, f"{m.duration:.0f}", v.vocabulary.n_segments, t])
    print("\nTime to derive with the defaults (median of 3, 1 process)")
    print(table(["motion", "frames", "seconds of motion", "segments", "derive [s]"], timing))


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", action="store_true", help="the development suite (see above)")
    ap.add_argument("--jobs", type=int, default=2, help="processes for the suite")
    a = ap.parse_args()
    if a.suite:
        suite_main(a.jobs)
    else:
        main()
