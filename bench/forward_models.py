"""Forward models of the derived vocabularies of CMU 86_01 and 86_09: synthesis,
prediction, classification, and their speed.

Run: python bench/forward_models.py [--rates 60,30] [--learned]   (about a minute; --rates
adds the prediction table on copies resampled to those frame rates, where 10 frames are
longer; --learned adds generic regressors from scikit-learn, about a minute more)

``--horizons 0.1,0.25,0.5,1.0 [--learned] [--suite N]``: only the prediction over those
horizons (seconds, at each trial's own rate) in held-out segments, p2v beside constant
velocity, constant posture and (``--learned``) the two regressors, on 86_01, 86_09 and
(``--suite``) the first N trials of each group of the vocabulary suite (bench/suite); each
error is the mean posture error over the horizon's frames. About 3 minutes a trial with
--learned on a loaded machine (the neural network's fit).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import LABELS, load_trial, median_time, table  # noqa: E402
from core.evaluate.noise import noisy  # noqa: E402
from core.evaluate.score import hungarian_accuracy, load_labels  # noqa: E402
from core.motion import Motion  # noqa: E402
from core.vocab.derive import derive  # noqa: E402
from core.vocab.forward import ForwardModels  # noqa: E402
from core.vocab.matching import limb_channels  # noqa: E402
from core.vocab.usecases import constant_velocity  # noqa: E402

warnings.simplefilter("ignore")
HORIZON = 10


def resample(x: np.ndarray, n: int) -> np.ndarray:
    return Motion(x, tuple(f"c{i}.rx" for i in range(x.shape[1])), 1.0).resample(
        n_frames=n).values


def synthesis_rows(trial: str, vocab) -> list[list[object]]:
    """Leave one exemplar out: synthesise from its start, compare with it."""
    reached, below, ratios, tempo, n = 0, 0, [], [], 0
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
            tempo.append(len(syn.values) / len(vocab.features[a:b]))
            n += 1
    return [[trial, n, reached / n, below / n, float(np.median(ratios)), float(np.mean(ratios)),
             float(np.median(tempo))]]


def switch_row(trial: str, vocab) -> list[object]:
    """Each behaviour synthesised for 600 frames: how smooth are the primitive switches?"""
    models = ForwardModels().fit(vocab)
    real = np.linalg.norm(np.diff(vocab.features, axis=0), axis=1)
    worst, switches = 0.0, 0
    for b in vocab.behaviors:
        syn = models.synthesize_behavior(b.id, frames=600)
        step = np.linalg.norm(np.diff(syn.values, axis=0), axis=1)
        at = np.flatnonzero(syn.primitives[1:] != syn.primitives[:-1])
        switches += len(at)
        if len(at):
            worst = max(worst, float(step[at].max() / np.median(step)))
    return [trial, vocab.n_behaviors, switches, worst,
            float(np.percentile(real, 99) / np.median(real))]


def _held_points(vocab) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Every fourth segment held out; every fifth frame inside them, with its primitive."""
    held = np.arange(vocab.n_segments)[2::4]
    n = vocab.n_frames
    points = [(t, int(vocab.primitive_labels[s])) for s in held
              for t in range(max(int(vocab.bounds[s, 0]), 1),
                             min(int(vocab.bounds[s, 1]), n - HORIZON - 1), 5)]
    return np.setdiff1d(np.arange(vocab.n_segments), held), points


def _constant_velocity_error(f: np.ndarray, points) -> float:
    """Mean posture error over the next HORIZON frames of constant velocity at ``points``."""
    return float(np.mean([np.linalg.norm(constant_velocity(f, t, HORIZON)
                                         - f[t + 1:t + 1 + HORIZON], axis=1).mean()
                          for t, _ in points]))


def _best_window(vocab, segments, t: int, speeds, limbs=None) -> float:
    """Oracle: the displacement of the training window (any frame, any of ``speeds``)
    closest to what follows frame ``t``, chosen knowing it; with ``limbs``, chosen for
    each limb on its own."""
    f, n = vocab.features, vocab.n_frames
    h = np.arange(1, HORIZON + 1)
    truth = f[t + 1:t + 1 + HORIZON] - f[t]
    errs = []
    for s in segments:
        a, b = (int(x) for x in vocab.bounds[s])
        for r in speeds:
            us = np.arange(a, min(b, n - int(np.ceil(r * HORIZON)) - 2))
            if not len(us):
                continue
            pos = us[:, None] + r * h[None]
            i0 = np.floor(pos).astype(int)
            w = (pos - i0)[..., None]
            errs.append((1 - w) * f[i0] + w * f[i0 + 1] - f[us][:, None] - truth[None])
    if not errs:
        return float("nan")
    err = np.concatenate(errs)  # (U, H, d)
    if limbs is None:
        return float(np.linalg.norm(err, axis=2).mean(1).min())
    best = np.empty_like(truth)
    for g in limbs:
        best[:, g] = err[np.argmin(np.sum(err[:, :, g] ** 2, axis=(1, 2)))][:, g]
    return float(np.linalg.norm(best, axis=1).mean())


def prediction_rows(trial: str, vocab) -> list[list[object]]:
    """Predict inside held-out segments, against constant velocity and an oracle.

    The oracle follows the one window of the primitive's training segments (at 0.8 to
    1.25 times their speed) that best matches what comes next, picked knowing it: a
    bound on any predictor that follows the primitive's instances from the current
    posture. The second oracle may pick from every training segment, at its own speed;
    the third picks a window of the primitive for each limb (a bound on predictors that
    follow the instances limb by limb, as p2v's does)."""
    train, points = _held_points(vocab)
    f = vocab.features
    rows = []
    cv_mean = _constant_velocity_error(f, points)
    for name, folds in (("p2v: limb-wise matches + last 3 differences", 4),
                        ("limb-wise matches of the primitive's instances alone", 0)):
        models = ForwardModels(correction_folds=folds).fit(vocab, segments=train)
        errs = []
        for t, p in points:
            pred = models.predict(f[t], HORIZON, previous=f[max(0, t - models.history):t])[p]
            errs.append(np.mean(np.linalg.norm(pred - f[t + 1:t + 1 + HORIZON], axis=1)))
        rows.append([trial, name, len(errs), float(np.mean(errs)), cv_mean,
                     float(np.mean(errs)) / cv_mean])
    limbs = limb_channels(vocab.channels, vocab.skeleton)
    for name, pick, speeds, per_limb in (
            ("oracle, knowing the future: best window of the primitive", True,
             (0.8, 0.9, 1.0, 1.1, 1.25), None),
            ("oracle, knowing the future: best window of any segment", False, (1.0,), None),
            ("oracle, knowing the future: best window of the primitive per limb", True,
             (1.0,), limbs)):
        oracle = [_best_window(vocab, train[vocab.primitive_labels[train] == p] if pick
                               else train, t, speeds, per_limb) for t, p in points]
        rows.append([trial, name, len(oracle), float(np.nanmean(oracle)), cv_mean,
                     float(np.nanmean(oracle)) / cv_mean])
    return rows


def learned_rows(trial: str, vocab) -> list[list[object]]:
    """Generic regressors (scikit-learn) from the current posture and the last 8 frame
    differences (24 principal axes) to the next 10 displacements, trained on every frame
    of the training segments whose future is in them too: what a predictor that ignores
    the primitives makes of the same data."""
    from sklearn.decomposition import PCA
    from sklearn.linear_model import Ridge
    from sklearn.neural_network import MLPRegressor

    train, points = _held_points(vocab)
    f, k = vocab.features, 8
    ok = np.isin(vocab.frame_table()[:, 1], train)
    ts = np.array([t for t in range(k + 1, vocab.n_frames - HORIZON - 1)
                   if ok[t - k - 1:t + HORIZON + 1].all()])
    axes = PCA(24).fit(f[ok]).components_

    def inputs(t):
        diffs = (f[t - k + 1:t + 1] - f[t - k:t]) @ axes.T
        return np.concatenate([f[t] @ axes.T, diffs.ravel()])

    def targets(t):
        return (f[t + 1:t + 1 + HORIZON] - f[t]).ravel()

    x, y = np.array([inputs(t) for t in ts]), np.array([targets(t) for t in ts])
    test = [t for t, _ in points]
    xt, yt = np.array([inputs(t) for t in test]), np.array([targets(t) for t in test])
    mu, sd, scale = x.mean(0), x.std(0) + 1e-9, y.std() + 1e-9
    cv = _constant_velocity_error(f, points)
    rows = []
    for name, model in (("ridge regression", Ridge(1.0)),
                        ("neural network (2 x 256, early stopping)",
                         MLPRegressor(hidden_layer_sizes=(256, 256), alpha=1e-3, max_iter=300,
                                      early_stopping=True, random_state=0))):
        model.fit((x - mu) / sd, y / scale)
        pred = model.predict((xt - mu) / sd) * scale
        err = float(np.linalg.norm((pred - yt).reshape(len(test), HORIZON, -1), axis=2)
                    .mean())
        rows.append([trial, name, len(ts), len(test), err, cv, err / cv])
    return rows


def _horizon_points(vocab, hmax: int, history: int) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Every fourth segment held out (as :func:`_held_points`); in its frames, a point
    every 5/120 s with ``hmax`` recorded frames after it and ``history`` before it, with
    the segment's primitive (unassigned segments have none to predict by)."""
    held = np.arange(vocab.n_segments)[2::4]
    n = vocab.n_frames
    stride = max(1, int(round(5 * vocab.fps / 120)))
    points = [(t, int(vocab.primitive_labels[s])) for s in held
              if vocab.primitive_labels[s] >= 0
              for t in range(max(int(vocab.bounds[s, 0]), history + 1),
                             min(int(vocab.bounds[s, 1]), n - hmax - 1), stride)]
    return np.setdiff1d(np.arange(vocab.n_segments), held), points


KNOTS = 12
"""Steps ahead the neural network predicts over a long horizon (evenly spaced, the last
one at the horizon), joined by straight lines: trained for every frame of a second ahead,
one fit took minutes."""


def _learned_predictions(vocab, train, points, hmax: int) -> dict[str, np.ndarray]:
    """(N, hmax, d) displacements predicted at ``points`` by the generic regressors of
    :func:`learned_rows`, trained on the training segments' frames (at up to 60 fps) whose
    past and next ``hmax`` frames are in them too: ridge regression for every frame ahead,
    the neural network for :data:`KNOTS` of them, linearly interpolated between (one fit
    serves every horizon; a shorter horizon reads the first frames)."""
    from sklearn.decomposition import PCA
    from sklearn.linear_model import Ridge
    from sklearn.neural_network import MLPRegressor

    f, k = vocab.features, 8
    ok = np.isin(vocab.frame_table()[:, 1], train)
    # Every frame at up to 60 fps (at 120 fps, neighbouring frames teach nearly the same;
    # every second one halves the network's fit on a loaded machine).
    every = max(1, int(round(vocab.fps / 60)))
    ts = np.array([t for t in range(k + 1, vocab.n_frames - hmax - 1, every)
                   if ok[t - k - 1:t + hmax + 1].all()])
    if len(ts) < 50:
        return {}
    axes = PCA(min(24, f.shape[1])).fit(f[ok]).components_

    def inputs(t):
        diffs = (f[t - k + 1:t + 1] - f[t - k:t]) @ axes.T
        return np.concatenate([f[t] @ axes.T, diffs.ravel()])

    knots = np.unique(np.round(np.linspace(1, hmax, min(KNOTS, hmax))).astype(int))
    x = np.array([inputs(t) for t in ts])
    y = np.array([f[t + 1:t + 1 + hmax] - f[t] for t in ts])  # (M, hmax, d)
    xt = np.array([inputs(t) for t, _ in points])
    mu, sd = x.mean(0), x.std(0) + 1e-9
    out = {}
    for name, model, at in (
            ("ridge", Ridge(1.0), np.arange(1, hmax + 1)),
            ("mlp", MLPRegressor(hidden_layer_sizes=(256, 256), alpha=1e-3, max_iter=300,
                                 early_stopping=True, random_state=0), knots)):
        target = y[:, at - 1].reshape(len(ts), -1)
        scale = target.std() + 1e-9
        model.fit((x - mu) / sd, target / scale)
        pred = (model.predict((xt - mu) / sd) * scale).reshape(len(points), len(at), -1)
        # Straight lines between the steps predicted, from no displacement at step 0.
        steps = np.r_[0, at]
        full = np.concatenate([np.zeros_like(pred[:, :1]), pred], axis=1)
        h = np.arange(1, hmax + 1)
        out[name] = np.stack([np.stack([np.interp(h, steps, full[n, :, c])
                                        for c in range(full.shape[2])], 1)
                              for n in range(len(points))])
    return out


HORIZON_COLUMNS = ("p2v", "constant velocity", "constant posture", "ridge", "mlp")


def horizon_errors(vocab, horizons_s: list[float], learned: bool,
                   models: ForwardModels | None = None) -> tuple[list[int], int, dict]:
    """Mean posture error (rad, averaged over the horizon's frames and the points) of each
    predictor at each horizon, on held-out segments: the frames per horizon, the points,
    and {predictor: [error per horizon]}."""
    frames = [max(1, int(round(h * vocab.fps))) for h in horizons_s]
    hmax = max(frames)
    models = models or ForwardModels()
    train, points = _horizon_points(vocab, hmax, models.history)
    if not points:
        return frames, 0, {}
    models.fit(vocab, segments=train)
    f = vocab.features
    truth = np.array([f[t + 1:t + 1 + hmax] - f[t] for t, _ in points])  # (N, hmax, d)
    pred = {
        "p2v": np.array([models.predict(f[t], hmax, previous=f[t - models.history:t])[p]
                         - f[t] for t, p in points]),
        "constant velocity": np.array([np.arange(1, hmax + 1)[:, None] * (f[t] - f[t - 1])
                                       for t, _ in points]),
        "constant posture": np.zeros_like(truth)}
    errs = {name: [float(np.linalg.norm(v[:, :h] - truth[:, :h], axis=2).mean())
                   for h in frames] for name, v in pred.items()}
    if learned:
        got = _learned_predictions(vocab, train, points, hmax)
        for name in ("ridge", "mlp"):
            errs[name] = [float(np.linalg.norm(got[name][:, :h] - truth[:, :h], axis=2)
                                .mean()) if name in got else float("nan") for h in frames]
    return frames, len(points), errs


def horizon_rows(name: str, frames: list[int], horizons_s: list[float], n: int,
                 errs: dict) -> list[list[object]]:
    rows = []
    for i, (h, k) in enumerate(zip(horizons_s, frames, strict=True)):
        vals = [errs[c][i] if c in errs else "-" for c in HORIZON_COLUMNS]
        base = [errs[c][i] for c in HORIZON_COLUMNS[1:] if c in errs and np.isfinite(errs[c][i])]
        ours = errs["p2v"][i]
        rows.append([name, f"{h:g}", k, n, *vals, ours / errs["constant velocity"][i],
                     ours / min(base), "yes" if ours < min(base) else "no"])
    return rows


HORIZON_HEADERS = ["data", "horizon s", "frames", "points", *HORIZON_COLUMNS, "p2v / cv",
                   "p2v / best baseline", "p2v best"]


def suite_vocabularies(per_group: int, groups: list[str] | None = None):
    """(group, trial name, vocabulary) of the first ``per_group`` trials of each group of
    the vocabulary suite (:mod:`bench.suite`), derived with the defaults."""
    from bench.suite import GROUPS, build_suite

    out = []
    trials = build_suite(groups=groups or list(GROUPS))
    for g in dict.fromkeys(t.group for t in trials):
        for t in [t for t in trials if t.group == g][:per_group]:
            out.append((g, t.name, derive(t.motion()).vocabulary))
    return out


def horizon_main(horizons_s: list[float], learned: bool, suite: int,
                 trials: tuple[str, ...] = ("86_01", "86_09")) -> None:
    print("Prediction over horizons (seconds at each trial's own rate) in held-out segments "
          "(every fourth segment held out; p2v predicts by the segment's primitive; mean "
          "posture error over the horizon's frames, rad)")
    rows = []
    for t in trials:
        vocab = derive(load_trial(t)).vocabulary
        frames, n, errs = horizon_errors(vocab, horizons_s, learned)
        rows += horizon_rows(t, frames, horizons_s, n, errs)
        print(table(HORIZON_HEADERS, rows[-len(horizons_s):]), flush=True)
    if suite:
        pooled: dict[str, list] = {}
        points = 0
        for _, name, vocab in suite_vocabularies(suite):
            frames, n, errs = horizon_errors(vocab, horizons_s, learned)
            if not n:
                print(f"{name}: no held-out points", flush=True)
                continue
            rows += horizon_rows(name, frames, horizons_s, n, errs)
            print(table(HORIZON_HEADERS, rows[-len(horizons_s):]), flush=True)
            points += n
            for c, v in errs.items():
                pooled.setdefault(c, []).append(v)
        # Each trial counts once, whatever its number of points.
        mean = {c: list(np.nanmean(np.array(v), axis=0)) for c, v in pooled.items()}
        rows += horizon_rows(f"suite, mean of {len(pooled.get('p2v', []))} trials",
                             ["-"] * len(horizons_s), horizons_s, points, mean)
    print()
    print(table(HORIZON_HEADERS, rows))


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


def _agree(pred, truth) -> float:
    ok = np.asarray(truth) >= 0
    return float(np.mean(np.asarray(pred)[ok] == np.asarray(truth)[ok]))


def classification_rows(trial: str, motion, vocab) -> list[list[object]]:
    rng = np.random.default_rng(0)
    models = ForwardModels().fit(vocab)
    truth = vocab.frame_table()[:, 2]
    # A capture-like copy (30 fps, 0.02 rad of noise correlated over a frame) classified
    # with its own vocabulary, as a captured performance would be.
    rough = derive(noisy(motion, 1, sigma=0.02, correlated=1.0)).vocabulary
    rough_models = ForwardModels().fit(rough)
    rows = []
    for method in ("window", "kalman"):
        own = models.classify(vocab.features, method=method)
        wv, wl = warp(vocab.features, truth, rng)
        warped = models.classify(wv, method=method)
        capture = rough_models.classify(rough.features, method=method)
        rough_truth = rough.frame_table()[:, 2]
        # Frames of unassigned segments (-1) have no primitive to agree with.
        rows.append([trial, method, _agree(own, truth), _agree(warped, wl),
                     _agree(capture, rough_truth)])
    return rows


def half_row(trial: str, motion) -> list[object]:
    """Derive from the first half, classify the second, score behaviours."""
    half = motion.n_frames // 2
    vocab = derive(motion.frames(0, half)).vocabulary
    models = ForwardModels().fit(vocab)
    full = derive(motion).vocabulary.features  # same channels
    second = full[half:]
    behs = models.classify_behaviors(second, motion.fps)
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

    def steps() -> None:
        for _ in range(2000):
            flow.step(x, phase, models.pull)  # a synthesis step: the flow and the pull

    t_steps, _ = median_time(steps, runs=5)
    step_ms = t_steps / 2000 * 1000
    frames = np.concatenate([vocabs["86_01"].features, vocabs["86_09"].features])[:5000]
    t_win, _ = median_time(lambda: models.classify(frames, method="window"))
    t_kal, _ = median_time(lambda: models.classify(frames, method="kalman"))
    return [[f"flow step, 1 posture, {x.shape[1]} channels", step_ms, 1000 / step_ms, ""],
            [f"classify 5000 frames, {vocab.n_primitives} primitives, window", t_win * 1000,
             "", "target <= 2000 ms"],
            [f"classify 5000 frames, {vocab.n_primitives} primitives, kalman", t_kal * 1000,
             "", "target <= 2000 ms"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="", help="also predict at these frame rates")
    parser.add_argument("--learned", action="store_true",
                        help="also predict with generic regressors (scikit-learn, ~1 min)")
    parser.add_argument("--horizons", default="",
                        help="seconds, e.g. 0.1,0.25,0.5,1.0: prediction over these horizons "
                        "(only that table, with --learned its regressors too)")
    parser.add_argument("--suite", type=int, default=0, metavar="N",
                        help="with --horizons: also the first N trials of each group of the "
                        "vocabulary suite")
    parser.add_argument("--trials", default="86_01,86_09",
                        help="with --horizons: the CMU trials ('' for none)")
    args = parser.parse_args()
    if args.horizons:
        horizon_main([float(h) for h in args.horizons.split(",") if h], args.learned,
                     args.suite, tuple(t for t in args.trials.split(",") if t))
        return
    motions = {t: load_trial(t) for t in ("86_01", "86_09")}
    vocabs = {t: derive(m).vocabulary for t, m in motions.items()}
    syn = [r for t in motions for r in synthesis_rows(t, vocabs[t])]
    print("Synthesis, leave one exemplar out (primitives with >= 3 exemplars)")
    print(table(["trial", "runs", "reached end", "dist < spread", "median dist/spread",
                 "mean dist/spread", "frames / held-out frames, median"], syn))
    sw = [switch_row(t, vocabs[t]) for t in motions]
    print("\nBehaviours synthesised for 600 frames: steps at primitive switches")
    print(table(["trial", "behaviours", "switches", "largest switch step / median step",
                 "recorded motion: 99th percentile step / median"], sw))
    pred = [r for t in motions for r in prediction_rows(t, vocabs[t])]
    print(f"\n{HORIZON}-frame prediction in held-out segments (every fourth segment; mean "
          "posture error, rad): the right primitive against constant velocity")
    print(table(["trial", "predictor", "frames", "error", "constant velocity", "ratio"], pred))
    if args.learned:
        rows = [r for t in motions for r in learned_rows(t, vocabs[t])]
        print("\nThe same points, predicted by generic regressors that ignore the primitives")
        print(table(["trial", "regressor", "training frames", "frames", "error",
                     "constant velocity", "ratio"], rows))
    rates = [float(r) for r in args.rates.split(",") if r]
    if rates:
        rows = [[f"{fps:g}", *r] for fps in rates for t in motions
                for r in prediction_rows(t, derive(
                    motions[t].resample(fps=fps)).vocabulary)]
        print(f"\nThe same on copies resampled to other rates ({HORIZON} frames at 120 fps "
              f"are {HORIZON / 120 * 1000:.0f} ms)")
        print(table(["fps", "trial", "predictor", "frames", "error", "constant velocity",
                     "ratio"], rows))
    cls = [r for t in motions for r in classification_rows(t, motions[t], vocabs[t])]
    print("\nClassification agreement with the derived primitive labels")
    print(table(["trial", "method", "own motion", "time-warped +-20% + noise",
                 "capture-like copy, own vocabulary"], cls))
    half = [half_row(t, motions[t]) for t in motions]
    print("\nDerive on the first half, classify the second: behaviour accuracy (human labels)")
    print(table(["trial", "train frames", "test frames", "behaviours", "accuracy"], half))
    print("\nSpeed (2 cores)")
    print(table(["what", "ms", "per second", "note"], timing_rows(vocabs)))


if __name__ == "__main__":
    main()
