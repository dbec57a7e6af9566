"""Fan-out of independent tasks to an executor: a local process pool's or a cluster's.

Core code that has independent pieces of work (a capture's frames, a derivation's blocks
of segment distances, geodesic searches from many sources) takes an optional
:class:`concurrent.futures.Executor`; anything with ``submit(fn, *args)`` returning a
future will do: a :class:`~concurrent.futures.ProcessPoolExecutor`, or a Dask cluster's
``Client.get_executor()`` (``app.cluster``; core never imports Dask). Tasks are module-level
functions whose arguments and results pickle, and each piece is computed exactly as the
serial path computes it, so results are identical bit for bit whoever runs them.

A call deep inside a use case finds the executor its caller chose with :func:`current`,
set for a block by :func:`using`, so learners need no executor parameter of their own.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, Future
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any, TypeVar

__all__ = ["Executor", "current", "using", "run_all", "cached", "blocks"]

T = TypeVar("T")

_CURRENT: ContextVar[Executor | None] = ContextVar("p2v_executor", default=None)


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


def run_all(executor: Executor, fn: Callable[..., T], args: Iterable[Sequence[Any]],
            on_result: Callable[[int, T], None] | None = None) -> list[T]:
    """``[fn(*a) for a in args]`` with every call submitted to ``executor`` at once.

    Results come back in the order of ``args``; ``on_result(i, result)`` is called for each
    in that order, as soon as it and those before it are done (progress). When a call
    fails, the calls not started yet are cancelled and its exception is raised.
    """
    futures: list[Future[T]] = [executor.submit(fn, *a) for a in args]
    out: list[T] = []
    try:
        for i, fut in enumerate(futures):
            res = fut.result()
            out.append(res)
            if on_result is not None:
                on_result(i, res)
    finally:
        for fut in futures[len(out):]:
            fut.cancel()
    return out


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
