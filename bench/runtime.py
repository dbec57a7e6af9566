"""The exported runtime (core/runtime.py) on the demo vocabulary (CMU 86_01): steps per
second on one core, beside p2v's own FlowField.step measured in the same run, and how far
its trajectories are from ``p2v synthesize``'s.

Run: python bench/runtime.py   (about 20 s)
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import load_trial, table  # noqa: E402
from core import runtime  # noqa: E402
from core.vocab.derive import VocabularyLearner  # noqa: E402
from core.vocab.forward import ForwardModels  # noqa: E402
from core.vocab.skill_library import export_skills  # noqa: E402

warnings.simplefilter("ignore")
STEPS = 2000
RUNS = 5


def rate(step, x0: np.ndarray) -> float:
    """Median steps per second over RUNS runs of STEPS steps."""
    out = []
    for _ in range(RUNS):
        x, phase = x0.copy(), 0.3
        t = time.perf_counter()
        for _ in range(STEPS):
            x, phase = step(x, phase)
        out.append(STEPS / (time.perf_counter() - t))
    return statistics.median(out)


def main() -> None:
    vocab = VocabularyLearner().fit(load_trial("86_01")).vocabulary_
    models = ForwardModels().fit(vocab)
    with tempfile.TemporaryDirectory() as tmp:
        export_skills(models, tmp)
        lib = runtime.SkillLibrary.load(tmp)
    rows = []
    for m in models.models_:
        skill = lib.skill(m.primitive)
        flow, pull = m.flow, models.pull

        def p2v_step(x, phase, flow=flow, pull=pull):
            nxt, dp = flow.step(x[None], np.array([phase]), pull)
            return nxt[0], min(1.0, phase + float(dp[0]))

        r_rt = rate(skill.step, skill.start_posture)
        r_p2v = rate(p2v_step, skill.start_posture)
        diff = float(np.max(np.abs(skill.run() - models.synthesize(m.primitive).values)))
        rows.append([f"P{m.primitive}", skill.n_channels, len(skill.postures),
                     r_rt / 1e3, r_p2v / 1e3, r_rt / r_p2v, f"{diff:.1e}"])
    print(table(["skill", "channels", "samples", "runtime kHz", "FlowField.step kHz",
                 "ratio", "max |runtime - synthesize| rad"], rows))
    print(f"\nmedian of {RUNS} runs of {STEPS} steps; one process, one thread")


if __name__ == "__main__":
    main()
