"""Run an exported p2v skill library on a robot: numpy and scipy only.

This one file is meant to be copied onto a robot's computer beside a library that
``p2v export VOCAB.json -o SKILLS/`` wrote; it imports nothing else of p2v. A skill is a
primitive's flow field: the samples of its sampled trajectories, each with its phase and
its step to the next posture. Stepping a skill looks up the nearest samples of the posture
and phase (a KD-tree), adds their weighted mean step, and pulls the posture a share of the
way towards their mean posture (at most ``pull_cap`` typical steps), exactly as p2v's
synthesis does, so a skill run here gives the trajectory ``p2v synthesize`` gives (to
rounding: 1e-12 over a skill of the demo vocabulary).

.. math:: x_{t+1} = x_t + \\sum_i w_i v_i
          + \\beta\\,\\mathrm{clip}\\Big(\\sum_i w_i x_i - x_t\\Big), \\quad
          w_i \\propto 1 / (\\lVert (P x_t, c \\tau_t) - (P x_i, c \\tau_i) \\rVert
          + 10^{-9})

Example::

    from runtime import SkillLibrary
    lib = SkillLibrary.load("SKILLS")
    walk = lib.skill("walk")               # by name, or lib.skill(0) by id
    frames = walk.run()                    # (F, d) radians at lib.fps
    ctl = walk.controller(rate=500.0)      # or tick at a control rate
    posture = ctl.tick()                   # (d,) radians, 1/500 s later each call

Library layout (schema ``p2v.skills`` version 1): ``manifest.json`` (channels, units,
rates, every skill's file and constants, behaviours as primitive sequences),
``projection.npz`` (``mean`` (d,), ``components`` (q, d)) and one ``skills/P<id>.npz`` per
primitive (``postures`` (M, d), ``phases`` (M,), ``steps`` (M, d), ``phase_steps`` (M,),
``end_postures`` (R, d), ``start_posture`` (d,)); optionally ``qpos/<robot>/P<id>.csv`` and
``.npz``: the skill's default run retargeted to a MuJoCo model, at a chosen rate. Every
array loads with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

__all__ = ["SkillLibrary", "Skill", "Controller", "RuntimeError_", "SCHEMA", "VERSION"]

SCHEMA = "p2v.skills"
VERSION = 1


class RuntimeError_(Exception):  # noqa: N801 (not the builtin RuntimeError)
    """A skill library cannot be read or a skill cannot be run as asked; the message says
    what was expected. (p2v's own error classes are not imported, so this file stands
    alone; p2v's ``export`` raises core errors.)"""


@dataclass(frozen=True, eq=False)
class Skill:
    """One exported primitive: its flow samples and the constants of its integration."""

    id: int
    name: str
    postures: npt.NDArray[np.float64]
    """(M, d) float64 sample postures, radians."""
    phases: npt.NDArray[np.float64]
    """(M,) float64 phase of each sample in [0, 1]."""
    steps: npt.NDArray[np.float64]
    """(M, d) float64 displacement to the next posture, radians per frame."""
    phase_steps: npt.NDArray[np.float64]
    """(M,) float64 phase advance per frame."""
    end_postures: npt.NDArray[np.float64]
    """(R, d) float64 last postures of the sampled trajectories (the end region), radians."""
    start_posture: npt.NDArray[np.float64]
    """(d,) float64 mean first posture of the recorded instances, radians."""
    mean: npt.NDArray[np.float64]
    """(d,) float64 projection centre, radians."""
    components: npt.NDArray[np.float64]
    """(q, d) float64 projection axes."""
    phase_weight: float
    n_neighbors: int
    length: int
    """Frames of a typical instance at the library's rate."""
    end_radius: float
    """[rad] distance to the nearest end posture that counts as arrived."""
    pull: float
    pull_cap: float
    end_phase: float
    fps: float
    """Rate of one step in [Hz]."""

    def __post_init__(self) -> None:
        keys = np.concatenate([(self.postures - self.mean) @ self.components.T,
                               self.phase_weight * self.phases[:, None]], axis=1)
        object.__setattr__(self, "_tree", cKDTree(keys))
        object.__setattr__(self, "_end_tree", cKDTree(self.end_postures))
        object.__setattr__(self, "_typical",
                           float(np.median(np.linalg.norm(self.steps, axis=1))))
        object.__setattr__(self, "_k", min(self.n_neighbors, len(self.postures)))
        object.__setattr__(self, "_proj_t", np.ascontiguousarray(self.components.T))
        object.__setattr__(self, "_limit", self.pull_cap * self._typical)  # type: ignore[attr-defined]

    @property
    def n_channels(self) -> int:
        return int(self.postures.shape[1])

    def step(self, x: npt.ArrayLike, phase: float) -> tuple[npt.NDArray[np.float64], float]:
        """One step from posture ``x`` (d,) [rad] at ``phase``: the next posture and phase.

        The operations of p2v's ``FlowField.step`` on one posture (its trajectory agrees to
        rounding, 1e-12 over a skill), written for one posture at a time: one KD-tree lookup
        and a few (k, d) products.
        """
        x = np.asarray(x, dtype=np.float64)
        key = np.empty(len(self.components) + 1)
        np.dot(x - self.mean, self._proj_t, out=key[:-1])  # type: ignore[attr-defined]
        key[-1] = self.phase_weight * phase
        dist, idx = self._tree.query(key, k=self._k)  # type: ignore[attr-defined]
        w = 1.0 / (dist + 1e-9)
        w /= w.sum()  # (k,)
        nxt = x + w @ self.steps[idx]
        if self.pull:
            v = self.pull * (w @ self.postures[idx] - x)
            norm = float(np.sqrt(v @ v))
            limit = self._limit  # type: ignore[attr-defined]
            if norm > limit:
                v *= limit / norm
            nxt += v
        return nxt, min(1.0, phase + float(w @ self.phase_steps[idx]))

    def arrived(self, x: npt.ArrayLike, phase: float) -> bool:
        """Whether posture ``x`` at ``phase`` ends the skill (its end region, late enough)."""
        if phase >= 1.0 - 0.5 / self.length:
            return True
        return phase > self.end_phase and \
            float(self._end_tree.query(np.asarray(x, dtype=np.float64))[0]) <= self.end_radius  # type: ignore[attr-defined]

    def run(self, start: npt.ArrayLike | None = None, max_frames: int | None = None
            ) -> npt.NDArray[np.float64]:
        """(F, d) postures [rad] at :attr:`fps` from ``start`` (default the mean start, at
        phase 0) to the end region, at most ``max_frames`` (default three typical lengths).
        From the default start this is ``p2v synthesize --primitive ID``'s trajectory."""
        x = self.start_posture.copy() if start is None else \
            np.asarray(start, dtype=np.float64).copy()
        if x.shape != (self.n_channels,):
            raise RuntimeError_(f"a posture has the library's {self.n_channels} channels; got "
                                f"shape {x.shape}.")
        frames = max_frames or 3 * self.length
        out = [x]
        phase = 0.0
        for _ in range(frames - 1):
            x, phase = self.step(x, phase)
            out.append(x)
            if self.arrived(x, phase):
                break
        return np.array(out)

    def controller(self, rate: float, start: npt.ArrayLike | None = None) -> Controller:
        """A controller ticking at ``rate`` [Hz] (any rate: postures between two steps of
        the skill are interpolated linearly)."""
        if not rate > 0 or not np.isfinite(rate):
            raise RuntimeError_(f"a control rate is a positive number of Hz; got {rate}.")
        x = self.start_posture.copy() if start is None else \
            np.asarray(start, dtype=np.float64).copy()
        return Controller(self, float(rate), x)


class Controller:
    """Steps a skill at a control rate; :meth:`tick` gives the posture one period later.

    The skill's own steps are integrated as time reaches them (one at a time, so the cost
    of a tick is one KD-tree lookup at most), and postures in between are interpolated.
    """

    def __init__(self, skill: Skill, rate: float, start: npt.NDArray[np.float64]) -> None:
        self.skill = skill
        self.rate = rate
        self.ticks = 0
        self.time = 0.0
        """[s] since the start."""
        self._prev = start
        self._next, self._phase = skill.step(start, 0.0)
        self._frame = 0
        self.done = False
        """The skill reached its end region (later ticks hold the last posture)."""

    def tick(self) -> npt.NDArray[np.float64]:
        """(d,) posture [rad] one control period after the previous tick."""
        self.ticks += 1
        self.time = self.ticks / self.rate  # counted, not summed: no drift over hours
        f = self.ticks * self.skill.fps / self.rate
        while not self.done and f >= self._frame + 1:
            self._frame += 1
            if self.skill.arrived(self._next, self._phase) or \
                    self._frame >= 3 * self.skill.length - 1:
                self.done = True
                self._prev = self._next
                break
            self._prev = self._next
            self._next, self._phase = self.skill.step(self._next, self._phase)
        if self.done:
            return self._prev.copy()
        a = f - self._frame
        return (1 - a) * self._prev + a * self._next


def _load_npz(path: Path) -> dict[str, npt.NDArray[np.float64]]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    except (OSError, ValueError) as e:
        raise RuntimeError_(f"cannot read {path} ({e}); export the library again with "
                            "p2v export.") from None


@dataclass(frozen=True, eq=False)
class SkillLibrary:
    """An exported skill library (:func:`SkillLibrary.load`)."""

    channels: tuple[str, ...]
    """The d channels every posture has, radians."""
    fps: float
    """[Hz] rate of the skills' steps."""
    skills: tuple[Skill, ...]
    behaviors: tuple[dict[str, Any], ...]
    """``{"id", "name", "primitives": [ids]}`` per behaviour."""
    manifest: dict[str, Any]

    @classmethod
    def load(cls, folder: str | os.PathLike[str]) -> SkillLibrary:
        root = Path(folder)
        path = root / "manifest.json"
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise RuntimeError_(f"cannot read {path} ({e}); give the folder p2v export "
                                "wrote.") from None
        if doc.get("schema") != SCHEMA or doc.get("version") != VERSION:
            raise RuntimeError_(f"{path} is not a {SCHEMA} version {VERSION} manifest "
                                f"(schema {doc.get('schema')!r}, version "
                                f"{doc.get('version')!r}).")
        proj = _load_npz(root / doc["projection"])
        fps = float(doc["fps"])
        skills = []
        for s in doc["skills"]:
            a = _load_npz(root / s["file"])
            skills.append(Skill(int(s["id"]), str(s["name"]), a["postures"], a["phases"],
                                a["steps"], a["phase_steps"], a["end_postures"],
                                a["start_posture"], proj["mean"], proj["components"],
                                float(s["phase_weight"]), int(s["n_neighbors"]),
                                int(s["length"]), float(s["end_radius"]), float(doc["pull"]),
                                float(doc["pull_cap"]), float(doc["end_phase"]), fps))
        return cls(tuple(doc["channels"]), fps, tuple(skills),
                   tuple(doc.get("behaviors", ())), doc)

    def skill(self, which: int | str) -> Skill:
        """A skill by id (``0`` or ``"P0"``) or by name."""
        for s in self.skills:
            if which in (s.id, s.name, f"P{s.id}"):
                return s
        names = ", ".join(f"P{s.id} {s.name!r}" for s in self.skills)
        raise RuntimeError_(f"no skill {which!r}; the library has {names}.")
