"""The vocabulary development suite: generated performances with per-frame truth, not CMU 86.

Deterministic from a seed. Every trial is written as the file a user would bring (AMC with
its ASF, BVH of another rig, CSV with or without a known naming, at 30, 60 or 120 fps, in
degrees or radians, some with only a dozen channels) and read back through
:func:`core.io.load_motion`, so the suite measures the paths users take. Groups:

- ``routines-amc``: procedural exercise routines (:mod:`bench.suite.exercises`), AMC, 120 fps;
- ``routines-csv``: the same kind as CSV with CMU channel names and no skeleton, degrees, at
  30/60/120 fps, two of them with a dozen channels;
- ``routines-bvh``: routines as BVH with Mixamo joint names, centimetres, 60 fps;
- ``recombined-amc``: the human-labelled instances of 86_01 and 86_09 in new orders and
  counts (:mod:`bench.suite.recombine`), AMC, 120 fps;
- ``recombined-csv``: the same kind as CSV in radians at 30 fps with joint names no rig
  knows;
- ``short-csv``: short routines (20-40 s, 4-6 exercises of 3-8 s, many repetitions) as CSV
  with CMU names and no skeleton, 120 fps, degrees;
- ``bodies-bvh``: routines performed by bodies scaled 0.8-1.2, BVH with Mixamo names,
  30 fps, metres;
- ``long-bvh``: about four minutes of recombined CMU performance (40-50 pieces), BVH,
  30 fps.

Files are cached under ``bench/.cache/suite`` (not tracked); delete it to regenerate.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from core.evaluate.score import TrialLabels
from core.io import load_motion, read_asf, save_motion, write_amc
from core.motion import Motion
from core.skeleton import Skeleton

__all__ = ["SuiteTrial", "GROUPS", "build_suite", "load_trial", "labels_at"]

ROOT = Path(__file__).resolve().parents[2]
ASF = ROOT / "sessions" / "demo" / "86.asf"
SOURCES = {"86_01": ROOT / "sessions" / "demo" / "86_01.amc",
           "86_09": ROOT / "tests" / "data" / "cmu86" / "86_09.amc"}
LABELS = ROOT / "tests" / "data" / "cmu86" / "labels.json"
CACHE = ROOT / "bench" / ".cache" / "suite"
VERSION = 2
"""Bump when a generator changes, so cached files are written anew."""

GROUPS = ("routines-amc", "routines-csv", "routines-bvh", "recombined-amc", "recombined-csv",
          "short-csv", "bodies-bvh", "long-bvh")
TRIALS_PER_GROUP = {"routines-amc": 6, "routines-csv": 8, "routines-bvh": 6,
                    "recombined-amc": 6, "recombined-csv": 6, "short-csv": 6,
                    "bodies-bvh": 6, "long-bvh": 3}

BVH_FORMATS = {"routines-bvh": (60.0, True, "cm"), "bodies-bvh": (30.0, True, "m"),
               "long-bvh": (30.0, False, "cm")}
"""Group -> (frame rate [Hz], Mixamo joint names, length unit) of the BVH groups."""

DOZEN = ("lowerback.rx", "lfemur.rx", "lfemur.rz", "rfemur.rx", "rfemur.rz", "ltibia.rx",
         "rtibia.rx", "lhumerus.rx", "lhumerus.rz", "rhumerus.rx", "rhumerus.rz",
         "lradius.rx", "rradius.rx")
"""The channels of a sparse export: a dozen angles of the big joints."""

MIXAMO = {"root": "Hips", "lhipjoint": "LeftHipJoint", "lfemur": "LeftUpLeg",
          "ltibia": "LeftLeg", "lfoot": "LeftFoot", "ltoes": "LeftToeBase",
          "rhipjoint": "RightHipJoint", "rfemur": "RightUpLeg", "rtibia": "RightLeg",
          "rfoot": "RightFoot", "rtoes": "RightToeBase", "lowerback": "Spine",
          "upperback": "Spine1", "thorax": "Spine2", "lowerneck": "Neck", "upperneck": "Neck1",
          "head": "Head", "lclavicle": "LeftShoulder", "lhumerus": "LeftArm",
          "lradius": "LeftForeArm", "lwrist": "LeftHand", "lhand": "LeftHandIndex1",
          "lfingers": "LeftHandIndex2", "lthumb": "LeftHandThumb1",
          "rclavicle": "RightShoulder", "rhumerus": "RightArm", "rradius": "RightForeArm",
          "rwrist": "RightHand", "rhand": "RightHandIndex1", "rfingers": "RightHandIndex2",
          "rthumb": "RightHandThumb1"}
"""CMU bone -> Mixamo joint, for the BVH of another rig."""


@dataclass(frozen=True, eq=False)
class SuiteTrial:
    """One trial of the suite: a file to load and its truth."""

    name: str
    group: str
    path: Path
    """The motion file a user would hand to p2v."""
    load: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of :func:`core.io.load_motion` a user would give (asf, fps, radians)."""
    labels: TrialLabels | None = None
    """Per-frame truth at the file's frame rate."""
    description: str = ""
    source: Motion | None = None
    """The motion itself, for trials not read from a file (CMU 86)."""

    def motion(self) -> Motion:
        return load_motion(self.path, **self.load) if self.source is None else self.source


def labels_at(name: str, frame_labels: npt.ArrayLike, names: Sequence[str],
              windows: npt.ArrayLike, fps_from: float, fps_to: float, n_to: int
              ) -> TrialLabels:
    """Truth at another frame rate (nearest source frame of every target frame)."""
    src = np.asarray(frame_labels, dtype=np.int64)
    idx = np.minimum(np.round(np.arange(n_to) * fps_from / fps_to).astype(np.int64),
                     len(src) - 1)
    lab = src[idx]
    win = np.round(np.asarray(windows, dtype=np.float64).reshape(-1, 2) * fps_to / fps_from
                   ).astype(np.int64)
    win = np.clip(win, 0, n_to - 1)
    bounds = np.flatnonzero(lab[1:] != lab[:-1]) + 1
    in_tr = np.zeros(n_to, dtype=bool)
    for a, b in win:
        in_tr[a:b + 1] = True
    # Each boundary's window: the blend window holding it (or a point window).
    wins = []
    for b in bounds:
        hold = [w for w in win if w[0] <= b <= w[1] + 1]
        wins.append(hold[0] if hold else (b, b))
    return TrialLabels(name, n_to, tuple(names), lab, bounds.astype(np.int64),
                       np.array(wins, dtype=np.int64).reshape(-1, 2), in_tr)


def _renamed(motion: Motion, names: dict[str, str]) -> Motion:
    sk = motion.skeleton
    assert sk is not None  # internal: suite sources all have skeletons
    new = tuple(names.get(n, n) for n in sk.names)
    skel = Skeleton(new, sk.parents, sk.offsets, sk.channels, sk.rotation_orders, sk.axes)
    chans = tuple(names.get(c.split(".")[0], c.split(".")[0]) + "." + c.split(".")[1]
                  for c in motion.channels)
    return Motion(motion.values, chans, motion.fps, skel)


def _unknown_names(motion: Motion) -> Motion:
    """Channels renamed to joint names no rig knows, skeleton dropped (a CSV of another
    tool)."""
    joints = list(dict.fromkeys(c.split(".")[0] for c in motion.channels))
    code = {j: f"j{k:02d}" for k, j in enumerate(joints)}
    code[joints[0]] = "base"
    chans = tuple(code[c.split(".")[0]] + "." + c.split(".")[1] for c in motion.channels)
    return Motion(motion.values, chans, motion.fps)


def _write(group: str, k: int, motion: Motion, out: Path
           ) -> tuple[Path, dict[str, Any], Motion]:
    """Write trial ``k`` of ``group`` in the group's format; return path, load kwargs and
    the motion as written (rate and channels)."""
    stem = out / f"{group}-{k:02d}"
    if group in ("routines-amc", "recombined-amc"):
        path = stem.with_suffix(".amc")
        write_amc(motion, path, read_asf(ASF))
        return path, {"asf": str(out / "86.asf")}, motion
    if group == "routines-csv":
        fps = (120.0, 60.0, 30.0)[k % 3]
        m = motion.resample(fps=fps) if fps != motion.fps else motion
        m = Motion(m.values, m.channels, m.fps)  # a CSV carries no skeleton
        if k in (3, 7):
            m = m.select([c for c in m.channels if c in DOZEN])
        path = stem.with_suffix(".csv")
        save_motion(m, path)
        return path, {"fps": fps}, m
    if group in BVH_FORMATS:
        fps, mixamo, units = BVH_FORMATS[group]
        m = motion.resample(fps=fps)
        m = _renamed(m, MIXAMO) if mixamo else m
        path = stem.with_suffix(".bvh")
        save_motion(m, path, units=units)
        return path, {}, m
    if group == "short-csv":
        path = stem.with_suffix(".csv")
        m = Motion(motion.values, motion.channels, motion.fps)
        save_motion(m, path)
        return path, {"fps": motion.fps}, m
    if group == "recombined-csv":
        m = _unknown_names(motion.resample(fps=30.0))
        path = stem.with_suffix(".csv")
        save_motion(m, path, radians=True)
        return path, {"fps": 30.0, "radians": True}, m
    raise ValueError(group)


def _generate(group: str, k: int, seed: int, sources: dict[str, Motion] | None
              ) -> tuple[Motion, npt.NDArray[np.int64], tuple[str, ...], npt.NDArray[np.int64]]:
    rng_seed = seed * 1000 + GROUPS.index(group) * 100 + k
    if group.startswith("routines") or group in ("short-csv", "bodies-bvh"):
        from bench.suite.exercises import make_routine

        if group == "short-csv":
            r = make_routine(rng_seed, n_exercises=4 + k % 3, bout_s=(3.0, 8.0))
        else:
            r = make_routine(rng_seed)
        motion = r.motion
        if group == "bodies-bvh":
            motion = _scaled(motion, 0.8 + 0.4 * k / (TRIALS_PER_GROUP[group] - 1))
        return motion, r.frame_labels, r.names, r.transitions
    from bench.suite.recombine import instances, recombine

    assert sources is not None
    pool = instances(json.loads(LABELS.read_text()), sources)
    kw = {"n_pieces": (40, 50), "piece_s": (4.0, 12.0)} if group == "long-bvh" else {}
    c = recombine(np.random.default_rng(rng_seed), pool, sources, **kw)
    return c.motion, c.frame_labels, c.names, c.transitions


def _scaled(motion: Motion, factor: float) -> Motion:
    """The performance of a body ``factor`` times the size: bones and root travel scaled."""
    assert motion.skeleton is not None  # internal: routines have skeletons
    vals = np.array(motion.values)
    trans = [i for i, c in enumerate(motion.channels) if c.rsplit(".", 1)[1].startswith("t")]
    vals[:, trans] *= factor
    return Motion(vals, motion.channels, motion.fps, motion.skeleton.scaled(factor))


def build_suite(*, seed: int = 0, groups: Sequence[str] | None = None,
                cache: Path = CACHE) -> list[SuiteTrial]:
    """Every trial of the suite, generating and writing the files that are not cached."""
    groups = list(GROUPS if groups is None else groups)
    out = cache / f"v{VERSION}-seed{seed}"
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "86.asf").exists():
        shutil.copy(ASF, out / "86.asf")
    sources: dict[str, Motion] | None = None
    trials = []
    for group in groups:
        for k in range(TRIALS_PER_GROUP[group]):
            meta = out / f"{group}-{k:02d}.json"
            if not meta.exists():
                if sources is None and (group.startswith("recombined") or group == "long-bvh"):
                    sources = {n: load_motion(p, asf=ASF) for n, p in SOURCES.items()}
                motion, lab, names, windows = _generate(group, k, seed, sources)
                path, load, written = _write(group, k, motion, out)
                truth = labels_at(f"{group}-{k:02d}", lab, names, windows, motion.fps,
                                  written.fps, written.n_frames)
                meta.write_text(json.dumps({
                    "path": path.name, "load": load, "names": list(truth.labels),
                    "frame_labels": truth.frame_labels.tolist(),
                    "windows": np.asarray(windows).tolist(), "fps_source": motion.fps,
                    "fps": written.fps, "frames": written.n_frames}))
            trials.append(load_trial(meta))
    return trials


def load_trial(meta_path: Path) -> SuiteTrial:
    """A cached trial from its ``.json`` record."""
    meta = json.loads(meta_path.read_text())
    name = meta_path.stem
    lab = np.asarray(meta["frame_labels"], dtype=np.int64)
    # The stored labels are already at the file's rate; windows are at the source rate.
    win = np.round(np.asarray(meta["windows"], dtype=np.float64).reshape(-1, 2)
                   * meta["fps"] / meta["fps_source"]).astype(np.int64)
    truth = labels_at(name, lab, meta["names"], win, 1.0, 1.0, meta["frames"])
    load = dict(meta["load"])
    if "asf" in load:
        load["asf"] = str(meta_path.parent / Path(load["asf"]).name)
    return SuiteTrial(name, name.rsplit("-", 1)[0], meta_path.parent / meta["path"], load,
                      truth, "")
