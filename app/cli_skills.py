"""The ``p2v`` commands for robot programmers: ``perform`` (skill programs) and ``export``
(a skill library for a robot), and the ``--at`` adverbs of ``synthesize``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from app.progress import Progress
from core.errors import DataError
from core.io import UNITS, save_motion

__all__ = ["add_skill_commands", "adverb_synthesis", "read_program", "cmd_perform", "cmd_export"]

VOCAB_HELP = "VOCAB.json (or its VOCAB.npz alone)"


def _out(text: str) -> None:
    sys.stdout.write(text + "\n")


def read_program(text: str) -> str:
    """The program itself, or with ``@FILE`` the text of that file."""
    if text.startswith("@"):
        path = Path(text[1:])
        try:
            return path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise DataError(f"cannot read the program file {str(path)!r} ({e}); give the "
                            "program itself, or @FILE of a text file.") from None
    return text


def adverb_synthesis(models: Any, primitive: int | None, at: str, start: Any,
                     limit: int | None):
    """``p2v synthesize --primitive P --at U1,U2``: the primitive at those adverbs."""
    from core.vocab.adverbs import parse_coordinates, synthesize_at

    if primitive is None:
        raise DataError("--at sets a primitive's adverbs: give --primitive ID with it, not "
                        "--behavior.")

    return synthesize_at(models, primitive, parse_coordinates(at), start, limit)


def _start(args: argparse.Namespace, vocab: Any, path: str | None):
    if not path:
        return None
    from app.cli import _observed

    motion, _, frame = path.rpartition(":")
    if not motion or not frame.lstrip("-").isdigit():
        raise DataError(f"--from takes MOTION:FRAME (e.g. walk.bvh:120); got {path!r}")
    obs = _observed(args, vocab, motion)
    f = int(frame)
    if not -obs.n_frames <= f < obs.n_frames:
        raise DataError(f"frame {f} is outside {motion} (0 to {obs.n_frames - 1}).")
    return obs.values[f]


def cmd_perform(args: argparse.Namespace) -> int:
    from app.cli import _forward_models
    from core.vocab.export import to_motion
    from core.vocab.program import parse_program, perform, resolve_program

    text = read_program(args.program)
    program = parse_program(text)  # a syntax error before the vocabulary is read
    with Progress("perform") as bar:
        vocab, models = _forward_models(args.vocab, bar)
        steps = resolve_program(program, vocab)
        start = _start(args, vocab, args.start)
        bar(0.5, f"performing {len(steps)} steps")
        perf = perform(steps, models, start, max_transition=args.max_transition)
        motion = to_motion(perf.values, vocab)
        note = ""
        if args.physics:
            note = _physics(motion, args, bar)
        save_motion(motion, args.output, units=args.out_units or "m",
                    radians=args.out_radians)
        bar(1.0, f"wrote {Path(args.output).name}")
    moving = int(perf.transition.sum())
    _out(f"wrote {args.output}: {len(steps)} steps ({'; '.join(perf.labels)}), "
         f"{motion.n_frames} frames ({motion.duration:.2f} s), {len(perf.switches)} "
         f"hand-overs ({moving} frames of transition), end regions "
         + ("reached" if perf.reached_end else "not all reached") + note)
    return 0


def _physics(motion: Any, args: argparse.Namespace, bar: Any) -> str:
    """Track the performance with the MuJoCo humanoid under physics; write its qpos."""
    from core.io import atomic_write_bytes
    from core.sim import load_humanoid, retarget, track

    bar(0.6, "retargeting to the humanoid")
    model = load_humanoid()
    ref = retarget(model, motion)
    bar(0.7, f"tracking {ref.n_frames} frames under physics")
    res = track(model, np.asarray(ref.qpos), motion.fps, support=not args.no_support)
    out = Path(args.output).with_suffix(".physics.npz")
    import io

    buf = io.BytesIO()
    np.savez(buf, qpos=np.asarray(res.qpos), reference=np.asarray(ref.qpos),
             fps=np.float64(motion.fps))
    atomic_write_bytes(out, buf.getvalue())
    fall = "root supported" if not args.no_support else (
        f"no support: fell after {res.fall_time:.2f} s" if res.fall_time is not None
        else "no support: stayed up")
    return (f"; physics: joint RMS {res.rms_total:.3f} rad, {fall}, humanoid qpos in "
            f"{out}")


def cmd_export(args: argparse.Namespace) -> int:
    from app.cli import _forward_models
    from core.vocab.skill_library import export_skills

    with Progress("export") as bar:
        vocab, models = _forward_models(args.vocab, bar)
        robots = []
        if args.robot:
            from core.sim.joint_map import joint_map, parse_map, robot_model

            given = parse_map(args.map or ())
            for r in args.robot:
                bar(0.4, f"loading {r}")
                name, model = robot_model(r)
                mine = {j: v for j, v in given.items() if j in
                        {model.joint(i).name for i in range(model.njnt)}}
                robots.append((name, model, joint_map(model, vocab.channels, mine,
                                                      robot=name)))
        bar(0.5, f"writing {vocab.n_primitives} skills")
        manifest = export_skills(models, args.output, robots=robots, rate=args.rate)
        bar(1.0, f"wrote {manifest}")
    _out(f"wrote {args.output}: {vocab.n_primitives} skills "
         f"({', '.join(vocab.primitive_names)}), {len(vocab.channels)} channels at "
         f"{vocab.fps:g} Hz, manifest.json and runtime.py")
    for name, model, jmap in robots:
        _out(f"  qpos for {name}: {len(jmap.joints)} of {model.nq} qpos entries driven, "
             f"at {args.rate:g} Hz, in {args.output}/qpos/{name}/")
    return 0


def add_skill_commands(sub: Any, motion_options: Any) -> None:
    """Add ``perform`` and ``export`` to the ``p2v`` subcommands."""
    p = sub.add_parser("perform", help="perform a skill program: primitives and behaviours "
                       "by name, joined by their flow fields")
    p.add_argument("vocab", metavar="VOCAB", help=VOCAB_HELP)
    p.add_argument("program", metavar="PROGRAM",
                   help="e.g. 'walk x3; kick(at=0.8,0); P2; B1' (names as given in the "
                        "viewer, or ids P<n>/B<n>), or @FILE")
    p.add_argument("-o", "--output", required=True, metavar="OUT.bvh", help=".bvh .csv .npz")
    p.add_argument("--from", dest="start", metavar="MOTION:FRAME",
                   help="start from this frame of a motion (default: the first primitive's "
                        "mean start)")
    p.add_argument("--max-transition", type=int, metavar="N",
                   help="most frames a transition may take (default: three typical "
                        "lengths of the primitive it leads into)")
    p.add_argument("--physics", action="store_true",
                   help="also track the performance with the MuJoCo humanoid under "
                        "physics: prints the tracking error, writes OUT.physics.npz")
    p.add_argument("--no-support", action="store_true",
                   help="with --physics: no root support; report when the humanoid falls")
    p.add_argument("--out-units", choices=tuple(UNITS), help="length unit of a .bvh output")
    p.add_argument("--out-radians", action="store_true", help="write CSV angles in radians")
    motion_options(p)
    p.set_defaults(func=cmd_perform)

    p = sub.add_parser("export", help="a skill library for a robot: flow fields, manifest, "
                       "runtime.py (numpy and scipy only), qpos for MuJoCo models")
    p.add_argument("vocab", metavar="VOCAB", help=VOCAB_HELP)
    p.add_argument("-o", "--output", required=True, metavar="SKILLS/", help="folder to write")
    p.add_argument("--robot", action="append", metavar="cmu|gymnasium|MJCF",
                   help="also write each skill's default run as this model's qpos "
                        "(repeatable; cmu: the CMU humanoid, gymnasium: Gymnasium's)")
    p.add_argument("--map", action="append", metavar="JOINT=CHANNEL",
                   help="drive a robot joint by a channel: JOINT=CHANNEL, JOINT=-CHANNEL or "
                        "JOINT=SCALE*CHANNEL+OFFSET (radians; repeatable; overrides the "
                        "built-in and by-name matches)")
    p.add_argument("--rate", type=float, default=50.0, help="rate of the qpos files in Hz "
                   "(default 50)")
    p.set_defaults(func=cmd_export)
