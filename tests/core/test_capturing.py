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
