"""The MuJoCo CMU humanoid performing CMU 86_01: direct retargeting against the ASF
skeleton, IK retargeting (mink) against the direct path, PD tracking with and without the
root support, and their speed.

Run: MUJOCO_GL=egl python bench/sim.py [--ik-frames 600] [--walk 0:480]   (about 20 s)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from bench._common import ROOT, load_trial  # noqa: E402
from core.io import load_motion  # noqa: E402
from core.sim import (  # noqa: E402
    compare_poses,
    compare_to_skeleton,
    load_humanoid,
    retarget_direct,
    retarget_ik,
    track,
)

BVH = sorted((ROOT / "tests" / "data" / "bvh").glob("*.bvh"))


def markdown(headers: list[str], rows: list[list[object]]) -> str:
    """A markdown table, numbers to 3 significant decimals."""
    def fmt(v: object) -> str:
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ik-frames", type=int, default=600)
    ap.add_argument("--walk", default="0:480", help="frames a:b of 86_01 that are walking")
    args = ap.parse_args()
    model = load_humanoid()
    motion = load_trial("86_01")
    rows: list[list[object]] = []

    t = time.perf_counter()
    direct = retarget_direct(model, motion)
    t_direct = time.perf_counter() - t
    n = motion.n_frames
    for fit, what in [("bones", "per-bone lengths (humanoid's)"),
                      ("scale", "one global scale"),
                      ("humanoid", "humanoid's rest offsets (mapping check)")]:
        err = compare_to_skeleton(model, direct.qpos, motion, fit=fit)
        note = f"scale {err.scale:.3f}" if fit == "scale" else ""
        rows.append([f"direct vs ASF FK, {what}", f"{n} frames",
                     f"{1000 * err.mean:.1f}", f"{1000 * err.max:.1f}", "mm", note])
    raw = retarget_direct(model, motion, clip=False)
    err = compare_to_skeleton(model, raw.qpos, motion, fit="bones")
    rows.append(["direct vs ASF FK, per-bone lengths, angles not clipped", f"{n} frames",
                 f"{1000 * err.mean:.1f}", f"{1000 * err.max:.1f}", "mm",
                 "what clipping to the joint ranges costs"])
    share = direct.n_clipped / direct.clipped.size / n
    rows.append(["direct: values clipped to joint ranges", f"{n} frames",
                 f"{direct.n_clipped}", "", "values", f"{100 * share:.1f}% of limited values; "
                 f"{n / t_direct:.0f} frames/s"])

    k = min(args.ik_frames, n)
    clip = motion.frames(0, k)
    t = time.perf_counter()
    ik = retarget_ik(model, clip)
    t_ik = time.perf_counter() - t
    err = compare_poses(model, direct.qpos[:k], ik.qpos, ik.bodies)
    rows.append(["IK (joint positions only) vs direct", f"{k} frames",
                 f"{1000 * err.mean:.1f}", f"{1000 * err.max:.1f}", "mm",
                 f"root-relative, {len(ik.bodies)} bodies; {k / t_ik:.0f} frames/s; "
                 f"residual {1000 * ik.residual.mean():.1f} mm"])
    for path in BVH:
        m = load_motion(path)
        t = time.perf_counter()
        out = retarget_ik(model, m)
        el = time.perf_counter() - t
        rows.append([f"IK of {path.name}: residual to targets", f"{m.n_frames} frames",
                     f"{1000 * out.residual.mean():.1f}", f"{1000 * out.residual.max():.1f}",
                     "mm", f"{len(out.bodies)} bodies matched; {m.n_frames / el:.0f} frames/s"])

    a, b = (int(x) for x in args.walk.split(":"))
    walk = direct.qpos[a:b]
    t = time.perf_counter()
    held = track(model, walk, motion.fps, support=True)
    t_held = time.perf_counter() - t
    worst = ", ".join(f"{name} {rms:.3f}" for name, rms in held.worst(5))
    rows.append([f"PD with root support, joint RMS (frames {a}:{b}, walking)",
                 f"{b - a} frames", f"{held.rms_total:.3f}", f"{held.rms.max():.3f}", "rad",
                 f"worst 5: {worst}"])
    rows.append(["PD with root support, root distance", f"{b - a} frames",
                 f"{1000 * held.root_error.mean():.1f}", f"{1000 * held.root_error.max():.1f}",
                 "mm", f"{(b - a) / motion.fps / t_held:.1f}x real time"])
    free = track(model, walk, motion.fps, support=False)
    fall = "did not fall" if free.fall_time is None else f"{free.fall_time:.2f}"
    rows.append(["PD without support, time to fall", f"{b - a} frames", fall, "", "s",
                 f"joint RMS {free.rms_total:.3f} rad (head < 0.6 x reference)"])
    print("CMU 86_01 on the MuJoCo CMU humanoid (2 cores, mean / max)\n")
    print(markdown(["what", "over", "mean", "max", "unit", "note"], rows))
    print(f"\nEach primitive of the demo vocabulary (86_01, default derivation), synthesised "
          f"from its mean start posture and then held to {HOLD_S:g} s\n")
    print(markdown(["primitive", "skill [s]", "supported joint RMS [rad]",
                    "unsupported: time to fall [s]"], primitive_rows(model, motion)))


HOLD_S = 3.0
"""Each synthesised primitive is followed by its last posture, held, up to this long."""


def primitive_rows(model, motion) -> list[list[object]]:
    import numpy as np

    from core.vocab.derive import VocabularyLearner
    from core.vocab.export import to_motion
    from core.vocab.forward import ForwardModels

    vocab = VocabularyLearner().fit(motion).vocabulary_
    models = ForwardModels().fit(vocab)
    rows: list[list[object]] = []
    for p in vocab.primitives:
        values = models.synthesize(p.id).values  # (F, d)
        hold = max(0, int(HOLD_S * vocab.fps) - len(values))
        values = np.concatenate([values, np.repeat(values[-1:], hold, axis=0)])
        qpos = retarget_direct(model, to_motion(values, vocab)).qpos
        held = track(model, qpos, vocab.fps, support=True)
        free = track(model, qpos, vocab.fps, support=False)
        rows.append([f"P{p.id} ({len(p.segments)} segments)",
                     f"{(len(values) - hold) / vocab.fps:.2f}", f"{held.rms_total:.3f}",
                     "stayed up" if free.fall_time is None else f"{free.fall_time:.2f}"])
    return rows


if __name__ == "__main__":
    main()
