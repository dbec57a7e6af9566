"""Silhouettes from frames and background plates, against the exact (segmentation) masks.

Renders CMU 86_01 frames 600:690 on the MuJoCo humanoid with one nuisance at a time
(``make_session`` options), computes the silhouettes from the frames and plates with the
plate stage (:func:`core.capture.silhouettes.plate_mask`: shadow, reflection, noise and
gain aware) and with the plain colour difference (:func:`background_mask`), and reports the
mask IoU with the exact masks (median and 5th percentile over cameras x frames). Then end
to end: an 8-camera 640x480 session with sensor noise, captured from its exact masks and
again from its frames and plates only; MPJPE of every captured joint but the end sites,
matched one-to-one to the humanoid's bodies (Hungarian on the mean distance over frames).
Last, the per-camera plausibility check, with one camera given another camera's plate.

Run: MUJOCO_GL=egl python bench/silhouettes.py [--folder DIR] [--step 3] [--skip-capture]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from bench._common import load_trial, table  # noqa: E402
from core.capture.session import open_session  # noqa: E402
from core.capture.silhouettes import background_mask, plate_mask  # noqa: E402
from core.motion import Motion  # noqa: E402

FRAMES = (600, 690)
"""Frames of 86_01 (120 Hz) rendered: walking with the arms swinging."""

NUISANCES = [
    ("none (shadowless light)", {"light": "shadowless"}),
    ("shadows (fixed light, default)", {}),
    ("noise 3", {"noise": 3.0}),
    ("noise 8", {"noise": 8.0}),
    ("jpeg 70", {"jpeg": 70}),
    ("drift 0.2", {"drift": 0.2}),
    ("holding a stick (rhand)", {"holding": "rhand"}),
    ("all: noise 3, jpeg 70, drift 0.2, stick", {"noise": 3.0, "jpeg": 70, "drift": 0.2,
                                                 "holding": "rhand"}),
    ("tracking light (the old default)", {"light": "tracking"}),
]


def clip(step: int) -> Motion:
    m = load_trial("86_01")
    a, b = FRAMES
    return Motion(m.values[a:b:step], m.channels, m.fps / step, m.skeleton)


def render(folder: Path, name: str, motion: Motion, cameras: int, **options) -> Path:
    from core.capture.synth import make_session

    out = folder / name
    if not (out / "calibration.toml").is_file():
        shutil.rmtree(out, ignore_errors=True)
        make_session(motion, out, cameras=cameras, size=(640, 480), **options)
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(int((a | b).sum()), 1))


def mask_table(folder: Path, step: int) -> None:
    import cv2

    motion = clip(step)
    rows = []
    t_new, t_old, n_masks = 0.0, 0.0, 0
    for label, options in NUISANCES:
        key = "iou_" + "_".join(f"{k}{v}" for k, v in options.items()) if options else "iou_fixed"
        s = open_session(render(folder, key, motion, 4, **options))
        plates = [cv2.imread(str(s.root / f"{c.name}_background.png")) for c in s.cameras]
        frames = [sorted((s.root / c.name).iterdir()) for c in s.cameras]
        new, old = [], []
        for f in range(s.n_frames):
            exact = s.masks(f)  # the session's masks folders
            for c in range(len(s.cameras)):
                img = cv2.imread(str(frames[c][f]))
                t = time.perf_counter()
                new.append(iou(plate_mask(img, plates[c]), exact[c]))
                t_new += time.perf_counter() - t
                t = time.perf_counter()
                old.append(iou(background_mask(img, plates[c]), exact[c]))
                t_old += time.perf_counter() - t
                n_masks += 1
        rows.append([label, float(np.median(new)), float(np.percentile(new, 5)),
                     float(np.median(old)), float(np.percentile(old, 5))])
    print(f"Mask IoU against the exact masks, 86_01 frames {FRAMES[0]}:{FRAMES[1]} every "
          f"{step}th ({motion.n_frames} frames) x 4 cameras, 640x480")
    print(table(["nuisance", "plate_mask median", "plate_mask p5", "background_mask median",
                 "background_mask p5"], rows))
    print(f"time per mask: plate_mask {t_new / n_masks * 1000:.0f} ms, background_mask "
          f"{t_old / n_masks * 1000:.0f} ms\n")


def mpjpe(result, gt) -> tuple[float, int]:
    """Mean [mm] over frames and joints (end sites left out) of the captured motion's
    forward kinematics against the humanoid bodies matched one-to-one, and the joint count."""
    from scipy.optimize import linear_sum_assignment

    names = result.motion.joints
    fk = result.motion.positions()  # (T, J, 3)
    joints = [j for j, n in enumerate(names) if not n.endswith("_end")]
    truth = gt["joint_positions"][result.frames]  # (T, B, 3)
    p = fk[:, joints]
    cost = np.linalg.norm(p[:, :, None] - truth[:, None], axis=3).mean(axis=0)  # (J, B)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].mean() * 1000), len(joints)


def end_to_end(folder: Path, step: int, noise: float) -> None:
    from core.capture.errors import CaptureError
    from core.capture.pipeline import capture

    motion = clip(step)
    with_masks = render(folder, f"e2e_step{step}_noise{noise:g}", motion, 8, noise=noise)
    frames_only = folder / f"e2e_step{step}_noise{noise:g}_frames"
    if not frames_only.is_dir():
        shutil.copytree(with_masks, frames_only, ignore=shutil.ignore_patterns("*_masks"))
    gt = np.load(with_masks / "ground_truth.npz")
    rows, errs = [], {}
    import core.capture.session as session_module

    for label, path, stage, tol in (
            ("exact masks", with_masks, plate_mask, 0),
            ("frames + plates (plate_mask)", frames_only, plate_mask, 0),
            ("frames + plates (plate_mask), carving tolerance 1", frames_only, plate_mask, 1),
            ("frames + plates (old background_mask)", frames_only, background_mask, 0)):
        s = open_session(path)
        t = time.perf_counter()
        session_module.plate_mask = stage  # the forked workers inherit it
        try:
            res = capture(s, resolution=128, jobs=2, tolerance=tol)
        except CaptureError as e:
            rows.append([label, f"failed: {e}", "", "", ""])
            continue
        finally:
            session_module.plate_mask = plate_mask
        err, n = mpjpe(res, gt)
        errs[label] = err
        rows.append([label, err, n, len(res.bad_frames), time.perf_counter() - t])
    print(f"End to end: 86_01 frames {FRAMES[0]}:{FRAMES[1]} every {step}th "
          f"({motion.n_frames} frames), 8 cameras 640x480, sensor noise {noise:g}; "
          "capture(resolution=128, jobs=2)")
    print(table(["silhouettes", "MPJPE [mm] (FK, no end sites)", "joints", "bad frames",
                 "wall [s]"], rows))
    if "exact masks" in errs and "frames + plates (plate_mask)" in errs:
        diff = errs["frames + plates (plate_mask)"] - errs["exact masks"]
        print(f"difference (frames with plate_mask - exact masks): {diff:+.1f} mm\n")
    check_table(frames_only)


def check_table(session_dir: Path) -> None:

    from core.capture.cameras import Camera
    from core.capture.silhouettes import check_silhouettes

    s = open_session(session_dir)
    rows = [[c.camera, "ok" if c.ok else "FLAGGED", c.area, c.relative_area, c.reason]
            for c in s.check_silhouettes()]
    frames = list(range(0, s.n_frames, max(1, s.n_frames // 7)))
    masks = [s.masks(f) for f in frames]
    centre = s.bounds.mean(axis=0)
    # Failures the check should name: a dead camera (black frames: all darker than any
    # shadow), and a camera calibrated with another lens's focal length (twice its own).
    dead = [[np.ones_like(m) if i == 2 else m for i, m in enumerate(row)] for row in masks]
    c = s.cameras[5]
    k = c.matrix.copy()
    k[0, 0] *= 2
    k[1, 1] *= 2
    wrong = list(s.cameras)
    wrong[5] = Camera(c.name, c.size, k, c.distortions, c.rotation, c.translation)
    for label, ms, cams, i in ((f"{s.cameras[2].name}: black frames", dead, s.cameras, 2),
                               (f"{c.name}: focal length x2 in calibration", masks, wrong, 5)):
        chk = check_silhouettes(ms, cams, centre)[i]
        rows.append([label, "ok" if chk.ok else "FLAGGED", chk.area, chk.relative_area,
                     chk.reason])
    print("Plausibility check of the frames-only session (CaptureSession.check_silhouettes), "
          "then two broken cameras")
    print(table(["camera", "verdict", "median area", "area / others (dist. corrected)",
                 "reason"], rows))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--folder", help="where the sessions are rendered (kept, reused)")
    ap.add_argument("--step", type=int, default=3, help="every step-th frame, end to end")
    ap.add_argument("--mask-step", type=int, default=9, help="every step-th frame, IoU table")
    ap.add_argument("--noise", type=float, default=3.0, help="sensor noise, end to end")
    ap.add_argument("--skip-capture", action="store_true")
    ap.add_argument("--skip-masks", action="store_true")
    args = ap.parse_args()
    folder = Path(args.folder or tempfile.mkdtemp())
    folder.mkdir(parents=True, exist_ok=True)
    if not args.skip_masks:
        mask_table(folder, args.mask_step)
    if not args.skip_capture:
        end_to_end(folder, args.step, args.noise)


if __name__ == "__main__":
    main()
