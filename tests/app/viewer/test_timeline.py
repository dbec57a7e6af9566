"""The timeline's bars show each frame's primitive and behaviour as the labels CSV has them."""

import numpy as np
import pytest

from app.viewer.state import UNASSIGNED_COLOUR, label_colours
from app.viewer.timeline_panel import GAP, ROW, STRIPE, WIDTH, frame_colours, timeline_image
from core.vocab.derive import VocabularyLearner
from tests.utils.synthetic import repeated_behaviours


@pytest.fixture(scope="module")
def vocab():
    motion, _ = repeated_behaviours(blocks=False)
    return VocabularyLearner(method="zfunction").fit(motion).vocabulary_


def test_frame_colours_are_the_labels_colours(vocab):
    table = vocab.frame_table()  # frame, segment, primitive, behaviour: the labels CSV
    prim, beh = frame_colours(vocab)
    np.testing.assert_array_equal(prim, label_colours(table[:, 2], vocab.n_primitives))
    np.testing.assert_array_equal(beh, label_colours(table[:, 3], vocab.n_behaviors))
    outside = table[:, 1] < 0
    assert np.all(prim[outside] == UNASSIGNED_COLOUR)


def test_each_column_is_the_frame_at_its_centre(vocab):
    img = timeline_image(vocab, None)
    assert img.shape == (2 * ROW + GAP, WIDTH, 4) and np.all(img[..., 3] == 255)
    table = vocab.frame_table()
    frames = ((np.arange(WIDTH) + 0.5) * vocab.n_frames / WIDTH).astype(int)
    prim, beh = frame_colours(vocab)
    seg = table[frames, 1]
    inside = np.ones(WIDTH, bool)
    inside[1:] &= seg[1:] == seg[:-1]  # boundary ticks are drawn over the primitive bar
    np.testing.assert_array_equal(img[ROW // 2, inside, :3], prim[frames][inside])
    bar = img[ROW + GAP + ROW // 2, :, :3]
    grey = np.all(beh[frames] == UNASSIGNED_COLOUR, axis=1)
    np.testing.assert_array_equal(bar[~grey], beh[frames][~grey])
    assert np.all(np.isin(bar[grey], [UNASSIGNED_COLOUR, STRIPE]).all(axis=1))


def test_the_playhead_marks_its_frame(vocab):
    f = vocab.n_frames // 3
    img = timeline_image(vocab, f)
    x = int((f + 0.5) * WIDTH / vocab.n_frames)
    assert np.all(img[:, x, :3] == 0) and np.all(img[:, x + 1, :3] == 255)
    assert not np.array_equal(img, timeline_image(vocab, f + vocab.n_frames // 3))
