"""Score p2v's vocabulary and its peers on the suite: per trial, per group, held out.

Used by ``python bench/vocab_scores.py --suite`` and by ``python bench/suite/run.py``
(``--groups``, ``--params JSON``, ``--jobs``) while choosing defaults.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench.suite import GROUPS, SuiteTrial, build_suite  # noqa: E402
from core.errors import CoreError  # noqa: E402
from core.evaluate.score import score_trial  # noqa: E402

__all__ = ["derive_scores", "peer_scores", "summarise"]


def derive_scores(trial: SuiteTrial, params: dict[str, Any] | None = None) -> dict[str, Any]:
    """p2v's scores on one trial (a failed derivation scores as one behaviour)."""
    from core.vocab.derive import VocabularyLearner

    motion = trial.motion()
    t = time.perf_counter()
    info: dict[str, Any] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            vocab = VocabularyLearner(**(params or {})).fit(motion).vocabulary_
            frames = np.asarray(vocab.frame_behaviors)
            lab = vocab.primitive_labels
            sizes = np.bincount(lab[lab >= 0], minlength=1)
            info = {"segments": vocab.n_segments, "primitives": vocab.n_primitives,
                    "behaviours": vocab.n_behaviors, "unassigned": len(vocab.unassigned),
                    "in_frequent": float(np.mean([p >= 0 and sizes[p] >= 3 for p in lab]))}
        except CoreError as e:
            frames = np.zeros(motion.n_frames, dtype=np.int64)
            info = {"error": str(e)[:120], "segments": 0, "primitives": 0, "behaviours": 1,
                    "unassigned": 0, "in_frequent": 0.0}
    info["seconds"] = time.perf_counter() - t
    assert trial.labels is not None
    info.update(score_trial(frames, trial.labels, motion.fps))
    info["true_k"] = len(np.unique(trial.labels.frame_labels))
    return info


def _features(trial: SuiteTrial) -> tuple[np.ndarray, float]:
    motion = trial.motion()
    return motion.values[:, motion.rotation_mask()], motion.fps


def peer_scores(trial: SuiteTrial, peers: dict[str, Callable] | None = None
                ) -> dict[str, dict[str, float]]:
    """Each peer's scores with the true number of behaviours."""
    if peers is None:
        from bench.peers import PEERS as peers  # noqa: N811
    feats, fps = _features(trial)
    assert trial.labels is not None
    k = len(np.unique(trial.labels.frame_labels))
    out = {}
    for name, fn in peers.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lab = fn(feats, k, fps, seed=0)
        out[name] = score_trial(lab, trial.labels, fps)
    return out


def _one(args: tuple[SuiteTrial, dict[str, Any] | None, bool]) -> dict[str, Any]:
    trial, params, peers = args
    row: dict[str, Any] = {"trial": trial.name, "group": trial.group,
                           "p2v": derive_scores(trial, params)}
    if peers:
        row["peers"] = peer_scores(trial)
    return row


def run(trials: Sequence[SuiteTrial], params: dict[str, Any] | None = None, *,
        peers: bool = False, jobs: int = 2) -> list[dict[str, Any]]:
    """Scores of every trial, ``jobs`` processes."""
    args = [(t, params, peers) for t in trials]
    if jobs <= 1:
        return [_one(a) for a in args]
    with ProcessPoolExecutor(jobs) as ex:
        return list(ex.map(_one, args))


def summarise(rows: list[dict[str, Any]], key: str = "accuracy") -> dict[str, float]:
    """Mean of ``key`` per group and over all trials."""
    out = {g: float(np.mean([r["p2v"][key] for r in rows if r["group"] == g]))
           for g in dict.fromkeys(r["group"] for r in rows)}
    out["mean"] = float(np.mean([r["p2v"][key] for r in rows]))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--groups", default=",".join(GROUPS))
    ap.add_argument("--params", default="{}", help="VocabularyLearner parameters as JSON")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--peers", action="store_true")
    ap.add_argument("--verbose", action="store_true")
    a = ap.parse_args(argv)
    trials = build_suite(groups=a.groups.split(","))
    rows = run(trials, json.loads(a.params), peers=a.peers, jobs=a.jobs)
    for r in rows:
        p = r["p2v"]
        line = (f"{r['trial']:20s} k={p['true_k']} seg={p['segments']:3d} "
                f"prim={p['primitives']:3d} beh={p['behaviours']:2d} acc={p['accuracy']:.3f} "
                f"nmi={p['nmi']:.3f} f1={p['boundary_f1']:.2f} {p['seconds']:.1f}s")
        if "peers" in r:
            line += "  " + " ".join(f"{v['accuracy']:.2f}" for v in r["peers"].values())
        if "error" in p:
            line += "  ERR " + p["error"][:60]
        print(line)
    print("accuracy", {k: round(v, 3) for k, v in summarise(rows).items()})
    print("nmi     ", {k: round(v, 3) for k, v in summarise(rows, "nmi").items()})


if __name__ == "__main__":
    main()
