"""The ``p2v`` command line: thin commands over ``core``."""

from __future__ import annotations

import argparse
import json
import sys
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

from app.cluster import cluster_executor
from app.errors import P2V_ERRORS
from app.parameters import add_options, from_args
from app.progress import Progress
from core.io import UNITS, bvh_units, load_motion, save_motion
from core.motion import Motion

__all__ = ["main", "build_parser", "is_vocabulary"]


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


def motion_files(paths: Sequence[str]) -> list[str]:
    """The motion files ``p2v derive`` reads: each path a file, or a folder standing for
    every motion file in it (:data:`core.io.MOTION_SUFFIXES`; no skeleton ``.asf``, no
    vocabulary ``.npz``), sorted by name."""
    from core.errors import DataError
    from core.io import MOTION_SUFFIXES

    out: list[str] = []
    for p in paths:
        path = Path(p)
        if not path.is_dir():
            out.append(p)
            continue
        found = sorted(str(f) for f in path.iterdir() if f.is_file()
                       and f.suffix.lower() in MOTION_SUFFIXES and not is_vocabulary(str(f)))
        if not found:
            raise DataError(f"{p} holds no motion file ({' '.join(MOTION_SUFFIXES)}).")
        out.extend(found)
    return out


def file_names(paths: Sequence[str]) -> list[str]:
    """Each file's name, or its path as given where two files share a name."""
    names = [Path(p).name for p in paths]
    return [n if names.count(n) == 1 else p for n, p in zip(names, paths, strict=True)]


def labels_paths(target: str, names: Sequence[str]) -> list[Path]:
    """Where ``--labels-out`` writes each file's labels: ``target`` with ``{name}``
    replaced by the file's name without its extension, else the folder ``target`` with
    NAME.labels.csv in it."""
    from core.errors import DataError

    stems = [Path(n).stem for n in names]
    stems = [s if stems.count(s) == 1 else Path(n).name for s, n in zip(stems, names,
                                                                      strict=True)]
    if "{name}" in target:
        return [Path(target.replace("{name}", s)) for s in stems]
    if target.lower().endswith(".csv"):
        raise DataError(f"--labels-out {target}: a collection writes one labels file per "
                        "motion; give a folder (DIR/NAME.labels.csv) or a pattern with "
                        "{name} (labels/{name}.csv).")
    return [Path(target) / f"{s}.labels.csv" for s in stems]


def cmd_derive(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from core.params import DeriveParams
    from core.vocab.collection import derive_collection
    from core.vocab.derive import derive

    t0 = time.perf_counter()
    params = from_args(DeriveParams, args)
    paths = motion_files(args.motion)
    names = file_names(paths)
    targets = labels_paths(args.labels_out, names) if args.labels_out and \
        (len(paths) > 1 or "{name}" in args.labels_out) else None
    motions = [read_motion(args, p) for p in paths]
    with cluster_executor(args.cluster) as executor, Progress("derive") as bar:
        if len(motions) == 1:
            result = derive(motions[0], params, progress=bar, source={"file": names[0]},
                            executor=executor)
        else:
            result = derive_collection(motions, params, names=names, progress=bar,
                                       executor=executor)
    vocab = result.vocabulary
    vocab.save(args.output)
    written = ""
    if targets is not None:
        for i, path in enumerate(targets):
            write_labels(vocab.frame_table(i), str(path))
        written = " and " + (str(targets[0]) if len(targets) == 1 else
                             f"{len(targets)} labels files ({targets[0].parent}/)")
    elif args.labels_out:
        write_labels(vocab.frame_table(), args.labels_out)
        written = f" and {args.labels_out}"
    elapsed = time.perf_counter() - t0
    for note in vocab.source.get("notes", []):
        _out(f"note: {note}")
    for f in vocab.sources:
        n_seg = int((vocab.segment_file == vocab.file_index(f.name)).sum())
        _out(f"{f.name}: {f.n_frames} frames, {n_seg} segments")
    _out(f"{len(vocab.sources)} motion(s): {vocab.n_frames} frames, {vocab.n_segments} "
         f"segments ({result.segmentation.method})")
    _out(f"{vocab.n_primitives} primitives:")
    per_file = vocab.segment_file
    for p in vocab.primitives:
        split = ""
        if vocab.files:  # how many from each file: a shared primitive is in several
            counts = np.bincount(per_file[list(p.segments)], minlength=len(vocab.files))
            split = "  (" + ", ".join(f"{f.name} {int(c)}" for f, c in
                                      zip(vocab.files, counts, strict=True) if c) + ")"
        _out(f"  {p.id:3d}  {p.name:<16} {len(p.segments):3d} segments{split}")
    if vocab.unassigned:
        _out(f"  {len(vocab.unassigned)} segments fit no primitive (unassigned)")
    _out(f"{vocab.n_behaviors} behaviours:")
    for b in vocab.behaviors:
        seq = " -> ".join(str(p) for p in b.primitives)
        _out(f"  {b.id:3d}  {b.name:<16} {len(b.segments):3d} segments  primitives {seq}")
    if vocab.levels:
        _out(f"higher levels: {[int(lv.max()) + 1 for lv in vocab.levels]} groups")
    _out(f"wrote {args.output}{written} in {elapsed:.2f} s")
    return 0


def write_labels(table, path: str) -> None:
    """LABELS.csv of a frame table (:func:`core.vocab.vocabulary.labels_csv`), atomically."""
    from core.io import atomic_write_text
    from core.vocab.vocabulary import labels_csv

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, labels_csv(table))


def cmd_serve(args: argparse.Namespace) -> int:
    import os

    from app.config import Settings
    from app.server import serve

    settings = Settings(
        sessions=Path(args.sessions or os.environ.get("P2V_SESSIONS", "sessions")),
        host=args.host, port=args.port, viewer_port=args.viewer_port,
        token=args.token or os.environ.get("P2V_TOKEN") or None, workers=args.workers,
        cluster=args.cluster or os.environ.get("P2V_CLUSTER") or None,
        **({} if args.max_upload is None else {"max_upload": args.max_upload}))
    return serve(settings, demo=args.command == "demo")


def is_vocabulary(path: str) -> bool:
    """Whether ``path`` names a vocabulary rather than a motion: a ``.json``, or an ``.npz``
    holding the vocabulary's JSON document (the member "document" that
    :meth:`~core.vocab.vocabulary.Vocabulary.save` writes into the arrays beside the JSON,
    which makes that ``.npz`` a vocabulary by itself). Any other ``.npz`` is a motion; a
    file that is no zip at all is left to the motion reader to report."""
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        return True
    if suffix != ".npz":
        return False
    from core.vocab.vocabulary import DOCUMENT

    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return f"{DOCUMENT}.npy" in names or DOCUMENT in names


def _forward_models(path: str, progress: Callable[[float, str], None] | None = None):
    from core.errors import DataError
    from core.vocab.forward import ForwardModels
    from core.vocab.vocabulary import load_vocabulary

    report = progress or (lambda f, m: None)
    if Path(path).is_file() and not is_vocabulary(path):  # a missing one: load_vocabulary
        raise DataError(f"{path} is not a vocabulary: give the VOCAB.json that derive wrote, "
                        "or the VOCAB.npz beside it (it holds the whole vocabulary).")
    report(0.0, f"reading {Path(path).name}")
    vocab = load_vocabulary(path)
    report(0.1, f"fitting forward models of {vocab.n_primitives} primitives")
    return vocab, ForwardModels().fit(vocab)


def _observed(args: argparse.Namespace, vocab, path: str):
    """A motion as the vocabulary sees it (its channels, radians)."""
    from core.vocab.usecases import observe

    return observe(vocab, read_motion(args, path), name=path)


def _synthesis(args: argparse.Namespace, path: str, params
               ) -> tuple[Motion, str, bool]:
    """The motion of ``--primitive``/``--behavior`` of a vocabulary, what it is, and
    whether it reached its end region."""
    from core.errors import DataError
    from core.vocab.export import to_motion
    from core.vocab.usecases import synthesize

    vocab, models = _forward_models(path)
    start = None
    if args.start:
        path, _, frame = args.start.rpartition(":")
        if not path or not frame.lstrip("-").isdigit():
            raise DataError(f"--from takes MOTION:FRAME (e.g. walk.bvh:120); got {args.start!r}")
        obs = _observed(args, vocab, path)
        f = int(frame)
        if not -obs.n_frames <= f < obs.n_frames:
            raise DataError(f"frame {f} is outside {path} (0 to {obs.n_frames - 1}).")
        start = obs.values[f]
    if getattr(args, "at", None) is not None:  # adverbs (app.cli_skills)
        from app.cli_skills import adverb_synthesis

        synth = adverb_synthesis(models, args.primitive, args.at, start, params.frames)
        what = f"primitive {args.primitive} ({vocab.primitive_names[args.primitive]}) at " \
            f"{args.at}"
        return to_motion(synth.values, vocab), what, bool(synth.reached_end)
    synth = synthesize(models, primitive=args.primitive, behavior=args.behavior, start=start,
                       params=params)
    if args.primitive is not None:
        what = f"primitive {args.primitive} ({vocab.primitive_names[args.primitive]})"
    else:
        what = f"behaviour {args.behavior} ({vocab.behavior_names[args.behavior]})"
    return to_motion(synth.values, vocab), what, bool(synth.reached_end)


def cmd_synthesize(args: argparse.Namespace) -> int:
    from core.params import SynthesisParams

    motion, what, reached = _synthesis(args, args.vocab, from_args(SynthesisParams, args))
    save_motion(motion, args.output, units=args.out_units or "m", radians=args.out_radians)
    _out(f"wrote {args.output}: {what}, {motion.n_frames} frames "
         f"({motion.duration:.2f} s), end region " + ("reached" if reached else "not reached"))
    return 0


def _size(text: str) -> tuple[int, int]:
    from core.errors import DataError

    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit():
        raise DataError(f"--size takes WIDTHxHEIGHT (e.g. 640x480); got {text!r}")
    return int(w), int(h)


def cmd_render(args: argparse.Namespace) -> int:
    size = _size(args.size)
    with Progress("render") as bar:
        return _render(args, size, bar)


def _render(args: argparse.Namespace, size: tuple[int, int],
            bar: Callable[[float, str], None]) -> int:
    import numpy as np

    from core.errors import DataError
    from core.sim import load_humanoid, render_gif, render_mp4, retarget, track

    if is_vocabulary(args.input):
        if args.primitive is None and args.behavior is None:
            raise DataError(f"{args.input} is a vocabulary: give --primitive ID or --behavior ID "
                            "to say which skill to render.")
        from core.params import SynthesisParams

        args.start = None
        bar(0.0, "synthesising the skill")
        motion, what, _ = _synthesis(args, args.input, SynthesisParams(seed=args.seed))
    else:
        if args.primitive is not None or args.behavior is not None:
            raise DataError("--primitive and --behavior go with a vocabulary (VOCAB.json or "
                            "VOCAB.npz), not a motion file.")
        bar(0.0, f"reading {Path(args.input).name}")
        motion, what = read_motion(args, args.input), args.input
    a, b = _frame_range(args.frames, motion.n_frames)
    motion = motion.frames(a, b)
    bar(0.2, "loading the humanoid")
    model = load_humanoid(args.model) if args.model else load_humanoid()
    mapping = {}
    for item in args.map or ():
        src, sep, body = item.partition("=")
        if not sep or not src or not body:
            raise DataError(f"--map takes SOURCE_JOINT=HUMANOID_BODY (e.g. Hips=root); got "
                            f"{item!r}")
        mapping[src] = body
    bar(0.25, f"retargeting {motion.n_frames} frames")
    ref = retarget(model, motion, mapping=mapping or None)
    qpos = np.asarray(ref.qpos)
    note = "kinematic"
    if args.physics:
        bar(0.35, "tracking under physics")
        res = track(model, qpos, motion.fps, support=not args.no_support)
        qpos = np.asarray(res.qpos)
        note = f"physics, joint RMS {res.rms_total:.3f} rad, " + (
            "root supported" if not args.no_support else
            f"no support: fell after {res.fall_time:.2f} s" if res.fall_time is not None
            else "no support: stayed up")
    step = max(1, int(round(motion.fps / args.video_fps)))
    fps = motion.fps / step
    render = render_gif if args.output.lower().endswith(".gif") else render_mp4
    bar(0.5, f"rendering {len(qpos[::step])} frames at {size[0]}x{size[1]}")
    out = render(model, qpos[::step], fps, args.output, size=size, camera=args.camera)
    bar(1.0, f"wrote {Path(out).name}")
    _out(f"wrote {out}: {what}, {len(qpos[::step])} frames at {fps:g} fps, {size[0]}x{size[1]}"
         f" ({note})")
    return 0


def cmd_predict(args: argparse.Namespace) -> int:
    with Progress("predict") as bar:
        return _predict(args, bar)


def _predict(args: argparse.Namespace, bar: Callable[[float, str], None]) -> int:
    import numpy as np

    from core.params import PredictParams
    from core.vocab.usecases import predict_report

    params = from_args(PredictParams, args)
    vocab, models = _forward_models(args.vocab, bar)
    bar(0.5, f"reading {Path(args.motion).name}")
    obs = _observed(args, vocab, args.motion)
    f, k = args.frame, params.horizon.frames(obs.fps)
    bar(0.6, f"predicting {k} frames from frame {f}")
    rep = predict_report(models, obs.values, f, params, fps=obs.fps)
    bar(1.0, "done")
    note = ""
    if rep.held_out is not None:
        p = rep.held_out_primitive
        which = f"P{p}" if p is not None and p >= 0 else "unassigned"
        note = (f" (the vocabulary's own motion: models built without segment "
                f"{rep.held_out}, {which}, which holds frame {f}"
                + (f"; P{p} has no other instance, so its figure is in-sample)"
                   if rep.in_sample else ")"))
    span = f" ({params.horizon})" if params.horizon.unit == "s" else ""
    _out(f"{k}-frame{span} prediction from frame {f} of {args.motion}{note} (RMS over "
         "frames, radians):")
    for p in np.argsort(rep.errors):
        _out(f"  P{p:<3d} {vocab.primitive_names[p]:<20} {rep.errors[p]:.4f}")
    _out(f"  constant velocity          {rep.constant_velocity:.4f}")
    return 0


def cmd_classify(args: argparse.Namespace) -> int:
    from core.io import atomic_write_text
    from core.params import ClassifyParams
    from core.vocab.usecases import classify

    params = from_args(ClassifyParams, args)
    vocab, models = _forward_models(args.vocab)
    obs = _observed(args, vocab, args.motion)
    result = classify(models, obs.values, obs.fps, params)
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.output, result.csv())
    _out(f"wrote {args.output}: {obs.n_frames} frames in {result.runs} intervals "
         f"({params.method})")
    return 0


def _frame_range(text: str | None, n: int) -> tuple[int, int]:
    from core.errors import DataError

    if not text:
        return 0, n
    a, sep, b = text.partition(":")
    try:
        lo = int(a) if a else 0
        hi = int(b) if b else n
    except ValueError:
        raise DataError(f"--frames takes a:b (e.g. 0:300); got {text!r}") from None
    if not sep or not 0 <= lo < hi <= n:
        raise DataError(f"--frames {text!r} must lie within 0:{n}")
    return lo, hi


def cmd_make_session(args: argparse.Namespace) -> int:
    import time

    from core.capture.synth import make_session

    t0 = time.perf_counter()
    motion = read_motion(args, args.motion)
    frames = _frame_range(args.frames, motion.n_frames)
    with Progress("make-session") as bar:
        out = make_session(motion, args.output, cameras=args.cameras, size=_size(args.size),
                           frames=frames, progress=bar, light=args.light,
                           scale=args.scale, thickness=args.thickness,
                           remove=tuple(args.remove), holding=args.holding, masks=args.masks,
                           noise=args.noise, jpeg=args.jpeg, drift=args.drift, seed=args.seed,
                           antialias=args.antialias, jobs=args.jobs)
    images = args.cameras * (frames[1] - frames[0])
    elapsed = time.perf_counter() - t0
    _out(f"wrote {out}: {args.cameras} cameras, frames {frames[0]}:{frames[1]}"
         + ("" if args.masks else ", no masks (silhouettes from frames and plates)")
         + f"; {images} images in {elapsed:.1f} s ({elapsed / images:.3f} s each)")
    return 0


def cmd_carve(args: argparse.Namespace) -> int:
    import numpy as np

    from core.capture.session import open_session
    from core.capture.volumes import save_volumes
    from core.capturing import carve
    from core.params import CarveParams

    params = from_args(CarveParams, args)
    session = open_session(args.session)
    a, b = _frame_range(args.frames, session.n_frames)
    with Progress("carve") as bar:
        res = carve(session, params, frames=range(a, b), bounds=args.bounds, progress=bar)
    if res.bounds_from_hull:
        _out("capture volume from the hull: [" + ", ".join(
            "[" + ", ".join(f"{x:.4g}" for x in row) + "]" for row in res.bounds) + "]")
    save_volumes(list(res.volumes), list(res.frames), args.output)
    sizes = [len(v.points) for v in res.volumes if v is not None]
    empty = list(res.empty)
    _out(f"wrote {args.output}: {b - a} frames at {params.resolution}^3, voxel "
         f"{res.voxel_size * 1000:.1f} mm, {int(np.median(sizes)) if sizes else 0} "
         "voxels per frame (median)" + (f"; empty frames: {empty}" if empty else ""))
    return 0


def cmd_capture(args: argparse.Namespace) -> int:
    from core.capture.record import record_capture, save_record
    from core.capture.session import open_session
    from core.capturing import capture
    from core.params import CaptureParams

    params = from_args(CaptureParams, args)
    session = open_session(args.session)
    a, b = _frame_range(args.frames, session.n_frames)
    with cluster_executor(args.cluster) as executor, Progress("capture") as bar:
        result = capture(session, params, frames=range(a, b), progress=bar,
                         keep_intermediate=bool(args.keep_intermediate), executor=executor)
    save_motion(result.motion, args.output, units=args.out_units or "m")
    model = result.model
    chains = sorted(set(model.chains))
    _out(f"wrote {args.output}: {result.motion.n_frames} frames, a common model of "
         f"{model.n_joints} joints on {len(chains)} chains ({', '.join(chains)}), "
         f"{result.timings.get('wall', 0.0):.1f} s")
    for why in result.dropped:
        _out(f"  left out: {why}")
    bad = [(int(f), s) for f, s in zip(result.frames, result.status, strict=True) if s != "ok"]
    for f, why in bad[:10]:
        _out(f"  frame {f}: {why}")
    if len(bad) > 10:
        _out(f"  ... and {len(bad) - 10} more frames reported (their chains interpolated)")
    if args.keep_intermediate:
        path = Path(args.output).with_suffix(".capture.npz")
        save_record(record_capture(result), path)
        _out(f"wrote {path}: voxels, skeleton curves and the fitted model per frame")
    return 0


def cmd_convert_session(args: argparse.Namespace) -> int:
    from core.capture.session import open_session
    from core.capturing import write_session

    session = open_session(args.source)
    out = write_session(session, args.output)
    _out(f"wrote {out}: {len(session.cameras)} cameras, {session.n_frames} frame(s)")
    return 0


VOCAB_HELP = "vocabulary: the VOCAB.json derive wrote, or the VOCAB.npz beside it alone"
"""Help of the commands' vocabulary argument (see :func:`is_vocabulary`)."""


def add_cluster_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--cluster local:N | tcp://HOST:8786`` (the optional Dask extra, app.cluster)."""
    p.add_argument("--cluster", metavar="local:N|tcp://HOST:8786",
                   help=f"a Dask cluster: N worker processes here, or a running scheduler; "
                        f"{what} (needs pip install -e '.[cluster]')")


def _server_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; "
                   "any other needs --token)")
    p.add_argument("--port", type=int, default=8000, help="API and page port (0: any free)")
    p.add_argument("--viewer-port", type=int, default=8080, help="Viser viewer port (0: any)")
    p.add_argument("--sessions", help="sessions folder (default sessions/, or P2V_SESSIONS)")
    p.add_argument("--token", help="bearer token every API call must carry (or P2V_TOKEN)")
    p.add_argument("--workers", type=int, default=1, help="jobs running at once")
    add_cluster_option(p, "jobs run their frames and blocks there (or P2V_CLUSTER)")
    p.add_argument("--max-upload", type=int, default=None,
                   help="largest upload in bytes (default 128 MB: reading a motion file "
                        "takes up to ~30x its size in memory)")


def build_parser() -> argparse.ArgumentParser:
    from core.params import (
        CaptureParams,
        CarveParams,
        ClassifyParams,
        DeriveParams,
        PredictParams,
        SynthesisParams,
    )

    parser = argparse.ArgumentParser(prog="p2v", description="From a human performance to "
                                     "a robot skill vocabulary.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                help="what to do (p2v COMMAND -h: its options)")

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

    p = sub.add_parser(
        "derive", help="derive a behaviour vocabulary from one long motion, or one "
        "vocabulary from several", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Several motions (or a folder: every motion file in it, sorted) give one "
        "vocabulary:\nprimitives and behaviours shared across files, each file segmented "
        "on its own;\nno segment, temporal neighbour or transition runs from one file into "
        "the next.\nThe motions must be of one skeleton: channels are matched by name "
        "(another order is\nfine; when one motion's channels are a subset of the others', "
        "the vocabulary uses\nthose, with a note); otherwise derive refuses, naming the "
        "files and what differs.\nMotions at another frame rate are resampled to the "
        "first's, with a note.\nThe vocabulary's frames are those of the files one after "
        "another; its segment table\ngives each segment's file and frames in that file.")
    p.add_argument("motion", nargs="+", metavar="MOTION|DIR",
                   help="motion files (.amc .bvh .csv .npz), or folders of them")
    p.add_argument("-o", "--output", required=True, metavar="VOCAB.json",
                   help="vocabulary to write (its arrays go beside it as .npz)")
    p.add_argument("--labels-out", metavar="LABELS",
                   help="per-frame table frame,segment,primitive,behavior: for one motion "
                   "the file LABELS.csv; for several, one file per motion, frames counted "
                   "from 0 in each: the folder LABELS/NAME.labels.csv, or a pattern such "
                   "as labels/{name}.csv (NAME: the motion file's name without extension)")
    g = p.add_argument_group("derivation parameters (defaults work across inputs)")
    add_options(g, DeriveParams)
    add_cluster_option(p, "blocks of distances and geodesic searches run there")
    add_motion_options(p)
    p.set_defaults(func=cmd_derive)

    p = sub.add_parser("synthesize", help="motion from a primitive's or behaviour's flow field")
    p.add_argument("vocab", metavar="VOCAB", help=VOCAB_HELP)
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--primitive", type=int, metavar="ID",
                       help="synthesise this primitive (its id in the vocabulary)")
    which.add_argument("--behavior", type=int, metavar="ID",
                       help="synthesise this behaviour: its primitives in turn")
    p.add_argument("--from", dest="start", metavar="MOTION:FRAME",
                   help="start from this frame of a motion (default: the mean start posture)")
    add_options(p, SynthesisParams)
    p.add_argument("--at", metavar="U1,U2", help="with --primitive: its adverbs, coordinates "
                   "on its principal axes in standard deviations (e.g. 0.2,-0.5)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.bvh", help=".bvh .csv .npz")
    p.add_argument("--out-units", choices=tuple(UNITS), help="length unit of a .bvh output")
    p.add_argument("--out-radians", action="store_true", help="write CSV angles in radians")
    add_motion_options(p)
    p.set_defaults(func=cmd_synthesize)

    p = sub.add_parser("render", help="a motion or a skill on the MuJoCo humanoid, as MP4 or GIF")
    p.add_argument("input", metavar="MOTION|VOCAB", help="motion file, or a vocabulary "
                   "(VOCAB.json, or its VOCAB.npz alone) with --primitive/--behavior")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--primitive", type=int, metavar="ID",
                       help="with a vocabulary: render this primitive")
    which.add_argument("--behavior", type=int, metavar="ID",
                       help="with a vocabulary: render this behaviour")
    p.add_argument("-o", "--output", required=True, metavar="OUT.mp4", help=".mp4 or .gif")
    p.add_argument("--physics", action="store_true", help="PD tracking under physics")
    p.add_argument("--no-support", action="store_true",
                   help="with --physics: no root support; report when the humanoid falls")
    p.add_argument("--camera", help="a camera of the model (default: follow the root)")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    p.add_argument("--video-fps", type=float, default=30.0, help="frames per second of video")
    p.add_argument("--frames", metavar="a:b", help="frame range of the motion")
    p.add_argument("--model", metavar="MJCF", help="another MJCF humanoid")
    p.add_argument("--map", action="append", metavar="JOINT=BODY",
                   help="for non-CMU skeletons: match a source joint to a humanoid body "
                        "(repeatable; overrides the automatic matching)")
    p.add_argument("--seed", type=int, help="sample behaviour transitions with this seed")
    add_motion_options(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("predict", help="each primitive's prediction error from a frame")
    p.add_argument("vocab", metavar="VOCAB", help=VOCAB_HELP)
    p.add_argument("motion", help="motion file")
    p.add_argument("--frame", type=int, required=True,
                   help="predict from this frame, with the frames before it as recent motion")
    add_options(p, PredictParams)
    add_motion_options(p)
    p.set_defaults(func=cmd_predict)

    p = sub.add_parser("classify", help="label each frame with the primitive that models it")
    p.add_argument("vocab", metavar="VOCAB", help=VOCAB_HELP)
    p.add_argument("motion", help="motion file")
    add_options(p, ClassifyParams)
    p.add_argument("-o", "--output", required=True, metavar="LABELS.csv",
                   help="per-frame table frame,primitive,behavior")
    add_motion_options(p)
    p.set_defaults(func=cmd_classify)

    p = sub.add_parser("make-session", help="render a synthetic multi-camera session "
                       "(MuJoCo CMU humanoid) with ground truth")
    p.add_argument("motion", help="CMU .amc motion")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="session folder to write (new or empty)")
    p.add_argument("--cameras", type=int, default=8, help="cameras on the ring (default 8)")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    p.add_argument("--frames", metavar="a:b", help="frame range of the motion")
    p.add_argument("--light", choices=("fixed", "tracking", "shadowless"), default="fixed",
                   help="fixed: a light over the volume (plates match the frames, shadows "
                        "stay); tracking: the model's light following the subject; "
                        "shadowless: fixed, casting no shadow")
    p.add_argument("--scale", type=float, default=1.0, help="subject size, 0.8 to 1.2")
    p.add_argument("--thickness", type=float, default=1.0,
                   help="factor on the limbs' radii, 0.5 to 2")
    p.add_argument("--remove", action="append", default=[], metavar="BODY",
                   help="remove a body and its subtree (e.g. lradius: the left forearm and "
                        "hand); repeatable")
    p.add_argument("--holding", metavar="BODY", help="a 0.6 m stick held by this body "
                   "(e.g. rhand)")
    p.add_argument("--no-masks", dest="masks", action="store_false",
                   help="write no exact masks: capture must use the frames and plates")
    p.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                   help="Gaussian sensor noise in grey levels (frames and plates)")
    p.add_argument("--jpeg", type=int, metavar="QUALITY", help="write frames as JPEG")
    p.add_argument("--drift", type=float, default=0.0,
                   help="slow global light change: gain 1 +- drift over the session")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.add_argument("--antialias", dest="antialias", action="store_true", default=False,
                   help="multisample frames and plates (smooth edges, about twice the "
                        "time); the masks are the same")
    p.add_argument("--no-antialias", dest="antialias", action="store_false",
                   help="one sample a pixel (the default): each pixel the surface at its "
                        "centre, as in the masks")
    p.add_argument("--jobs", type=int, default=-1,
                   help="processes rendering cameras at once (default -1: one per core, "
                        "given 80 images or more each)")
    add_motion_options(p)
    p.set_defaults(func=cmd_make_session)

    p = sub.add_parser("carve", help="voxel carving (visual hull) of a session's frames")
    p.add_argument("session", help="session folder, or a Middlebury folder")
    p.add_argument("-o", "--output", required=True, metavar="VOLUMES.npz",
                   help="the carved volumes, one per frame")
    p.add_argument("--frames", metavar="a:b", help="frame range of the session (default all)")
    add_options(p, CarveParams)
    p.add_argument("--bounds", type=float, nargs=6,
                   metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
                   help="capture volume in metres (default: session.toml, else the volume "
                        "every camera sees)")
    p.set_defaults(func=cmd_carve)

    p = sub.add_parser("capture", help="markerless capture: a session's cameras to a skeleton "
                       "and its joint angles (BVH)")
    p.add_argument("session", help="session folder (cameras, calibration.toml, session.toml)")
    p.add_argument("-o", "--output", required=True, metavar="MOTION.bvh",
                   help=".bvh (or .csv .npz), session world frame")
    p.add_argument("--frames", metavar="a:b", help="frame range of the session (default all)")
    add_options(p, CaptureParams)
    p.add_argument("--keep-intermediate", action="store_true",
                   help="also write OUT.capture.npz: voxels, curves and model per frame")
    add_cluster_option(p, "frames run there, read from the session folder (shared storage)")
    p.add_argument("--units", dest="out_units", choices=tuple(UNITS),
                   help="length unit of the .bvh (default m; cm for tools that expect it)")
    p.set_defaults(func=cmd_capture)

    p = sub.add_parser("convert-session", help="write a Middlebury folder as a session folder")
    p.add_argument("source", help="Middlebury folder (*_par.txt and images)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="session folder to write (new or empty)")
    p.set_defaults(func=cmd_convert_session)

    from app.cli_skills import add_skill_commands  # perform, export

    add_skill_commands(sub, add_motion_options)

    p = sub.add_parser("serve", help="the web application: sessions page, API and 3D viewer")
    _server_options(p)
    p.set_defaults(func=cmd_serve)
    p = sub.add_parser("demo", help="the web application with the CMU 86_01 demo session")
    _server_options(p)
    p.set_defaults(func=cmd_serve)
    return parser


Command = Callable[[argparse.Namespace], int]


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; an error of p2v (core or app) is one line on stderr, exit status 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except P2V_ERRORS as e:
        sys.stderr.write(f"p2v {args.command}: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("p2v: interrupted\n")
        return 130
    except BrokenPipeError:  # the reader went away (| head): not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
