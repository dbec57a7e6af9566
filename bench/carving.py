"""Voxel carving: the Middlebury dino against its silhouettes and published bounding box;
synthetic 8-camera sessions of CMU 86_01 against the humanoid's own geometry; speed of the
lookup-table carver against projecting every voxel every frame (and Open3D when installed).

Run: MUJOCO_GL=egl python bench/carving.py [--frames 30]   (renders a session first)
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from bench._common import ROOT, table  # noqa: E402
from core.capture.carve import Carver, carve_naive  # noqa: E402
from core.capture.session import open_session  # noqa: E402

DINO = ROOT / "tests" / "data" / "middlebury_dino"
TIGHT = np.array([[-0.061897, -0.018874, -0.057845], [0.010897, 0.068227, 0.015495]])


def reprojection_iou(cam, volume, mask) -> float:
    """IoU of the hull's image (voxels splatted at their footprint) with the silhouette."""
    uv = np.floor(cam.project(volume.points)).astype(int)
    w, h = cam.size
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    img = np.zeros((h, w), np.uint8)
    img[uv[ok, 1], uv[ok, 0]] = 1
    r = int(np.ceil(np.mean(np.diag(cam.matrix)[:2]) * volume.voxel_size
                    / np.median(cam.depth(volume.points)))) + 1
    img = cv2.morphologyEx(img, cv2.MORPH_CLOSE, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
    img = img.astype(bool)
    return float((img & mask).sum() / (img | mask).sum())


def _ious(cams, points, voxel_size, masks) -> list[float]:
    from core.capture.carve import Volume

    vol = Volume(points, voxel_size, None, np.arange(len(points)))  # type: ignore[arg-type]
    return [reprojection_iou(c, vol, m) for c, m in zip(cams, masks, strict=True)]


def dino_rows() -> list[list[object]]:
    """p2v's carver (as ``p2v carve DIR`` runs it, with and without the published box)
    against a plain carver (every voxel centre projected, in the published box), IoU of
    each view's projected hull with the data set's recipe silhouette (threshold 0.19,
    dilate 10, erode 7; ``threshold_mask``'s defaults)."""
    from core.capture.pipeline import session_bounds

    s = open_session(DINO)
    masks = s.masks(0)
    rows = []
    t = time.perf_counter()
    hull_box = session_bounds(s)
    t_box = time.perf_counter() - t
    for name, box, extra in (("p2v carve, published tight box", TIGHT, 0.0),
                             ("p2v carve DIR (box from the hull)", hull_box, t_box)):
        t = time.perf_counter()
        carver = Carver(s.cameras, box, resolution=128)
        t_lut = time.perf_counter() - t + extra
        t = time.perf_counter()
        vol = carver.carve(masks)
        t_carve = time.perf_counter() - t
        ious = _ious(s.cameras, vol.points, vol.voxel_size, masks)
        rows.append([name, len(s.cameras), len(vol.points), float(np.median(ious)), min(ious),
                     t_lut, t_carve])
    from core.capture.carve import VoxelGrid

    grid = VoxelGrid.covering(TIGHT, 128)
    t = time.perf_counter()
    keep = carve_naive(s.cameras, grid, masks)
    t_plain = time.perf_counter() - t
    ious = _ious(s.cameras, grid.centres(keep), grid.voxel_size, masks)
    rows.append(["plain carver (peer), tight box", len(s.cameras), len(keep),
                 float(np.median(ious)), min(ious), 0.0, t_plain])
    return rows


def _inside(points: np.ndarray, model, data) -> np.ndarray:
    """(N,) points inside any humanoid geom (analytic tests in each geom's frame)."""
    import mujoco

    hit = np.zeros(len(points), dtype=bool)
    for g in np.flatnonzero(model.geom_bodyid > 0):
        local = (points - data.geom_xpos[g]) @ data.geom_xmat[g].reshape(3, 3)
        size = model.geom_size[g]
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            inside = np.linalg.norm(local, axis=1) <= size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            z = np.clip(local[:, 2], -size[1], size[1])
            inside = np.linalg.norm(local - np.stack([0 * z, 0 * z, z], 1), axis=1) <= size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            inside = np.sum((local / size) ** 2, axis=1) <= 1
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            inside = (np.linalg.norm(local[:, :2], axis=1) <= size[0]) & \
                (np.abs(local[:, 2]) <= size[1])
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            inside = np.all(np.abs(local) <= size, axis=1)
        else:
            continue
        hit |= inside
    return hit


def _surface_points(model, data, rng, per_geom: int = 400) -> np.ndarray:
    """Points on the humanoid's surface: samples near each geom, kept where they sit on
    the boundary of the union (inside, with a neighbour 5 mm out outside)."""
    pts = []
    for g in np.flatnonzero(model.geom_bodyid > 0):
        r = float(np.max(model.geom_rbound[g]))
        p = data.geom_xpos[g] + rng.uniform(-r, r, size=(per_geom * 20, 3))
        pts.append(p)
    p = np.concatenate(pts)
    inside = _inside(p, model, data)
    p = p[inside]
    normal = rng.normal(size=p.shape)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    on_edge = ~_inside(p + 0.005 * normal, model, data)
    return p[on_edge]


def synthetic_rows(frames: int, folder: Path, cameras: int) -> tuple[list, list]:
    import mujoco

    from core.capture.synth import load_humanoid
    from core.io import load_motion

    session_dir = folder / f"s{cameras}"
    if not (session_dir / "calibration.toml").is_file():
        from core.capture.synth import make_session

        motion = load_motion(ROOT / "sessions" / "demo" / "86_01.amc")
        make_session(motion, session_dir, cameras=cameras, frames=(0, frames * 10))
    s = open_session(session_dir)
    gt = np.load(session_dir / "ground_truth.npz")
    model = load_humanoid()
    data = mujoco.MjData(model)
    carver = Carver(s.cameras, s.bounds, resolution=128)
    rng = np.random.default_rng(0)
    contained, ratios, t_lut, t_naive = [], [], [], []
    for f in range(0, s.n_frames, 10):
        masks = s.masks(f)
        t = time.perf_counter()
        vol = carver.carve(masks)
        t_lut.append(time.perf_counter() - t)
        t = time.perf_counter()
        carve_naive(s.cameras, carver.fine, masks)
        t_naive.append(time.perf_counter() - t)
        data.qpos[:] = gt["qpos"][f]
        mujoco.mj_kinematics(model, data)
        surf = _surface_points(model, data, rng)
        occ = vol.occupancy()
        ijk = np.round((surf - carver.fine.origin) / carver.fine.voxel_size).astype(int)
        ok = np.all((ijk >= 0) & (ijk < np.array(carver.fine.shape)), axis=1)
        hit = np.zeros(len(surf), bool)
        hit[ok] = occ[tuple(ijk[ok].T)]
        contained.append(hit.mean())
        lo, hi = vol.points.min(0) - 0.05, vol.points.max(0) + 0.05
        sample = rng.uniform(lo, hi, size=(400_000, 3))
        body = _inside(sample, model, data).mean() * np.prod(hi - lo)
        ratios.append(len(vol.points) * vol.voxel_size**3 / body)
    quality = [[cameras, len(contained), float(np.min(contained)), float(np.mean(contained)),
                float(np.max(ratios)), float(np.mean(ratios))]]
    lut_fps = 1 / float(np.median(t_lut))
    naive_fps = 1 / float(np.median(t_naive))
    speed = [[cameras, f"{s.cameras[0].size[0]}x{s.cameras[0].size[1]}", "p2v lookup tables",
              lut_fps, lut_fps / naive_fps],
             [cameras, f"{s.cameras[0].size[0]}x{s.cameras[0].size[1]}",
              "project every voxel", naive_fps, 1.0]]
    try:
        import open3d as o3d
    except ImportError:
        o3d = None
    if o3d is None:
        speed.append([cameras, "", "Open3D carve_silhouette", "not installed", ""])
    else:
        b = carver.bounds
        ext = b[1] - b[0]
        times = []
        for f in range(0, s.n_frames, 10):
            masks = s.masks(f)
            t = time.perf_counter()
            grid = o3d.geometry.VoxelGrid.create_dense(
                origin=b[0], color=[0.5, 0.5, 0.5], voxel_size=carver.fine.voxel_size,
                width=ext[0], height=ext[1], depth=ext[2])
            for c, m in zip(s.cameras, masks, strict=True):
                par = o3d.camera.PinholeCameraParameters()
                par.intrinsic = o3d.camera.PinholeCameraIntrinsic(c.size[0], c.size[1],
                                                                  c.matrix)
                ext_m = np.eye(4)
                ext_m[:3, :3] = c.R_cam_world
                ext_m[:3, 3] = c.translation
                par.extrinsic = ext_m
                grid.carve_silhouette(o3d.geometry.Image(m.astype(np.float32)), par,
                                      keep_voxels_outside_image=True)
            times.append(time.perf_counter() - t)
        o3d_fps = 1 / float(np.median(times))
        speed.append([cameras, f"{s.cameras[0].size[0]}x{s.cameras[0].size[1]}",
                      "Open3D VoxelGrid.carve_silhouette", o3d_fps, o3d_fps / naive_fps])
        speed.append(["", "", "p2v / Open3D", lut_fps / o3d_fps, ""])
    return quality, speed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=20, help="frames carved (every 10th)")
    ap.add_argument("--folder", help="where to render the synthetic sessions (kept)")
    args = ap.parse_args()
    folder = Path(args.folder or tempfile.mkdtemp())
    print("Middlebury dino, 128^3: projected hull vs the recipe silhouettes")
    print(table(["carver", "views", "voxels", "IoU median", "IoU min", "box + LUT [s]",
                 "carve [s]"], dino_rows()))
    quality, speed = synthetic_rows(args.frames, folder, 8)
    print("\nSynthetic sessions of 86_01 (MuJoCo humanoid), 128^3")
    print(table(["cameras", "frames", "surface contained min", "mean", "volume ratio max",
                 "mean"], quality))
    print("\nCarving speed, one process, median over frames")
    print(table(["cameras", "size", "method", "frames/s", "ratio"], speed))


if __name__ == "__main__":
    main()
