"""Defaults chosen by leave-one-group-out: each group's score is that of the candidate that
did best on the other groups, so no group's figure comes from settings tuned on it."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["leave_one_group_out"]


def leave_one_group_out(scores: dict[str, dict[str, float]]
                        ) -> dict[str, tuple[str, float]]:
    """For every group, the candidate best on the mean of the other groups and its score on
    the held-out group.

    Args:
        scores: {candidate: {group: mean score}}.

    Returns:
        {group: (candidate chosen without it, its score on the group)}.
    """
    groups = list(next(iter(scores.values())))
    out: dict[str, tuple[str, float]] = {}
    for g in groups:
        def rest(c: str, g: str = g) -> float:
            return float(np.mean([v for h, v in scores[c].items() if h != g]))
        best = max(scores, key=rest)
        out[g] = (best, scores[best][g])
    return out


def describe(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items()) or "defaults"
