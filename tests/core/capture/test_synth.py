"""A tiny synthetic session: the MuJoCo humanoid from two cameras (needs EGL or OSMesa)."""

import numpy as np
import pytest

from core.capture.carve import Carver
from core.capture.session import open_session
from core.io import load_motion

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def session(tmp_path_factory, amc_01):
    from core.capture.synth import make_session

    out = tmp_path_factory.mktemp("synth") / "s"
    make_session(load_motion(amc_01), out, cameras=3, size=(160, 120), frames=(0, 2))
    return out


def test_the_session_has_frames_masks_calibration_and_ground_truth(session):
    names = sorted(p.name for p in session.iterdir())
    assert {"calibration.toml", "ground_truth.npz", "session.toml", "cam1", "cam1_masks",
            "cam1_background.png"} <= set(names)
    s = open_session(session)
    assert s.n_frames == 2 and len(s.cameras) == 3 and s.bounds is not None
    masks = s.masks(0)
    assert all(0.01 < m.mean() < 0.5 for m in masks)  # a person, not the whole frame
    gt = np.load(session / "ground_truth.npz")
    assert gt["joint_positions"].shape[:2] == (2, len(gt["joint_names"]))


def test_the_humanoid_projects_inside_its_masks(session):
    s = open_session(session)
    gt = np.load(session / "ground_truth.npz")
    joints = gt["joint_positions"][0]
    for cam, mask in zip(s.cameras, s.masks(0), strict=True):
        uv = np.floor(cam.project(joints)).astype(int)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < cam.size[0]) & (uv[:, 1] >= 0) & \
            (uv[:, 1] < cam.size[1])
        assert ok.all()
        assert mask[uv[:, 1], uv[:, 0]].mean() > 0.9


def test_carving_the_session_holds_the_joints(session):
    s = open_session(session)
    vol = Carver(s.cameras, s.bounds, resolution=64).carve(s.masks(1))
    joints = np.load(session / "ground_truth.npz")["joint_positions"][1]
    occ = vol.occupancy()
    ijk = np.round((joints - vol.grid.origin) / vol.voxel_size).astype(int)
    assert occ[tuple(ijk.T)].mean() > 0.9


@pytest.fixture(scope="module")
def variants(tmp_path_factory, motion_01):
    """2 cameras, 160x120, 3 frames of 86_01 (the arms away from the body): the default
    subject, the same holding a stick, and one missing its left forearm and lower left leg
    written without masks as JPEG, and the old tracking light."""
    from core.capture.synth import make_session

    root = tmp_path_factory.mktemp("variants")
    common = {"cameras": 2, "size": (160, 120), "frames": (600, 603)}
    out = {}
    for name, kw in (("base", {}), ("stick", {"holding": "rhand"}),
                     ("amputee", {"remove": ["lradius", "ltibia"], "masks": False,
                                  "jpeg": 80, "noise": 2.0, "drift": 0.1}),
                     ("tracking", {"light": "tracking"})):
        out[name] = make_session(motion_01, root / name, **common, **kw)
    return out


def test_removed_bodies_leave_the_ground_truth(variants):
    base = list(np.load(variants["base"] / "ground_truth.npz")["joint_names"])
    gt = np.load(variants["amputee"] / "ground_truth.npz")
    names = list(gt["joint_names"])
    gone = {"lradius", "lwrist", "lhand", "lfingers", "lthumb", "ltibia", "lfoot", "ltoes"}
    assert set(names) == set(base) - gone
    assert gt["joint_positions"].shape == (3, len(names), 3)
    assert "stick_ends" not in gt


def test_no_masks_jpeg_frames_and_options_in_session_toml(variants):
    import tomllib

    root = variants["amputee"]
    assert not list(root.glob("*_masks"))
    assert sorted(p.name for p in (root / "cam1").iterdir()) == \
        ["000001.jpg", "000002.jpg", "000003.jpg"]
    meta = tomllib.loads((root / "session.toml").read_text())
    assert meta["synthetic"]["remove"] == ["lradius", "ltibia"]
    assert meta["synthetic"]["masks"] is False and meta["synthetic"]["jpeg"] == 80
    assert "remove=('lradius', 'ltibia')" in meta["notes"]
    s = open_session(root)  # frames + plates: the plate stage
    assert all(0.005 < m.mean() < 0.4 for m in s.masks(1))


def test_holding_a_stick_adds_foreground_outside_the_body(variants):
    base, stick = open_session(variants["base"]), open_session(variants["stick"])
    gt = np.load(variants["stick"] / "ground_truth.npz")
    assert list(gt["joint_names"]) == \
        list(np.load(variants["base"] / "ground_truth.npz")["joint_names"])
    ends = gt["stick_ends"]  # (T, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1), 0.6)
    added = 0
    for a, b in zip(base.masks(0), stick.masks(0), strict=True):
        assert not (a & ~b).any()  # the same pose: the body's pixels stay
        added += (b & ~a).sum()
    assert added > 30  # and the stick adds some (in one view it is mostly behind the body)


def test_fixed_light_plate_matches_the_frames_away_from_the_subject(variants):
    """Pixels more than 15 px from the subject that differ from the plate by > 3 grey
    levels: a few with the fixed light (its long shadow), half the image with tracking."""
    import cv2

    diffs = {}
    for name in ("base", "tracking"):
        root = variants[name]
        s = open_session(root)
        near = cv2.dilate(s.masks(2)[0].astype(np.uint8), np.ones((31, 31))) > 0
        frame = cv2.imread(str(root / "cam1" / "000003.png")).astype(float)
        plate = cv2.imread(str(root / "cam1_background.png")).astype(float)
        diffs[name] = (np.abs(frame - plate).max(axis=2) > 3)[~near].mean()
    assert diffs["base"] < 0.05  # only the shadow and the reflection reach that far
    assert diffs["tracking"] > 0.3  # the light followed the subject: the floor changed


def test_a_bad_body_name_lists_the_bodies(tmp_path, motion_01):
    from core.capture.errors import CaptureError
    from core.capture.synth import make_session

    with pytest.raises(CaptureError, match=r"bodies \['lforearm'\] are not bodies of the "
                                           r"humanoid. Available: \['root', 'lhipjoint', "):
        make_session(motion_01, tmp_path / "x", cameras=2, size=(64, 48), frames=(0, 1),
                     remove=["lforearm"])
    assert not (tmp_path / "x").exists()
    with pytest.raises(CaptureError, match=r"scale must be in \[0.8, 1.2\]; got 2"):
        make_session(motion_01, tmp_path / "x", scale=2)


def test_scale_and_thickness_change_the_subject():
    from core.capture.synth import SessionOptions, load_humanoid

    base = load_humanoid()
    big = load_humanoid(options=SessionOptions(scale=1.2, thickness=0.5))
    i = base.body("ltibia").id
    np.testing.assert_allclose(big.body_pos[i], 1.2 * base.body_pos[i])
    g = base.geom("ltibia").id
    assert big.geom_size[g][0] == pytest.approx(base.geom_size[g][0] * 1.2 * 0.5)
    assert big.geom_size[g][1] == pytest.approx(base.geom_size[g][1] * 1.2)


def test_make_session_flags_parse_and_a_bad_body_exits_2(tmp_path, amc_01, capsys):
    from app.cli import build_parser, main

    args = build_parser().parse_args([
        "make-session", str(amc_01), "-o", str(tmp_path / "s"), "--light", "tracking",
        "--scale", "0.9", "--thickness", "1.5", "--remove", "lradius", "--remove", "ltibia",
        "--holding", "rhand", "--no-masks", "--noise", "3", "--jpeg", "70", "--drift", "0.2",
        "--no-antialias", "--jobs", "2"])
    assert (args.light, args.scale, args.thickness, args.remove, args.holding, args.masks,
            args.noise, args.jpeg, args.drift, args.antialias, args.jobs) == \
        ("tracking", 0.9, 1.5, ["lradius", "ltibia"], "rhand", False, 3.0, 70, 0.2, False, 2)
    defaults = build_parser().parse_args(["make-session", str(amc_01), "-o", "x"])
    assert (defaults.light, defaults.masks, defaults.remove, defaults.jpeg,
            defaults.antialias, defaults.jobs) == ("fixed", True, [], None, False, -1)
    assert build_parser().parse_args(["make-session", str(amc_01), "-o", "x",
                                      "--antialias"]).antialias is True
    code = main(["make-session", str(amc_01), "-o", str(tmp_path / "s"), "--cameras", "2",
                 "--size", "64x48", "--frames", "0:1", "--remove", "lforearm"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("p2v make-session: error: bodies ['lforearm'] are not bodies of "
                          "the humanoid. Available: ['root', ")


def test_a_window_of_the_view_renders_the_same_pixels(motion_01):
    """Only the window the subject, its shadow and its reflection fall in is rendered into
    the plate: outside it the whole view equals the plate, inside within rounding; a whole
    view is what MuJoCo's own renderer gives but for a few specks of the floor shadowing
    itself (shadow acne: the floor is left out of the shadow map), the masks (segmentation
    of the whole view, read whole or in part) are exactly its."""
    from core.capture.synth import (
        FIXED_LIGHT_POS,
        SessionOptions,
        _changed_points,
        _geom_corners,
        _Renderer,
        _session_model,
        _window,
        humanoid_qpos,
        load_humanoid,
        ring_cameras,
    )

    opt = SessionOptions()
    cams = ring_cameras(3, (160, 120))
    model = _session_model(cams, opt)  # as make_session renders: fewer triangles, 1 sample
    qpos = humanoid_qpos(load_humanoid(options=opt, stick=False), motion_01.frames(600, 700))
    data = mujoco.MjData(model)
    geoms = np.flatnonzero(model.geom_bodyid > 0)
    ours = _Renderer(model)
    theirs = mujoco.Renderer(model, 120, 160)
    theirs.enable_segmentation_rendering()
    try:
        plates = []
        data.qpos[:] = qpos[0]
        data.qpos[2] = -100.0
        mujoco.mj_forward(model, data)
        for c in cams:
            ours.use(c.name)
            plates.append(ours.colour(data, c.size))
            theirs.disable_segmentation_rendering()
            theirs.update_scene(data, camera=c.name)
            reference = theirs.render().astype(int)  # the same renderer
            specks = (plates[-1] != reference).any(axis=2)  # (H, W)
            assert specks.mean() < 0.002
            assert (plates[-1][specks] > reference[specks]).all()  # acne, lit in ours
            theirs.enable_segmentation_rendering()
        differ = total = hidden = 0
        for t in (0, 50, 99):
            data.qpos[:] = qpos[t]
            mujoco.mj_forward(model, data)
            corners = _geom_corners(model, data, geoms)
            for c, plate in zip(cams, plates, strict=True):
                ours.use(c.name)
                whole = ours.colour(data, c.size)
                x0, y0, x1, y1 = _window(c, _changed_points(corners, FIXED_LIGHT_POS))
                assert 0 < (x1 - x0) * (y1 - y0) < 160 * 120
                outside = np.ones((120, 160), bool)
                outside[y0:y1, x0:x1] = False
                np.testing.assert_array_equal(whole[outside], plate[outside])
                d = np.abs(ours.colour(data, c.size, (x0, y0, x1, y1)).astype(int)
                           - whole[y0:y1, x0:x1])
                differ += int((d.max(axis=2) > 0).sum())
                total += d.shape[0] * d.shape[1]
                theirs.update_scene(data, camera=c.name)
                ids = theirs.render()
                mask = (ids[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & np.isin(ids[:, :, 0],
                                                                                 geoms)
                np.testing.assert_array_equal(ours.mask(data, c.size, geoms), mask)
                sub = _window(c, corners)
                np.testing.assert_array_equal(ours.mask(data, c.size, geoms, read=sub),
                                              mask[sub[1]:sub[3], sub[0]:sub[2]])
                assert mask[sub[1]:sub[3], sub[0]:sub[2]].sum() == mask.sum()
                if corners[:, 2].min() >= 0:  # nothing below the floor: it hides nothing
                    hidden += 1
                    np.testing.assert_array_equal(ours.mask(data, c.size, geoms,
                                                            hide=frozenset({0})), mask)
        assert differ / total < 0.005 and hidden > 0
    finally:
        ours.close()
        theirs.close()


def test_processes_antialiasing_and_progress(tmp_path, motion_01):
    """One process or two or three (this one rendering some cameras too) write the same
    files (each camera has its own noise stream); antialias=True changes the frames'
    edges, not the masks; progress says what is being done, up to 1."""
    import cv2

    from core.capture.synth import make_session

    common = {"cameras": 3, "size": (64, 48), "frames": (600, 602), "noise": 2.0}
    calls, calls3 = [], []
    one = make_session(motion_01, tmp_path / "one", **common, jobs=1,
                       progress=lambda f, m: calls.append((f, m)))
    two = make_session(motion_01, tmp_path / "two", **common, jobs=2)
    three = make_session(motion_01, tmp_path / "three", **common, jobs=3,
                         progress=lambda f, m: calls3.append((f, m)))
    files = sorted(p.relative_to(one) for p in one.rglob("*") if p.is_file())
    assert len(files) == 3 * (1 + 2 + 2) + 3  # plates, frames, masks; toml, npz, toml
    for other in (two, three):
        assert files == sorted(p.relative_to(other) for p in other.rglob("*") if p.is_file())
        for f in files:
            if f.suffix == ".png":
                np.testing.assert_array_equal(cv2.imread(str(one / f)),
                                              cv2.imread(str(other / f)))
    for said in (calls, calls3):
        fractions = [f for f, _ in said]
        assert fractions == sorted(fractions) and fractions[-1] == 1.0
    said = " | ".join(m for _, m in calls)
    assert "building the humanoid and 3 cameras" in said and "retargeting 2 frames" in said
    assert "rendering 3 cameras x 2 frames: 6 of 6 images" in said
    assert "rendering 3 cameras x 2 frames in 3 processes: 6 of 6 images" in \
        " | ".join(m for _, m in calls3)
    smooth = make_session(motion_01, tmp_path / "smooth", **common, antialias=True)
    edges = 0
    for cam in ("cam1", "cam2", "cam3"):
        for i in (1, 2):
            name = f"{i:06d}.png"
            np.testing.assert_array_equal(cv2.imread(str(one / f"{cam}_masks" / name)),
                                          cv2.imread(str(smooth / f"{cam}_masks" / name)))
            edges += int((cv2.imread(str(one / cam / name)) !=
                          cv2.imread(str(smooth / cam / name))).any(axis=2).sum())
    assert edges > 0
    assert "antialias = true" in (smooth / "session.toml").read_text()
    assert "antialias = false" in (one / "session.toml").read_text()


def test_jobs_must_be_a_number_of_processes(tmp_path, motion_01):
    from core.capture.errors import CaptureError
    from core.capture.synth import make_session

    with pytest.raises(CaptureError, match=r"jobs must be a positive number of processes or "
                                           r"-1 \(one per core\); got 0"):
        make_session(motion_01, tmp_path / "x", cameras=2, size=(64, 48), frames=(0, 1),
                     jobs=0)


def test_the_smaller_floor_changes_only_a_band_under_the_horizon():
    """The session's floor ends 30 m away (the model's 100 m): the same grid and texture,
    so the plate is the model's but for a band where the far floor was (sky now)."""
    from core.capture.synth import (
        FLOOR_HALF_SIZE,
        SessionOptions,
        _Renderer,
        _session_model,
        load_humanoid,
        ring_cameras,
    )

    cams = ring_cameras(2, (160, 120))
    ours = _session_model(cams, SessionOptions())
    full = load_humanoid(cams, options=SessionOptions())
    full.vis.quality.offsamples = 0
    floor = full.geom("floor").id
    assert ours.geom_size[floor][0] == FLOOR_HALF_SIZE < full.geom_size[floor][0]
    plates = []
    for model in (ours, full):
        data = mujoco.MjData(model)
        data.qpos[2] = -100.0  # the subject below the floor: a plate
        mujoco.mj_forward(model, data)
        renderer = _Renderer(model)
        try:
            for c in cams:
                renderer.use(c.name)
                plates.append(renderer.colour(data, c.size).astype(int))
        finally:
            renderer.close()
    for a, b in zip(plates[:2], plates[2:], strict=True):
        d = np.abs(a - b).max(axis=2)  # (H, W)
        rows = np.flatnonzero((d > 2).any(axis=1))
        assert 0 < len(rows) and rows.max() - rows.min() < 15  # one band
        assert (d > 2).mean() < 0.05 and (d[rows.max() + 1:] <= 2).all()


def test_the_shadow_map_fitted_to_the_subject_casts_the_same_shadows(motion_01):
    """Narrowed to the subject's box (SHADOW_DENSITY of the texels a radian), the fixed
    light's shadow map is smaller and the frames are the same but for shadow edges a texel
    moves; the other lights keep the model's map."""
    from core.capture.synth import (
        SessionOptions,
        _fit_shadow,
        _Renderer,
        _session_model,
        humanoid_qpos,
        ring_cameras,
    )

    cams = ring_cameras(3, (160, 120))
    models = [_session_model(cams, SessionOptions()) for _ in range(2)]
    geoms = np.flatnonzero(models[0].geom_bodyid > 0)
    qpos = humanoid_qpos(models[0], motion_01.frames(600, 640))
    data = mujoco.MjData(models[0])
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_forward(models[0], data)
        pad = models[0].geom_rbound[geoms][:, None]
        lo = np.minimum(lo, (data.geom_xpos[geoms] - pad).min(axis=0))
        hi = np.maximum(hi, (data.geom_xpos[geoms] + pad).max(axis=0))
    _fit_shadow(models[1], SessionOptions(), lo, hi)
    assert models[1].vis.quality.shadowsize < models[0].vis.quality.shadowsize / 1.5
    assert models[1].vis.map.shadowscale < models[0].vis.map.shadowscale
    shadowless = _session_model(cams, SessionOptions(light="shadowless"))
    _fit_shadow(shadowless, SessionOptions(light="shadowless"), lo, hi)
    assert shadowless.vis.quality.shadowsize == models[0].vis.quality.shadowsize
    frames = []
    for model in models:
        renderer = _Renderer(model)
        try:
            for c in cams:
                renderer.use(c.name)
                for t in (0, 39):
                    data.qpos[:] = qpos[t]
                    mujoco.mj_forward(model, data)
                    frames.append(renderer.colour(data, c.size).astype(int))
        finally:
            renderer.close()
    n = len(frames) // 2
    d = np.array([np.abs(a - b).max(axis=2) for a, b in zip(frames[:n], frames[n:],
                                                            strict=True)])
    assert (d > 0).mean() < 0.005 and (d > 8).mean() < 0.003
