"""Export a vocabulary's forward models as a self-contained skill library for a robot.

The library is what :mod:`core.runtime` (numpy and scipy only) loads: a JSON manifest
(names, channels, units, rates, the integration's constants) and plain ``.npz`` arrays (no
pickles) of each primitive's flow samples. The layout is documented in :mod:`core.runtime`.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from core._validation import check_is_fitted
from core.errors import DataError
from core.io._text import atomic_write_bytes, atomic_write_text
from core.vocab.flow import PULL_CAP
from core.vocab.forward import ForwardModels
from core.vocab.program import END_PHASE

__all__ = ["export_skills", "RUNTIME_SCHEMA", "RUNTIME_VERSION"]

RUNTIME_SCHEMA = "p2v.skills"
RUNTIME_VERSION = 1


def _npz(arrays: dict[str, npt.NDArray[Any]]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **{k: np.ascontiguousarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]
    return buf.getvalue()


def export_skills(models: ForwardModels, folder: str | os.PathLike[str], *,
                  copy_runtime: bool = True, robots: Sequence[tuple[str, Any, Any]] = (),
                  rate: float = 50.0) -> Path:
    """Write the skill library of fitted ``models`` into ``folder``; its manifest's path.

    Args:
        models: fitted forward models.
        folder: where to write (created).
        copy_runtime: also write ``runtime.py`` (:mod:`core.runtime`), so the folder is all
            a robot needs.
        robots: ``(name, MjModel, JointMap)`` per robot model (:mod:`core.sim.joint_map`):
            each skill's default run is written as ``qpos/<name>/P<id>.csv`` and ``.npz``.
        rate: [Hz] rate of the qpos files.

    Every file is written under a temporary name and renamed into place; the manifest last.
    """
    check_is_fitted(models, "models_")
    vocab = models.vocabulary_
    root = Path(folder)
    if root.exists() and not root.is_dir():
        raise DataError(f"{root} is a file; give a folder for the skill library.")
    (root / "skills").mkdir(parents=True, exist_ok=True)
    proj = models.projection_
    atomic_write_bytes(root / "projection.npz", _npz({"mean": proj.mean,
                                                      "components": proj.components}))
    skills = []
    for m in models.models_:
        f = m.flow
        name = f"skills/P{m.primitive}.npz"
        atomic_write_bytes(root / name, _npz({
            "postures": f.postures, "phases": f.phases, "steps": f.steps,
            "phase_steps": f.phase_steps, "end_postures": m.end_postures,
            "start_posture": m.start_posture}))
        skills.append({"id": m.primitive, "name": vocab.primitive_names[m.primitive],
                       "kind": "primitive", "file": name, "length": int(m.length),
                       "samples": int(len(f.postures)),
                       "trajectories": int(len(f.lengths)),
                       "end_radius": float(m.end_radius), "phase_weight": float(f.phase_weight),
                       "n_neighbors": int(f.n_neighbors)})
    doc: dict[str, Any] = {"schema": RUNTIME_SCHEMA, "version": RUNTIME_VERSION,
           "channels": list(vocab.channels),
           "units": {"angles": "rad", "steps": "rad per frame", "rate": "Hz"},
           "fps": float(vocab.fps), "pull": float(models.pull), "pull_cap": float(PULL_CAP),
           "end_phase": float(END_PHASE), "projection": "projection.npz",
           "source": dict(vocab.source), "skills": skills,
           "behaviors": [{"id": b.id, "name": b.name, "primitives": list(b.primitives)}
                         for b in vocab.behaviors],
           "qpos": []}
    for robot, model, jmap in robots:
        doc["qpos"].append(_write_qpos(models, root, robot, model, jmap, float(rate)))
    if copy_runtime:
        src = Path(__file__).resolve().parents[1] / "runtime.py"
        atomic_write_bytes(root / "runtime.py", src.read_bytes())
    path = root / "manifest.json"
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")
    return path


def _write_qpos(models: ForwardModels, root: Path, robot: str, model: Any, jmap: Any,
                rate: float) -> dict[str, Any]:
    """Each primitive's default run (``p2v synthesize --primitive ID``) as the robot's
    qpos at ``rate``; the manifest's entry for the robot."""
    from core.sim.joint_map import qpos_names, to_qpos

    vocab = models.vocabulary_
    folder = root / "qpos" / robot
    folder.mkdir(parents=True, exist_ok=True)
    names = qpos_names(model)
    files = []
    clipped = 0
    for m in models.models_:
        values = models.synthesize(m.primitive).values  # (F, d) rad at vocab.fps
        t, q, n = to_qpos(model, values, vocab.channels, jmap, vocab.fps, rate)
        clipped += n
        stem = f"P{m.primitive}"
        rows = [",".join(["time", *names])]
        rows += [",".join(f"{x:.9g}" for x in (ti, *qi)) for ti, qi in zip(t, q, strict=True)]
        atomic_write_text(folder / f"{stem}.csv", "\n".join(rows) + "\n")
        atomic_write_bytes(folder / f"{stem}.npz", _npz({"time": t, "qpos": q,
                                                          "names": np.array(names)}))
        files.append({"skill": m.primitive, "csv": f"qpos/{robot}/{stem}.csv",
                      "npz": f"qpos/{robot}/{stem}.npz", "frames": int(len(t))})
    return {"robot": robot, "rate": rate, "nq": int(model.nq), "names": list(names),
            "map": jmap.as_dict(), "clipped": clipped, "files": files,
            "root": "the model's default position and orientation (no heading or root "
                    "translation in a vocabulary)"}
