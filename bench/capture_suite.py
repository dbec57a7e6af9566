"""Capture suite (issue #16): markerless capture of the postures and subjects users bring.

Trials are CMU-skeleton motions rendered with the project's own renderer
(:func:`core.capture.synth.make_session`, 8 cameras, 640x480, 90 frames at 30 fps) and
cached under ``bench/.cache/capture_suite/<VERSION>/<trial>/``:

- posture groups (:mod:`bench.suite.postures`): ``bend`` (toe touch), ``arms`` (pressed
  against the torso, crossed over the chest), ``kneel`` (one knee, both knees), ``sit`` (on
  the floor, legs forward), ``lie`` (on the back, on the side), ``jump`` (tuck jumps),
  ``spin`` (a 360-degree turn); ``exercises`` (squats, jumping jacks, trunk twists of
  :mod:`bench.suite.exercises`); ``reference`` (CMU 86_01 at 30 fps, frames 600:690: a
  punch, then walking);
- subject groups, each on the reference and on the squats: ``scale`` (0.8, 1.2),
  ``thickness`` (limb radius x0.8, x1.3), ``amputee`` (no left forearm, no left leg below
  the knee), ``holding`` (a stick in the right hand). An option ``make_session`` does not
  have yet is reported as "n/a (make_session has no <opt>)";
- ``checks`` (only with ``--groups checks``): eight trials of other motions on other
  subjects, for a new default's figures on trials it was not tuned on (:data:`CHECKS`).

Each trial is captured at 128^3 with 8 cameras and with 4 (0, 2, 4, 6) and scored as issue
#16 defines it (:func:`score_trial`): every joint of the captured skeleton but its end sites
matched one-to-one to the humanoid's bodies (Hungarian on the mean distance over frames);
MPJPE is the mean distance over frames and matched joints.

Run: MUJOCO_GL=egl python bench/capture_suite.py [--quick] [--groups kneel,lie]
     [--cameras 8,4] [--frames 90] [--jobs 2] [--render-only | --cached] [--json OUT]
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import re
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from bench._common import table  # noqa: E402
from core.motion import Motion  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
VERSION = "v1"
"""Bump when a trial's motion or rendering changes, so cached sessions are rendered anew."""
CACHE = ROOT / "bench" / ".cache" / "capture_suite" / VERSION
FPS = 30.0
N_FRAMES = 90
FOUR = (0, 2, 4, 6)
"""The cameras of the 4-camera capture."""
TARGETS = {"8": "<= 40 mm, >= 15 joints (full human)", "4": "<= 60 mm",
           "amputee": "<= 45 mm (8 cameras)"}
EXERCISES = ("squats", "jumping_jacks", "trunk_twists")
QUICK = ("reference_86_01", "toe_touch", "kneel_one", "lie_back", "exercise_squats")
"""Trials of ``--quick``."""


@dataclass(frozen=True)
class Trial:
    """A trial of the suite: a motion and the subject performing it."""

    name: str
    group: str
    description: str
    motion: Callable[[], Motion]
    """The CMU-skeleton motion (built on demand), at least ``N_FRAMES`` frames."""
    subject: dict[str, Any] = field(default_factory=dict)
    """Extra keyword arguments of ``make_session`` (``scale``, ``remove``...)."""
    motion_name: str = ""
    reground: bool = True
    """Correct the root height on the humanoid's geoms (:func:`ground_on_humanoid`); the
    CMU reference keeps its own."""


def _reference() -> Motion:
    from bench._common import load_trial

    m = load_trial("86_01")
    return Motion(m.values[::4], m.channels, m.fps / 4, m.skeleton).frames(600, 690)


def _posture(name: str) -> Callable[[], Motion]:
    def build() -> Motion:
        from bench.suite.postures import make_posture

        return make_posture(name, fps=FPS, n_frames=N_FRAMES)
    return build


def _exercise(name: str, seed: int) -> Callable[[], Motion]:
    def build() -> Motion:
        from bench.suite.exercises import make_routine

        r = make_routine(seed, n_exercises=1, library=[name], fps=FPS, bout_s=(3.0, 3.6),
                         noise=0.01)
        return r.motion.frames(0, N_FRAMES)
    return build


SUBJECTS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("scale", "scale 0.8", {"scale": 0.8}),
    ("scale", "scale 1.2", {"scale": 1.2}),
    ("thickness", "thickness 0.8", {"thickness": 0.8}),
    ("thickness", "thickness 1.3", {"thickness": 1.3}),
    ("amputee", "missing left forearm", {"remove": ("lradius",)}),
    ("amputee", "missing left leg below the knee", {"remove": ("ltibia",)}),
    ("holding", "holding a stick (right hand)", {"holding": "rhand"}),
)
"""(group, description, make_session options) of the subject trials."""

CHECKS: tuple[tuple[str, int | None, dict[str, Any]], ...] = (
    ("exercise_jumping_jacks", 40, {"scale": 0.9}),
    ("exercise_trunk_twists", 41, {"thickness": 1.15}),
    ("exercise_squats", 42, {"scale": 1.1}),
    ("spin", None, {"scale": 1.1}),
    ("kneel_one", None, {"scale": 0.85}),
    ("lie_side", None, {"thickness": 0.9}),
    ("arms_crossed", None, {"scale": 1.1}),
    ("sit_floor", None, {"thickness": 1.15}),
)
"""Group ``checks``, not in the default run (``--groups checks``): other postures and
exercises (new routine seeds) on other subjects than the suite's, made after its defaults
were chosen, to measure a new default on trials it was not tuned on. (base trial, routine
seed of an exercise or None, make_session options)."""


@lru_cache(maxsize=1)
def trials() -> tuple[Trial, ...]:
    """Every trial of the suite, postures first, then the subjects."""
    from bench.suite.postures import POSTURES

    out = [Trial(n, p.group, p.description, _posture(n), motion_name=n)
           for n, p in POSTURES.items()]
    out += [Trial(f"exercise_{n}", "exercises", n.replace("_", " "), _exercise(n, 16 + k),
                  motion_name=f"exercise_{n}") for k, n in enumerate(EXERCISES)]
    out.append(Trial("reference_86_01", "reference", "CMU 86_01 at 30 fps, frames 600:690",
                     _reference, motion_name="reference_86_01", reground=False))
    base = {t.name: t for t in out}
    for name, seed, opts in CHECKS:
        what = ", ".join(f"{k} {v}" for k, v in opts.items())
        b = base[name]
        motion = b.motion if seed is None else _exercise(name[len("exercise_"):], seed)
        out.append(Trial(f"check_{name}+{'+'.join(f'{k}-{v}' for k, v in opts.items())}"
                         + ("" if seed is None else f"@{seed}"), "checks",
                         f"{b.description}, {what}", motion, dict(opts), name, b.reground))
    for group, desc, opts in SUBJECTS:
        slug = "_".join(f"{k}-{'-'.join(v) if isinstance(v, tuple) else v}"
                        for k, v in opts.items())
        for m in ("reference_86_01", "exercise_squats"):
            out.append(Trial(f"{m}+{slug}", group, desc, base[m].motion, dict(opts), m,
                             base[m].reground))
    return tuple(out)


def select(groups: Sequence[str] | None = None, quick: bool = False) -> list[Trial]:
    """Trials whose group or name is in ``groups`` (all when None); ``quick``: a few."""
    chosen = [t for t in trials() if groups or t.group != "checks"]
    if quick:
        chosen = [t for t in chosen if t.name in QUICK]
    if groups:
        known = {t.group for t in trials()} | {t.name for t in trials()}
        unknown = sorted(set(groups) - known)
        if unknown:
            raise SystemExit(f"unknown groups or trials {unknown}; choose from "
                             f"{sorted({t.group for t in trials()})} or trial names "
                             f"{[t.name for t in trials()]}")
        chosen = [t for t in chosen if t.group in groups or t.name in groups]
    return chosen


def missing_options(subject: dict[str, Any]) -> list[str]:
    """The options of ``subject`` that ``make_session`` does not take (yet)."""
    from core.capture.synth import make_session

    have = inspect.signature(make_session).parameters
    return [k for k in subject if k not in have]


def session_dir(trial: Trial, frames: int = N_FRAMES) -> Path:
    return CACHE / (trial.name if frames == N_FRAMES else f"{trial.name}@{frames}")


def _humanoid_lowest(motion: Motion, ground: bool = True) -> np.ndarray:
    """(T,) lowest geom surface [m] of the standard humanoid under direct retargeting."""
    from core.sim.humanoid import _lowest_point, load_humanoid, mujoco_module
    from core.sim.retarget import retarget_direct

    mujoco = mujoco_module()
    model = load_humanoid()
    qpos = retarget_direct(model, motion, ground=ground).qpos
    data = mujoco.MjData(model)
    geoms = np.flatnonzero(model.geom_bodyid > 0)
    low = np.empty(len(qpos))
    for t in range(len(qpos)):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        low[t] = _lowest_point(model, data, geoms)
    return low


def ground_on_humanoid(motion: Motion) -> tuple[Motion, float]:
    """The motion with its root height corrected frame by frame so the humanoid's lowest
    geom surface is where the skeleton's capsule model (:func:`postures.lowest_point`) puts
    the body's lowest point: on the floor when the body touches it, in the air in a jump.

    Returns the motion and the range of the correction in [m] (the humanoid's body is not
    the capsule model's: a constant part of the correction does not matter, the renderer
    puts frame 0 on the floor).
    """
    from bench.suite.postures import lowest_point

    sk = motion.skeleton
    assert sk is not None  # internal: suite motions are CMU-skeleton motions
    model_low = lowest_point(motion.positions(), sk.names, sk.parents)  # (T,) [m]
    fix = _humanoid_lowest(motion, ground=False) - np.maximum(model_low, 0.0)  # (T,) [m]
    values = motion.values.copy()
    values[:, motion.index("root.ty")] -= fix  # ASF y is the humanoid's z
    return Motion(values, motion.channels, motion.fps, sk), float(np.ptp(fix))


def floor_check(motion: Motion) -> dict[str, Any]:
    """How the standard humanoid meets the floor under the renderer's retargeting.

    Returns ``lowest_mm`` (min and max over frames of the lowest geom surface, [mm]; the
    retargeting puts frame 0's at 0) and ``clipped`` (joints the retargeting clips to the
    humanoid's ranges by more than 3 degrees: name and the largest clip [deg]).
    """
    from core.sim.humanoid import load_humanoid
    from core.sim.retarget import retarget_direct

    low = _humanoid_lowest(motion)
    model = load_humanoid()
    q = retarget_direct(model, motion).qpos
    q_free = retarget_direct(model, motion, clip=False).qpos
    gap = np.degrees(np.abs(q - q_free).max(axis=0))  # (nq,) [deg]; root columns 0 (same)
    clipped = {}
    for j in range(model.njnt):
        adr = int(model.jnt_qposadr[j])
        if int(model.jnt_type[j]) in (2, 3) and gap[adr] > 3:
            clipped[model.joint(j).name] = round(float(gap[adr]), 1)
    return {"lowest_mm": [float(low.min() * 1000), float(low.max() * 1000)],
            "clipped": clipped}


def render(trial: Trial, frames: int = N_FRAMES, log: Callable[[str], None] = print
           ) -> Path | None:
    """The trial's 8-camera session, rendered once (None: ``make_session`` lacks an option)."""
    from core.capture.synth import make_session

    out = session_dir(trial, frames)
    if (out / "calibration.toml").is_file():
        if not (out / "trial.json").is_file():  # rendered by hand: describe it
            motion = trial.motion().frames(0, frames)
            info = {"trial": trial.name, "group": trial.group, "frames": motion.n_frames,
                    "fps": motion.fps, "floor": floor_check(motion)}
            (out / "trial.json").write_text(json.dumps(info, indent=1))
        return out
    if missing_options(trial.subject):
        return None
    motion, fix = trial.motion().frames(0, frames), 0.0
    if trial.reground:
        motion, fix = ground_on_humanoid(motion)
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    make_session(motion, tmp, cameras=8, size=(640, 480), **trial.subject)
    seconds = time.perf_counter() - t
    info = {"trial": trial.name, "group": trial.group, "description": trial.description,
            "subject": {k: list(v) if isinstance(v, tuple) else v
                        for k, v in trial.subject.items()},
            "frames": motion.n_frames, "fps": motion.fps, "render_s": seconds,
            "floor": floor_check(motion), "reground_max_m": fix}
    (tmp / "trial.json").write_text(json.dumps(info, indent=1))
    os.replace(tmp, out)
    log(f"rendered {trial.name}: {motion.n_frames} frames, 8 cameras, 640x480 in "
        f"{seconds:.0f} s")
    return out


def _removed_bodies(names: Sequence[str], removed: Sequence[str]) -> set[str]:
    """The humanoid bodies a ``remove=`` option takes away: the named ones and their
    descendants (by the standard humanoid's tree)."""
    from core.sim.humanoid import load_humanoid

    model = load_humanoid()
    gone = {model.body(i).name for i in range(1, model.nbody)
            if any(_ancestor(model, i, r) for r in removed)}
    return gone & set(names)


def _ancestor(model, body: int, name: str) -> bool:
    while body > 0:
        if model.body(body).name == name:
            return True
        body = int(model.body_parentid[body])
    return False


LIMBS = {"left arm": ("lhumerus", "lradius", "lwrist", "lhand", "lfingers"),
         "right arm": ("rhumerus", "rradius", "rwrist", "rhand", "rfingers"),
         "left leg": ("lfemur", "ltibia", "lfoot", "ltoes"),
         "right leg": ("rfemur", "rtibia", "rfoot", "rtoes")}
"""Humanoid bodies along each limb, shoulder or hip first (the truth's limb lengths)."""


def _bone(body: str) -> float:
    """Length in [m] of the standard humanoid's bone ending at ``body`` (its origin's
    offset from its parent's)."""
    from core.sim.humanoid import load_humanoid

    model = load_humanoid()
    return float(np.linalg.norm(model.body(body).pos))


def _scale(session_root: Path) -> float:
    """The subject's ``scale`` from the session's ``[synthetic]`` table (1 without one)."""
    import tomllib

    meta = tomllib.loads((session_root / "session.toml").read_text())
    return float(meta.get("synthetic", {}).get("scale", 1.0))


def score_trial(session_dir: str | os.PathLike[str], cameras: Sequence[int] | None = None,
                *, resolution: int = 128, jobs: int = 2, removed: Sequence[str] = (),
                **capture_kwargs: Any) -> dict[str, Any]:
    """Capture a rendered session and score it as issue #16 defines it.

    Args:
        session_dir: A session made by ``make_session`` (with ``ground_truth.npz``).
        cameras: Indices of the cameras to capture with; all when None.
        resolution: Voxels along the capture volume's longest side.
        jobs: Worker processes of the capture.
        removed: Humanoid bodies the subject lacks (``remove=`` of ``make_session``); they
            and their descendants are left out of the truth when the session still lists
            them.
        capture_kwargs: Passed on to :func:`core.capture.pipeline.capture`.

    Returns:
        ``mpjpe_mm`` (mean over frames and matched joints, [mm]), ``joints`` (the captured
        skeleton's joints but its end sites), ``chains`` (sorted chain names),
        ``chain_joints`` and ``chain_length_m`` per chain (joints on the chain but its base,
        end site included; bone lengths summed, [m]), ``bad_reasons`` (bad frames by the
        first clause of their reason, numbers masked), ``truth_limb_m`` (the subject's limbs,
        shoulder or hip to the last body it has, [m]), ``bad_frames``, ``frames``,
        ``wall_s`` and ``s_per_frame`` of the capture, ``matches`` (captured joint -> truth
        body, mean error [mm]); or ``error`` when the capture failed.
    """
    from scipy.optimize import linear_sum_assignment

    from core.capture.errors import CaptureError
    from core.capture.pipeline import capture
    from core.capture.session import open_session

    root = Path(session_dir)
    session = open_session(root)
    if cameras is not None:
        session = session.subset(cameras)
    t = time.perf_counter()
    try:
        res = capture(session, resolution=resolution, jobs=jobs, **capture_kwargs)
    except CaptureError as err:
        return {"error": str(err), "wall_s": time.perf_counter() - t}
    wall = time.perf_counter() - t
    gt = np.load(root / "ground_truth.npz")
    names = [str(n) for n in gt["joint_names"]]
    gone = _removed_bodies(names, removed) if removed else set()
    keep_b = [b for b, n in enumerate(names) if n not in gone]
    truth = gt["joint_positions"][res.frames][:, keep_b]  # (T, B', 3) [m]
    sk = res.motion.skeleton
    joints = [j for j, n in enumerate(sk.names) if not n.endswith("_end")]
    fk = res.motion.positions()[:, joints]  # (T, J, 3) [m]
    dist = np.linalg.norm(fk[:, :, None] - truth[:, None], axis=3)  # (T, J, B')
    rows, cols = linear_sum_assignment(dist.mean(axis=0))
    err = dist[:, rows, cols]  # (T, M) [m]
    model = res.model
    chain_joints, chain_length = {}, {}
    offsets = np.linalg.norm(sk.offsets, axis=1)
    for chain in sorted(set(model.chains)):
        on = [j for j, c in enumerate(model.chains) if c == chain
              and not model.names[j].endswith("_base")]
        chain_joints[chain] = len(on)
        chain_length[chain] = float(sum(offsets[sk.index(model.names[j])] for j in on))
    reasons: dict[str, int] = {}
    for st in res.status:
        if st != "ok":
            why = st.split("(", 1)[1] if st.startswith("interpolated") and "(" in st else st
            key = re.sub(r"\d+(\.\d+)?", "#", re.split(r"[:;]| \(", why)[0]).strip(" )")
            if st.startswith("interpolated") and "(" not in st:
                key = "interpolated (a chain missing in the frame's model)"
            reasons[key] = reasons.get(key, 0) + 1
    limbs = {}  # the subject's own limbs: joint to joint along the bodies it has ...
    for limb, bodies in LIMBS.items():
        have = [keep_b.index(names.index(b)) for b in bodies if b in names
                and names.index(b) in keep_b]
        seg = np.linalg.norm(np.diff(truth[:, have], axis=1), axis=2)  # (T, n-1) [m]
        limbs[limb] = float(seg.sum(axis=1).mean()) if have else 0.0
        gone_next = [b for b in bodies if b not in names]
        if have and gone_next:  # ... and the stump: the bone to the first removed body
            limbs[limb] += _bone(gone_next[0]) * _scale(root)
    return {"mpjpe_mm": float(err.mean() * 1000), "joints": len(joints),
            "chains": sorted(set(model.chains)), "chain_joints": chain_joints,
            "chain_length_m": chain_length, "bad_frames": len(res.bad_frames),
            "bad_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
            "truth_limb_m": limbs, "frames": len(res.frames), "wall_s": wall,
            "s_per_frame": wall / len(res.frames),
            "fitted_frames": int(res.fitted.sum()) if res.fitted is not None else 0,
            "matches": {sk.names[joints[r]]: [names[keep_b[c]], float(err[:, k].mean() * 1000)]
                        for k, (r, c) in enumerate(zip(rows, cols, strict=True))}}


def _chains(score: dict[str, Any], lengths: bool = False) -> str:
    if "chain_joints" not in score:
        return "-"
    if lengths:
        return " ".join(f"{c}:{n}/{score['chain_length_m'][c]:.2f}m"
                        for c, n in score["chain_joints"].items())
    return " ".join(f"{c}:{n}" for c, n in score["chain_joints"].items())


def _cells(score: dict[str, Any] | None, lengths: bool = False) -> list[object]:
    if score is None:
        return ["-", "-", "-", "-"]
    if "error" in score:
        return [f"failed: {score['error'][:40]}", "-", "-", "-"]
    return [round(score["mpjpe_mm"], 1), score["joints"], _chains(score, lengths),
            score["bad_frames"]]


def run(chosen: Sequence[Trial], cameras: Sequence[int], frames: int = N_FRAMES, jobs: int = 2,
        render_only: bool = False, log: Callable[[str], None] = print, cached: bool = False,
        compare: bool = False) -> dict[str, dict[str, Any]]:
    """Render (once) and score ``chosen``; returns per trial its info and scores by camera
    count (``"8"``, ``"4"``). ``cached``: score only the trials already rendered.
    ``compare``: also capture without the refinement of hard frames (``"8 off"``...)."""
    out: dict[str, dict[str, Any]] = {}
    for trial in chosen:
        missing = missing_options(trial.subject)
        if missing:
            out[trial.name] = {"na": f"n/a (make_session has no {', '.join(missing)})"}
            continue
        if cached and not (session_dir(trial, frames) / "calibration.toml").is_file():
            out[trial.name] = {"na": "not rendered yet (run without --cached)"}
            continue
        folder = render(trial, frames, log)
        assert folder is not None  # internal: no option is missing
        info = json.loads((folder / "trial.json").read_text())
        entry: dict[str, Any] = {"info": info}
        if not render_only:
            for n in cameras:
                cams = None if n == 8 else (FOUR if n == 4 else tuple(range(n)))
                s = score_trial(folder, cams, jobs=jobs,
                                removed=trial.subject.get("remove", ()))
                entry[str(n)] = s
                log(f"  {trial.name}, {n} cameras: " + (
                    f"MPJPE {s['mpjpe_mm']:.1f} mm, {s['joints']} joints, {_chains(s)}, "
                    f"{s['bad_frames']} bad, {s['s_per_frame']:.2f} s/frame"
                    if "error" not in s else f"failed: {s['error']}"))
                if compare:
                    entry[f"{n} off"] = score_trial(folder, cams, jobs=jobs, refine=False,
                                                    removed=trial.subject.get("remove", ()))
        out[trial.name] = entry
    return out


def report(chosen: Sequence[Trial], results: dict[str, dict[str, Any]],
           cameras: Sequence[int]) -> str:
    """The posture table and the subject table."""
    lines = []
    cams = [str(c) for c in cameras]
    heads = []
    for c in cams:
        heads += [f"{c}c MPJPE [mm]", f"{c}c joints", f"{c}c chains:joints", f"{c}c bad"]
    postures = [t for t in chosen if not t.subject]
    if postures:
        rows = []
        for t in postures:
            r = results.get(t.name, {})
            if "na" in r:
                rows.append([t.group, t.name, r["na"]] + [""] * (len(heads) + 2))
                continue
            info = r.get("info", {})
            floor = info.get("floor", {})
            low = floor.get("lowest_mm", [np.nan, np.nan])
            s8 = r.get(cams[0], {}) if cams else {}
            row = [t.group, t.name]
            for c in cams:
                row += _cells(r.get(c))
            clip = floor.get("clipped", {})
            row += [f"{low[0]:+.0f}/{low[1]:+.0f}",
                    " ".join(f"{k}:{v:.0f}" for k, v in clip.items()) or "none",
                    f"{s8['s_per_frame']:.2f}" if "s_per_frame" in s8 else "-"]
            rows.append(row)
        lines.append("Postures (8 cameras: " + TARGETS["8"] + "; 4 cameras: " + TARGETS["4"]
                     + "). floor: lowest humanoid surface min/max over frames [mm] (frame 0 "
                       "at 0); clipped: joints clipped to the humanoid's ranges by > 3 deg "
                       "(largest clip, deg)")
        lines.append(table(["group", "trial"] + heads + ["floor [mm]", "clipped [deg]",
                                                         "s/frame"], rows))
    why = [[t.name, c, " | ".join(f"{k}: {v}" for k, v in results[t.name][c]["bad_reasons"]
                                 .items())]
           for t in chosen for c in cams
           if "bad_reasons" in results.get(t.name, {}).get(c, {})
           and results[t.name][c]["bad_reasons"]]
    if why:
        lines.append("\nBad frames by reason")
        lines.append(table(["trial", "cameras", "reasons (frames)"], why))
    subjects = [t for t in chosen if t.subject]
    if subjects:
        rows = []
        for t in subjects:
            r = results.get(t.name, {})
            if "na" in r:
                rows.append([t.group, t.description, t.motion_name, r["na"]]
                            + [""] * len(heads))
                continue
            row = [t.group, t.description, t.motion_name]
            for c in cams:
                row += _cells(r.get(c), lengths=t.group in ("amputee", "holding"))
            limbs = r.get(cams[0], {}).get("truth_limb_m", {}) if cams else {}
            row.append(" ".join(f"{k.replace(' ', '_')}:{v:.2f}m" for k, v in limbs.items())
                       if t.group in ("amputee", "holding") else "")
            rows.append(row)
        lines.append("\nSubjects (amputees: " + TARGETS["amputee"] + ", MPJPE on the joints "
                     "they have; chains as chain:joints[/length])")
        lines.append(table(["group", "subject", "motion"] + heads
                           + ["truth limbs (amputees, stick)"], rows))
    cmp = [[t.name, c, round(off["mpjpe_mm"], 1), round(on["mpjpe_mm"], 1),
            round(on["mpjpe_mm"] - off["mpjpe_mm"], 1), on.get("fitted_frames", 0),
            round(off["s_per_frame"], 3), round(on["s_per_frame"], 3),
            round(on["s_per_frame"] / off["s_per_frame"], 2)]
           for t in chosen for c in cams
           if "mpjpe_mm" in (on := results.get(t.name, {}).get(c, {}))
           and "mpjpe_mm" in (off := results.get(t.name, {}).get(f"{c} off", {}))]
    if cmp:
        lines.append("\nThe hard frames fitted to their volumes (default) against their chains "
                     "interpolated (--no-refine), same run")
        lines.append(table(["trial", "cameras", "interpolated [mm]", "fitted [mm]",
                            "difference [mm]", "frames fitted", "s/frame interpolated",
                            "s/frame fitted", "time ratio"], cmp))
        d = np.array([r[4] for r in cmp])
        ratio = np.array([r[8] for r in cmp])
        lines.append(f"difference: median {np.median(d):+.1f} mm, better in {int((d < 0).sum())}"
                     f" of {len(d)}, worse by more than 1 mm in {int((d > 1).sum())}; time "
                     f"ratio median {np.median(ratio):.2f}, max {ratio.max():.2f}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--groups", help="comma-separated groups or trial names (default all): "
                    + ", ".join(dict.fromkeys(t.group for t in trials())))
    ap.add_argument("--cameras", default="8,4", help="camera counts to capture with: 8, 4 "
                    "(cameras 0,2,4,6) or n (the first n)")
    ap.add_argument("--frames", type=int, default=N_FRAMES, help="frames per trial")
    ap.add_argument("--quick", action="store_true", help="only " + ", ".join(QUICK))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--render-only", action="store_true", help="render the sessions, no score")
    ap.add_argument("--cached", action="store_true", help="score only trials already rendered")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--compare", action="store_true", help="also capture every trial without "
                    "the refinement of hard frames (--no-refine) and tabulate both")
    args = ap.parse_args(argv)
    groups = [g.strip() for g in args.groups.split(",")] if args.groups else None
    chosen = select(groups, args.quick)
    cameras = [int(c) for c in args.cameras.split(",") if c.strip()]
    t = time.perf_counter()
    results = run(chosen, cameras, args.frames, args.jobs, args.render_only,
                  log=lambda m: print(m, flush=True), cached=args.cached,
                  compare=args.compare)
    print(f"\n{len(chosen)} trials in {time.perf_counter() - t:.0f} s; sessions in {CACHE}\n")
    if not args.render_only:
        print(report(chosen, results, cameras))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=str))


if __name__ == "__main__":
    main()
