"""The ``p2v`` command line: thin commands over ``core``."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from core.errors import CoreError
from core.io import UNITS, bvh_units, load_motion, save_motion
from core.motion import Motion

__all__ = ["main", "build_parser"]


def add_motion_options(p: argparse.ArgumentParser) -> None:
    """The options every command that reads a motion shares."""
    g = p.add_argument_group("reading motion files")
    g.add_argument("--asf", metavar="ASF", help="skeleton of an .amc file "
                   "(default: the one .asf in the same folder)")
    g.add_argument("--fps", type=float, metavar="F", help="frame rate of a .csv or .amc "
                   "file (default 120), or an override for the others")
    g.add_argument("--radians", action="store_true", help="CSV angles are radians, not degrees")
    g.add_argument("--units", default="auto", choices=("auto", *UNITS),
                   help="length unit of a .bvh file (default: guessed from its size)")


def read_motion(args: argparse.Namespace, path: str) -> Motion:
    """The one loader behind every command."""
    return load_motion(path, asf=args.asf, fps=args.fps, radians=args.radians,
                       units=args.units)


def _out(text: str) -> None:
    sys.stdout.write(text + "\n")


def cmd_info(args: argparse.Namespace) -> int:
    m = read_motion(args, args.file)
    joints = list(m.joints)
    if args.json:
        _out(json.dumps({"frames": m.n_frames, "fps": m.fps, "duration": m.duration,
                         "channels": list(m.channels), "joints": joints}))
        return 0
    _out(f"{args.file}")
    _out(f"  frames    {m.n_frames}")
    _out(f"  fps       {m.fps:g}")
    _out(f"  duration  {m.duration:.2f} s")
    _out(f"  channels  {m.n_channels}")
    _out(f"  joints    {len(joints)}: {' '.join(joints)}")
    if m.skeleton is not None:
        p = m.skeleton.forward_kinematics(m.values[:1], m.channels)[0]
        _out(f"  height    {p[:, 1].max() - p[:, 1].min():.2f} m (frame 0, y up)")
    return 0


def cmd_convert(args: argparse.Namespace) -> int:
    m = read_motion(args, args.input)
    units = args.out_units
    if units is None:
        # BVH to BVH keeps the source's unit so the file stays comparable to the original.
        units = bvh_units(args.input) if (Path(args.input).suffix.lower() == ".bvh"
                                          and args.units == "auto") else \
            (args.units if args.units != "auto" else "m")
    save_motion(m, args.output, units=units, radians=args.out_radians)
    _out(f"wrote {args.output}: {m.n_frames} frames, {m.n_channels} channels")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="p2v", description="From a human performance to "
                                     "a robot skill vocabulary.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("info", help="frames, rate, duration, channels and joints of a motion")
    p.add_argument("file", help="motion file: .amc .bvh .csv .npz")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    add_motion_options(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("convert", help="convert a motion between .amc .bvh .csv .npz")
    p.add_argument("input", help="motion file: .amc .bvh .csv .npz")
    p.add_argument("output", help="output: .bvh .csv .npz")
    p.add_argument("--out-units", choices=tuple(UNITS), help="length unit of a .bvh output "
                   "(default: metres, or the input's unit for BVH to BVH)")
    p.add_argument("--out-radians", action="store_true", help="write CSV angles in radians")
    add_motion_options(p)
    p.set_defaults(func=cmd_convert)
    return parser


Command = Callable[[argparse.Namespace], int]


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; a CoreError becomes one line on stderr and exit status 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except CoreError as e:
        sys.stderr.write(f"p2v {args.command}: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("p2v: interrupted\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
