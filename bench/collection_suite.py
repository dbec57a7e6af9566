"""How a collection's behaviours are joined across files: rules chosen by leave-one-group-out.

A suite of collections with known answers: CMU 86_01 + 86_09 (real, their walks are one
behaviour), and generated pairs (one triple) of exercise routines (bench/suite/exercises.py)
that share some exercises and not others, performed in other orders, by bodies of other
sizes (0.85-1.15), at other rates (30/60/120 Hz, resampled to the first file's) and noise
(0.01-0.04 rad). Each collection is derived once; each file's own behaviours
(core.vocab.derive.file_window_behaviors) are then joined by every rule of
core.vocab.file_behaviors.RULES at every threshold. For each held-out group the rule and
threshold with the fewest wrong + missed joins over the other groups is applied to it.

A behaviour's truth is the label most of its frames (outside transitions) carry; a join is
correct when both behaviours carry one label, wrong otherwise; a label carried by
behaviours of two files that no join links is missed. "joint" is behaviour accuracy over
all files with one matching of ids to label names; peers: joining nothing, and k-means
over all files' window descriptors with k (2..12) chosen by silhouette.

Run: python bench/collection_suite.py [--groups 10]   (a few minutes on 2 cores)
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import LABELS, load_trial, table  # noqa: E402
from core.evaluate.score import TrialLabels, hungarian_accuracy, load_labels  # noqa: E402
from core.motion import Motion  # noqa: E402
from core.params import DeriveParams  # noqa: E402
from core.vocab.collection import collect  # noqa: E402
from core.vocab.derive import (  # noqa: E402
    VocabularyLearner,
    apply_groups,
    file_window_behaviors,
)
from core.vocab.features import extent_weights  # noqa: E402
from core.vocab.file_behaviors import (  # noqa: E402
    JOIN_RULE,
    JOIN_THRESHOLD,
    RULES,
    join_pairs,
    pair_statistics,
)
from core.vocab.sources import file_starts, frame_files  # noqa: E402

THRESHOLDS = {"spread": np.round(np.arange(0.5, 3.01, 0.1), 2),
              "sibling": np.round(np.arange(0.1, 1.51, 0.05), 2),
              "primitives": np.round(np.arange(0.05, 0.96, 0.05), 2),
              "sibling*primitives": np.round(np.arange(0.02, 1.01, 0.02), 2),
              "segments": np.round(np.arange(0.8, 4.01, 0.1), 2),
              "sibling*segments": np.round(np.arange(0.1, 3.01, 0.1), 2),
              "sibling*tempo": np.round(np.arange(0.1, 2.01, 0.05), 2)}


CONFUSABLE = (("jogging", "knee_raises"), ("side_bends", "hip_circles"),
              ("toe_touch", "toe_touch_one_hand"), ("squats", "lunges"),
              ("boxing", "arm_circles"), ("arm_raises", "jumping_jacks"),
              ("trunk_twists", "side_reaches"))
"""Pairs of exercises alike in posture or rhythm."""


def _generated(k: int) -> tuple[list[Motion], list[str], list[TrialLabels]]:
    from bench.suite import _scaled
    from bench.suite.exercises import EXERCISES, make_routine, to_trial_labels

    rng = np.random.default_rng(1000 + k)
    n_files = 3 if k % 4 == 3 else 2
    # Each file has one of a pair of look-alike exercises the other lacks: a join of the
    # two is wrong. The others are shared or one file's own.
    a, b = CONFUSABLE[k % len(CONFUSABLE)]
    pool = [e for e in rng.permutation(EXERCISES) if e not in (a, b)]
    n_shared = int(rng.integers(1, 4))
    shared, rest = pool[:n_shared], pool[n_shared:]
    owns = [[a], [b], []]
    for f in range(n_files):
        owns[f] += rest[2 * f:2 * f + int(rng.integers(0, 2))]
    motions, names, truths = [], [], []
    for f in range(n_files):
        lib = list(rng.permutation(shared + owns[f]))
        fps = 120.0 if f == 0 else float(rng.choice([30.0, 60.0, 120.0]))
        r = make_routine(int(rng.integers(1 << 30)), n_exercises=len(lib), fps=fps,
                         noise=float(rng.uniform(0.01, 0.04)), library=lib, repeat_prob=0.0,
                         bout_s=(4.0, 9.0))
        m = r.motion if f == 0 else _scaled(r.motion, float(rng.uniform(0.85, 1.15)))
        name = f"g{k}f{f}"
        t = to_trial_labels(r, name)
        if fps != 120.0:  # the collection is at the first file's rate: truth resampled
            m = m.resample(fps=120.0)
            n = m.n_frames
            src = np.minimum((np.arange(n) * fps / 120.0).round().astype(int), t.frames - 1)
            t = TrialLabels(name, n, t.labels, t.frame_labels[src],
                            (t.boundaries * 120.0 / fps).round().astype(np.int64),
                            (t.windows * 120.0 / fps).round().astype(np.int64),
                            t.in_transition[src])
        motions.append(m)
        names.append(name)
        truths.append(t)
    return motions, names, truths


def _cmu() -> tuple[list[Motion], list[str], list[TrialLabels]]:
    names = ["86_01", "86_09"]
    return ([load_trial(n) for n in names], names, [load_labels(LABELS, n) for n in names])


def _cmu_routines() -> tuple[list[Motion], list[str], list[TrialLabels]]:
    """bench/collection.py's collection: CMU 86 and the suite's first two AMC routines."""
    from bench.suite import build_suite

    motions, names, truths = _cmu()
    for trial in build_suite(groups=["routines-amc"])[:2]:
        assert trial.labels is not None
        motions.append(trial.motion())
        names.append(trial.name)
        truths.append(trial.labels)
    return motions, names, truths


def _prepare(motions: list[Motion], names: list[str]) -> dict[str, object]:
    """Derive once; each file's behaviours before joining, and their pair statistics."""
    col = collect(motions, names)
    p = DeriveParams()
    v = VocabularyLearner(**p.to_dict()).fit(col.motion, files=col.files).vocabulary_
    w = extent_weights(v.skeleton, v.channels, p.extent_weight)
    seg, frames, desc = file_window_behaviors(
        v.features, v.bounds, v.fps, col.files, n_components=p.n_components, weights=w,
        width_s=p.window_s, parsimony=p.parsimony, k_max=p.max_behaviors,
        min_run_s=p.min_run_s, primitives=v.primitive_labels, share=p.share,
        refine_s=p.refine_s, entry_s=p.entry_s)
    ff = frame_files(file_starts(col.files), len(frames))
    pts = (v.exemplars * w[None, None, :]).reshape(len(v.exemplars), -1)
    return {"files": col.files, "seg": seg, "frames": frames, "desc": desc, "ff": ff,
            "prims": v.primitive_labels, "pts": pts, "bounds": v.bounds}


def _stats(prep: dict[str, object]) -> None:
    """The pair statistics of every rule, kept in ``prep`` (cheap: done at every run)."""
    prep["stats"], prep["owner"] = pair_statistics(
        prep["desc"], prep["frames"], prep["ff"], segment_labels=prep["seg"],
        segment_primitives=prep["prims"], segment_points=prep["pts"],
        segment_durations=np.diff(prep["bounds"], axis=1)[:, 0])


def _truth(prep: dict[str, object], truths: list[TrialLabels]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T,) int label id of every frame, (T,) bool scored, (B,) label id of each behaviour."""
    ids: dict[str, int] = {}
    lab = np.concatenate([[ids.setdefault(t.labels[i], len(ids)) for i in t.frame_labels]
                          for t in truths]).astype(np.int64)
    mask = ~np.concatenate([t.in_transition for t in truths])
    frames = prep["frames"]
    assert isinstance(frames, np.ndarray)
    n = int(frames.max()) + 1
    of = np.full(n, -1, dtype=np.int64)
    for b in range(n):
        sel = (frames == b) & mask
        if sel.any():
            of[b] = int(np.bincount(lab[sel]).argmax())
    return lab, mask, of


def _score_joins(group: np.ndarray, owner: np.ndarray, of: np.ndarray) -> tuple[int, int, int]:
    correct = wrong = 0
    for g in np.unique(group):
        mem = np.flatnonzero(group == g)
        for i, a in enumerate(mem):
            for b in mem[i + 1:]:
                if of[a] == of[b]:
                    correct += 1
                else:
                    wrong += 1
    missed = 0
    files = np.unique(owner[owner >= 0])
    for lab in np.unique(of[of >= 0]):
        for i, f in enumerate(files):
            for g in files[i + 1:]:
                fa = np.flatnonzero((owner == f) & (of == lab))
                ga = np.flatnonzero((owner == g) & (of == lab))
                if len(fa) and len(ga) and not any(group[a] == group[b]
                                                   for a in fa for b in ga):
                    missed += 1
    return correct, wrong, missed


def _kmeans_peer(desc: np.ndarray, step: int = 12) -> np.ndarray:
    from sklearn.cluster import KMeans
    from sklearn.metrics import silhouette_score

    x = desc[::step]
    best, best_s = None, -np.inf
    for k in range(2, 13):
        km = KMeans(n_clusters=k, n_init=4, random_state=0).fit(x)
        s = silhouette_score(x, km.labels_, sample_size=min(len(x), 2000), random_state=0)
        if s > best_s:
            best, best_s = km, s
    assert best is not None
    out: np.ndarray = best.predict(desc)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", type=int, default=10,
                    help="collections: CMU 86, CMU 86 with two routines, and this many "
                    "minus two generated")
    ap.add_argument("--cache", type=Path, default=None,
                    help="keep the derived groups in this pickle and read them from it")
    args = ap.parse_args(argv)
    groups = {"cmu86": _cmu, "cmu86+routines": _cmu_routines} | {
        f"gen{k}": (lambda k=k: _generated(k)) for k in range(args.groups - 2)}
    data = {}
    if args.cache is not None and args.cache.exists():
        import pickle

        data = pickle.loads(args.cache.read_bytes())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, make in groups.items():
            if name in data:
                continue
            motions, names, truths = make()
            prep = _prepare(motions, names)
            lab, mask, of = _truth(prep, truths)
            data[name] = (prep, truths, lab, mask, of)
            print(f"{name}: {len(names)} files, {len(lab)} frames, "
                  f"{int(prep['frames'].max()) + 1} behaviours before joining", flush=True)
    if args.cache is not None:
        import pickle

        tmp = args.cache.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(data))
        tmp.replace(args.cache)
    data = {g: data[g] for g in groups}
    for prep, *_ in data.values():
        _stats(prep)

    def errors(g: str, rule: str, thr: float) -> tuple[int, int, int]:
        prep, _, _, _, of = data[g]
        grp = join_pairs(prep["stats"][rule], prep["owner"], thr)
        return _score_joins(grp, prep["owner"], of)

    print()
    rows = []
    for rule in RULES:
        for thr in THRESHOLDS[rule]:
            per = [errors(g, rule, float(thr)) for g in data]
            rows.append((sum(w + m for _, w, m in per), rule, float(thr), per))
    print("every rule at its best threshold over all groups (wrong + missed joins)")
    best_rows = []
    for rule in RULES:
        mine = [r for r in rows if r[1] == rule]
        e = min(r[0] for r in mine)
        thr = [r[2] for r in mine if r[0] == e]
        best_rows.append([rule, e, f"{min(thr):g}..{max(thr):g}"])
    print(table(["rule", "errors", "thresholds"], best_rows))
    print()

    def choose(rule: str, train: list[str]) -> float:
        """The threshold of ``rule`` with the fewest wrong + missed joins over ``train``
        (the middle of the tied ones)."""
        errs = [sum(sum(errors(g, rule, float(t))[1:]) for g in train)
                for t in THRESHOLDS[rule]]
        tied = [float(t) for t, e in zip(THRESHOLDS[rule], errs, strict=True)
                if e == min(errs)]
        return tied[len(tied) // 2]

    def joint(g: str, grp: np.ndarray) -> float:
        prep, _, lab, mask, _ = data[g]
        _, fr = apply_groups(prep["seg"], prep["frames"], grp)
        return float(hungarian_accuracy(fr, lab, mask & (fr >= 0)))

    held_out: dict[str, dict[str, tuple[float, tuple[int, int, int], float]]] = {}
    rows = []
    for rule in RULES:
        held_out[rule] = {}
        tot = np.zeros(3, dtype=int)
        for held in data:
            thr = choose(rule, [g for g in data if g != held])
            prep = data[held][0]
            grp = join_pairs(prep["stats"][rule], prep["owner"], thr)
            cwm = _score_joins(grp, prep["owner"], data[held][4])
            held_out[rule][held] = (thr, cwm, joint(held, grp))
            tot += cwm
        accs = [v[2] for v in held_out[rule].values()]
        rows.append([rule, f"{choose(rule, list(data)):g}", int(tot[0]), int(tot[1]),
                     int(tot[2]), int(tot[1] + tot[2]), float(np.mean(accs))])
    print("leave-one-group-out: each group joined at the threshold chosen on the others; "
          "joins summed over the held-out groups, joint accuracy their mean")
    print(table(["rule", "threshold (all groups)", "correct", "wrong", "missed",
                 "wrong+missed", "mean joint"], rows))
    print()

    best = min(RULES, key=lambda r: (sum(sum(v[1][1:]) for v in held_out[r].values()),
                                     -np.mean([v[2] for v in held_out[r].values()])))
    out = []
    for held in data:
        prep, truths, lab, mask, of = data[held]
        thr, (c, w, m), acc = held_out[best][held]
        old = join_pairs(prep["stats"]["spread"], prep["owner"], 1.5)
        co, wo, mo = _score_joins(old, prep["owner"], of)
        none = hungarian_accuracy(prep["frames"], lab, mask & (prep["frames"] >= 0))
        kma = hungarian_accuracy(_kmeans_peer(prep["desc"]), lab, mask)
        out.append([held, len(truths), f"{thr:g}", f"{c}/{w}/{m}", acc,
                    f"{co}/{wo}/{mo}", joint(held, old), none, kma])
    print(f"per group, held out: {best} (the rule with the fewest held-out errors) at the "
          "threshold chosen on the other groups; the previous rule (spread 1.5, chosen on "
          "CMU); joining nothing; k-means over all files' windows. joins: correct/wrong/"
          "missed; joint: behaviour accuracy over all files, one matching")
    print(f"(core.vocab.file_behaviors joins by {JOIN_RULE} at {JOIN_THRESHOLD:g})")
    print(table(["group", "files", f"{best} thr", "joins", "joint", "spread 1.5 joins",
                 "joint", "join nothing", "k-means"], out))


if __name__ == "__main__":
    main()
