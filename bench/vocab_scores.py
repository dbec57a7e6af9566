"""Behaviour vocabulary of CMU 86_01 and 86_09 against the human labels, with a baseline.

Also the robustness to noise: each trial at 30 fps with 0.01 rad of white noise on every
angle (about a capture's jitter), six seeds, with the defaults and with the published
relations (no centroid smoothing to speak of, CTN pairs without shared neighbours); and
the same with 0.02 rad of noise correlated over a frame, as a capture's error is.

Run: python bench/vocab_scores.py   (prints tables; about a minute)
"""

from __future__ import annotations

import sys
import warnings

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench._common import LABELS, load_trial, median_time, noisy, table  # noqa: E402
from core.motion import Motion  # noqa: E402
from core.vocab.derive import VocabularyLearner  # noqa: E402
from core.vocab.score import kmeans_baseline, load_labels, score_trial  # noqa: E402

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
            vocab = VocabularyLearner(**params).fit(noisy(motion, seed, step, **noise)
                                                    ).vocabulary_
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
        t_derive, learner = median_time(lambda m=motion: VocabularyLearner().fit(m))
        vocab = learner.vocabulary_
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
          {k: v for k, v in VocabularyLearner().get_params().items() if v is not None})


if __name__ == "__main__":
    main()
