"""Where the runs of a sweep execute: a local process pool or a Ray cluster.

Workers run with BLAS pinned to one thread: the variables of :data:`BLAS_ENV` are in every
worker's environment before it starts, and threadpoolctl (the ``bench`` extra), where it is
installed, limits the libraries already loaded. Ray is the optional extra ``ray``.
"""

from __future__ import annotations

import collections
import contextlib
import multiprocessing
import os
import signal
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Generator, Iterator, Mapping, Sequence

import numpy  # noqa: F401  (numpy's and scipy's BLAS loaded before threadpoolctl limits them)
import scipy.linalg  # noqa: F401

from sliding_star.scenarios import signals
from sliding_star.scenarios.schema import ScenarioError

try:  # the optional extra "bench"
    from threadpoolctl import threadpool_info, threadpool_limits
except ImportError:
    threadpool_info = threadpool_limits = None
try:  # the optional extra "ray"
    import ray
except ImportError:
    ray = None

#: Environment of every worker process: one BLAS/OpenMP thread each.
BLAS_ENV: Mapping[str, str] = MappingProxyType(
    {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
#: The engines.
ENGINES = ("pool", "ray")


@dataclass(frozen=True)
class EngineConfig:
    """Where the runs execute.

    Attributes
    ----------
    engine : str
        ``"pool"`` (a local process pool) or ``"ray"`` (a Ray cluster).
    workers : int, optional
        Pool: number of worker processes (default: every core this process may use).
        Ray: CPUs of the local instance started when ``address`` is ``None``, or the most
        runs in flight on a cluster (default: no limit).
    address : str, optional
        Ray only: address of a running cluster (``auto``, ``HOST:PORT``, ``ray://HOST:10001``);
        ``None`` starts a local instance for the sweep.
    """

    engine: str = "pool"
    workers: int | None = None
    address: str | None = None

    def check(self) -> None:
        """Raise ScenarioError on an unknown engine, a bad worker count or a stray address."""
        if self.engine not in ENGINES:
            raise ScenarioError(f"--engine {self.engine!r}: expected one of {', '.join(ENGINES)}")
        if self.workers is not None and (isinstance(self.workers, bool) or int(self.workers) < 1):
            raise ScenarioError(f"--workers {self.workers!r}: expected a positive integer")
        if self.address is not None and self.engine != "ray":
            raise ScenarioError("--address: only with --engine ray")


def worker_init() -> None:
    """Initializer of every worker process: one BLAS/OpenMP thread; prints go to stderr.

    The variables of :data:`BLAS_ENV` are already in the worker's environment when it starts
    (see :func:`_worker_environment`); here they are set again for libraries loaded later, and
    threadpoolctl, where installed, limits the libraries already loaded.
    """
    os.environ.update(BLAS_ENV)
    sys.stdout = sys.stderr  # a plug-in that prints, even on import, leaves the sweep's table on stdout alone
    signals.worker_signals()
    if threadpool_limits is not None:
        threadpool_limits(limits=1)


def blas_threads() -> dict[str, int]:
    """``{library: threads}`` of the BLAS/OpenMP libraries loaded in this process (empty without
    threadpoolctl)."""
    if threadpool_info is None:
        return {}
    return {f"{i['internal_api']}:{Path(i['filepath']).name}": int(i["num_threads"]) for i in threadpool_info()}


def default_workers() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _worker_environment(env: Mapping[str, str]) -> Iterator[None]:
    """Set ``env`` in this process's environment while worker processes are started (they
    inherit it, so BLAS reads it before any import), then restore it."""
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _terminate(pool: ProcessPoolExecutor) -> None:
    """End a pool's worker processes at once (SIGTERM, then SIGKILL after 2 s)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(2.0)
        if p.is_alive():
            p.kill()
            p.join(1.0)


def _tracked(fn: Callable[[Any], Any], folder: str, key: int, item: Any) -> Any:
    """``fn(item)`` in a pool worker, after writing ``key`` into ``folder/<pid>`` (so that the
    parent knows which item a worker that dies was running)."""
    Path(folder, str(os.getpid())).write_text(str(key))
    return fn(item)


def _culprit(procs: Sequence[multiprocessing.process.BaseProcess], folder: Path) -> tuple[int | None, str]:
    """The key of the item whose worker ended a broken pool, and how it ended (its exit status,
    or the signal that killed it); the pool ends the other workers with SIGTERM. ``None`` if
    that worker is not known (it was ended by SIGTERM too, or before it took its item)."""
    t_end = time.monotonic() + 5.0  # the pool ends the others meanwhile; its thread may reap them first
    while any(p.exitcode is None for p in procs) and time.monotonic() < t_end:
        for p in procs:
            p.join(0.05)
    dead = [p for p in procs if p.exitcode is not None and p.exitcode != -signal.SIGTERM]
    if len(dead) != 1:
        return None, "its worker process died"
    code = dead[0].exitcode
    how = (f"its worker process was killed by {signal.Signals(-code).name}" if code < 0
           else f"its worker process ended with status {code}")
    try:
        return int((folder / str(dead[0].pid)).read_text()), how
    except (OSError, ValueError):
        return None, how


class PoolEngine:
    """Runs on a local :class:`~concurrent.futures.ProcessPoolExecutor` (spawn context).

    A worker process that dies (a plug-in calling ``os._exit``, SIGKILL, the OOM killer) breaks
    the pool: the item that worker was running is given to ``crashed``, whatever the number of
    workers; the other items in flight and those not yet started go on in a new pool. (Where the
    dead worker's item is not known, a worker ended by SIGTERM, the items that were in flight
    run again one at a time, each in a pool of its own.)

    Parameters
    ----------
    workers : int
        Worker processes.
    """

    name = "pool"

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any],
            crashed: Callable[[Any, str], Any] | None = None) -> Iterator[Any]:
        """``fn(item)`` for every item, yielded as they complete.

        Parameters
        ----------
        crashed : callable, optional
            ``crashed(item, reason)``: what to yield for an item whose worker process died
            (``reason``: one line). Without it, a dead worker raises ``BrokenProcessPool``.
        """
        todo = collections.deque(enumerate(items))
        n = max(1, min(self.workers, len(items)))
        while todo:
            culprit, others, reason = yield from self._pool(fn, todo, n)
            if culprit is None and not others:
                continue
            if crashed is None:
                raise BrokenProcessPool(reason)
            if culprit is not None:
                yield crashed(culprit[1], reason)
                todo.extendleft(reversed(others))
                continue
            for key, item in others:  # which of them ended its worker: each alone
                lone, _, reason = yield from self._pool(fn, collections.deque([(key, item)]), 1)
                if lone is not None:
                    yield crashed(item, reason)

    @staticmethod
    def _pool(fn: Callable[[Any], Any], todo: collections.deque, n: int) -> Generator[
            Any, None, tuple[tuple[int, Any] | None, list[tuple[int, Any]], str]]:
        """Run the ``(key, item)`` pairs of ``todo`` (taken from its left) on a pool of ``n``
        workers, at most ``n`` in flight, yielding results. Return ``(None, [], "")`` when
        ``todo`` is done; when a worker died, the pair it ran (None if not known), the other pairs
        in flight and how it died."""
        ctx = multiprocessing.get_context("spawn")
        with tempfile.TemporaryDirectory(prefix="sliding-star-pool-") as folder, \
                ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=worker_init) as pool:
            flight: dict[Any, tuple[int, Any]] = {}
            procs: dict[int, Any] = {}
            try:
                while todo or flight:
                    while todo and len(flight) < n:
                        key, item = todo.popleft()
                        with _worker_environment(BLAS_ENV):  # workers are spawned inside submit()
                            flight[pool.submit(_tracked, fn, folder, key, item)] = (key, item)
                        procs.update(getattr(pool, "_processes", None) or {})
                    done, _ = wait(flight, return_when=FIRST_COMPLETED)
                    for f in done:
                        try:
                            result = f.result()
                        except BrokenProcessPool:
                            key, how = _culprit(list(procs.values()), Path(folder))
                            pairs = sorted(flight.values(), key=lambda kv: kv[0])
                            if len(pairs) == 1:
                                key = pairs[0][0]  # the only one in flight
                            culprit = next((kv for kv in pairs if kv[0] == key), None)
                            return culprit, [kv for kv in pairs if kv is not culprit], how
                        del flight[f]
                        yield result
            except BaseException:  # an error, SIGINT, SIGTERM or closed early: the workers end now
                _terminate(pool)  # (the pool then fails every pending run; none is cancelled before)
                raise
        return None, [], ""


class RayEngine:
    """Runs as Ray tasks (one CPU each) on a local instance or a running cluster.

    Parameters
    ----------
    workers : int, optional
        CPUs of the local instance, or the most tasks in flight on a cluster.
    address : str, optional
        Cluster address; ``None`` starts (and afterwards stops) a local instance.

    Raises
    ------
    ScenarioError
        If Ray is not installed.
    """

    name = "ray"

    def __init__(self, workers: int | None, address: str | None) -> None:
        if ray is None:
            raise ScenarioError("--engine ray: Ray is not installed; install the optional extra: "
                                "pip install 'sliding-star[ray]'")
        self.address = address
        self.workers = workers

    @contextlib.contextmanager
    def session(self) -> Iterator[int]:
        """Connect (or start a local instance) for the sweep; yield the cluster's CPUs.

        Raises
        ------
        ScenarioError
            If the cluster cannot be reached or the local instance cannot start.
        """
        owned = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                      "configure_logging": False}
            if self.address is None:
                kwargs["num_cpus"] = self.workers or default_workers()
            try:
                ray.init(address=self.address, **kwargs)
            except Exception as exc:  # noqa: BLE001 (Ray raises many kinds; one line for all)
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise ScenarioError(f"--engine ray --address {self.address}: cannot start or reach Ray: "
                                    f"{first}") from None
            owned = True
        try:
            yield int(ray.cluster_resources().get("CPU", 1))
        finally:
            if owned:
                ray.shutdown()

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any],
            crashed: Callable[[Any, str], Any] | None = None) -> Iterator[Any]:
        """``fn(item)`` as Ray tasks, yielded as they complete (call within :meth:`session`);
        ``crashed(item, reason)`` for a task whose worker died (as :meth:`PoolEngine.map`)."""
        remote = ray.remote(fn).options(num_cpus=1, max_retries=0, runtime_env={"env_vars": dict(BLAS_ENV)})
        limit = self.workers if (self.workers and self.address is not None) else len(items)
        queue = list(items)
        in_flight: list[Any] = []
        item_of: dict[Any, Any] = {}
        try:
            while queue or in_flight:
                while queue and len(in_flight) < limit:
                    ref = remote.remote(queue[0])
                    item_of[ref] = queue.pop(0)
                    in_flight.append(ref)
                done, in_flight = ray.wait(in_flight, num_returns=1)
                for ref in done:
                    try:
                        yield ray.get(ref)
                    except tuple(getattr(ray.exceptions, name) for name in ("WorkerCrashedError", "OutOfMemoryError")
                                 if hasattr(ray.exceptions, name)) as exc:  # the names of Ray 2
                        if crashed is None:
                            raise
                        yield crashed(item_of[ref], f"its Ray worker died ({type(exc).__name__})")
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)


@contextlib.contextmanager
def open_engine(cfg: EngineConfig) -> Iterator[tuple[PoolEngine | RayEngine, int]]:
    """The engine of ``cfg``, ready to ``map``, and the workers (pool) or CPUs (Ray) it uses."""
    cfg.check()
    if cfg.engine == "pool":
        workers = cfg.workers or default_workers()
        yield PoolEngine(workers), workers
    else:
        eng = RayEngine(cfg.workers, cfg.address)
        with eng.session() as cpus:
            yield eng, (min(cfg.workers, cpus) if cfg.workers else cpus)


def _probe(_: int) -> dict[str, Any]:
    return {"env": {k: os.environ.get(k) for k in BLAS_ENV}, "blas": blas_threads(), "pid": os.getpid()}


def probe_workers(cfg: EngineConfig, tasks: int = 4) -> list[dict[str, Any]]:
    """What workers of an engine see: ``{"env": BLAS variables, "blas": {library: threads}, "pid": ...}``
    for each of ``tasks`` tasks (``blas`` is empty where threadpoolctl is not installed)."""
    with open_engine(cfg) as (eng, _):
        return list(eng.map(_probe, list(range(tasks))))
