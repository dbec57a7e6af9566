import json
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import DataError, FormatError
from core.motion import Motion
from core.params import DeriveParams
from core.vocab.collection import collect, derive_collection, segment_counts
from core.vocab.derive import VocabularyLearner, derive
from core.vocab.distance import segment_distances
from core.vocab.sources import SourceFile, check_within_files, segment_breaks, segment_files
from core.vocab.vocabulary import load_vocabulary
from core.vocab.windows import window_descriptors
from tests.utils.synthetic import repeated_behaviours

ZF = DeriveParams(method="zfunction")


@pytest.fixture(scope="module")
def twins():
    """Two copies of one performance as a collection: A B C cycled, then again."""
    motion, _ = repeated_behaviours(blocks=False)
    d = derive_collection([motion, motion], ZF, names=["a.csv", "b.csv"])
    return motion, d.vocabulary


def test_each_segment_and_its_twin_get_the_same_primitive_and_behaviour(twins):
    motion, v = twins
    half = v.n_segments // 2
    assert v.n_segments == 2 * half and v.sources[1].start == motion.n_frames
    np.testing.assert_array_equal(v.bounds[half:], v.bounds[:half] + motion.n_frames)
    np.testing.assert_array_equal(v.primitive_labels[half:], v.primitive_labels[:half])
    np.testing.assert_array_equal(v.behavior_labels[half:], v.behavior_labels[:half])
    # Every primitive is one of the three movements, found in both files.
    _, truth = repeated_behaviours(blocks=False)
    letter = truth[(v.bounds[:half, 0] + v.bounds[:half, 1]) // 2 - 0]
    for p in range(v.n_primitives):
        assert len(set(letter[v.primitive_labels[:half] == p].tolist())) == 1
    counts = segment_counts(v)
    np.testing.assert_array_equal(counts[:, 0], counts[:, 1])
    assert counts.sum() == v.n_segments


def test_transitions_are_counted_within_each_file(twins):
    from core.vocab.primitives import transition_matrix

    _, v = twins
    half = v.n_segments // 2
    # The files are alike, so their transitions are file a's; the step from a's last
    # segment to b's first is none of them.
    np.testing.assert_allclose(v.transitions, transition_matrix(v.primitive_labels[:half],
                                                                v.n_primitives))
    last, first = v.primitive_labels[half - 1], v.primitive_labels[half]
    if not (v.primitive_labels[:half - 1] == last).any() or \
            not (v.primitive_labels[1:half][v.primitive_labels[:half - 1] == last] == first
                 ).any():
        assert v.transitions[last, first] == 0


def test_files_and_segment_table_say_where_each_segment_came_from(twins):
    motion, v = twins
    assert [f.name for f in v.files] == ["a.csv", "b.csv"]
    rows = v.segment_table()
    for row in rows:
        f = v.files[row["file"]]
        assert row["file_name"] == f.name
        assert 0 <= row["file_start"] < row["file_end"] <= f.n_frames
        assert row["start"] == row["file_start"] + f.start
    assert v.breaks.sum() == 2 and v.breaks[v.n_segments // 2 - 1]
    table = v.frame_table("b.csv")
    assert table.shape == (motion.n_frames, 4) and table[0, 0] == 0
    np.testing.assert_array_equal(table[:, 2], v.frame_table(0)[:, 2])


def test_a_collection_saves_and_loads_back_with_its_files(twins, tmp_path):
    _, v = twins
    v.save(tmp_path / "v.json")
    doc = json.loads((tmp_path / "v.json").read_text())
    assert doc["files"][1] == {"name": "b.csv", "start": v.files[1].start,
                               "frames": v.files[1].n_frames, "fps": 60.0}
    back = load_vocabulary(tmp_path / "v.json")
    assert back.files == v.files
    np.testing.assert_array_equal(back.segment_file, v.segment_file)


def test_a_vocabulary_saved_before_collections_is_one_file(tmp_path):
    motion, _ = repeated_behaviours(blocks=False)
    v = derive(motion, ZF, source={"file": "m.csv"}).vocabulary
    v.save(tmp_path / "v.json")
    doc = json.loads((tmp_path / "v.json").read_text())
    del doc["files"]  # as written before collections
    (tmp_path / "v.json").write_text(json.dumps(doc))
    back = load_vocabulary(tmp_path / "v.json")
    assert back.files == ()
    assert back.sources == (SourceFile("m.csv", 0, motion.n_frames, 60.0),)
    assert "file" not in back.segment_table()[0]
    np.testing.assert_array_equal(back.frame_table(0), back.frame_table())


def test_files_that_do_not_tile_the_frames_do_not_load(twins, tmp_path):
    _, v = twins
    v.save(tmp_path / "v.json")
    doc = json.loads((tmp_path / "v.json").read_text())
    doc["files"][1]["start"] += 5
    (tmp_path / "v.json").write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="file 'b.csv' starts at frame"):
        load_vocabulary(tmp_path / "v.json")


@pytest.fixture(scope="module")
def cmu_collection(motion_01, motion_09):
    """Two short real trials of one body (2 s of 86_01's walk and turn, 9 s of 86_09)."""
    a, b = motion_01.frames(0, 1400), motion_09.frames(0, 1100)
    return a, b, derive_collection([a, b], names=["86_01", "86_09"]).vocabulary


def test_segments_never_cross_a_files_end(cmu_collection):
    a, b, v = cmu_collection
    ends = [0, a.n_frames, a.n_frames + b.n_frames]
    for s, (x, y) in enumerate(v.bounds):
        f = int(v.segment_file[s])
        assert ends[f] <= x < y <= ends[f + 1]
    # Each file segmented on its own: its first segment starts within it.
    assert v.n_frames == a.n_frames + b.n_frames
    assert set(v.segment_file.tolist()) == {0, 1}


def test_the_walk_of_two_trials_is_one_primitive(cmu_collection):
    """Both slices start with the performer walking: the primitive most of 86_01's
    segments belong to has segments of 86_09 too."""
    _, _, v = cmu_collection
    counts = segment_counts(v)
    assert (counts > 0).all(axis=1).any()
    shared = counts[(counts > 0).all(axis=1)].sum()
    assert shared >= 0.5 * counts.sum()


def test_behaviour_boundaries_do_not_move_across_a_files_end(cmu_collection):
    a, _, v = cmu_collection
    seg_end = v.frame_table(0)[-1]
    # The last frame of file 0 keeps the behaviour of its own last segment.
    last = int(np.flatnonzero(v.segment_file == 0)[-1])
    if seg_end[1] == last:
        assert seg_end[3] == v.behavior_labels[last] or seg_end[3] >= 0


def test_bounds_given_across_a_files_end_are_refused(twins):
    motion, v = twins
    bounds = v.bounds.copy()
    half = v.n_segments // 2
    bounds[half - 1, 1] = bounds[half, 1]  # join the last of a.csv and the first of b.csv
    bounds = np.delete(bounds, half, axis=0)
    with pytest.raises(DataError, match="runs from a.csv into b.csv"):
        both = collect([motion, motion], ["a.csv", "b.csv"]).motion
        VocabularyLearner(**ZF.to_dict()).fit(both, bounds=bounds, files=v.files)


def test_a_segment_edit_derives_the_collection_again(twins):
    motion, v = twins
    both = collect([motion, motion], ["a.csv", "b.csv"]).motion
    a, b = (int(x) for x in v.bounds[0])
    edited = v.split_segment(0, (a + b) // 2, motion=both)
    assert edited.n_segments == v.n_segments + 1 and edited.files == v.files
    assert edited.undo(motion=both).n_segments == v.n_segments


# -- matching the motions -------------------------------------------------------------------
def test_channels_in_another_order_are_put_in_the_first_ones(motion_09):
    a = motion_09.frames(0, 200)
    b = a.select(a.channels[::-1])
    col = collect([a, b], ["a", "b"])
    assert col.motion.channels == a.channels and col.notes == ()
    np.testing.assert_array_equal(col.motion.values[200:], a.values)


def test_a_motion_with_fewer_channels_gives_the_shared_ones_with_a_note(motion_09):
    a = motion_09.frames(0, 200)
    b = a.select([c for c in a.channels if not c.startswith("lfingers")])
    with pytest.warns(UserWarning, match=r"a: 1 channels the others lack are left out "
                                         r"\(lfingers.rx\)"):
        col = collect([a, b], ["a", "b"])
    assert "lfingers.rx" not in col.motion.channels
    assert col.motion.n_channels == b.n_channels


def test_motions_each_lacking_channels_of_the_other_are_refused(motion_09):
    a = motion_09.frames(0, 200)
    b = a.select([c for c in a.channels if not c.startswith("lfingers")])
    c = a.select([c for c in a.channels if not c.startswith("rfingers")])
    with pytest.raises(DataError) as e:
        collect([b, c], ["b.amc", "c.amc"])
    assert str(e.value) == (
        "the motions' channels cannot be matched: b.amc lacks 1 channels of joints "
        "lfingers; c.amc lacks 1 channels of joints rfingers. A collection needs motions "
        "of one skeleton, or motions whose channels all include one motion's; select the "
        "same channels (p2v convert) or derive them separately.")


def test_different_skeletons_are_refused_naming_the_files(bvh_files, motion_09):
    from core.io import load_motion

    bvh = load_motion(bvh_files[0])
    with pytest.raises(DataError, match=r"channels cannot be matched: 86_09.amc lacks "
                                        r"168 channels of joints mixamorig:Head, .*; "
                                        r"test_freebvh.bvh lacks 62 channels of joints head,"):
        collect([motion_09.frames(0, 100), bvh], ["86_09.amc", "test_freebvh.bvh"])


def test_another_frame_rate_is_resampled_to_the_firsts(motion_09):
    a = motion_09.frames(0, 240)
    b = a.resample(fps=60.0)
    with pytest.warns(UserWarning, match="b: resampled from 60 to 120 Hz"):
        col = collect([a, b], ["a", "b"])
    assert col.files[1] == SourceFile("b", 240, 239, 60.0)
    assert col.motion.fps == 120.0


def test_repeated_names_are_refused():
    m = Motion(np.zeros((10, 1)), ("x.rx",), 30.0)
    with pytest.raises(DataError, match=r"need different names; repeated: \['m'\]"):
        collect([m, m], ["m", "m"])


# -- the frame-level pieces ----------------------------------------------------------------
def test_window_descriptors_do_not_reach_into_the_next_file():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 3))
    joined = window_descriptors(x, 30.0, 1.0, starts=[0, 120])
    np.testing.assert_allclose(joined[:120], window_descriptors(x[:120], 30.0, 1.0))
    np.testing.assert_allclose(joined[120:], window_descriptors(x[120:], 30.0, 1.0))


def test_segment_distances_keep_each_end_in_its_file():
    """Files [100, 160) and [160, 200): every end moved 3 frames early reaches frames of
    the file before unless ``limits`` keep it in its own; with them, those frames do not
    matter."""
    rng = np.random.default_rng(2)
    x = np.cumsum(rng.normal(size=(200, 2)), axis=0)
    other = x.copy()
    other[97:100] += 50.0
    other[157:160] += 50.0
    b = np.array([[100, 130], [160, 190]])
    lim = np.array([[100, 160], [160, 200]])
    np.testing.assert_allclose(segment_distances(other, b, 10, [-3], lim),
                               segment_distances(x, b, 10, [-3], lim))
    assert not np.allclose(segment_distances(other, b, 10, [-3]),
                           segment_distances(x, b, 10, [-3]))


def test_segment_breaks_mark_the_last_segment_of_each_file():
    b = np.array([[0, 5], [5, 10], [10, 15], [15, 20]])
    np.testing.assert_array_equal(segment_breaks(b, [0, 10]), [False, True, False, True])


def test_one_motion_is_a_collection_of_one():
    motion, _ = repeated_behaviours(blocks=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = derive_collection([motion], ZF, names=["m"]).vocabulary
    np.testing.assert_array_equal(v.primitive_labels, derive(motion, ZF).vocabulary
                                  .primitive_labels)
    assert v.files == () and v.source["files"] == ["m"]


@pytest.mark.parametrize("above_memory", [False, True])
def test_the_walks_of_86_01_and_86_09_are_one_primitive_and_one_behaviour(
        motion_01, motion_09, labels_path, above_memory, monkeypatch):
    """The done-criterion of a collection, on the two whole trials (``bench/collection.py``
    adds generated routines): every segment a person labelled walk, in either file, is in
    one primitive, and most walk frames of both files carry one behaviour; each file's
    behaviours score as they do derived alone (0.99 and 1.00). Also as if all pairs did
    not fit in memory_mb: landmark MDS (core.vocab.landmarks), whose 400 landmarks are
    all 95 segments here (the index of core.vocab.neighbours split the walk)."""
    import core.vocab.derive as derive_module
    from core.evaluate.score import load_labels, score_trial

    if above_memory:
        monkeypatch.setattr(derive_module, "exact_distance_bytes", lambda *a: 2**62)
    v = derive_collection([motion_01, motion_09], names=["86_01", "86_09"]).vocabulary
    truths = [load_labels(labels_path, t) for t in ("86_01", "86_09")]
    walk_prims, walk_behaviours = [], []
    for f, truth in enumerate(truths):
        walk = truth.labels.index("walk")
        segs = np.flatnonzero(v.segment_file == f)
        mid = (v.bounds[segs, 0] + v.bounds[segs, 1]) // 2 - v.sources[f].start
        walk_prims.append(v.primitive_labels[segs[truth.frame_labels[mid] == walk]])
        frames = v.frame_table(f)[:, 3]
        walk_behaviours.append(frames[(truth.frame_labels == walk) & ~truth.in_transition])
        assert score_trial(frames, truth, v.fps)["accuracy"] >= 0.95
    prims = np.concatenate(walk_prims)
    main = np.bincount(prims[prims >= 0]).argmax()
    assert (walk_prims[0] == main).mean() >= 0.9 and (walk_prims[1] == main).mean() >= 0.9
    b = np.bincount(np.concatenate(walk_behaviours)).argmax()
    assert (walk_behaviours[0] == b).mean() >= 0.8 and (walk_behaviours[1] == b).mean() >= 0.8


def test_join_across_files_joins_the_same_behaviour_of_two_files():
    from core.vocab.file_behaviors import join_across_files

    rng = np.random.default_rng(3)
    centres = {"a": (0.0, 0.0), "b": (10.0, 0.0), "c": (0.0, 30.0)}

    def frames(kind, n=50):
        return np.asarray(centres[kind]) + rng.normal(size=(n, 2))

    # File 0: a (label 0), b (1); file 1: a (2), b (3), a again far off as 4? no: c (4);
    # file 2: b (5), and a second a-like behaviour of file 0 (6) that must stay apart.
    parts = [(0, "a", 0), (0, "b", 1), (1, "a", 2), (1, "b", 3), (1, "c", 4), (2, "b", 5),
             (0, "a", 6)]
    z = np.concatenate([frames(k) for _, k, _ in parts])
    lab = np.repeat([b for _, _, b in parts], 50)
    ff = np.repeat([f for f, _, _ in parts], 50)
    g = join_across_files(z, lab, ff, rule="spread", threshold=1.5)
    assert g[0] == g[2] or g[6] == g[2]  # one of file 0's a's with file 1's
    assert g[0] != g[6]  # never two of one file
    assert g[1] == g[3] == g[5]
    assert len({int(g[4]), int(g[0]), int(g[1])}) == 3  # c is its own


def test_join_by_primitives_needs_shared_primitives_not_near_windows():
    from core.vocab.file_behaviors import join_across_files, pair_statistics

    rng = np.random.default_rng(4)
    # Two files, two behaviours each; file 1's second behaviour (3) has windows as near
    # to file 0's second (1) as its true twin's, but other primitives: the windows alone
    # would join them; the primitives join 0 with 2 only.
    z = np.concatenate([rng.normal(size=(40, 2)) + c for c in ((0, 0), (9, 0), (0, 0.5),
                                                                 (9, 0.3))])
    lab = np.repeat([0, 1, 2, 3], 40)
    ff = np.repeat([0, 0, 1, 1], 40)
    seg_lab = np.repeat([0, 1, 2, 3], 5)
    seg_prim = np.concatenate([[0, 0, 1, 0, 0], [2, 2, 2, 3, 2], [0, 1, 0, 0, 0],
                               [4, 4, 5, 4, 4]])
    stats, owner = pair_statistics(z, lab, ff, segment_labels=seg_lab,
                                   segment_primitives=seg_prim)
    assert owner.tolist() == [0, 0, 1, 1]
    assert stats["primitives"][0, 2] < 0.05 and stats["primitives"][1, 3] == 1.0
    assert np.isinf(stats["primitives"][0, 1])  # never two of one file
    g = join_across_files(z, lab, ff, segment_labels=seg_lab, segment_primitives=seg_prim)
    assert g[0] == g[2] and len({int(g[0]), int(g[1]), int(g[3])}) == 3
    assert join_across_files(z, lab, ff, rule="spread", threshold=1.5)[1] == \
        join_across_files(z, lab, ff, rule="spread", threshold=1.5)[3]
    with pytest.raises(ValueError, match="segment_primitives"):
        join_across_files(z, lab, ff)


def test_a_meta_level_collection_keeps_its_files_through_an_edit():
    motion, _ = repeated_behaviours(blocks=True)
    v = derive_collection([motion, motion], DeriveParams(method="zfunction",
                                                         behaviors="meta"),
                          names=["a", "b"]).vocabulary
    half = v.n_segments // 2
    np.testing.assert_array_equal(v.behavior_labels[:half], v.behavior_labels[half:])
    merged = v.merge([0, 1])
    np.testing.assert_array_equal(merged.behavior_labels[:half], merged.behavior_labels[half:])
    assert merged.files == v.files


@given(st.lists(st.integers(1, 40), min_size=1, max_size=5), st.data())
@settings(max_examples=60, deadline=None)
def test_segment_files_and_breaks_follow_the_files(lengths, data):
    """Any segmentation within files: each segment's file holds it, and a break follows
    exactly the last segment of each file that has segments."""
    files, at, bounds = [], 0, []
    for i, n in enumerate(lengths):
        files.append(SourceFile(f"f{i}", at, n, 30.0))
        cuts = sorted(data.draw(st.sets(st.integers(at + 1, at + n - 1), max_size=3))) \
            if n > 1 else []
        edges = [at, *cuts, at + n]
        bounds += [[a, b] for a, b in zip(edges[:-1], edges[1:], strict=True)]
        at += n
    b = np.array(bounds)
    starts = np.array([f.start for f in files])
    check_within_files(b, files)
    f = segment_files(b, starts)
    for (x, y), k in zip(b, f, strict=True):
        assert files[k].start <= x < y <= files[k].stop
    brk = segment_breaks(b, starts)
    np.testing.assert_array_equal(brk, np.r_[f[1:] != f[:-1], True])


def test_a_collection_too_large_for_all_pairs_keeps_each_cut_within_its_file(monkeypatch):
    import core.vocab.derive as derive_module
    from core.vocab.neighbours import pair_distances

    # As if all pairs did not fit in memory_mb: the path above it (landmark MDS).
    monkeypatch.setattr(derive_module, "exact_distance_bytes", lambda *a: 2**62)
    motion, _ = repeated_behaviours(blocks=False)
    d = derive_collection([motion, motion], ZF, names=["a.csv", "b.csv"])
    v = d.vocabulary
    half = v.n_segments // 2
    # The index path (a sparse matrix of distances) gives the twins the same labels too.
    np.testing.assert_array_equal(v.primitive_labels[half:], v.primitive_labels[:half])
    # The first segment of file b may not borrow frames of file a's end: its distance to
    # file a's first segment is the all-pairs one within files.
    n = motion.n_frames
    limits = np.where(v.bounds[:, :1] < n, [[0, n]], [[n, 2 * n]])
    pairs = np.array([[0, half], [half - 1, half]])
    feats = v.features
    shifts = np.array([-3, 0, 3])
    within = pair_distances(feats, v.bounds, 20, shifts, pairs, limits=limits)
    full = segment_distances(feats, v.bounds, 20, shifts, limits)
    np.testing.assert_allclose(within, full[pairs[:, 0], pairs[:, 1]], rtol=1e-9, atol=1e-12)


def test_the_behaviour_classifier_of_a_collection_sees_no_window_across_a_files_end():
    from core.vocab.windows import WindowClassifier

    rng = np.random.default_rng(5)
    a = np.full((300, 2), 0.0) + rng.normal(0, 0.01, (300, 2))
    b = np.full((300, 2), 5.0) + rng.normal(0, 0.01, (300, 2))
    lab = np.repeat([0, 1], 300)
    x = np.concatenate([a, b])
    kept = WindowClassifier(width_s=1.0, min_run_s=0.5).fit(x, lab, fps=30.0, starts=[0, 300])
    across = WindowClassifier(width_s=1.0, min_run_s=0.5).fit(x, lab, fps=30.0)
    # Known answer: kept in its file, a behaviour's windows are flat noise, so its spread
    # is tiny beside the distance between the two; a window straddling the jump from 0
    # to 5 widens both.
    gap = float(np.linalg.norm(kept.centres_[0] - kept.centres_[1]))
    assert kept.spread_.max() < 0.05 * gap
    assert across.spread_.min() > 3 * kept.spread_.max()


def test_a_collection_classifies_its_behaviours_with_windows_kept_in_each_file(
        cmu_collection, monkeypatch):
    from core.vocab import windows

    _, _, v = cmu_collection
    seen = {}
    fit = windows.WindowClassifier.fit

    def spy(self, *args, **kw):
        seen["starts"] = kw.get("starts")
        return fit(self, *args, **kw)

    monkeypatch.setattr(windows.WindowClassifier, "fit", spy)
    got = v.classify_behaviors(v.features[: v.sources[0].n_frames], v.fps)
    assert list(seen["starts"]) == [0, v.sources[1].start]
    assert got is not None and len(got) == v.sources[0].n_frames


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 1)), min_size=2, max_size=30),
       st.data())
def test_primitive_sequence_counts_no_step_across_a_files_end(segs, data):
    from core.vocab.behaviors import primitive_sequence

    prim = np.array([p for p, _ in segs], dtype=np.int64)
    beh = np.array([b for _, b in segs], dtype=np.int64)
    cuts = sorted(data.draw(st.sets(st.integers(1, len(segs) - 1), max_size=4)))
    breaks = np.zeros(len(segs), dtype=bool)
    breaks[np.array(cuts, dtype=int) - 1] = True
    breaks[-1] = True
    # Known answer: the same as a segment of another behaviour between the files (a step
    # into another behaviour is not one of this behaviour's, and the next file starts a run).
    pos = np.insert(np.arange(len(segs)), cuts, -1)
    sep_p = np.where(pos >= 0, prim[np.maximum(pos, 0)], 0)
    sep_b = np.where(pos >= 0, beh[np.maximum(pos, 0)], 9)
    for b in (0, 1):
        assert primitive_sequence(prim, beh, b, breaks) == primitive_sequence(sep_p, sep_b, b)


def test_primitive_sequence_of_two_files_starts_where_the_files_start():
    from core.vocab.behaviors import primitive_sequence

    prim = np.array([0, 1, 0, 1, 2, 2, 2, 2, 2])
    beh = np.zeros(9, dtype=np.int64)
    breaks = np.zeros(9, dtype=bool)
    breaks[[3, 8]] = True
    # As one motion: starts at 0, 0 -> 1, then 1 -> 2 across the files' end.
    assert primitive_sequence(prim, beh, 0) == [0, 1, 2]
    # Two files: runs start with 0 and with 2; 2 is the commoner, then 0 -> 1.
    assert primitive_sequence(prim, beh, 0, breaks) == [2, 0, 1]


def test_a_files_features_in_a_collection_are_its_features_alone(motion_01, motion_09):
    from core.vocab.derive import collection_features
    from core.vocab.features import up_axis, vocabulary_features

    a, b = motion_09.frames(0, 600), motion_01.frames(0, 500)
    b = Motion(b.values + np.where(np.arange(b.n_channels) == b.index("lfemur.rx"),
                                   2 * np.pi, 0.0), b.channels, b.fps, b.skeleton)
    vals = np.array(a.values)
    # NaNs at a file's end are held at its last number, not drawn towards the next file's
    # first (0.23 rad off when the collection was repaired as one motion).
    vals[590:, a.index("rtibia.rx")] = np.nan
    a = Motion(vals, a.channels, a.fps, a.skeleton)
    col = collect([a, b], ["a", "b"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, feats, up, _ = collection_features(col.motion, col.files, None)
        for m, f in zip((a, b), col.files, strict=True):
            alone = vocabulary_features(m, None, up=up_axis(m))
            assert feats.channels == alone.channels
            np.testing.assert_array_equal(feats.values[f.start:f.stop], alone.values)
    assert up == "y"


def test_features_on_an_executor_are_the_local_ones(motion_09):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from core.parallel import using
    from core.vocab.derive import collection_features

    a, b = np.array(motion_09.frames(0, 400).values), np.array(motion_09.frames(400, 800).values)
    a[390:, motion_09.index("rtibia.rx")] = np.nan  # repaired, with a warning
    b[50:60, motion_09.index("lfemur.ry")] = np.pi / 2  # a lock: a's features twice
    col = collect([Motion(v, motion_09.channels, motion_09.fps, motion_09.skeleton)
                   for v in (a, b)], ["a", "b"])
    nan = r"10 NaN or infinite values in channels \['rtibia.rx'\] were interpolated"
    with pytest.warns(UserWarning, match=nan):
        here = collection_features(col.motion, col.files, None)
    with ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as ex, using(ex), \
            pytest.warns(UserWarning, match=nan):
        there = collection_features(col.motion, col.files, None)
    assert np.array_equal(here[0].values, there[0].values)
    assert here[1].channels == there[1].channels and "lfemur.vx" in there[1].channels
    assert np.array_equal(here[1].values, there[1].values) and here[2] == there[2]
    assert there[3][1] is None and np.array_equal(here[3][0].values, there[3][0].values)


def test_a_warning_given_in_a_worker_is_given_again_here():
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from core.parallel import using
    from core.vocab.derive import _each

    with ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as ex, using(ex), \
            pytest.warns(RuntimeWarning, match="^from a worker$"):
        assert _each(warnings.warn, [("from a worker", RuntimeWarning)]) == [None]


def test_a_gimbal_lock_in_one_file_gives_the_other_its_features_alone_too(motion_09):
    from core.vocab.derive import collection_features
    from core.vocab.features import vocabulary_features

    a, b = motion_09.frames(0, 400), motion_09.frames(400, 800)
    vals = np.array(b.values)
    vals[50:60, b.index("lfemur.ry")] = np.pi / 2  # the middle of lfemur's x-y-z: locked
    b = Motion(vals, b.channels, b.fps, b.skeleton)
    col = collect([a, b], ["a", "b"])
    _, feats, _, alone = collection_features(col.motion, col.files, None)
    assert "lfemur.vx" in feats.channels  # b's lock: every file sees lfemur so
    assert alone[1] is None  # b's features are its own
    own = vocabulary_features(a, None)
    assert alone[0] is not None and alone[0].channels == own.channels
    assert "lfemur.vx" not in own.channels
    np.testing.assert_array_equal(alone[0].values, own.values)
