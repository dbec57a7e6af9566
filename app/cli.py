"""The ``p2v`` command line: thin commands over ``core``."""

from __future__ import annotations

import argparse
import json
import sys
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

from app.progress import Progress
from core.errors import CoreError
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


def cmd_derive(args: argparse.Namespace) -> int:
    import time

    from core.vocab.derive import VocabularyLearner

    t0 = time.perf_counter()
    motion = read_motion(args, args.motion)
    channels = None if args.channels is None else [c.strip() for c in args.channels.split(",")
                                                   if c.strip()]
    learner = VocabularyLearner(
        method=args.method, n_samples=args.n, n_neighbors=args.k, c_ctn=args.c_ctn,
        c_atn=args.c_atn, c_offset=args.c_offset, ctn_support=args.ctn_support,
        max_shift_s=args.max_shift, gap=args.gap,
        threshold=args.threshold, min_run_s=args.min_run, refine_s=args.refine,
        behaviors=args.behaviors, share=args.share, extent_weight=args.extent_weight,
        entry_s=args.entry, channels=channels, n_jobs=args.jobs)
    with Progress("derive") as bar:
        learner.fit(motion, progress=bar, source={"file": Path(args.motion).name})
    vocab = learner.vocabulary_
    vocab.save(args.output)
    if args.labels_out:
        write_labels(vocab.frame_table(), args.labels_out)
    elapsed = time.perf_counter() - t0
    _out(f"{args.motion}: {motion.n_frames} frames, {vocab.n_segments} segments "
         f"({learner.segmentation_.method})")
    _out(f"{vocab.n_primitives} primitives:")
    for p in vocab.primitives:
        _out(f"  {p.id:3d}  {p.name:<16} {len(p.segments):3d} segments")
    if vocab.unassigned:
        _out(f"  {len(vocab.unassigned)} segments fit no primitive (unassigned)")
    _out(f"{vocab.n_behaviors} behaviours:")
    for b in vocab.behaviors:
        seq = " -> ".join(str(p) for p in b.primitives)
        _out(f"  {b.id:3d}  {b.name:<16} {len(b.segments):3d} segments  primitives {seq}")
    if vocab.levels:
        _out(f"higher levels: {[int(lv.max()) + 1 for lv in vocab.levels]} groups")
    _out(f"wrote {args.output}" + (f" and {args.labels_out}" if args.labels_out else "")
         + f" in {elapsed:.2f} s")
    return 0


def write_labels(table, path: str) -> None:
    """LABELS.csv of a frame table (:func:`core.vocab.vocabulary.labels_csv`), atomically."""
    from core.io._text import atomic_write_text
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
    from core.errors import DataError
    from core.vocab.features import repair_nans, rotation_vector_joints, vocabulary_features

    motion = repair_nans(read_motion(args, path))
    feats = vocabulary_features(motion, vocab.params.get("channels"),
                                rotation_vectors=rotation_vector_joints(vocab.channels))
    missing = [c for c in vocab.channels if c not in feats.channels]
    if missing:
        raise DataError(f"{path} lacks the vocabulary's channels {missing[:5]}; classify "
                        "motions of the same skeleton.")
    return feats.select(vocab.channels)


def _synthesis(args: argparse.Namespace, path: str, limit: int | None
               ) -> tuple[Motion, str, bool]:
    """The motion of ``--primitive``/``--behavior`` of a vocabulary, what it is, and
    whether it reached its end region."""
    from core.vocab.export import to_motion

    vocab, models = _forward_models(path)
    start = None
    if args.start:
        path, _, frame = args.start.rpartition(":")
        if not path or not frame.lstrip("-").isdigit():
            from core.errors import DataError

            raise DataError(f"--from takes MOTION:FRAME (e.g. walk.bvh:120); got {args.start!r}")
        obs = _observed(args, vocab, path)
        f = int(frame)
        if not -obs.n_frames <= f < obs.n_frames:
            from core.errors import DataError

            raise DataError(f"frame {f} is outside {path} (0 to {obs.n_frames - 1}).")
        start = obs.values[f]
    if args.primitive is not None:
        synth = models.synthesize(args.primitive, start, limit)
        what = f"primitive {args.primitive} ({vocab.primitive_names[args.primitive]})"
    else:
        synth = models.synthesize_behavior(args.behavior, start, limit, seed=args.seed,
                                           mode="sample" if args.seed is not None else "likely")
        what = f"behaviour {args.behavior} ({vocab.behavior_names[args.behavior]})"
    return to_motion(synth.values, vocab), what, bool(synth.reached_end)


def cmd_synthesize(args: argparse.Namespace) -> int:
    motion, what, reached = _synthesis(args, args.vocab, args.frames)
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
        args.start = None
        bar(0.0, "synthesising the skill")
        motion, what, _ = _synthesis(args, args.input, None)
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

    from core.errors import DataError

    vocab, models = _forward_models(args.vocab, bar)
    bar(0.5, f"reading {Path(args.motion).name}")
    obs = _observed(args, vocab, args.motion)
    f, k = args.frame, args.horizon
    if not 1 <= f < obs.n_frames - k:
        raise DataError(f"--frame must leave {k} frames after it and one before: 1 to "
                        f"{obs.n_frames - k - 1}; got {f}.")
    note = ""
    s = int(vocab.frame_table()[f, 1]) if f < vocab.n_frames else -1
    if s >= 0 and obs.values.shape == vocab.features.shape \
            and np.allclose(obs.values, vocab.features):
        # The vocabulary's own motion: its models would remember what follows frame f.
        # Predict with models built without the segment holding it, as for new motion.
        p = int(vocab.primitive_labels[s])
        bar(0.6, f"refitting the forward models without segment {s}")
        models = type(models)(**models.get_params()).fit(
            vocab, [x for x in range(vocab.n_segments) if x != s])
        alone = p >= 0 and int(np.sum(vocab.primitive_labels == p)) == 1
        which = f"P{p}" if p >= 0 else "unassigned"
        note = (f" (the vocabulary's own motion: models built without segment {s}, {which}, "
                f"which holds frame {f}"
                + (f"; P{p} has no other instance, so its figure is in-sample)" if alone
                   else ")"))
    bar(0.9, f"predicting {k} frames from frame {f}")
    pred = models.predict(obs.values[f], k, previous=obs.values[max(0, f - models.history):f])
    bar(1.0, "done")
    truth = obs.values[f + 1:f + 1 + k]
    cv = obs.values[f] + np.arange(1, k + 1)[:, None] * (obs.values[f] - obs.values[f - 1])
    err = np.sqrt(np.mean(np.sum((pred - truth) ** 2, axis=2), axis=1))
    _out(f"{k}-frame prediction from frame {f} of {args.motion}{note} (RMS over frames, "
         "radians):")
    for p in np.argsort(err):
        _out(f"  P{p:<3d} {vocab.primitive_names[p]:<20} {err[p]:.4f}")
    _out(f"  constant velocity          {np.sqrt(np.mean(np.sum((cv - truth) ** 2, axis=1))):.4f}")
    return 0


def cmd_classify(args: argparse.Namespace) -> int:
    from core.io._text import atomic_write_text

    vocab, models = _forward_models(args.vocab)
    obs = _observed(args, vocab, args.motion)
    prims = models.classify(obs.values, method=args.method)
    behs = models.classify_behaviors(obs.values, obs.fps, prims)
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    lines = ["frame,primitive,behavior"] + [f"{t},{int(p)},{int(b)}"
                                            for t, (p, b) in enumerate(zip(prims, behs,
                                                                          strict=True))]
    atomic_write_text(args.output, "\n".join(lines) + "\n")
    runs = 1 + int((prims[1:] != prims[:-1]).sum())
    _out(f"wrote {args.output}: {obs.n_frames} frames in {runs} intervals ({args.method})")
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

    from core.capture.carve import Carver
    from core.capture.errors import EmptyVolumeError
    from core.capture.pipeline import session_bounds
    from core.capture.session import open_session
    from core.capture.volumes import save_volumes

    session = open_session(args.session)
    a, b = _frame_range(args.frames, session.n_frames)
    if args.bounds:
        bounds = np.array(args.bounds, dtype=float).reshape(2, 3)
    elif session.bounds is not None:
        bounds = session.bounds
    else:
        bounds = session_bounds(session, range(a, b))
        _out("capture volume from the hull: [" + ", ".join(
            "[" + ", ".join(f"{x:.4g}" for x in row) + "]" for row in bounds) + "]")
    carver = Carver(session.cameras, bounds, resolution=args.resolution,
                    tolerance=args.tolerance)
    volumes, empty = [], []
    with Progress("carve") as bar:
        for k, f in enumerate(range(a, b)):
            try:
                volumes.append(carver.carve(session.masks(f)))
            except EmptyVolumeError:
                volumes.append(None)
                empty.append(f)
            bar((k + 1) / (b - a), f"frame {f}")
    save_volumes(volumes, list(range(a, b)), args.output)
    sizes = [len(v.points) for v in volumes if v is not None]
    _out(f"wrote {args.output}: {b - a} frames at {args.resolution}^3, voxel "
         f"{carver.fine.voxel_size * 1000:.1f} mm, {int(np.median(sizes)) if sizes else 0} "
         "voxels per frame (median)" + (f"; empty frames: {empty}" if empty else ""))
    return 0


def cmd_capture(args: argparse.Namespace) -> int:
    from core.capture.pipeline import capture
    from core.capture.record import record_capture, save_record
    from core.capture.session import open_session

    session = open_session(args.session)
    a, b = _frame_range(args.frames, session.n_frames)
    with Progress("capture") as bar:
        result = capture(session, frames=range(a, b), resolution=args.resolution,
                         jobs=args.jobs, progress=bar,
                         keep_intermediate=bool(args.keep_intermediate), track=args.track,
                         **({} if args.smooth is None else {"smooth_s": args.smooth}))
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
    import shutil

    import cv2

    from core.capture.cameras import write_calibration
    from core.capture.session import open_session

    session = open_session(args.source)
    out = Path(args.output)
    if out.exists() and any(out.iterdir()):
        from core.errors import DataError

        raise DataError(f"{out} exists and is not empty; choose a new folder.")
    tmp = out.parent / f".{out.name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for i, cam in enumerate(session.cameras):
        (tmp / cam.name).mkdir()
        (tmp / f"{cam.name}_masks").mkdir()
        for f in range(session.n_frames):
            cv2.imwrite(str(tmp / cam.name / f"{f + 1:06d}.png"), session.image(i, f))
        for f in range(session.n_frames):
            cv2.imwrite(str(tmp / f"{cam.name}_masks" / f"{f + 1:06d}.png"),
                        session.masks(f)[i].astype("uint8") * 255)
    write_calibration(session.cameras, tmp / "calibration.toml")
    if out.exists():
        out.rmdir()
    tmp.rename(out)
    _out(f"wrote {out}: {len(session.cameras)} cameras, {session.n_frames} frame(s)")
    return 0


VOCAB_HELP = "vocabulary: the VOCAB.json derive wrote, or the VOCAB.npz beside it alone"
"""Help of the commands' vocabulary argument (see :func:`is_vocabulary`)."""


def _server_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; "
                   "any other needs --token)")
    p.add_argument("--port", type=int, default=8000, help="API and page port (0: any free)")
    p.add_argument("--viewer-port", type=int, default=8080, help="Viser viewer port (0: any)")
    p.add_argument("--sessions", help="sessions folder (default sessions/, or P2V_SESSIONS)")
    p.add_argument("--token", help="bearer token every API call must carry (or P2V_TOKEN)")
    p.add_argument("--workers", type=int, default=1, help="jobs running at once")
    p.add_argument("--max-upload", type=int, default=None,
                   help="largest upload in bytes (default 128 MB: reading a motion file "
                        "takes up to ~30x its size in memory)")


def build_parser() -> argparse.ArgumentParser:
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

    p = sub.add_parser("derive", help="derive a behaviour vocabulary from one long motion")
    p.add_argument("motion", help="motion file: .amc .bvh .csv .npz")
    p.add_argument("-o", "--output", required=True, metavar="VOCAB.json",
                   help="vocabulary to write (its arrays go beside it as .npz)")
    p.add_argument("--labels-out", metavar="LABELS.csv",
                   help="per-frame table frame,segment,primitive,behavior")
    g = p.add_argument_group("derivation parameters (defaults work across inputs)")
    g.add_argument("--method", default="auto", choices=("auto", "kcs", "angles", "zfunction"),
                   help="segmentation (auto: KCS with a skeleton, else KCS on groups of "
                   "channels that move together: angles)")
    g.add_argument("--n", type=int, default=50, help="frames per normalised segment")
    g.add_argument("--k", type=int, default=5, help="ST-Isomap neighbours")
    g.add_argument("--c-ctn", type=float, default=10.0, help="common temporal neighbour factor")
    g.add_argument("--c-atn", type=float, default=50.0,
                   help="adjacent temporal neighbour factor at the behaviour level")
    g.add_argument("--c-offset", type=float, default=1.0,
                   help="offset of non-spatial temporal neighbours (median neighbour distances)")
    g.add_argument("--ctn-support", type=int, default=2,
                   help="spatial neighbours a pair of common temporal neighbours must share "
                   "(0: the published relation)")
    g.add_argument("--max-shift", type=float, default=0.1, metavar="SECONDS",
                   help="segments are compared with their ends moved by up to this much, "
                   "the closest fit counting (0: as cut, as published)")
    g.add_argument("--gap", type=float, default=0.5,
                   help="sweep-and-prune gap in median neighbour distances")
    g.add_argument("--threshold", type=float, help="absolute sweep-and-prune threshold")
    g.add_argument("--min-run", type=float, default=2.0, help="shortest behaviour run [s]")
    g.add_argument("--refine", type=float, default=0.5,
                   help="how far behaviour boundaries may move to the best frame [s]")
    g.add_argument("--behaviors", choices=("windows", "meta"), default="windows",
                   help="behaviours from windowed posture statistics (default) or the "
                   "published meta-level spatio-temporal Isomap of the primitive sequence")
    g.add_argument("--share", type=float, default=1.0,
                   help="windows: behaviours whose primitive histograms overlap this much "
                   "(Bhattacharyya coefficient) are one; 1 joins none")
    g.add_argument("--extent-weight", type=float, default=0.5,
                   help="windows: a channel counts in proportion to the body beyond its "
                   "joint up to this share of the median joint's; 0 counts all alike")
    g.add_argument("--entry", type=float, default=1.0,
                   help="a behaviour starts where frames resembling neither neighbour begin, "
                   "when they last at least this long [s] (sitting down, standing up); 0: off")
    g.add_argument("--channels", help="comma-separated channel names or patterns "
                   "(default: every joint angle plus root.pitch,root.roll)")
    g.add_argument("--jobs", type=int, default=1, help="processes (-1: one per core)")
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
    p.add_argument("--frames", type=int, help="frame limit")
    p.add_argument("--seed", type=int, help="sample behaviour transitions with this seed")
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
    p.add_argument("--horizon", type=int, default=10, help="frames ahead (default 10)")
    add_motion_options(p)
    p.set_defaults(func=cmd_predict)

    p = sub.add_parser("classify", help="label each frame with the primitive that models it")
    p.add_argument("vocab", metavar="VOCAB", help=VOCAB_HELP)
    p.add_argument("motion", help="motion file")
    p.add_argument("--method", choices=("window", "kalman"), default="window",
                   help="window: prediction errors over a sliding window (default); kalman: "
                        "each primitive's Kalman filter, frame by frame")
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
    p.add_argument("--resolution", type=int, default=128,
                   help="voxels along the longest side (default 128)")
    p.add_argument("--tolerance", type=int, default=0,
                   help="cameras that may reject a voxel without carving it")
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
    p.add_argument("--resolution", type=int, default=128, help="voxels along the longest side")
    p.add_argument("--frames", metavar="a:b", help="frame range of the session (default all)")
    p.add_argument("--jobs", type=int, default=1, help="processes for the per-frame stages")
    p.add_argument("--smooth", type=float, metavar="SECONDS",
                   help="low-pass the joint positions over time with a Gaussian this wide "
                        "before fitting angles (default 0.05; 0 for none)")
    p.add_argument("--track", action="store_true",
                   help="follow a chain a frame lacks from the frames around it into that "
                        "frame's skeleton curve before interpolating it")
    p.add_argument("--keep-intermediate", action="store_true",
                   help="also write OUT.capture.npz: voxels, curves and model per frame")
    p.add_argument("--units", dest="out_units", choices=tuple(UNITS),
                   help="length unit of the .bvh (default m; cm for tools that expect it)")
    p.set_defaults(func=cmd_capture)

    p = sub.add_parser("convert-session", help="write a Middlebury folder as a session folder")
    p.add_argument("source", help="Middlebury folder (*_par.txt and images)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="session folder to write (new or empty)")
    p.set_defaults(func=cmd_convert_session)

    p = sub.add_parser("serve", help="the web application: sessions page, API and 3D viewer")
    _server_options(p)
    p.set_defaults(func=cmd_serve)
    p = sub.add_parser("demo", help="the web application with the CMU 86_01 demo session")
    _server_options(p)
    p.set_defaults(func=cmd_serve)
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
    except BrokenPipeError:  # the reader went away (| head): not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
