"""The embedding coloured by the motion each segment came from (a collection)."""

import numpy as np
import pytest

from app.viewer.embedding_panel import _colours, legend
from app.viewer.state import COLOUR_BY, label_colours
from core.motion import Motion
from core.params import DeriveParams
from core.vocab.collection import derive_collection
from tests.utils.synthetic import repeated_behaviours


@pytest.fixture(scope="module")
def vocab():
    motion, _ = repeated_behaviours(blocks=False)
    rng = np.random.default_rng(0)
    again = Motion(motion.values + 1e-6 * rng.standard_normal(motion.values.shape),
                   motion.channels, motion.fps)
    return derive_collection([motion, again], DeriveParams(method="zfunction"),
                             names=["a.csv", "b.csv"]).vocabulary


def test_points_take_their_motions_colour(vocab):
    assert "motion" in COLOUR_BY
    colours = _colours(vocab, "motion")
    np.testing.assert_array_equal(colours, label_colours(vocab.segment_file, 2))
    half = vocab.n_segments // 2
    assert (colours[:half] == colours[0]).all() and (colours[half:] == colours[-1]).all()
    assert not np.array_equal(colours[0], colours[-1])


def test_the_legend_names_each_motion_and_its_segments(vocab):
    half = vocab.n_segments // 2
    rows = legend(vocab, "motion").split("  \n")
    assert len(rows) == 2
    # Names are escaped for markdown (a.csv -> a\\.csv).
    assert rows[0].endswith(f"M0 a\\.csv ({half})")
    assert rows[1].endswith(f"M1 b\\.csv ({half})")


def test_one_motion_is_one_colour():
    from core.vocab.derive import derive

    motion, _ = repeated_behaviours(blocks=False)
    v = derive(motion, DeriveParams(method="zfunction"), source={"file": "m.csv"}).vocabulary
    assert len(np.unique(_colours(v, "motion"), axis=0)) == 1
    assert legend(v, "motion").endswith(f"M0 m\\.csv ({v.n_segments})")
