"""A behaviour vocabulary derived from captured motion against one derived from the original.

Renders the MuJoCo humanoid performing the whole of CMU 86_01 (every 4th frame, 30 fps,
320x240) from a ring of 8 cameras widened to hold the whole walk, captures it model-free at
128^3 (``core.capture.pipeline.capture``), derives a vocabulary with the default
``VocabularyLearner`` from the captured motion and from the original (120 fps, and
subsampled to 30 fps the same way), and scores each against the human labels (120 fps
frames; a 30 fps frame t stands for the original frames 4t .. 4t+3, so its behaviour is
repeated 4 times and scored at 120 fps).

Issue #7's target: captured accuracy within 0.1 of the original's.

Run: MUJOCO_GL=egl python bench/capture_vocab.py [--folder DIR] [--recapture]
[--also 160,192,224]   (the
session and the captured motion are kept in DIR and reused; rendering takes ~25 min on a
busy 2-core machine, capture ~20 s on 2 processes, deriving seconds)

A diagnostic row refits the humanoid's true joint positions with the captured skeleton
(the capture's last step, ``reapply``, given exact positions): a capture without position
error, which separates the capture's error from the vocabulary's handling of the captured
(z-up, differently named) skeleton.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from bench._common import LABELS, load_trial, table  # noqa: E402
from core.evaluate.score import load_labels, score_trial  # noqa: E402
from core.motion import Motion  # noqa: E402
from core.vocab.derive import VocabularyLearner  # noqa: E402

STEP = 4  # 120 fps -> 30 fps
SIZE = (320, 240)
# The walk of 86_01 spans x -1.6..2.4 m, y -0.6..0.8 m: the default ring (2.5-4 m around
# the origin, 45 deg) loses it in several views, so the ring is centred on the walk and
# moved out.
RING = {"radius": (4.5, 5.5), "target": (0.4, 0.1, 0.9), "fovy_deg": 55.0}


def subsample(motion: Motion, step: int = STEP) -> Motion:
    return Motion(motion.values[::step], motion.channels, motion.fps / step, motion.skeleton)


def render(folder: Path, step: int = STEP) -> Path:
    """The 8-camera session of the whole of 86_01 (every ``step``-th frame), rendered once."""
    out = folder / "s8"
    if not (out / "calibration.toml").is_file():
        from core.capture.synth import make_session

        if out.exists():  # an interrupted render
            import shutil

            shutil.rmtree(out)
        last = [0.0]

        def progress(f: float, msg: str) -> None:
            if f - last[0] >= 0.1 or f >= 1.0:
                last[0] = f
                print(f"  rendering: {msg}", flush=True)

        make_session(subsample(load_trial("86_01"), step), out, cameras=8, size=SIZE,
                     progress=progress, **RING)
    return out


def refit_ground_truth(result, gt) -> Motion:
    """The humanoid's true joint positions fitted with the captured skeleton, as the
    capture's last step (``reapply``) fits its own: a capture without position error.

    Captured joints are matched to the humanoid's bodies (Hungarian on the mean distance);
    ``*_base`` joints (no offset) take their parent's position.
    """
    from scipy.optimize import linear_sum_assignment

    from core.capture.reapply import reapply

    names = result.model.names
    truth = gt["joint_positions"][result.frames]  # (T, B, 3)
    joints = [j for j, n in enumerate(names) if not n.endswith("_base")]
    fk = result.motion.positions()[:, joints]
    cost = np.linalg.norm(fk[:, :, None] - truth[:, None], axis=3).mean(axis=0)
    rows, cols = linear_sum_assignment(cost)
    pos = np.empty_like(result.positions)
    for r, c in zip(rows, cols, strict=True):
        pos[:, joints[r]] = truth[:, c]
    for j, n in enumerate(names):
        if n.endswith("_base"):
            pos[:, j] = pos[:, result.model.parents[j]]

    class Exact:  # the common model, its joints placed at the true positions
        def __getattr__(self, key: str) -> object:
            return getattr(result.model, key)

        def positions(self, aligned: object, snap: float = 0.05) -> np.ndarray:
            return pos

    return reapply(Exact(), None, result.motion.fps, smooth_s=0.0)[0]


def captured(folder: Path, jobs: int, again: bool = False, resolution: int = 128
             ) -> tuple[Motion, Motion | None, dict[str, str]]:
    """The captured motion, the ground truth refitted with its skeleton (None if that
    failed) and some facts of the capture; kept as ``captured*.npz`` next to the session."""
    from core.io import load_motion, save_motion

    tag = "" if resolution == 128 else f"_{resolution}"
    path, path_gt = folder / f"captured{tag}.npz", folder / f"captured{tag}_gt.npz"
    info_path = folder / f"captured{tag}_info.txt"
    if path.is_file() and info_path.is_file() and not again:
        info = dict(line.split("=", 1) for line in info_path.read_text().splitlines())
        return load_motion(path), load_motion(path_gt) if path_gt.is_file() else None, info
    from core.capture.pipeline import capture
    from core.capture.session import open_session

    session = open_session(render(folder))
    res = capture(session, resolution=resolution, jobs=jobs)
    info = {"bad": str(len(res.bad_frames)), "wall": f"{res.timings['wall']:.0f}",
            "joints": str(res.motion.skeleton.n_joints)}
    save_motion(res.motion, path)
    path_gt.unlink(missing_ok=True)
    refit = None
    try:
        refit = refit_ground_truth(res, np.load(session.root / "ground_truth.npz"))
        save_motion(refit, path_gt)
    except Exception as e:  # noqa: BLE001 - a diagnostic row only
        print(f"(refitting the ground truth failed: {e})")
    info_path.write_text("".join(f"{k}={v}\n" for k, v in info.items()))
    return res.motion, refit, info


def to_label_frames(frame_behaviors: np.ndarray, step: int, n_frames: int) -> np.ndarray:
    """Behaviour per original (120 fps) frame from one per ``step``-th frame."""
    out = np.repeat(np.asarray(frame_behaviors), step)[:n_frames]
    if out.size < n_frames:  # the last few original frames take the last subsampled one
        out = np.concatenate([out, np.full(n_frames - out.size, out[-1])])
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--folder", help="where the session and the captured motion are kept")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--recapture", action="store_true",
                    help="capture again even if the folder holds a captured motion")
    ap.add_argument("--also", default="",
                    help="more capture resolutions to score, e.g. 160,192,224 (each captured "
                    "once and kept in the folder)")
    args = ap.parse_args()
    also = [int(r) for r in args.also.split(",") if r.strip()]
    folder = Path(args.folder or tempfile.mkdtemp())
    folder.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    render(folder)
    t_render = time.perf_counter() - t
    made = args.recapture or not (folder / "captured_info.txt").is_file()
    t = time.perf_counter()
    cap, refit, info = captured(folder, args.jobs, args.recapture)
    t_capture = time.perf_counter() - t
    labels = load_labels(LABELS, "86_01")
    original = load_trial("86_01")
    sources = [("original 120 fps", original, 1), ("original 30 fps", subsample(original), STEP),
               ("captured 30 fps", cap, STEP)]
    if refit is not None:
        sources.append(("true positions, captured skeleton", refit, STEP))
    for r in also:
        sources.append((f"captured 30 fps at {r}^3", captured(folder, args.jobs, args.recapture,
                                                              r)[0], STEP))
    rows, scores = [], {}
    for name, motion, step in sources:
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                vocab = VocabularyLearner().fit(motion).vocabulary_
            except Exception as e:  # noqa: BLE001 - reported in the table
                rows.append([name, motion.n_frames, f"failed: {e}", "", "", "", "", "", ""])
                continue
        t_derive = time.perf_counter() - t
        pred = to_label_frames(vocab.frame_behaviors, step, labels.frames)
        # Scored at 120 fps: the boundary tolerance (0.25 s) is in the labels' frames.
        s = score_trial(pred, labels, 120.0)
        scores[name] = s
        rows.append([name, motion.n_frames, vocab.n_segments, vocab.n_primitives,
                     vocab.n_behaviors, s["accuracy"], s["nmi"], s["boundary_f1"], t_derive])
    print(f"session: 86_01, {cap.n_frames} frames (1 in {STEP}, 30 fps), 8 cameras "
          f"{SIZE[0]}x{SIZE[1]}, ring {RING}; rendered or found in {t_render:.0f} s; captured "
          f"at 128^3: {info.get('joints')} joints, {info.get('bad')} bad (interpolated) frames, "
          f"capture wall {info.get('wall')} s on {args.jobs} processes (this run: "
          f"{t_capture:.0f} s, captured motion {'made' if made else 'reused'})\n")
    print("Behaviour vocabulary (VocabularyLearner defaults) against the human labels of "
          "86_01, scored at 120 fps (transition windows left out of accuracy and NMI)")
    print(table(["source", "frames", "segments", "primitives", "behaviours", "accuracy", "NMI",
                 "bnd F1", "derive [s]"], rows))
    diff = []
    for src, ref in (("captured 30 fps", "original 120 fps"),
                     ("captured 30 fps", "original 30 fps"),
                     ("true positions, captured skeleton", "original 30 fps")):
        if ref in scores and src in scores:
            a, b = scores[src], scores[ref]
            d = [a[k] - b[k] for k in ("accuracy", "nmi", "boundary_f1")]
            diff.append([f"{src} - {ref}", *d, "yes" if d[0] >= -0.1 else "no"])
    print("(true positions, captured skeleton: a diagnostic, the humanoid's true joint positions "
          "fitted with the captured skeleton, i.e. a capture without position error)")
    if diff:
        print("\nDifference (issue #7: accuracy within 0.1 of the original's)")
        print(table(["", "accuracy", "NMI", "bnd F1", "target met"], diff))


if __name__ == "__main__":
    main()
