"""The meta-level flow field (one field per behaviour, core/vocab/meta_flow.py) against
today's switching (ForwardModels.synthesize_behavior): smoothness where one primitive hands
over to the next, and distance to the behaviour's recorded frames.

For each behaviour of two or more primitives of the vocabularies of CMU 86_01 and 86_09 and
of a generated cyclic routine (three movements in turn), the meta field runs three passes
through the sequence; switching runs as many frames. "switch ratio" is the largest step
(norm over every channel, radians) within a frame of a change of primitive over the
motion's median step (0 when there was no hand-over); "distance" is the mean distance of
a synthesised frame to the nearest recorded frame of the behaviour [rad].

Run: python bench/meta_flow.py   (about a minute)
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench._common import load_trial, table  # noqa: E402
from core.vocab.derive import VocabularyLearner  # noqa: E402
from core.vocab.forward import ForwardModels  # noqa: E402
from core.vocab.meta_flow import BehaviorFlow  # noqa: E402
from tests.utils.synthetic import repeated_behaviours  # noqa: E402

warnings.simplefilter("ignore")


def measures(values: np.ndarray, labels: np.ndarray, recorded: cKDTree
             ) -> tuple[int, float, float]:
    """Hand-overs, switch ratio and mean distance to the recorded frames [rad]."""
    steps = np.linalg.norm(np.diff(values, axis=0), axis=1)  # (F - 1,)
    changes = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    worst = max((float(steps[max(k - 2, 0):k + 1].max()) for k in changes), default=0.0)
    return (len(changes), worst / float(np.median(steps)),
            float(np.mean(recorded.query(values)[0])))


def vocabularies():
    yield "86_01", VocabularyLearner().fit(load_trial("86_01")).vocabulary_
    yield "86_09", VocabularyLearner().fit(load_trial("86_09")).vocabulary_
    motion, _ = repeated_behaviours(blocks=False)
    yield "cyclic", VocabularyLearner(method="zfunction").fit(motion).vocabulary_


def main() -> None:
    rows, sums = [], {"meta field": [], "switching": []}
    for trial, vocab in vocabularies():
        models = ForwardModels().fit(vocab)
        for b in vocab.behaviors:
            if len(b.primitives) < 2:
                continue
            recorded = cKDTree(vocab.features[vocab.frame_behaviors == b.id])
            meta = BehaviorFlow.fit(models, b.id).run(passes=3)
            switch = models.synthesize_behavior(b.id, frames=len(meta.values))
            for name, syn in (("meta field", meta), ("switching", switch)):
                n, ratio, dist = measures(syn.values, syn.primitives, recorded)
                sums[name].append((ratio, dist))
                rows.append([trial, f"B{b.id}", " ".join(f"P{p}" for p in b.primitives), name,
                             len(syn.values), n, ratio, dist])
    print(table(["trial", "behaviour", "primitives", "method", "frames", "hand-overs",
                 "switch ratio", "distance rad"], rows))
    for name, vals in sums.items():
        r = np.array(vals)
        print(f"{name}: mean switch ratio {r[:, 0].mean():.2f} (max {r[:, 0].max():.2f}), "
              f"mean distance {r[:, 1].mean():.3f} rad over {len(r)} behaviours")


if __name__ == "__main__":
    main()
