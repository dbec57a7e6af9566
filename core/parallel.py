"""Fan-out of independent tasks to an executor: a local process pool's or a cluster's.

Core code that has independent pieces of work (a capture's frames, a derivation's blocks
of segment distances, geodesic searches from many sources) takes an optional
:class:`concurrent.futures.Executor`; anything with ``submit(fn, *args)`` returning a
future will do: a :class:`~concurrent.futures.ProcessPoolExecutor`, or a Dask cluster's
(``app.cluster.ClusterExecutor``; core never imports Dask). Tasks are module-level
functions whose arguments and results pickle, and each piece is computed exactly as the
serial path computes it, so results are identical bit for bit whoever runs them.

An argument that many tasks take (the exemplars every block of distances is compared
with) goes to a cluster's workers once, by :func:`share`. Tasks whose results are needed
later are submitted at once (:func:`submit_all`) and waited for then (:func:`gather`), so
the workers run them while this process does something else.

A call deep inside a use case finds the executor its caller chose with :func:`current`,
set for a block by :func:`using`, so learners need no executor parameter of their own;
likewise a job that shows how many of its tasks are done sets :func:`counting` once.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, Future, ThreadPoolExecutor, as_completed
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any, TypeVar

from threadpoolctl import threadpool_limits

__all__ = ["Executor", "current", "using", "counting", "Ticks", "run_all", "run_here",
           "submit_all", "gather", "share", "cached", "blocks"]

T = TypeVar("T")

_CURRENT: ContextVar[Executor | None] = ContextVar("p2v_executor", default=None)

Ticks = Callable[[int, int], None]
"""Called with the tasks of a :func:`run_all` done so far and its number of tasks."""

_TICKS: ContextVar[Ticks | None] = ContextVar("p2v_ticks", default=None)


def current() -> Executor | None:
    """The executor set by the innermost :func:`using`, None when work runs here."""
    return _CURRENT.get()


@contextmanager
def using(executor: Executor | None) -> Iterator[Executor | None]:
    """Run the block with ``executor`` as :func:`current` (None: in this process)."""
    token = _CURRENT.set(executor)
    try:
        yield executor
    finally:
        _CURRENT.reset(token)


@contextmanager
def counting(ticks: Ticks | None) -> Iterator[Ticks | None]:
    """Call ``ticks(done, total)`` in the block each time a task of a :func:`run_all`
    finishes, in the thread that called it (a job's "12/48 tasks")."""
    token = _TICKS.set(ticks)
    try:
        yield ticks
    finally:
        _TICKS.reset(token)


def submit_all(executor: Executor, fn: Callable[..., T], args: Iterable[Sequence[Any]], *,
               sizes: Sequence[float] | None = None) -> list[Future[T]]:
    """``executor.submit(fn, *a)`` for every ``a`` of ``args``, the futures in the order of
    ``args``; with ``sizes`` (each call's work, in any unit) the largest are submitted
    first, so that a long call does not start last while the other workers wait."""
    items = list(args)
    order = range(len(items)) if sizes is None else \
        sorted(range(len(items)), key=lambda i: -sizes[i])  # stable: ties keep their order
    futures: list[Future[T] | None] = [None] * len(items)
    for i in order:
        futures[i] = executor.submit(fn, *items[i])
    return futures  # type: ignore[return-value]


def gather(futures: Sequence[Future[T]], on_result: Callable[[int, T], None] | None = None
           ) -> list[T]:
    """The results of ``futures`` (:func:`submit_all`), in their order, as :func:`run_all`
    gives them: ``on_result`` in order, the ticks of :func:`counting` as each finishes, and
    the calls not started yet cancelled when one fails."""
    at = {fut: i for i, fut in enumerate(futures)}
    ticks = _TICKS.get()
    out: list[T | None] = [None] * len(futures)
    ready = [False] * len(futures)
    given = 0  # results passed to on_result: the first ``given`` in order
    ok = False
    try:
        for done, fut in enumerate(as_completed(futures), 1):
            i = at[fut]
            out[i], ready[i] = fut.result(), True
            if ticks is not None:
                ticks(done, len(futures))
            while given < len(futures) and ready[given]:
                if on_result is not None:
                    on_result(given, out[given])  # type: ignore[arg-type]
                given += 1
        ok = True
    finally:
        if not ok:
            for fut in futures:
                fut.cancel()
    return out  # type: ignore[return-value]


def run_all(executor: Executor, fn: Callable[..., T], args: Iterable[Sequence[Any]],
            on_result: Callable[[int, T], None] | None = None, *,
            sizes: Sequence[float] | None = None) -> list[T]:
    """``[fn(*a) for a in args]`` with every call submitted to ``executor`` at once
    (largest first with ``sizes``, :func:`submit_all`).

    Results come back in the order of ``args``; ``on_result(i, result)`` is called for each
    in that order, as soon as it and those before it are done (progress). The ticks of
    :func:`counting` are called as each task finishes, in whatever order. When a call
    fails, the calls not started yet are cancelled and its exception is raised.
    """
    return gather(submit_all(executor, fn, args, sizes=sizes), on_result)


def run_here(fn: Callable[..., T], args: Iterable[Sequence[Any]]) -> list[T]:
    """``[fn(*a) for a in args]`` on this machine's cores: in threads (numpy's products
    release the GIL), each on one BLAS thread, so that every call computes the numbers a
    single-threaded worker of an executor would (OpenBLAS's threaded product rounds
    differently)."""
    items = list(args)
    with threadpool_limits(1), \
            ThreadPoolExecutor(max(1, min(len(items), os.cpu_count() or 1))) as threads:
        return list(threads.map(lambda a: fn(*a), items))


def share(executor: Executor, value: Any) -> Any:
    """``value`` as an argument of many tasks on ``executor``: sent to the workers once
    where the executor can (a cluster's ``share``, :mod:`app.cluster`, gives a handle
    that each task receives as the value), instead of with every task; elsewhere the
    value itself."""
    put = getattr(executor, "share", None)
    return value if put is None else put(value)


def blocks(n: int, size: int) -> list[tuple[int, int]]:
    """[start, stop) ranges of at most ``size`` covering 0..n, in order."""
    size = max(1, int(size))
    return [(a, min(n, a + size)) for a in range(0, n, size)]


_CACHE: dict[str, Any] = {}
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 2
"""Entries a worker process keeps (a cluster worker serves the jobs one after another)."""


def cached(key: str, build: Callable[[], T]) -> T:
    """What ``build()`` gives, made once per process for ``key`` and kept.

    A task that needs a large derived state (a capture's carver with its lookup tables,
    tens of MB) ships the small recipe and builds the state on first use in each worker,
    instead of shipping the state with every task. ``key`` must name the recipe uniquely
    (a fresh token per job). The last :data:`_CACHE_SIZE` entries are kept.
    """
    with _CACHE_LOCK:
        if key in _CACHE:
            hit: T = _CACHE[key]
            return hit
        value = build()  # under the lock: a worker's threads build it once, not each
        _CACHE[key] = value
        while len(_CACHE) > _CACHE_SIZE:
            del _CACHE[next(iter(_CACHE))]
        return value
