"""Where the evaluations run: in process, on a local process pool, or on Dask.

Every backend is a :class:`concurrent.futures.Executor` (Dask through ``Client.get_executor``),
so the search submits the same batches to each and collects them by batch index, never by
completion order: results are identical whichever backend ran them. :func:`run_batches` runs a
whole (lazily read) sequence of batches; :func:`submit` starts one batch and :func:`collect` waits
for it later, with the same reruns (the pipelined genetic search keeps several out at once).

A worker that dies takes its batch with it. On a process pool that breaks the pool: the pool is
restarted and the batches that were in flight run again, one at a time, so a batch that kills
its worker again is identified; after ``retries`` attempts it is reported as failed, never
silently dropped. Dask reschedules tasks of a dead worker itself and raises ``KilledWorker`` when
a task has killed too many; that is counted as one attempt the same way.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import re
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from modman.design.errors import DesignError, SchedulerError
from modman.errors import ModmanError
from modman.validate import is_finite_real, shown

__all__ = [
    "MAX_RETRIES",
    "MAX_WORKERS",
    "BatchOutcome",
    "ExecutorSpec",
    "Pool",
    "Submitted",
    "check_retries",
    "collect",
    "die_with_parent",
    "open_pool",
    "run_batches",
    "submit",
]

Kind = Literal["serial", "local", "dask"]
MAX_WORKERS = 4096
"""Most processes of a local pool or workers of a LocalCluster (each is started up front)."""
MAX_RETRIES = 100
"""Most attempts after the first for a batch whose worker died: a batch that kills its worker
every time ends as failed instead of restarting the pool without end."""
_END = object()
_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx)://[^\s]+$")


@dataclass(frozen=True, slots=True, kw_only=True)
class ExecutorSpec:
    """Which backend runs the evaluations.

    Attributes:
        kind: ``serial`` (this process), ``local`` (a process pool), ``dask``.
        workers: Processes of a local pool, or workers of a Dask LocalCluster, at most
            :data:`MAX_WORKERS`.
        scheduler: Address of a running Dask scheduler, e.g. ``tcp://10.0.0.5:8786``; ``None``
            with ``kind="dask"`` starts a LocalCluster on 127.0.0.1 with ``workers`` workers.
        timeout: Seconds to wait for a scheduler connection or a cluster start.
        dashboard: Dask dashboard address of a LocalCluster (``None``: off).

    Raises:
        DesignError: An unknown kind, a number of workers that is not an integer in
            ``[1, MAX_WORKERS]``, a
            timeout that is not a positive finite number, or a dashboard that is not a string.
        SchedulerError: A scheduler address that is not a ``tcp://HOST:PORT`` string.
    """

    kind: Kind = "local"
    workers: int = 1
    scheduler: str | None = None
    timeout: float = 10.0
    dashboard: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in ("serial", "local", "dask"):
            raise DesignError(f"unknown executor kind {shown(self.kind)}, one of: serial, local, dask")
        # exact integers: 2.5 workers would fail later in the pool, "2" here in a comparison
        if (
            isinstance(self.workers, bool)
            or not isinstance(self.workers, int | np.integer)
            or not 1 <= self.workers <= MAX_WORKERS
        ):
            raise DesignError(
                f"the number of workers must be an integer in [1, {MAX_WORKERS}], got {shown(self.workers)}"
            )
        if self.scheduler is not None and (
            not isinstance(self.scheduler, str) or not _ADDRESS.match(self.scheduler)
        ):
            raise SchedulerError(
                f"scheduler address {shown(self.scheduler)} is not of the form tcp://HOST:PORT"
            )
        if not is_finite_real(self.timeout) or self.timeout <= 0:
            raise DesignError(
                f"the scheduler timeout must be a positive number of seconds, got {shown(self.timeout)}"
            )
        if self.dashboard is not None and not isinstance(self.dashboard, str):
            raise DesignError(
                f"the dashboard address must be a string such as ':8787', got {shown(self.dashboard)}"
            )
        object.__setattr__(self, "workers", int(self.workers))


class _SerialExecutor(cf.Executor):
    """Runs every submission at once in the calling process (the reference backend)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        future: cf.Future[Any] = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future, as a pool would
            future.set_exception(exc)
        return future


class Pool:
    """A backend opened by :func:`open_pool`: an executor, its size, and how to restart it."""

    def __init__(self, spec: ExecutorSpec) -> None:
        self.spec = spec
        # multiprocessing children that exist before the pool are not its workers
        self._other_children = {c.pid for c in multiprocessing.active_children()}
        self.executor: cf.Executor = self._start()
        self.description = self._describe()
        self.generation = 0
        """How many times the executor was restarted: a future of an older generation died
        with a pool that has been replaced already."""

    @property
    def capacity(self) -> int:
        """Batches that can run at once: a running scheduler's worker threads when it was
        opened, else the spec's workers."""
        if self.spec.kind == "serial":
            return 1
        if self.spec.kind == "dask" and self.spec.scheduler is not None:
            workers = self._client.scheduler_info().get("workers", {})
            return max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
        return self.spec.workers

    def _start(self) -> cf.Executor:
        if self.spec.kind == "serial":
            return _SerialExecutor()
        if self.spec.kind == "local":
            # fork, not spawn/forkserver: those re-import the caller's __main__ in every worker,
            # which runs a script without a __main__ guard again (and again); the kernels are
            # fork-safe, and warm_up() starts the workers before the caller starts threads
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            ctx = multiprocessing.get_context(method)
            return cf.ProcessPoolExecutor(
                max_workers=self.spec.workers,
                mp_context=ctx,
                initializer=die_with_parent,
                initargs=(os.getpid(),),
            )
        return self._start_dask()

    def _start_dask(self) -> cf.Executor:
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - dask is in the 'design' extra
            raise DesignError("Dask is not installed: pip install 'modman[design]'") from None
        self._cluster: Any = None
        try:
            if self.spec.scheduler is None:
                import dask

                # the workers' statistical profiler samples every thread's stack every 10 ms:
                # a few per cent of a CPU-bound task, for a profile nobody reads here
                with dask.config.set({"distributed.worker.profile.enabled": False}):
                    self._cluster = self._local_cluster(LocalCluster)
                self._client = Client(self._cluster, timeout=self.spec.timeout)
            else:
                self._client = Client(self.spec.scheduler, timeout=self.spec.timeout)
        except (OSError, TimeoutError) as exc:
            self.close()
            where = self.spec.scheduler or "a local cluster"
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SchedulerError(f"cannot reach the Dask scheduler at {where}: {first}") from None
        return self._client.get_executor(pure=False)

    def _local_cluster(self, LocalCluster: Any) -> Any:
        return LocalCluster(
            n_workers=self.spec.workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=self.spec.dashboard,
            silence_logs=logging.ERROR,
        )

    def _describe(self) -> str:
        if self.spec.kind == "serial":
            return "in process"
        if self.spec.kind == "local":
            return f"local process pool, {self.spec.workers} worker(s)"
        n = len(self._client.scheduler_info().get("workers", {}))
        where = self.spec.scheduler or "LocalCluster on 127.0.0.1"
        return f"Dask {where}, {n} worker(s)"

    def warm_up(self) -> None:
        """Start every worker now (a process pool forks them on its first submission)."""
        if self.spec.kind == "local":
            for f in [self.executor.submit(_ready) for _ in range(self.spec.workers)]:
                f.result()

    def restart(self) -> None:
        """Replace a broken process pool with a fresh one."""
        if self.spec.kind == "local":
            self.executor.shutdown(wait=False, cancel_futures=True)
            self.executor = self._start()
            self.generation += 1

    def close(self, *, abort: bool = False) -> None:
        """Shut the backend down (a LocalCluster too). ``abort``: a process pool's workers are
        terminated instead of finishing their tasks (an interrupted search: a task of the
        exhaustive search may run for many seconds)."""
        executor = getattr(self, "executor", None)
        if isinstance(executor, cf.ProcessPoolExecutor) and abort:
            executor.shutdown(wait=False, cancel_futures=True)
            for child in multiprocessing.active_children():
                if child.pid not in self._other_children:  # ours: started with the pool
                    child.terminate()
                    child.join(5)
        elif isinstance(executor, cf.ProcessPoolExecutor):
            executor.shutdown(wait=True, cancel_futures=True)
        elif executor is not None:
            executor.shutdown(wait=True)
        for name in ("_client", "_cluster"):
            obj = getattr(self, name, None)
            if obj is not None:
                try:
                    obj.close()
                except Exception:
                    logging.getLogger(__name__).debug("closing %s failed", name, exc_info=True)


def _ready() -> bool:
    return True


def die_with_parent(parent: int) -> None:
    """In a pool worker: end when the process that started it ends, however it ends.

    A worker outlives a parent killed by SIGKILL (or one whose SIGTERM skips the pool's shutdown),
    reparented to PID 1 and holding the parent's stdout open. On Linux the kernel sends the worker
    SIGTERM when its parent dies (``PR_SET_PDEATHSIG``); a parent that died before this ran is
    caught by comparing the parent PID.
    """
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        with contextlib.suppress(OSError, AttributeError):  # no prctl: the check below still runs
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:
        os._exit(1)


@contextmanager
def open_pool(spec: ExecutorSpec) -> Iterator[Pool]:
    """Open a backend and always close it."""
    pool = Pool(spec)
    try:
        yield pool
    except BaseException:
        pool.close(abort=True)  # Ctrl-C, an error: do not wait for the tasks in flight
        raise
    pool.close()


def default_workers() -> int:
    """Processes of the default local pool: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def check_retries(retries: object) -> int:
    """``retries`` as an integer in ``[0, MAX_RETRIES]``.

    Raises:
        DesignError: Anything else (bools and floats included).
    """
    if (
        isinstance(retries, bool)
        or not isinstance(retries, int | np.integer)
        or not 0 <= retries <= MAX_RETRIES
    ):
        raise DesignError(f"retries must be an integer in [0, {MAX_RETRIES}], got {shown(retries)}")
    return int(retries)


@dataclass(frozen=True)
class BatchOutcome:
    """Results by batch index, and the batches that failed (index -> reason)."""

    results: dict[int, Any]
    failed: dict[int, str]


def _is_worker_death(exc: BaseException) -> bool:
    # Dask cancels a task whose inputs died with a worker (seen when a worker is killed mid-run)
    if isinstance(exc, cf.process.BrokenProcessPool | cf.CancelledError):
        return True
    return type(exc).__name__ == "KilledWorker"


def run_batches(
    pool: Pool,
    fn: Callable[..., Any],
    batches: Iterable[Any],
    *,
    args: tuple[Any, ...] = (),
    retries: int = 2,
    on_done: Callable[[int, Any], None] | None = None,
) -> BatchOutcome:
    """Run ``fn(*args, batch)`` for every batch on ``pool``; see the module docstring.

    ``batches`` is read lazily, a batch when a worker can take one (at most two per worker
    ahead), so an iterator may size each batch from the results so far. ``on_done(index,
    result)`` is called as each batch finishes (for progress); the outcome is keyed by batch
    index, the order in which the batches were read. A :class:`~modman.errors.ModmanError` raised
    in a worker is re-raised.

    Raises:
        DesignError: ``retries`` is not an integer in ``[0, MAX_RETRIES]``.
    """
    retries = check_retries(retries)
    results: dict[int, Any] = {}
    failed: dict[int, str] = {}
    source = iter(batches)
    drawn: list[Any] = []
    attempts: list[int] = []
    exhausted = False
    suspects: list[int] = []
    running: dict[cf.Future[Any], int] = {}
    prefetch = 2 * pool.capacity  # keep every worker busy while results travel back
    while not exhausted or suspects or running:
        while suspects and not running:
            i = suspects.pop()
            running[pool.executor.submit(fn, *args, drawn[i])] = i
        while not exhausted and not suspects and len(running) < prefetch:
            batch = next(source, _END)
            if batch is _END:
                exhausted = True
                break
            drawn.append(batch)
            attempts.append(0)
            running[pool.executor.submit(fn, *args, batch)] = len(drawn) - 1
        if not running:
            continue
        done, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
        broken = False
        for fut in sorted(done, key=lambda f: running[f]):
            i = running.pop(fut)
            try:
                result = fut.result()
            except ModmanError:
                raise
            except BaseException as exc:
                if not _is_worker_death(exc):
                    raise
                broken = True
                attempts[i] += 1
                if attempts[i] > retries:
                    failed[i] = f"its worker died {attempts[i]} times ({type(exc).__name__})"
                else:
                    suspects.append(i)
                continue
            results[i] = result
            if on_done is not None:
                on_done(i, result)
        if broken:
            # every other batch in flight died with the pool: run them again, one at a time
            for fut, i in sorted(running.items(), key=lambda kv: kv[1]):
                fut.cancel()
                suspects.append(i)
            running.clear()
            suspects.sort(reverse=True)
            pool.restart()
    return BatchOutcome(results=results, failed=failed)


@dataclass(frozen=True)
class Submitted:
    """A batch on its way: ``fn(*args, batch)`` running as ``future`` on the pool's executor of
    restart generation ``generation``."""

    fn: Callable[..., Any]
    args: tuple[Any, ...]
    batch: Any
    future: cf.Future[Any]
    generation: int


def submit(pool: Pool, fn: Callable[..., Any], batch: Any, *, args: tuple[Any, ...] = ()) -> Submitted:
    """Start ``fn(*args, batch)`` on ``pool`` without waiting (collect it with :func:`collect`).

    A process pool that a dead worker broke refuses new work: it is restarted and the batch
    submitted to the new one (the batches still out on the old one fail and are rerun when
    collected).
    """
    try:
        future = pool.executor.submit(fn, *args, batch)
    except cf.process.BrokenProcessPool:
        pool.restart()
        future = pool.executor.submit(fn, *args, batch)
    return Submitted(fn, args, batch, future, pool.generation)


def collect(pool: Pool, sub: Submitted, *, retries: int = 2) -> tuple[bool, Any]:
    """Wait for a submitted batch: ``(True, result)``, or ``(False, reason)`` when its worker
    died more than ``retries`` times (the reruns go through :func:`run_batches`, one at a time).

    A :class:`~modman.errors.ModmanError` raised in a worker is re-raised.

    Raises:
        DesignError: ``retries`` is not an integer in ``[0, MAX_RETRIES]``.
    """
    retries = check_retries(retries)
    try:
        return True, sub.future.result()
    except ModmanError:
        raise
    except BaseException as exc:
        if not _is_worker_death(exc):
            raise
        if pool.generation == sub.generation:
            pool.restart()  # its pool is broken (a no-op on Dask, which reschedules by itself)
        out = run_batches(pool, sub.fn, [sub.batch], args=sub.args, retries=retries - 1) if retries else None
        if out is not None and 0 in out.results:
            return True, out.results[0]
        return False, f"its worker died {retries + 1} times ({type(exc).__name__} first)"
