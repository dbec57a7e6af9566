"""Synthetic motions with known structure, for tests."""

from __future__ import annotations

import numpy as np

from core.motion import Motion


def repeated_behaviours(order=("A", "B", "C"), reps: int = 6, fps: float = 60.0,
                        seed: int = 0, blocks: bool = True) -> tuple[Motion, np.ndarray]:
    """Three distinct movements, each repeated ``reps`` times with a pause between.

    Every repetition lasts 0.8 s and moves the whole time (speed is zero only at its ends, so
    the z-function cuts between repetitions and nowhere else): A draws a circle with
    channels 0 and 1, B a circle with channels 2 and 3, C a figure eight with 0 and 2.

    With ``blocks`` each movement is repeated ``reps`` times before the next (three
    behaviours); otherwise the whole ``order`` is cycled ``reps`` times (one behaviour made
    of three primitives).

    Returns:
        The motion (4 angle channels, radians, no skeleton) and (T,) int behaviour of each
        frame (index into ``order``'s distinct letters).
    """
    rng = np.random.default_rng(seed)
    letters = sorted(set(order))
    t = np.linspace(0.0, 1.0, int(0.8 * fps))
    phase = 2 * np.pi * (t - np.sin(2 * np.pi * t) / (2 * np.pi))  # 0 -> 2 pi, still at ends
    circle = np.stack([np.cos(phase) - 1, np.sin(phase)], axis=1)
    eight = np.stack([np.sin(phase), 0.5 * np.sin(2 * phase)], axis=1)
    shapes = {"A": np.pad(0.8 * circle, ((0, 0), (0, 2))),
              "B": np.pad(0.6 * circle, ((0, 0), (2, 0))),
              "C": np.stack([0.7 * eight[:, 0], 0 * t, 0.7 * eight[:, 1], 0 * t], axis=1)}
    pause = np.zeros((int(0.3 * fps), 4))
    rows, labels = [], []
    sequence = [x for x in order for _ in range(reps)] if blocks else list(order) * reps
    for letter in sequence:
        for _ in range(1):
            amp = 1.0 + 0.02 * rng.standard_normal()
            rows += [amp * shapes[letter], pause]
            labels += [letters.index(letter)] * (len(t) + len(pause))
    rows, labels = rows[:-1], labels[: len(labels) - len(pause)]  # ends still, no rest
    values = np.concatenate(rows) + 0.001 * rng.standard_normal((len(labels), 4))
    return Motion(values, ("a.rx", "a.ry", "b.rx", "c.rz"), fps), np.array(labels)
