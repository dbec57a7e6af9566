import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core.capture.cameras import Camera
from core.capture.carve import Carver, VoxelGrid, carve_naive
from core.capture.errors import CaptureError, EmptyVolumeError

R = 0.5  # sphere radius [m]


def axis_cameras(distance=20.0, size=(300, 300), focal=4000.0):
    """Six nearly orthographic cameras looking at the origin along +-x, +-y, +-z."""
    cams = []
    for i, fwd in enumerate([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1),
                             (0, 0, -1)]):
        f = np.array(fwd, dtype=float)
        up = np.array([0, 0, 1.0]) if abs(f[2]) < 0.5 else np.array([0, 1.0, 0])
        right = np.cross(f, up)
        down = np.cross(f, right)
        rot = np.stack([right, down, f])
        pos = -f * distance
        cams.append(Camera(f"c{i}", size, [[focal, 0, size[0] / 2], [0, focal, size[1] / 2],
                                           [0, 0, 1]], np.zeros(5),
                           Rotation.from_matrix(rot).as_rotvec(), -rot @ pos))
    return cams


def sphere_masks(cams, radius=R):
    masks = []
    for c in cams:
        w, h = c.size
        v, u = np.mgrid[0:h, 0:w]
        centre = c.project(np.zeros((1, 3)))[0]
        r_px = c.matrix[0, 0] * radius / np.linalg.norm(c.centre)
        masks.append((u + 0.5 - centre[0]) ** 2 + (v + 0.5 - centre[1]) ** 2 <= r_px**2)
    return masks


def sphere_surface(n=4000, seed=0):
    p = np.random.default_rng(seed).normal(size=(n, 3))
    return R * p / np.linalg.norm(p, axis=1, keepdims=True)


BOUNDS = [[-0.6] * 3, [0.6] * 3]


def test_sphere_from_six_silhouettes():
    cams = axis_cameras()
    vol = Carver(cams, BOUNDS, resolution=64).carve(sphere_masks(cams))
    occ = vol.occupancy()
    ijk = np.round((sphere_surface() - vol.grid.origin) / vol.voxel_size).astype(int)
    assert occ[tuple(ijk.T)].mean() >= 0.99  # the hull holds the sphere
    ratio = len(vol.points) * vol.voxel_size**3 / (4 / 3 * np.pi * R**3)
    # Three silhouette cylinders intersect in 8(2 - sqrt 2) r^3, 1.12 times the sphere.
    assert 1.0 < ratio < 1.35


def test_lookup_tables_match_projecting_every_voxel():
    cams = axis_cameras()
    masks = sphere_masks(cams)
    carver = Carver(cams, BOUNDS, resolution=32, margin=0.0)
    fast = carver.carve(masks).indices
    slow = carve_naive(cams, carver.fine, masks)
    np.testing.assert_array_equal(fast, slow)


def test_tolerance_forgives_a_bad_mask():
    cams = axis_cameras()
    masks = sphere_masks(cams)
    masks[0] = np.zeros_like(masks[0])  # one camera sees nothing
    with pytest.raises(EmptyVolumeError, match="no voxel survived"):
        Carver(cams, BOUNDS, resolution=32).carve(masks)
    vol = Carver(cams, BOUNDS, resolution=32, tolerance=1).carve(masks)
    assert len(vol.points) > 100


def test_bad_masks_and_parameters():
    cams = axis_cameras()
    carver = Carver(cams, BOUNDS, resolution=32)
    with pytest.raises(CaptureError, match=r"camera 'c0': mask is 10x10, the calibration says "
                                           r"300x300"):
        carver.carve([np.zeros((10, 10), bool)] + sphere_masks(cams)[1:])
    with pytest.raises(CaptureError, match="5 masks for 6 cameras"):
        carver.carve(sphere_masks(cams)[1:])
    with pytest.raises(CaptureError, match="multiple of 4"):
        Carver(cams, BOUNDS, resolution=30)
    with pytest.raises(CaptureError, match="min < max"):
        VoxelGrid.covering([[0, 0, 0], [1, 0, 1]], 8)


def test_hull_bounds_fit_the_subject_not_the_search_box():
    """A 0.3 m sphere off-centre in a 1.4 m box: the hull's box holds the sphere with a
    margin of a few coarse voxels, not the whole search box."""
    from core.capture.carve import hull_bounds

    cams = axis_cameras()
    centre = np.array([0.3, -0.2, 0.1])
    masks = []
    for c in cams:
        w, h = c.size
        v, u = np.mgrid[0:h, 0:w]
        p = c.project(centre[None])[0]
        r_px = c.matrix[0, 0] * 0.3 / float(c.depth(centre[None])[0])
        masks.append((u + 0.5 - p[0]) ** 2 + (v + 0.5 - p[1]) ** 2 <= r_px**2)
    box = hull_bounds(cams, [masks], [[-0.7] * 3, [0.7] * 3], resolution=64)
    coarse = 1.4 / 64
    assert np.all(box[0] <= centre - 0.3) and np.all(box[1] >= centre + 0.3)
    assert np.all(box[0] >= centre - 0.3 - 5 * coarse)
    assert np.all(box[1] <= centre + 0.3 + 5 * coarse)
    with pytest.raises(EmptyVolumeError):
        hull_bounds(cams, [[np.zeros_like(m) for m in masks]], BOUNDS)
