"""Vocabulary edits: names that stay true through merges and splits, behaviour-count changes
said, and edits of the segmentation that derive the vocabulary again and undo exactly."""

import json

import numpy as np
import pytest

from core.errors import DataError, EditError
from core.motion import Motion
from core.vocab.derive import VocabularyLearner
from core.vocab.segment import check_bounds, join_segments, move_boundary, split_segment
from core.vocab.vocabulary import default_names, is_default_name, load_vocabulary
from tests.utils.synthetic import repeated_behaviours

ARRAYS = ("bounds", "exemplars", "embedding", "features", "primitive_labels",
          "behavior_labels", "frame_behaviors", "behavior_embedding")


@pytest.fixture(scope="module")
def cycle():
    """A, B, C cycled 6 times: 18 segments, 3 primitives (0 = A, 1 = B, 2 = C)."""
    motion, _ = repeated_behaviours(blocks=False)
    return motion, VocabularyLearner(method="zfunction").fit(motion).vocabulary_


@pytest.fixture(scope="module")
def blocks_meta():
    """Six A, six B, six C; meta-level behaviours: 5 primitives, 3 behaviours."""
    motion, _ = repeated_behaviours(blocks=True)
    learner = VocabularyLearner(method="zfunction", behaviors="meta")
    return motion, learner.fit(motion).vocabulary_


def same(a, b):
    """Two vocabularies alike in their document and every array."""
    assert a.to_dict() == b.to_dict()
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert len(a.levels) == len(b.levels)


def without_redo(v):
    doc = v.to_dict()
    doc.pop("redo")
    return doc


# -- names -----------------------------------------------------------------------------------
def test_default_names_are_letters_in_british_spelling(cycle):
    _, v = cycle
    assert v.primitive_names == ("primitive A", "primitive B", "primitive C")
    assert all(n.startswith("behaviour ") for n in v.behavior_names)
    assert default_names("primitive", 3, start=24) == ("primitive Y", "primitive Z",
                                                       "primitive AA")
    assert is_default_name("primitive AB") and is_default_name("behavior 3")  # older files
    assert not is_default_name("step") and not is_default_name("primitive A step")


def test_merge_then_split_gives_distinct_names_none_tied_to_an_id(cycle):
    _, v = cycle
    merged = v.merge([0, 1])
    assert merged.primitive_names == ("primitive A", "primitive C")
    assert merged.history[-1].description == "merge P0 + P1"
    b_segments = list(v.primitives[1].segments)
    split = merged.split(0, b_segments)
    # The new primitive takes the next label never used, not B (merged away) nor an id.
    assert split.primitive_names == ("primitive A", "primitive C", "primitive D")
    assert split.history[-1].description == "split P0: 6 segments -> P2 'primitive D'"
    again = split.merge([1, 2]).split(1, list(v.primitives[2].segments))
    assert again.primitive_names == ("primitive A", "primitive C", "primitive E")
    for vocab in (merged, split, again):
        assert len(set(vocab.primitive_names)) == vocab.n_primitives
        assert not any(ch.isdigit() for n in vocab.primitive_names for ch in n)


def test_renamed_names_survive_merges(cycle):
    _, v = cycle
    named = v.rename(1, "step")
    assert named.merge([0, 1]).primitive_names == ("step", "primitive C")
    both = named.rename(2, "kick").merge([1, 2])
    assert both.primitive_names == ("primitive A", "step + kick")
    assert named.rename(2, "step").merge([1, 2]).primitive_names == ("primitive A", "step")
    split = both.split(1, list(v.primitives[2].segments))
    assert split.primitive_names == ("primitive A", "step + kick", "primitive D")


def test_undo_restores_names(cycle):
    _, v = cycle
    edited = v.rename(0, "circle").merge([1, 2]).split(1).rename_behavior(0, "loop")
    back = edited.undo().undo().undo().undo()
    assert back.primitive_names == v.primitive_names
    assert back.behavior_names == v.behavior_names
    redone = back.redo().redo().redo().redo()
    assert redone.primitive_names == edited.primitive_names
    assert redone.behavior_names == edited.behavior_names


def test_a_merge_that_joins_two_behaviours_says_so(blocks_meta):
    _, v = blocks_meta
    assert (v.n_primitives, v.n_behaviors) == (5, 3)
    merged = v.merge([0, 2])  # the A block's and the B block's primitive: one run now
    assert merged.n_behaviors == 2
    assert merged.history[-1].description == "merge P0 + P2 (behaviours 3 -> 2)"
    assert merged.behavior_change == (3, 2)
    assert merged.to_dict()["history"][-1] == {"description": "merge P0 + P2 (behaviours "
                                               "3 -> 2)", "behavior_counts": [3, 2],
                                               "resegmented": False}
    # The surviving behaviours keep their names; none is renamed to what it is not.
    assert set(merged.behavior_names) < set(v.behavior_names)
    back = merged.undo()
    assert back.n_behaviors == 3 and back.behavior_names == v.behavior_names
    assert back.behavior_change is None and back.redo_stack[-1].behaviors == (3, 2)
    assert v.merge([1, 3]).behavior_change is None  # a merge that keeps them says nothing


def test_window_behaviours_do_not_change_with_primitive_edits(cycle):
    _, v = cycle
    merged = v.merge([0, 1])
    assert merged.behavior_change is None
    assert merged.to_dict()["history"][-1]["behavior_counts"] is None


def test_history_with_counts_and_bounds_round_trips(blocks_meta, tmp_path):
    motion, v = blocks_meta
    edited = v.merge([0, 2]).move_boundary(3, int(v.bounds[3, 1]) + 3, motion=motion)
    back = load_vocabulary(edited.save(tmp_path / "v.json"))
    assert back.history == edited.history
    same(back, edited)
    same(back.undo(motion=motion), edited.undo(motion=motion))


# -- bounds ----------------------------------------------------------------------------------
B = np.array([[0, 10], [10, 30], [30, 40], [45, 60]])


def test_bounds_edits_have_known_answers():
    assert move_boundary(B, 0, 14, min_len=4).tolist() == [[0, 14], [14, 30], [30, 40],
                                                          [45, 60]]
    assert split_segment(B, 1, 20, min_len=4).tolist() == [[0, 10], [10, 20], [20, 30],
                                                          [30, 40], [45, 60]]
    assert join_segments(B, 2).tolist() == [[0, 10], [10, 30], [30, 60]]
    assert B.tolist()[0] == [0, 10]  # the input is not changed


@pytest.mark.parametrize(("call", "message"), [
    (lambda: move_boundary(B, 0, 27, min_len=4),
     "frame 27 would leave segment 0 or 1 (at least 4 frames each) too short; choose a "
     "frame from 4 to 26."),
    (lambda: move_boundary(B, 2, 42, min_len=4),
     "segment 2 [30, 40) and segment 3 [45, 60) do not meet (frames 40 to 44 lie between "
     "them), so they share no boundary to move; give the edited bounds whole instead."),
    (lambda: move_boundary(B, 3, 50, min_len=4),
     "no segment 3 followed by another; segments 0 to 2 have a next one (there are 4 "
     "segments)."),
    (lambda: move_boundary(B, 0, 10, min_len=4),
     "the boundary between segments 0 and 1 is already at frame 10."),
    (lambda: move_boundary(B, 0, 12.5, min_len=4), "the frame must be a whole number; got 12.5."),
    (lambda: move_boundary(B, True, 12, min_len=4),
     "the segment must be a whole number; got True."),
    (lambda: move_boundary(B, 0, 12, min_len=16),
     "segments 0 and 1 have 30 frames together, too few for two of at least 16; join them "
     "instead."),
    (lambda: split_segment(B, 0, 5, min_len=6),
     "segment 0 [0, 10) has 10 frames, too few to split into two of at least 6."),
    (lambda: split_segment(B, 1, 12, min_len=4),
     "frame 12 would leave a part of segment 1 (at least 4 frames each) too short; choose a "
     "frame from 14 to 26."),
    (lambda: split_segment(B, 4, 12, min_len=4), "no segment 4; segments are 0 to 3."),
    (lambda: join_segments(B, -1),
     "no segment -1 followed by another; segments 0 to 2 have a next one (there are 4 "
     "segments)."),
])
def test_bounds_edits_refuse_with_the_valid_choices(call, message):
    with pytest.raises(EditError) as e:
        call()
    assert str(e.value) == message


@pytest.mark.parametrize(("bounds", "message"), [
    ([[0, 10, 20]], "segment bounds must be an (S, 2) array of [start, end) frames, one row "
                    "per segment; got shape (1, 3)."),
    ([[0.0, 10.0]], "segment bounds must be whole frame numbers (an integer array); got "
                    "dtype float64."),
    ([[0, 10], [20, 15]], "segment 1 [20, 15) ends before it starts; each row is [start, "
                          "end) with end after start."),
    ([[0, 10], [90, 101]], "segment 1 [90, 101) lies outside the motion, whose frames are 0 "
                           "to 99 (an end may be at most 100)."),
    ([[20, 30], [0, 10]], "segment bounds are not sorted: segment 1 [0, 10) starts before "
                          "segment 0 [20, 30); sort the rows by start frame."),
    ([[0, 20], [15, 30]], "segment 0 [0, 20) and segment 1 [15, 30) overlap; segment 1 must "
                          "start at frame 20 or later."),
    ([[0, 20], [20, 23]], "segment 1 [20, 23) has 3 frames; each segment needs at least 4 "
                          "(the learner's min_len_s): join it to a neighbour or lengthen it."),
])
def test_given_bounds_are_checked(bounds, message):
    with pytest.raises(DataError) as e:
        check_bounds(bounds, 100, min_len=4)
    assert str(e.value) == message


def test_fit_on_given_bounds_skips_segmentation(cycle):
    motion, v = cycle
    learner = VocabularyLearner(method="zfunction").fit(motion, bounds=v.bounds)
    assert learner.segmentation_.method == "given"
    same(learner.vocabulary_, v)  # the segmenter's own bounds give the same vocabulary
    with pytest.raises(DataError, match=r"5 segments given; a vocabulary needs at least 6"):
        VocabularyLearner().fit(motion, bounds=v.bounds[:5])
    with pytest.raises(DataError, match=r"segment 0 \[0, 5\) has 5 frames; each segment "
                                        r"needs at least 12"):
        VocabularyLearner().fit(motion, bounds=[[0, 5], *v.bounds[1:].tolist()])


@pytest.mark.parametrize("behaviors", ["windows", "meta"])
def test_fit_on_bounds_with_a_gap(behaviors):
    motion, _ = repeated_behaviours(blocks=True)
    # Behaviour boundaries move up to 2 s to their best frame: one next to the gap (the
    # second block starts at segment 6) must not move into it.
    learner = VocabularyLearner(method="zfunction", behaviors=behaviors, refine_s=2.0)
    v = learner.fit(motion).vocabulary_
    s = 7
    gap = np.delete(v.bounds, s, axis=0)
    w = learner.fit(motion, bounds=gap).vocabulary_
    a, b = v.bounds[s]
    assert w.n_segments == 17 and w.n_behaviors == 3
    assert np.all(w.frame_table()[a:b, 1:] == -1)  # no segment, primitive or behaviour
    assert np.all(w.frame_behaviors[:a] >= 0) and np.all(w.frame_behaviors[b:] >= 0)


# -- edits of the segmentation ---------------------------------------------------------------
def test_move_boundary_rederive_undo_redo_is_exact(cycle):
    motion, v = cycle
    start = v.rename(0, "circle")
    f = int(v.bounds[4, 1]) - 4
    moved = start.move_boundary(4, f, motion=motion)
    assert moved.bounds[4, 1] == moved.bounds[5, 0] == f
    assert moved.history[-1].description == (f"move the boundary between segments 4 and 5 "
                                             f"from frame {int(v.bounds[4, 1])} to {f}")
    assert moved.history[-1].bounds == tuple(map(tuple, v.bounds.tolist()))
    assert moved.to_dict()["history"][-1]["resegmented"] is True
    assert moved.primitive_names == start.primitive_names  # every primitive survived
    assert not np.array_equal(moved.exemplars, start.exemplars)
    back = moved.undo(motion=motion)
    assert without_redo(back) == without_redo(start)
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(start, k), err_msg=k)
    same(back.redo(motion=motion), moved)
    # Undo reaches past the re-derivation to the rename before it.
    assert back.undo().primitive_names == v.primitive_names


def test_split_and_join_segments(cycle):
    motion, v = cycle
    a, b = (int(x) for x in v.bounds[7])
    split = v.split_segment(7, (a + b) // 2, motion=motion)
    assert split.n_segments == v.n_segments + 1
    assert split.bounds[7].tolist() == [a, (a + b) // 2]
    assert split.history[-1].description.startswith(f"split segment 7 at frame {(a + b) // 2}")
    joined = split.join_segments(7, motion=motion)
    assert joined.bounds.tolist() == v.bounds.tolist()
    assert joined.history[-1].description.startswith("join segments 7 and 8")
    # Back on the first segmentation, the derivation is the first one's.
    assert joined.to_dict()["primitives"] == v.to_dict()["primitives"]
    back = joined.undo(motion=motion).undo(motion=motion)
    assert without_redo(back) == without_redo(v) and len(back.redo_stack) == 2
    np.testing.assert_array_equal(back.embedding, v.embedding)


def test_names_follow_the_primitive_they_share_most_frames_with(cycle):
    motion, v = cycle
    named = v.rename(0, "circle").rename(1, "small circle").rename_behavior(0, "loop")
    w = named.join_segments(0, motion=motion)  # an A and a B become one segment
    assert w.history[-1].description == "join segments 0 and 1"
    assert {"circle", "small circle"} <= set(w.primitive_names)
    circle = w.primitive_names.index("circle")
    assert set(w.primitives[circle].segments) >= {s - 1 for s in v.primitives[0].segments
                                                  if s > 1}
    assert "loop" in w.behavior_names
    assert len(set(w.primitive_names)) == w.n_primitives


def test_rederiving_needs_the_same_motion(cycle):
    motion, v = cycle
    f = int(v.bounds[0, 1]) + 2
    moved = v.move_boundary(0, f, motion=motion)
    assert v.needs_motion("move_boundary") and moved.needs_motion("undo")
    assert not moved.needs_motion("redo") and not v.needs_motion("merge")
    with pytest.raises(EditError, match=r"undoing or redoing 'move the boundary between "
                                        r"segments 0 and 1 .*' derives the vocabulary again "
                                        r"and needs the motion it was derived from"):
        moved.undo()
    short = motion.frames(0, motion.n_frames - 1)
    with pytest.raises(EditError, match=rf"this motion has {motion.n_frames - 1} frames at "
                                        rf"60 Hz; the vocabulary was derived from "
                                        rf"{motion.n_frames} frames at 60 Hz"):
        v.move_boundary(0, f, motion=short)
    other = Motion(motion.values[:, ::-1].copy(), motion.channels, motion.fps)
    with pytest.raises(EditError, match="this motion's channels differ"):
        v.move_boundary(0, f, motion=other)
    with pytest.raises(EditError, match="segment bounds already"):
        v.resegment(v.bounds, motion=motion)


def test_the_service_resegments_under_the_lock_and_undoes(tmp_path):
    """VocabularyService.resegment reads the session's motion, saves the re-derived
    vocabulary, and its undo (through ``edit``) restores the saved file's vocabulary."""
    from app.services.store import Session, SessionStore
    from app.services.vocab_service import VocabularyService
    from core.io import save_motion

    motion, _ = repeated_behaviours(blocks=False)
    folder = tmp_path / "sessions" / "s1"
    (folder / "inputs").mkdir(parents=True)
    save_motion(motion, folder / "inputs" / "m.npz")
    session = Session("s1", "cycle", 0.0, ["m.npz"], state="derived", motion="m.npz")
    (folder / "session.json").write_text(json.dumps(session.to_dict()))
    store = SessionStore(tmp_path / "sessions")
    VocabularyLearner(method="zfunction").fit(store.load_motion("s1")).vocabulary_.save(
        store.vocabulary_path("s1"))
    service = VocabularyService(store)
    seen = []
    service.subscribe(lambda sid, v: seen.append(v.n_segments))
    before = service.get("s1")
    after = service.resegment("s1", "split_segment", segment=2,
                              frame=int(before.bounds[2].mean()))
    assert after.n_segments == before.n_segments + 1 and seen == [after.n_segments]
    same(load_vocabulary(store.vocabulary_path("s1")), after)
    undone = service.edit("s1", "undo")
    assert without_redo(undone) == without_redo(before)
    same(service.edit("s1", "redo"), after)
    with pytest.raises(EditError, match=r"no segmentation edit 'merge'; they are "
                                        r"\['move_boundary', 'split_segment'"):
        service.resegment("s1", "merge", primitives=[0, 1])
    with pytest.raises(EditError, match=r"no edit 'join_segments'"):
        service.edit("s1", "join_segments", segment=0)
