"""New performances cut from the human-labelled behaviour instances of CMU 86_01 and 86_09.

Each labelled stretch (walk, jump, punch, leg_kick, look_around, clap, stand_and_clap) is an
instance; a recombined trial strings pieces of instances together in a new order and count,
the joins blended so that neither the posture nor the root jumps. The labels are the
instances' own, so the known answer is the humans' one, on sequences nobody labelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from core.motion import Motion

__all__ = ["Instance", "Composite", "instances", "recombine"]


@dataclass(frozen=True, eq=False)
class Instance:
    """One labelled stretch of a trial."""

    label: str
    trial: str
    start: int
    """First frame in the trial."""
    stop: int
    """One past the last frame."""


@dataclass(frozen=True, eq=False)
class Composite:
    """A recombined performance with its per-frame truth."""

    motion: Motion
    """The CMU skeleton's channels, 120 fps (the source rate)."""
    frame_labels: npt.NDArray[np.int64]
    """(T,) int64 index into ``names`` per frame."""
    names: tuple[str, ...]
    """Labels in order of first appearance."""
    boundaries: npt.NDArray[np.int64]
    """(B,) int64 first frame of every piece but the first."""
    transitions: npt.NDArray[np.int64]
    """(B, 2) int64 inclusive [first, last] frames of each join's blend."""


def instances(labels_json: dict, trials: dict[str, Motion]) -> list[Instance]:
    """Every labelled stretch of the given trials (the labels file's ``trials`` entries)."""
    out = []
    for name in trials:
        start = 0
        for seg in labels_json["trials"][name]["segments"]:
            stop = int(seg["end"])
            out.append(Instance(seg["label"], name, start, stop))
            start = stop
    return out


def _smooth_ramp(n: int) -> npt.NDArray[np.float64]:
    """(n,) from 1 to 0 with zero slope at both ends."""
    x = np.linspace(0.0, 1.0, max(n, 1))
    return 1.0 - (3 * x**2 - 2 * x**3)


def recombine(rng: np.random.Generator, pool: list[Instance], trials: dict[str, Motion], *,
              n_pieces: tuple[int, int] = (4, 7), piece_s: tuple[float, float] = (3.0, 9.0),
              blend_s: tuple[float, float] = (0.3, 0.7)) -> Composite:
    """A new performance of ``n_pieces`` pieces, no label twice in a row.

    A piece is a random window of ``piece_s`` seconds of an instance (the whole instance
    when it is shorter). At a join the next piece is offset so that it starts at the posture
    the last one ended in, the offset fading out over ``blend_s`` seconds; root translation
    along the floor is carried on, so the performer does not jump.
    """
    any_motion = next(iter(trials.values()))
    fps = any_motion.fps
    channels = any_motion.channels
    root = channels[0].split(".")[0]
    rot = any_motion.rotation_mask()
    horizontal = np.array([c in (f"{root}.tx", f"{root}.tz") for c in channels])
    labels_avail = sorted({i.label for i in pool})
    count = int(rng.integers(n_pieces[0], n_pieces[1] + 1))
    chosen: list[str] = []
    for _ in range(count):
        options = [x for x in labels_avail if not chosen or x != chosen[-1]]
        chosen.append(str(rng.choice(options)))
    pieces, names = [], []
    for label in chosen:
        inst = [i for i in pool if i.label == label]
        src = inst[int(rng.integers(len(inst)))]
        n = src.stop - src.start
        want = int(rng.uniform(*piece_s) * fps)
        a = src.start + (int(rng.integers(0, n - want + 1)) if n > want else 0)
        b = min(src.stop, a + want)
        pieces.append(np.array(trials[src.trial].values[a:b]))
        names.append(label)
    out = [pieces[0]]
    bounds, windows = [], []
    t = len(pieces[0])
    for p in pieces[1:]:
        prev = out[-1][-1]
        delta = prev - p[0]
        delta[rot] = np.angle(np.exp(1j * delta[rot]))  # the short way round
        blend = int(rng.uniform(*blend_s) * fps)
        ramp = np.zeros(len(p))
        ramp[:blend] = _smooth_ramp(blend)[: len(p)]
        shifted = p + np.outer(ramp, np.where(horizontal, 0.0, delta))
        shifted[:, horizontal] += delta[horizontal]  # keep walking from where it stopped
        out.append(shifted)
        bounds.append(t)
        windows.append((max(0, t - int(0.1 * fps)), t + blend))
        t += len(p)
    values = np.concatenate(out, axis=0)
    order = tuple(dict.fromkeys(names))
    frame_labels = np.repeat(np.array([order.index(x) for x in names], dtype=np.int64),
                             [len(p) for p in pieces])
    return Composite(Motion(values, channels, fps, any_motion.skeleton), frame_labels, order,
                     np.array(bounds, dtype=np.int64),
                     np.array(windows, dtype=np.int64).reshape(-1, 2))
