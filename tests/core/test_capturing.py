import numpy as np

from core.capture.session import open_session
from core.capturing import carve
from core.params import CarveParams


def test_carve_gives_one_volume_per_frame_inside_the_bounds(tiny_session):
    session = open_session(tiny_session)
    res = carve(session, CarveParams(resolution=32), frames=[0, 2])
    assert res.frames == (0, 2) and len(res.volumes) == 2 and res.empty == ()
    assert not res.bounds_from_hull  # the session says its capture volume
    for v in res.volumes:
        assert v is not None and len(v.points) > 50
        assert np.all(v.points >= res.bounds[0] - res.voxel_size)
        assert np.all(v.points <= res.bounds[1] + res.voxel_size)
    # Given bounds win, and set the voxel size: the longest side over the resolution.
    box = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]])
    res = carve(session, CarveParams(resolution=32), frames=[1], bounds=box.ravel())
    np.testing.assert_allclose(res.bounds, box)
    assert abs(res.voxel_size - 2.0 / 32) < 1e-9


def test_write_session_writes_a_session_that_reads_back_the_same(tiny_session, tmp_path):
    import pytest

    from core.capturing import write_session
    from core.errors import DataError

    src = open_session(tiny_session)
    out = write_session(src, tmp_path / "copy")
    back = open_session(out)
    assert [c.name for c in back.cameras] == [c.name for c in src.cameras]
    assert back.n_frames == src.n_frames
    for f in (0, src.n_frames - 1):
        assert all(np.array_equal(a, b) for a, b in zip(back.masks(f), src.masks(f),
                                                        strict=True))
    assert not (tmp_path / ".copy.partial").exists()
    with pytest.raises(DataError, match="exists and is not empty; choose a new folder"):
        write_session(src, out)
