"""Skill programs over the demo vocabulary (CMU 86_01): do they run to the end, and how
large is the step where one primitive hands over to the next?

Programs of 1 to 6 steps over the vocabulary's primitives, written with their names, are
sampled (``--programs``, 200 by default, seed 0) and performed by :func:`core.vocab.program.
perform`. Beside it, the baseline measured in the same run: the steps chained with
``ForwardModels.synthesize(p, start=<previous end>)`` (what a behaviour's switching does
today: the next field from the previous end, its phase from the nearest samples).

A *switch step* is a per-frame change of posture (the norm over every channel, radians)
from the previous primitive's last frame to the next primitive's first frame of its own
(through the transition, when there is one). The ratio is the largest switch step of a
program over the median step of that whole program; "max w/o 1st" leaves out the next
primitive's first step of its own (a primitive that starts fast, as 86_01's C does, would
move at its own pace from its first frame; :func:`perform` eases it in from the speed the
transition arrived with, so that step is at most one acceleration above the one before).

Run: python bench/programs.py [--programs 200]   (about a minute)
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import load_trial, table  # noqa: E402
from core.vocab.derive import VocabularyLearner  # noqa: E402
from core.vocab.forward import ForwardModels  # noqa: E402
from core.vocab.program import UnreachableStep, perform  # noqa: E402

warnings.simplefilter("ignore")


def switch_ratios(values: np.ndarray, handovers: list[tuple[int, int]]
                  ) -> tuple[float, float]:
    """The largest switch step over the program's median step: with the next primitive's
    first step, and without it (the transition and the step into it alone).

    Args:
        values: (F, d) the program's postures, radians.
        handovers: per hand-over ``(a, b)``: the previous primitive's last frame and the
            next one's first frame of its own (a transition between them when ``b > a + 1``).
    """
    steps = np.linalg.norm(np.diff(values, axis=0), axis=1)  # (F - 1,) rad per frame
    if not handovers:
        return 0.0, 0.0
    med = float(np.median(steps))
    worst = max(float(steps[a:b].max()) for a, b in handovers)
    inner = max(float(steps[a:max(b - 1, a + 1)].max()) for a, b in handovers)
    return worst / med, inner / med


def program_run(text: str, models: ForwardModels) -> tuple[bool, float, float]:
    perf = perform(text, models)
    firsts = set(int(k) for k in perf.switches)
    runs = []  # (start, stop) of each primitive's own frames, in order
    i = 0
    n = len(perf.values)
    while i < n:
        while i < n and perf.transition[i]:
            i += 1
        j = i + 1
        while j < n and not perf.transition[j] and j not in firsts:
            j += 1
        runs.append((i, j))
        i = j
    handovers = [(a1 - 1, b0) for (_, a1), (b0, _) in zip(runs, runs[1:], strict=False)]
    return (perf.reached_end, *switch_ratios(perf.values, handovers))


def chained_run(seq: list[int], models: ForwardModels) -> tuple[bool, float, float]:
    parts, runs, done, n = [], [], True, 0
    x = None
    for p in seq:
        syn = models.synthesize(p, x)
        vals = syn.values if x is None else syn.values[1:]
        parts.append(vals)
        runs.append((n, n + len(vals)))
        n += len(vals)
        x = syn.values[-1]
        done = done and syn.reached_end
    handovers = [(a1 - 1, b0) for (_, a1), (b0, _) in zip(runs, runs[1:], strict=False)]
    return (done, *switch_ratios(np.concatenate(parts), handovers))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--programs", type=int, default=200)
    args = ap.parse_args()
    t = time.perf_counter()
    vocab = VocabularyLearner().fit(load_trial("86_01")).vocabulary_
    models = ForwardModels().fit(vocab)
    print(f"86_01: {vocab.n_primitives} primitives ({', '.join(vocab.primitive_names)}), "
          f"derived and fitted in {time.perf_counter() - t:.1f} s")
    rng = np.random.default_rng(0)
    total = sum(vocab.n_primitives**n for n in range(1, 7))
    programs = [list(rng.integers(0, vocab.n_primitives, rng.integers(1, 7)))
                for _ in range(min(args.programs, total))]
    stats: dict[str, dict[int, list[tuple[bool, float, float, float]]]] = {
        "program": {}, "chained": {}}
    unreachable = []
    for seq in programs:
        text = "; ".join(vocab.primitive_names[p] for p in seq)
        for name, by_len in stats.items():
            t = time.perf_counter()
            try:
                done, ratio, local = program_run(text, models) if name == "program" else \
                    chained_run(seq, models)
            except UnreachableStep as e:
                unreachable.append(str(e))
                done, ratio, local = False, float("nan"), float("nan")
            by_len.setdefault(len(seq), []).append((done, ratio, local,
                                                    time.perf_counter() - t))
    rows = []
    for name, by_len in stats.items():
        for n in sorted(by_len) + [0]:
            runs = [r for k in sorted(by_len) for r in by_len[k]] if n == 0 else by_len[n]
            # Ratios of the programs that switch (one step of one primitive does not).
            ratios = np.array([r[1] for r in runs if np.isfinite(r[1]) and r[1] > 0])
            local = np.array([r[2] for r in runs if np.isfinite(r[2]) and r[2] > 0])
            has = len(ratios) > 0
            rows.append([name, "all" if n == 0 else n, len(runs),
                         np.mean([r[0] for r in runs]),
                         float(np.max(ratios)) if has else "-",
                         float(np.median(ratios)) if has else "-",
                         float(np.percentile(ratios, 90)) if has else "-",
                         float(np.max(local)) if has else "-",
                         float(np.mean([r[3] for r in runs]))])
    print(table(["method", "steps", "programs", "completed", "max ratio", "median ratio",
                 "p90 ratio", "max w/o 1st", "s / program"], rows))
    prog = [r for k in stats["program"] for r in stats["program"][k]]
    base = [r for k in stats["chained"] for r in stats["chained"][k]]
    pr = np.array([r[1] for r in prog if np.isfinite(r[1]) and r[1] > 0])
    br = np.array([r[1] for r in base if np.isfinite(r[1]) and r[1] > 0])
    inner = np.array([r[2] for r in prog if np.isfinite(r[2]) and r[2] > 0])
    print(f"\nprograms completed: {np.mean([r[0] for r in prog]):.3f}; largest switch step "
          f"{pr.max():.2f} median steps (target <= 3; {np.mean(pr <= 3):.3f} of the "
          f"{len(pr)} programs that switch are within it, {np.mean(inner <= 3):.3f} without "
          f"the next primitive's first step); chained synthesis {br.max():.2f} "
          f"({np.mean(br <= 3):.3f} within 3); median ratio program/chained "
          f"{np.median(pr) / np.median(br):.2f}")
    if unreachable:
        print(f"{len(unreachable)} unreachable, e.g. {unreachable[0]}")


if __name__ == "__main__":
    main()
