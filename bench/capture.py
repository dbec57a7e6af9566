"""Model-free capture (Chu, Jenkins and Mataric 2003) of synthetic sessions of CMU 86_01.

Renders the MuJoCo humanoid performing 86_01 (every 3rd frame, 40 fps) from a ring of 8
cameras, captures it at 128^3 with 8, 6 and 4 of the cameras, and reports: the common
model's structure, its joints matched to the humanoid's joints (Hungarian on the mean
distance over frames) with their position errors, the bad frames, NSS time per frame on one
core and the whole capture's wall time on 2 cores; then the hard cases (an empty frame, a
frame leaving the capture volume).

Run: MUJOCO_GL=egl python bench/capture.py [--frames 300] [--folder DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from bench._common import table  # noqa: E402
from core.capture.carve import Carver  # noqa: E402
from core.capture.errors import CaptureError  # noqa: E402
from core.capture.nss import NonlinearSphericalShells  # noqa: E402
from core.capture.pipeline import CaptureResult, capture  # noqa: E402
from core.capture.session import CaptureSession, open_session  # noqa: E402


def render(folder: Path, frames: int, step: int = 3) -> Path:
    """The 8-camera session of 86_01 (every ``step``-th frame), rendered once."""
    out = folder / "s8"
    if not (out / "calibration.toml").is_file():
        from bench._common import load_trial
        from core.capture.synth import make_session
        from core.motion import Motion

        m = load_trial("86_01")
        sub = Motion(m.values[::step][:frames], m.channels, m.fps / step, m.skeleton)
        make_session(sub, out, cameras=8)
    return out


def in_view(result: CaptureResult) -> np.ndarray:
    """(T,) frames whose subject was in view (not "outside"/"empty"): held poses after the
    subject walked away say nothing about the capture."""
    return np.array([not st.startswith(("outside", "empty")) for st in result.status])


def match(result: CaptureResult, gt) -> tuple[list[int], np.ndarray, np.ndarray, np.ndarray]:
    """Model joints matched to ground-truth bodies (Hungarian on mean distance over the
    frames in view). ``*_base`` joints sit at no offset from their parent (the same point)
    and are left out.

    Returns the evaluated model joints, the GT body of each, and their (T', J') errors of the
    fitted motion (forward kinematics of its skeleton) and of the chain positions, in [m].
    """
    from scipy.optimize import linear_sum_assignment

    keep = in_view(result)
    joints = [j for j, n in enumerate(result.model.names) if not n.endswith("_base")]
    truth = gt["joint_positions"][result.frames[keep]]  # (T', B, 3)
    fk = result.motion.positions()[keep][:, joints]  # (T', J', 3)
    pos = result.positions[keep][:, joints]
    cost = np.linalg.norm(fk[:, :, None] - truth[:, None], axis=3).mean(axis=0)  # (J', B)
    rows, cols = linear_sum_assignment(cost)
    order = np.empty(len(rows), dtype=np.int64)
    order[rows] = cols
    err_fk = np.linalg.norm(fk - truth[:, order], axis=2)
    err_pos = np.linalg.norm(pos - truth[:, order], axis=2)
    return joints, order, err_fk, err_pos


def structure(result: CaptureResult) -> str:
    m = result.model
    parts = []
    for chain in m.chain_names():
        n = sum(1 for c, peak in zip(m.chains, m.peaks, strict=True)
                if c == chain and np.isfinite(peak))  # found joints, not bases, hips, ends
        parts.append(f"{chain}:{n}")
    return " ".join(parts)


def nss_speed(session: CaptureSession, frames: list[int]) -> tuple[float, float]:
    """Median and max NSS seconds per frame, one core, at 128^3 (margin 0, as captured)."""
    carver = Carver(session.cameras, session.bounds, resolution=128, margin=0.0)
    nss = NonlinearSphericalShells()
    times = []
    for f in frames:
        v = carver.carve(session.masks(f))
        t = time.perf_counter()
        nss.fit(v.points, v.voxel_size)
        times.append(time.perf_counter() - t)
    return float(np.median(times)), float(np.max(times))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--step", type=int, default=3, help="every step-th frame of 86_01 (120 Hz)")
    ap.add_argument("--folder", help="where the session is rendered (kept)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    folder = Path(args.folder or tempfile.mkdtemp())
    t = time.perf_counter()
    s8 = open_session(render(folder, args.frames, args.step))
    t_render = time.perf_counter() - t
    gt = np.load(s8.root / "ground_truth.npz")
    names = gt["joint_names"]
    print(f"session: {s8.n_frames} frames of 86_01 (1 in {args.step}, {s8.fps:g} fps), "
          f"640x480, rendered/opened in {t_render:.0f} s; voxel edge at 128: "
          f"{float(np.max(s8.bounds[1] - s8.bounds[0])) / 128 * 1000:.1f} mm\n")
    rows, per_joint, res8 = [], [], None
    for n_cams, cams in ((8, list(range(8))), (6, [0, 1, 3, 4, 5, 7]), (4, [0, 2, 4, 6])):
        s = s8.subset(cams)
        try:
            res = capture(s, resolution=128, jobs=args.jobs)
        except CaptureError as e:
            rows.append([n_cams, f"failed: {e}", "", "", "", "", "", "", ""])
            continue
        joints, order, err_fk, err_pos = match(res, gt)
        ends = np.array([res.model.names[j].endswith("_end") for j in joints])
        rows.append([n_cams, structure(res), len(joints), len(res.bad_frames),
                     int((~in_view(res)).sum()), float(err_fk.mean() * 1000),
                     float(err_fk[:, ~ends].mean() * 1000),
                     float(err_pos[:, ~ends].mean() * 1000), res.timings["wall"]])
        if n_cams == 8:
            res8 = res
            for k, j in enumerate(joints):
                per_joint.append([res.model.names[j], str(names[order[k]]),
                                  float(err_fk[:, k].mean() * 1000),
                                  float(np.median(err_fk[:, k]) * 1000),
                                  float(err_pos[:, k].mean() * 1000),
                                  f"{res.model.peaks[j]:.2f}" if np.isfinite(res.model.peaks[j])
                                  else "-"])
    assert res8 is not None
    print("Capture at 128^3 (carving margin 0); errors over the frames in view, model joints "
          "matched to the humanoid's bodies (Hungarian), *_base joints (no offset) left out")
    print(table(["cameras", "chains:inner joints", "joints", "bad frames", "not in view",
                 "mean err [mm]", "w/o end sites [mm]", "chain pos. w/o ends [mm]",
                 f"wall, {args.jobs} procs [s]"], rows))
    print("\nPer joint, 8 cameras: error of the fitted motion (BVH skeleton) and of the "
          "chain positions it was fitted to")
    print(table(["joint", "matched GT body", "mean [mm]", "median [mm]", "chain pos. [mm]",
                 "density peak"], per_joint))
    reasons: dict[str, int] = {}
    for st in res8.status:
        if st != "ok":
            key = st if st.startswith(("outside", "empty")) else st.split(" (")[0]
            key = key.split(" cameras")[0]
            reasons[key] = reasons.get(key, 0) + 1
    print("\nBad frames, 8 cameras (their chains interpolated from the frames around)")
    print(table(["reason", "frames"], [[k, v] for k, v in sorted(reasons.items())]
                or [["none", 0]]))
    med, worst = nss_speed(s8, list(range(0, s8.n_frames, max(1, s8.n_frames // 30))))
    tm = res8.timings
    print("\nSpeed, 8 cameras, 128^3")
    print(table(["stage", "seconds"], [
        ["NSS per frame, one core, median (30 frames)", med],
        ["NSS per frame, one core, max", worst],
        ["carving lookup tables (once)", tm["lut"]], ["masks (sum over frames)", tm["masks"]],
        ["carve (sum)", tm["carve"]], ["NSS (sum)", tm["nss"]],
        ["kinematic (sum)", tm["kinematic"]], ["align", tm["align"]],
        ["common model", tm["model"]], ["reapply", tm["reapply"]],
        [f"wall, {s8.n_frames} frames, {args.jobs} processes", tm["wall"]]]))
    hard_cases(s8, gt, res8)


def hard_cases(s8: CaptureSession, gt, res8: CaptureResult) -> None:
    """An empty frame, the subject walking out of the capture volume, arms on the body."""

    @dataclasses.dataclass
    class Blank(CaptureSession):
        def masks(self, frame):
            ms = super().masks(frame)
            return [np.zeros_like(m) for m in ms] if frame == 5 else ms

    s = Blank(**{f.name: getattr(s8, f.name) for f in dataclasses.fields(s8)})
    res = capture(s, frames=range(40), jobs=2)
    # Leaving the volume: the side it walks towards moved to where its root is at frame 60,
    # so the subject walks out through it around frame 45.
    root = gt["joint_positions"][:, list(gt["joint_names"]).index("root")]
    walk = int(np.argmax(np.abs(root[80] - root[0])[:2]))
    box = s8.bounds.copy()
    sign = np.sign(root[80, walk] - root[0, walk])
    box[1 if sign > 0 else 0, walk] = root[60, walk]
    res_out = capture(s8, frames=range(100), jobs=2, bounds=box)
    out_count = sum(st.startswith("outside") for st in res_out.status)
    cut_count = sum("cut by the edge" in st for st in res_out.status)
    touching = sum("touching the body" in st for st in res8.status)
    print("\nHard cases")
    print(table(["case", "outcome"], [
        ["frame 5 of 0-39 has blank masks", res.status[5]],
        ["  its joints interpolated, finite", str(bool(np.isfinite(res.positions[5]).all()))],
        [f"volume's {'xy'[walk]} side at the root's frame-60 place, frames 0-99",
         f"{out_count} frames outside, {cut_count} with chains cut, "
         f"first bad: {min(res_out.bad_frames, default=None)}"],
        ["  joints finite in every frame", str(bool(np.isfinite(res_out.positions).all()))],
        ["arm not found (against the body), 8 cameras", f"{touching} frames interpolated"]]))


if __name__ == "__main__":
    main()
