"""One vocabulary of a collection: CMU 86_01, 86_09 and generated routines, derived together.

Prints, per primitive, how many segments come from each file (a primitive found in several
files is shared), where the human-labelled walks of 86_01 and 86_09 fall (the same walk
step in both files should be one primitive), and each file's behaviour accuracy against
its labels in the collection beside the same file derived on its own. "joint" scores the
collection's behaviours over all files at once with one matching of ids to label names
(a walk must carry the same behaviour id in 86_01 and 86_09); single derivations number
their behaviours independently, so they have no joint score.

Run: python bench/collection.py [--routines 2]   (about a minute on 2 cores)
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import LABELS, load_trial, table  # noqa: E402
from core.evaluate.score import hungarian_accuracy, load_labels, score_trial  # noqa: E402
from core.vocab.collection import derive_collection, segment_counts  # noqa: E402
from core.vocab.derive import derive  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routines", type=int, default=2,
                    help="generated AMC routines of bench/suite added to the CMU trials")
    args = ap.parse_args(argv)

    names, motions, truths = [], [], []
    for t in ("86_01", "86_09"):
        names.append(t)
        motions.append(load_trial(t))
        truths.append(load_labels(LABELS, t))
    if args.routines:
        from bench.suite import build_suite

        for trial in build_suite(groups=["routines-amc"])[:args.routines]:
            names.append(trial.name)
            motions.append(trial.motion())
            assert trial.labels is not None
            truths.append(trial.labels)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        vocab = derive_collection(motions, names=names).vocabulary
        t_col = time.perf_counter() - t0
        singles, t_single = [], 0.0
        for m in motions:
            t0 = time.perf_counter()
            singles.append(derive(m).vocabulary)
            t_single += time.perf_counter() - t0

    print(f"collection of {len(names)} files, {vocab.n_frames} frames at {vocab.fps:g} Hz: "
          f"{vocab.n_segments} segments, {vocab.n_primitives} primitives, "
          f"{vocab.n_behaviors} behaviours; {t_col:.1f} s (the files derived one by one: "
          f"{t_single:.1f} s in all; one run each)")
    print()
    counts = segment_counts(vocab)
    rows = []
    for p in range(vocab.n_primitives):
        rows.append([f"P{p}", *[int(c) for c in counts[p]], int((counts[p] > 0).sum())])
    rows.append(["unassigned", *[int(((vocab.primitive_labels < 0)
                                      & (vocab.segment_file == i)).sum())
                                 for i in range(len(names))], ""])
    print("segments of each primitive from each file")
    print(table(["primitive", *names, "files"], rows))
    print()

    # Each segment's human label: the one most of its frames carry.
    seg_label: list[str | None] = []
    for s, (a, b) in enumerate(vocab.bounds):
        f = int(vocab.segment_file[s])
        src = vocab.sources[f]
        lab = truths[f].frame_labels[a - src.start:b - src.start]
        seg_label.append(truths[f].labels[int(np.bincount(lab).argmax())])
    walk = [s for s, lab in enumerate(seg_label) if lab == "walk"]
    prim = vocab.primitive_labels
    main_p = int(np.bincount(prim[walk][prim[walk] >= 0]).argmax())
    rows = []
    for f in (0, 1):
        mine = [s for s in walk if vocab.segment_file[s] == f]
        rows.append([names[f], len(mine), f"P{main_p}", int((prim[mine] == main_p).sum()),
                     float(np.mean(prim[mine] == main_p)),
                     " ".join(f"P{int(p)}" if p >= 0 else "-"
                              for p in np.unique(prim[mine]))])
    print("segments labelled walk: the primitive most of them (both files) fall in")
    print(table(["file", "walk segs", "primitive", "in it", "share", "all their primitives"],
                rows))
    print()

    rows = []
    for b in range(vocab.n_behaviors):
        cells = []
        for f, truth in enumerate(truths):
            frames = vocab.frame_table(f)[:, 3] == b
            if not frames.any():
                cells.append("")
                continue
            lab = truth.labels[int(np.bincount(truth.frame_labels[frames]).argmax())]
            cells.append(f"{int(frames.sum())} {lab}")
        rows.append([f"B{b}", *cells, sum(c != "" for c in cells)])
    print("frames of each behaviour in each file, with the human label most of them carry")
    print(table(["behaviour", *names, "files"], rows))
    print()
    rows = []
    joint_pred, joint_true, joint_mask = [], [], []
    label_ids: dict[str, int] = {}
    for f, (name, truth) in enumerate(zip(names, truths, strict=True)):
        frames = vocab.frame_table(f)[:, 3]
        col = score_trial(frames, truth, vocab.fps)
        one = score_trial(singles[f].frame_behaviors, truth, vocab.fps)
        rows.append([name, truth.frames, col["accuracy"], one["accuracy"],
                     col["boundary_f1"], one["boundary_f1"]])
        joint_pred.append(frames)
        joint_true.append(np.array([label_ids.setdefault(truth.labels[i], len(label_ids))
                                    for i in truth.frame_labels]))
        joint_mask.append(~truth.in_transition)
    joint = hungarian_accuracy(np.concatenate(joint_pred), np.concatenate(joint_true),
                               np.concatenate(joint_mask))
    rows.append(["joint", vocab.n_frames, joint, "", "", ""])
    print("behaviour accuracy against the human labels (transition windows left out)")
    print(table(["file", "frames", "collection", "alone", "F1 collection", "F1 alone"], rows))


if __name__ == "__main__":
    main()
