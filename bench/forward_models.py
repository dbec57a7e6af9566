"""Forward models of the derived vocabularies of CMU 86_01 and 86_09: synthesis,
prediction, classification, and their speed.

Run: python bench/forward_models.py   (about a minute)
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import LABELS, load_trial, median_time, table  # noqa: E402
from core.motion import Motion  # noqa: E402
from core.vocab.derive import VocabularyLearner  # noqa: E402
from core.vocab.forward import ForwardModels  # noqa: E402
from core.vocab.score import hungarian_accuracy, load_labels  # noqa: E402

warnings.simplefilter("ignore")
HORIZON = 10


def resample(x: np.ndarray, n: int) -> np.ndarray:
    return Motion(x, tuple(f"c{i}.rx" for i in range(x.shape[1])), 1.0).resample(
        n_frames=n).values


def synthesis_rows(trial: str, vocab) -> list[list[object]]:
    """Leave one exemplar out: synthesise from its start, compare with it."""
    reached, below, ratios, n = 0, 0, [], 0
    for p in vocab.primitives:
        members = list(p.segments)
        if len(members) < 3:
            continue
        ex = vocab.exemplars[members]  # (m, n, d)
        for i, s in enumerate(members):
            keep = [x for x in range(vocab.n_segments) if x != s]
            models = ForwardModels().fit(vocab, segments=keep)
            a, b = vocab.bounds[s]
            start = vocab.features[a]
            syn = models.synthesize(p.id, start)
            held = ex[i]
            dist = float(np.mean(np.linalg.norm(resample(syn.values, len(held)) - held, axis=1)))
            others = np.delete(ex, i, axis=0)
            spread = float(np.mean(np.linalg.norm(others - held[None], axis=2)))
            reached += syn.reached_end
            below += dist < spread
            ratios.append(dist / spread)
            n += 1
    return [[trial, n, reached / n, below / n, float(np.median(ratios)), float(np.mean(ratios))]]


def prediction_row(trial: str, vocab) -> list[object]:
    """Hold out every fourth segment; predict inside held-out segments."""
    held = np.arange(vocab.n_segments)[2::4]
    models = ForwardModels().fit(vocab, segments=np.setdiff1d(np.arange(vocab.n_segments), held))
    f = vocab.features
    errs, cv = [], []
    for s in held:
        a, b = vocab.bounds[s]
        p = int(vocab.primitive_labels[s])
        for t in range(max(a, 1), min(b, len(f) - HORIZON - 1), 5):
            pred = models.predict(f[t], HORIZON, previous=f[t - 1])[p]
            truth = f[t + 1:t + 1 + HORIZON]
            const = f[t] + np.arange(1, HORIZON + 1)[:, None] * (f[t] - f[t - 1])
            errs.append(np.mean(np.linalg.norm(pred - truth, axis=1)))
            cv.append(np.mean(np.linalg.norm(const - truth, axis=1)))
    return [trial, len(errs), float(np.mean(errs)), float(np.mean(cv)),
            float(np.mean(errs) / np.mean(cv))]


def warp(values: np.ndarray, labels: np.ndarray, rng: np.random.Generator
         ) -> tuple[np.ndarray, np.ndarray]:
    """Time-warped by up to +-20% (a smooth speed change) with 0.01 rad noise."""
    n = len(values)
    t = np.linspace(0, 1, n)
    speed = 1 + 0.2 * np.sin(2 * np.pi * 3 * t + rng.uniform(0, 2 * np.pi))
    pos = np.cumsum(speed)
    pos = (pos - pos[0]) / (pos[-1] - pos[0]) * (n - 1)  # new frame -> old frame
    idx = np.arange(n)
    out = np.stack([np.interp(pos, idx, values[:, c]) for c in range(values.shape[1])], 1)
    out += 0.01 * rng.standard_normal(out.shape)
    return out, labels[np.clip(np.round(pos).astype(int), 0, n - 1)]


def classification_rows(trial: str, motion, vocab) -> list[list[object]]:
    rng = np.random.default_rng(0)
    models = ForwardModels().fit(vocab)
    truth = vocab.frame_table()[:, 2]
    rows = []
    for method in ("window", "kalman"):
        own = models.classify(vocab.features, method=method)
        wv, wl = warp(vocab.features, truth, rng)
        warped = models.classify(wv, method=method)
        rows.append([trial, method, float(np.mean(own == truth)), float(np.mean(warped == wl))])
    return rows


def half_row(trial: str, motion) -> list[object]:
    """Derive from the first half, classify the second, score behaviours."""
    half = motion.n_frames // 2
    vocab = VocabularyLearner().fit(motion.frames(0, half)).vocabulary_
    models = ForwardModels().fit(vocab)
    full = VocabularyLearner().fit(motion).vocabulary_.features  # same channels
    second = full[half:]
    prims = models.classify(second)
    behs = models.behaviors_of(prims, motion.fps)
    labels = load_labels(LABELS, trial)
    mask = ~labels.in_transition[half:]
    acc = hungarian_accuracy(behs, labels.frame_labels[half:], mask)
    return [trial, half, motion.n_frames - half, vocab.n_behaviors, float(acc)]


def timing_rows(vocabs) -> list[list[object]]:
    vocab = vocabs["86_01"]
    while vocab.n_primitives < 20:  # 20 primitives: split the largest until there are
        big = max(vocab.primitives, key=lambda p: len(p.segments))
        vocab = vocab.split(big.id)
    models = ForwardModels().fit(vocab)
    flow = models.models_[0].flow
    x = vocab.features[100][None]
    phase = np.array([0.3])
    t0 = time.perf_counter()
    for _ in range(2000):
        flow(x, phase)
    step_ms = (time.perf_counter() - t0) / 2000 * 1000
    frames = np.concatenate([vocabs["86_01"].features, vocabs["86_09"].features])[:5000]
    t_win, _ = median_time(lambda: models.classify(frames, method="window"))
    t_kal, _ = median_time(lambda: models.classify(frames, method="kalman"), runs=1)
    return [[f"flow step, 1 posture, {x.shape[1]} channels", step_ms, 1000 / step_ms, ""],
            [f"classify 5000 frames, {vocab.n_primitives} primitives, window", t_win * 1000,
             "", "target <= 2000 ms"],
            [f"classify 5000 frames, {vocab.n_primitives} primitives, kalman", t_kal * 1000,
             "", "(sequential filter)"]]


def main() -> None:
    motions = {t: load_trial(t) for t in ("86_01", "86_09")}
    vocabs = {t: VocabularyLearner().fit(m).vocabulary_ for t, m in motions.items()}
    syn = [r for t in motions for r in synthesis_rows(t, vocabs[t])]
    print("Synthesis, leave one exemplar out (primitives with >= 3 exemplars)")
    print(table(["trial", "runs", "reached end", "dist < spread", "median dist/spread",
                 "mean dist/spread"], syn))
    pred = [prediction_row(t, vocabs[t]) for t in motions]
    print(f"\n{HORIZON}-frame prediction in held-out segments (mean posture error, rad)")
    print(table(["trial", "frames", "right primitive", "constant velocity", "ratio"], pred))
    cls = [r for t in motions for r in classification_rows(t, motions[t], vocabs[t])]
    print("\nClassification agreement with the derived primitive labels")
    print(table(["trial", "method", "own motion", "time-warped +-20% + noise"], cls))
    half = [half_row(t, motions[t]) for t in motions]
    print("\nDerive on the first half, classify the second: behaviour accuracy (human labels)")
    print(table(["trial", "train frames", "test frames", "behaviours", "accuracy"], half))
    print("\nSpeed (2 cores)")
    print(table(["what", "ms", "per second", "note"], timing_rows(vocabs)))


if __name__ == "__main__":
    main()
