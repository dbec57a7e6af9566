"""core.parallel: the executor a use case runs its pieces on, and the pieces' results
equal to the serial path's bit for bit (threads and processes here; a Dask cluster in
tests/app/test_cluster.py)."""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
import scipy.sparse as sp

from core.manifold import geodesic_distances, knn
from core.parallel import (
    blocks,
    cached,
    counting,
    current,
    gather,
    run_all,
    share,
    submit_all,
    using,
)
from core.vocab.distance import DISTANCE_BLOCKS, boundary_shifts, segment_distances


def test_using_sets_the_current_executor_for_its_block_only():
    assert current() is None
    with ThreadPoolExecutor(1) as a, ThreadPoolExecutor(1) as b:
        with using(a):
            assert current() is a
            with using(b):
                assert current() is b
            assert current() is a
        assert current() is None


def test_run_all_keeps_the_order_and_reports_each_result_in_turn():
    seen = []
    with ThreadPoolExecutor(3) as ex:
        # The first call finishes last; results and reports keep the order of the calls.
        out = run_all(ex, lambda d, x: (time.sleep(d), x)[1], [(0.2, "a"), (0.0, "b"),
                                                               (0.1, "c")],
                      on_result=lambda i, r: seen.append((i, r)))
    assert out == ["a", "b", "c"] and seen == [(0, "a"), (1, "b"), (2, "c")]


def test_counting_ticks_as_each_task_finishes_not_in_order_of_the_calls():
    ticks, seen = [], []
    release = threading.Event()

    def work(i):
        if i == 0:
            release.wait(5)  # the first call finishes last
        return i

    def tick(done, total):
        ticks.append((done, total, list(seen)))
        if done == 2:
            release.set()

    with ThreadPoolExecutor(3) as ex, counting(tick):
        out = run_all(ex, work, [(0,), (1,), (2,)], on_result=lambda i, r: seen.append(i))
    # Two ticks before any result could be reported in order; the third with it.
    assert out == [0, 1, 2]
    assert [(d, t) for d, t, _ in ticks] == [(1, 3), (2, 3), (3, 3)]
    assert ticks[1][2] == [] and seen == [0, 1, 2]
    with ThreadPoolExecutor(1) as ex:  # outside the block: no ticks
        run_all(ex, abs, [(-1,)])
    assert len(ticks) == 3


def test_run_all_raises_the_first_failure_and_cancels_what_has_not_started():
    started = []

    def work(i):
        started.append(i)
        if i == 0:
            raise ValueError("bad piece")
        time.sleep(0.05)
        return i

    with ThreadPoolExecutor(1) as ex, pytest.raises(ValueError, match="bad piece"):
        run_all(ex, work, [(i,) for i in range(50)])
    assert len(started) < 50


class _Serial:
    """Runs each call when it is submitted, in this thread, recording the order; ``share``
    wraps a value in a box that its tasks are given unwrapped, as a cluster's handles."""

    def __init__(self, sharing=False):
        self.order, self.shared = [], []
        if sharing:
            self.share = self._share

    def _share(self, value):
        self.shared.append(value)
        return _Box(value)

    def submit(self, fn, *args):
        from concurrent.futures import Future

        self.order.append(args)
        fut = Future()
        fut.set_result(fn(*[a.value if isinstance(a, _Box) else a for a in args]))
        return fut


class _Box:
    def __init__(self, value):
        self.value = value


def test_sizes_submit_the_largest_calls_first_and_results_keep_the_order_of_the_calls():
    ex = _Serial()
    out = run_all(ex, lambda x: -x, [(1,), (5,), (3,), (5,)], sizes=[1, 5, 3, 5])
    assert out == [-1, -5, -3, -5]
    assert ex.order == [(5,), (5,), (3,), (1,)]  # ties keep their order
    futures = submit_all(ex, abs, [(-2,), (-7,)], sizes=[2, 7])
    assert gather(futures) == [2, 7] and ex.order[-2:] == [(-7,), (-2,)]


def test_share_sends_a_value_once_where_the_executor_can():
    ex, plain = _Serial(sharing=True), _Serial()
    value = np.arange(3.0)
    handle = share(ex, value)
    assert isinstance(handle, _Box) and ex.shared == [value]
    assert run_all(ex, np.sum, [(handle,)] * 3) == [3.0] * 3
    assert share(plain, value) is value  # an executor without share: the value itself


def test_segment_distances_send_the_exemplars_once():
    rng = np.random.default_rng(2)
    values = rng.normal(size=(660, 2)).cumsum(axis=0)
    bounds = np.stack([np.arange(0, 640, 20), np.arange(20, 660, 20)], axis=1)  # 32
    shifts = boundary_shifts(0.05, 60.0)
    ex = _Serial(sharing=True)
    there = segment_distances(values, bounds, 10, shifts, executor=ex)
    assert len(ex.shared) == 1 and ex.shared[0].shape == (32, 20)  # (S, n * d)
    assert len(ex.order) == DISTANCE_BLOCKS and all(isinstance(a[-1], _Box) for a in ex.order)
    assert np.array_equal(there, segment_distances(values, bounds, 10, shifts))


def test_blocks_cover_the_range_in_order():
    assert blocks(7, 3) == [(0, 3), (3, 6), (6, 7)]
    assert blocks(0, 3) == [] and blocks(2, 0) == [(0, 1), (1, 2)]


def test_cached_builds_once_per_key_across_threads():
    calls = []

    def build():
        calls.append(1)
        time.sleep(0.05)
        return object()

    got = []
    ts = [threading.Thread(target=lambda: got.append(cached("k-test", build)))
          for _ in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert len(calls) == 1 and all(g is got[0] for g in got)
    for i in range(3):  # a few jobs later the old state is let go
        cached(f"other-{i}", object)
    assert cached("k-test", build) is not got[0] and len(calls) == 2


def test_geodesics_on_an_executor_are_the_serial_ones_bit_for_bit():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(700, 3))
    d, i = knn(x, 6)
    g = sp.coo_matrix((d.ravel(), (np.repeat(np.arange(700), 6), i.ravel())),
                      shape=(700, 700)).tocsr()
    g = g.maximum(g.T).tocsr()
    here = geodesic_distances(g)
    with ThreadPoolExecutor(2) as ex:
        there = geodesic_distances(g, executor=ex)
        with using(ex):  # found by the call, as inside a derivation
            ambient = geodesic_distances(g, np.arange(0, 700, 1))
    assert np.array_equal(here, there) and np.array_equal(here, ambient)


def test_segment_distances_on_processes_are_the_serial_ones_bit_for_bit():
    rng = np.random.default_rng(1)
    t = np.arange(3000) / 120.0
    values = np.stack([np.sin(2 * np.pi * f * t) for f in (0.5, 0.8, 1.3)], axis=1)
    values += 0.01 * rng.normal(size=values.shape)
    cuts = np.cumsum(rng.integers(40, 90, size=40))
    bounds = np.stack([cuts[:-1], cuts[1:]], axis=1)
    bounds = bounds[bounds[:, 1] <= 3000]
    shifts = boundary_shifts(0.05, 120.0)
    here = segment_distances(values, bounds, 20, shifts)
    with ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as ex:
        there = segment_distances(values, bounds, 20, shifts, executor=ex)
    assert here.shape == (len(bounds), len(bounds)) and np.array_equal(here, there)


def test_run_here_gives_the_results_in_the_order_of_the_calls():
    from core.parallel import run_here

    assert run_here(pow, [(2, k) for k in range(9)]) == [2 ** k for k in range(9)]
