"""Jobs on a Dask cluster: ``--cluster local:N`` (N worker processes on this machine) or
``--cluster tcp://HOST:8786`` (a running scheduler), from the optional extra
``pip install -e '.[cluster]'``.

The core library takes any :class:`concurrent.futures.Executor` (:mod:`core.parallel`);
this module starts or reaches the cluster and hands core a :class:`ClusterExecutor`
(``Client.get_executor()``, and a way to send an argument of many tasks once). Dask
is imported only here, and only when a cluster is asked for: the default install runs its
work in local processes and has no Dask at all.

Workers read sessions and motions where the job names them: the sessions folder must be
at the same path on every worker (shared storage: NFS, a cluster file system) unless all
the workers run on this machine. Small inputs (a motion's channels) travel with the tasks.
"""

from __future__ import annotations

import concurrent.futures as cf
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from app.errors import AppError

__all__ = ["ClusterError", "ClusterSpec", "Cluster", "ClusterExecutor", "parse_cluster",
           "cluster_executor", "RETRIES", "INSTALL_HINT"]

RETRIES = 2
"""Times a task that raised is run again (a worker lost mid-task is rescheduled by the
scheduler anyway, up to ``distributed.scheduler.allowed-failures`` times)."""

WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
"""Dask configuration of the workers a local cluster starts. Dask sets glibc's
MALLOC_TRIM_THRESHOLD_ in its workers by default, which also fixes the size above which
every allocation is a fresh mmap: a capture's frames (many large numpy temporaries) then
ran 1.8x slower than in a plain process. Left unset, as in any Python process. Workers on
other machines take it from the environment of ``dask worker``:
``DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON__MALLOC_TRIM_THRESHOLD_=None``."""

CONNECT_S = 10.0
"""Seconds to reach a scheduler before giving up."""

WORKERS_S = 60.0
"""Seconds a job waits for a scheduler that has no workers to get one before it fails
(workers that are still starting join within a few seconds)."""

INSTALL_HINT = "install the cluster extra: pip install -e '.[cluster]'"

_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx)://[^\s/]+$")


class ClusterError(AppError):
    """The cluster cannot be started or reached, or went away during a job."""


@dataclass(frozen=True)
class ClusterSpec:
    """What ``--cluster`` asked for."""

    address: str | None
    """A running scheduler's address (``tcp://HOST:8786``); None for a local cluster."""
    workers: int = 0
    """Worker processes of a local cluster (one thread each)."""

    def __str__(self) -> str:
        return self.address if self.address is not None else f"local:{self.workers}"


def parse_cluster(text: str) -> ClusterSpec:
    """``local:N`` or a scheduler address ``tcp://HOST:PORT``."""
    t = text.strip()
    if t.startswith("local:"):
        n = t[len("local:"):]
        if not n.isdigit() or not 1 <= int(n) <= 256:
            raise ClusterError(f"--cluster {text!r}: local:N takes N worker processes, 1 to "
                               "256 (local:2, say).")
        return ClusterSpec(None, int(n))
    if _ADDRESS.match(t):
        return ClusterSpec(t)
    raise ClusterError(f"--cluster {text!r} is neither local:N (N worker processes here) nor "
                       "a scheduler address such as tcp://HOST:8786.")


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as e:
        raise ClusterError(f"--cluster needs Dask, which is not installed; {INSTALL_HINT}"
                           ) from e
    return distributed


def _lost(e: BaseException) -> bool:
    """Whether ``e`` says the cluster (scheduler, connection) went away. (Not any OSError:
    a job's own file errors are its own.)"""
    from distributed.comm.core import CommClosedError

    return isinstance(e, (cf.CancelledError, CommClosedError))


def _killed(e: BaseException) -> bool:
    """Whether ``e`` says one task took down worker after worker."""
    from distributed.scheduler import KilledWorker

    return isinstance(e, KilledWorker)


class ClusterExecutor(cf.Executor):
    """Dask's executor of a client (``Client.get_executor``), which runs core's tasks
    again up to :data:`RETRIES` times, and :meth:`share` for :func:`core.parallel.share`."""

    def __init__(self, client: Any) -> None:
        self._client = client
        self._inner = client.get_executor(retries=RETRIES, pure=False)

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        future: cf.Future[Any] = self._inner.submit(fn, *args, **kwargs)
        return future

    def share(self, value: Any) -> Any:
        """``value`` on every worker, as a handle that tasks given it as an argument
        receive as the value (on every worker: a worker lost takes no copy with it)."""
        return self._client.scatter(value, broadcast=True, hash=False)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._inner.shutdown(wait=wait)


class Cluster:
    """A cluster for the duration of a ``with`` block: started (``local:N``) or reached
    (an address); :attr:`executor` runs core's tasks there.

    Errors raised in the block that mean the cluster went away become a
    :class:`ClusterError` that says so; the job can simply be run again.
    """

    def __init__(self, spec: ClusterSpec | str) -> None:
        self.spec = parse_cluster(spec) if isinstance(spec, str) else spec
        self._local: Any = None
        self.client: Any = None
        self.executor: cf.Executor | None = None
        self._address: str | None = None

    @property
    def address(self) -> str:
        """The scheduler's address (a local cluster's once started)."""
        return self._address or str(self.spec)

    def start(self) -> Cluster:
        dist = _distributed()
        try:
            if self.spec.address is None:
                import dask

                with dask.config.set(WORKER_CONFIG):
                    self._local = dist.LocalCluster(n_workers=self.spec.workers,
                                                    threads_per_worker=1, processes=True,
                                                    dashboard_address=":0")  # any free port
                self.client = dist.Client(self._local)
            else:
                self.client = dist.Client(self.spec.address, timeout=CONNECT_S)
        except (OSError, TimeoutError) as e:
            self.close()
            raise ClusterError(f"cannot reach the Dask scheduler at {self.spec} ({e}); start "
                               "it (dask scheduler) and its workers (dask worker "
                               f"{self.spec}), or use --cluster local:N.") from e
        self._address = str(self.client.scheduler.address)  # kept: the client may lose it
        try:  # tasks on a scheduler without workers would wait for ever
            self.client.wait_for_workers(1, timeout=WORKERS_S)
        except TimeoutError as e:
            address = self._address
            self.close()
            raise ClusterError(f"the Dask scheduler at {address} has no workers (none "
                               f"joined in {WORKERS_S:g} s); start some (dask worker "
                               f"{address}), or use --cluster local:N.") from e
        self.executor = ClusterExecutor(self.client)
        return self

    def close(self) -> None:
        for part in (self.client, self._local):
            if part is not None:
                try:
                    part.close()
                except Exception:  # closing what is gone already is no error
                    pass
        self.client = self._local = self.executor = None

    def __enter__(self) -> Cluster:
        return self.start()

    def __exit__(self, kind: Any, error: BaseException | None, tb: Any) -> None:
        try:
            if error is None or isinstance(error, ClusterError) or self._address is None:
                return
            if _lost(error):
                raise ClusterError(f"the Dask cluster at {self.address} went away during the "
                                   f"job ({type(error).__name__}: {error}); check that its "
                                   "scheduler and workers are running, then run the job "
                                   "again.") from error
            if _killed(error):
                raise ClusterError(f"workers of the Dask cluster at {self.address} died "
                                   f"running one task, again and again ({error}); they may "
                                   "be short of memory: give them more (dask worker "
                                   "--memory-limit) or fewer at once per machine, then run "
                                   "the job again.") from error
        finally:
            self.close()


@contextmanager
def cluster_executor(spec: str | None) -> Iterator[cf.Executor | None]:
    """The executor of ``--cluster spec`` for the block, or None (local processes) when
    ``spec`` is None or empty."""
    if not spec:
        yield None
        return
    with Cluster(spec) as cluster:
        yield cluster.executor
