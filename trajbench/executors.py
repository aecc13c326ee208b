"""Executors: where an experiment's tasks run.

- :class:`LocalExecutor`: in this process (``workers=1``) or a local process pool;
- :class:`RayExecutor`: a local Ray instance, or an existing cluster (``address``).

Both run the same pure function on the same self-contained tasks, so the same seeds give the same
results whichever executor runs them. A worker that dies (segfault, out-of-memory kill) is retried
a bounded number of times; then the executor yields a :class:`WorkerDied` in place of the task's
result, and the caller records the task as failed and goes on. Executors know nothing of what a
task is: they run any picklable function on any picklable items.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar

from trajbench.errors import InputError, MissingDependencyError
from trajbench.interrupts import die_with_parent

PREFETCH_PER_WORKER = 1
"""Tasks queued per pool worker beyond the one it runs, so that none waits for the next."""

WORKER_STOP_S = 5.0
"""How long an interrupted pool waits for each terminated worker to exit [s]."""

GROWTH_POLL_S = 0.05
"""How often a pool with fewer workers than allowed reconsiders starting another [s]."""

DEFAULT_MAX_RETRIES = 2
"""Times a task whose worker died is tried again before it is recorded as failed."""

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class WorkerDied:
    """Yielded in place of a result when the task's worker died on every attempt.

    Attributes:
        attempts: how many times the task was tried.
        reason: what the pool or Ray said.
    """

    attempts: int
    reason: str

    @property
    def message(self) -> str:
        """One line for the run's record."""
        return f"worker died on all {self.attempts} attempts ({self.reason}); recorded as failed"


class Executor(Protocol):
    """Runs tasks; yields (task, result or :class:`WorkerDied`) pairs in completion order."""

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[T, R | WorkerDied]]:
        """Execute ``fn`` on every task."""
        ...


THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def init_worker(parent: int | None = None) -> None:
    """Pool initializer: the worker dies with its parent (the process ``parent``, which started
    it: gone already if it was killed while the worker started) and leaves Ctrl-C to it
    (:func:`trajbench.interrupts.die_with_parent`), and uses one BLAS/OpenMP thread (a worker is
    a core) unless the user set these variables; runs before a task imports numpy's or torch's
    kernels. Ray does the same for its workers."""
    die_with_parent(parent)
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


def _ready(fn: Callable[..., Any]) -> None:
    """A worker's first call: it returns once the worker has started and imported ``fn``'s
    module (its start-up measured)."""


def _timed(fn: Callable[[T], R], task: T) -> tuple[R, float]:
    """``fn(task)`` and how long it took in the worker [s]."""
    start = time.perf_counter()
    result = fn(task)
    return result, time.perf_counter() - start


@dataclass
class Growth:
    """When a pool starts another worker (workers start one at a time, as the work asks).

    With ``w`` workers busy and ``R`` seconds of work waiting, another worker that is ready
    after its start-up ``S`` ends the batch at ``S + (R - S w) / (w + 1)`` instead of ``R / w``:
    sooner exactly when ``R > S w``. ``S`` is the first worker's measured start-up; ``R`` is
    the waiting tasks times the mean task time so far, tasks still running counted at their
    elapsed time (a lower bound), so that long tasks start the next worker before the first
    ends. A small job thus runs on one worker, as fast as ``workers=1``.
    """

    startup_s: float | None = None
    total_s: float = 0.0
    count: int = 0

    def started(self, seconds: float) -> None:
        """A worker was ready ``seconds`` after it was spawned."""
        if self.startup_s is None:
            self.startup_s = seconds

    def finished(self, seconds: float) -> None:
        """A task took ``seconds`` in its worker."""
        self.total_s += seconds
        self.count += 1

    def worth_another(
        self, workers: int, starting: int, waiting: int, running: Sequence[float]
    ) -> bool:
        """Whether one more worker ends the batch sooner.

        Args:
            workers: workers started.
            starting: of these, the ones not ready yet (none is added while one starts).
            waiting: tasks not started yet.
            running: elapsed times of the tasks running now [s].
        """
        n = self.count + len(running)
        if starting or self.startup_s is None or not waiting or not n:
            return False
        mean_s = (self.total_s + sum(running)) / n
        return waiting * mean_s > self.startup_s * workers


@dataclass
class _Worker(Generic[T, R]):
    """One worker process of a batch (a pool of width 1, so that workers start one at a time).

    Attributes:
        pool: the worker's pool.
        ping: its :func:`_ready` call until it returned.
        spawned: when it was started (monotonic) [s].
        last: when its last call returned, i.e. when its running task started [s].
        running: its tasks in flight (the first running, the others queued behind it).
    """

    pool: cf.ProcessPoolExecutor
    ping: cf.Future[None] | None
    spawned: float
    last: float = 0.0
    running: dict[cf.Future[tuple[R, float]], tuple[int, T]] = field(default_factory=dict)

    @property
    def futures(self) -> list[cf.Future[Any]]:
        """What the worker has in flight."""
        return [*self.running, *([self.ping] if self.ping is not None else [])]

    @property
    def busy(self) -> bool:
        """Whether anything is in flight."""
        return bool(self.running) or self.ping is not None


class LocalExecutor:
    """Tasks in this process (``workers=1``) or a pool of ``workers`` spawned processes.

    Args:
        workers: number of worker processes; 1 runs in this process (no retry possible: a
            crash there ends the experiment, which ``--resume`` continues), unless
            ``isolated``.
        max_retries: retries of a task whose worker process died. When a worker dies, every
            task that was in flight (running or queued in the pool) is run again alone, and only
            a task that kills its worker alone is charged an attempt.
        isolated: with ``workers=1``, still run the tasks in one worker process, so that this
            process stays responsive (an interrupt is acted on at once, even while a solver
            runs in C) and a crash of a task is retried; ``trajbench run`` does so. About a
            second of start-up.
    """

    growth: type[Growth] = Growth
    """When another worker is started (a benchmark swaps in a policy that starts all at once)."""

    def __init__(
        self, workers: int = 1, *, max_retries: int = DEFAULT_MAX_RETRIES, isolated: bool = False
    ) -> None:
        if workers < 1:
            raise InputError(f"workers must be at least 1, got {workers}", field="workers")
        if max_retries < 0:
            raise InputError(f"max_retries must be >= 0, got {max_retries}", field="max_retries")
        self.workers = workers
        self.max_retries = max_retries
        self.isolated = isolated

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[T, R | WorkerDied]]:
        """Execute ``fn`` on every task."""
        if self.workers == 1 and not self.isolated:
            for task in tasks:
                yield task, fn(task)
            return
        queue = list(enumerate(tasks))[::-1]  # pop() from the end keeps the submission order
        suspects: list[tuple[int, T]] = []  # in flight when a worker died: each retried alone
        attempts: Counter[int] = Counter()
        while queue or suspects:
            if suspects:
                yield from self._alone(fn, suspects.pop(), suspects, attempts)
            else:
                yield from self._batch(fn, queue, suspects)

    @contextlib.contextmanager
    def _pool(self, width: int) -> Iterator[cf.ProcessPoolExecutor]:
        """A pool of ``width`` spawned workers; on an interrupt (or any error) its workers are
        stopped at once instead of finishing their tasks."""
        ctx = multiprocessing.get_context("spawn")
        pool = cf.ProcessPoolExecutor(
            width, mp_context=ctx, initializer=init_worker, initargs=(os.getpid(),)
        )
        try:
            yield pool
        except BaseException:
            processes = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            for process in processes:
                process.join(WORKER_STOP_S)
            raise
        pool.shutdown(wait=True)

    def _batch(
        self, fn: Callable[[T], R], queue: list[tuple[int, T]], suspects: list[tuple[int, T]]
    ) -> Iterator[tuple[T, R | WorkerDied]]:
        """Run queued tasks on up to ``workers`` worker processes, started one at a time while
        :class:`Growth` says another pays for its start-up, until the queue is empty or a worker
        dies; the tasks in flight on a worker that dies go to ``suspects``."""
        with contextlib.ExitStack() as stack:
            workers: list[_Worker[T, R]] = []
            growth = self.growth()
            broken = False

            def add_worker() -> None:
                pool = stack.enter_context(self._pool(1))
                workers.append(_Worker(pool, pool.submit(_ready, fn), time.monotonic()))

            def refill() -> None:
                """Keep each worker's tasks queued; mark the batch broken when a worker is."""
                nonlocal broken
                for worker in workers:
                    while queue and not broken and len(worker.running) <= PREFETCH_PER_WORKER:
                        try:
                            future = worker.pool.submit(_timed, fn, queue[-1][1])
                        except BrokenProcessPool:  # died since the last check: not submitted
                            broken = True
                            break
                        worker.running[future] = queue.pop()

            add_worker()
            refill()
            while any(w.busy for w in workers):
                futures = [f for w in workers for f in w.futures]
                poll = GROWTH_POLL_S if len(workers) < self.workers else None
                done, _ = cf.wait(futures, timeout=poll, return_when=cf.FIRST_COMPLETED)
                finished: list[tuple[T, R | WorkerDied]] = []
                now = time.monotonic()
                for worker in workers:
                    if worker.ping is not None and worker.ping in done:
                        ping, worker.ping = worker.ping, None
                        worker.last = now
                        try:
                            ping.result()
                        except BrokenProcessPool:  # died starting: its tasks fail below
                            broken = True
                        else:
                            growth.started(now - worker.spawned)
                    for future in [f for f in worker.running if f in done]:
                        item = worker.running.pop(future)
                        worker.last = now
                        try:
                            result, duration = future.result()
                        except BrokenProcessPool:
                            broken = True
                            suspects.append(item)
                            continue
                        growth.finished(duration)
                        finished.append((item[1], result))
                ready = [w for w in workers if w.ping is None]
                waiting = (
                    len(queue)
                    + sum(len(w.running) for w in workers)
                    - sum(1 for w in ready if w.running)
                )
                running = [now - w.last for w in ready if w.running]
                if (
                    not broken
                    and len(workers) < self.workers
                    and growth.worth_another(
                        len(workers), len(workers) - len(ready), waiting, running
                    )
                ):
                    add_worker()
                # refill before handing results back, so that no worker waits on the caller
                refill()
                yield from finished

    def _alone(
        self,
        fn: Callable[[T], R],
        item: tuple[int, T],
        suspects: list[tuple[int, T]],
        attempts: Counter[int],
    ) -> Iterator[tuple[T, R | WorkerDied]]:
        """Run one suspect in a pool of its own: a death now is its own, and costs an attempt."""
        index, task = item
        with self._pool(1) as pool:
            try:
                yield task, pool.submit(fn, task).result()
                return
            except BrokenProcessPool as exc:
                reason = str(exc)
        attempts[index] += 1
        if attempts[index] > self.max_retries:
            yield task, WorkerDied(attempts[index], reason)
        else:
            suspects.append(item)


class RayExecutor:
    """Tasks on Ray: a local instance with ``workers`` CPUs, or the cluster at ``address``.

    Args:
        workers: CPUs of a local Ray instance (ignored with an address).
        address: an existing cluster (``ray://host:10001``, ``HOST:6379`` or ``auto``); None
            takes Ray's own ``RAY_ADDRESS`` variable, and without it starts a local instance.
        max_retries: Ray's retries of a task whose worker died.
    """

    def __init__(
        self,
        workers: int | None = None,
        *,
        address: str | None = None,
        max_retries: int = DEFAULT_MAX_RETRIES,
    ) -> None:
        if workers is not None and workers < 1:
            raise InputError(f"workers must be at least 1, got {workers}", field="workers")
        self.workers = workers
        self.address = address
        self.max_retries = max_retries

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[T, R | WorkerDied]]:
        """Execute ``fn`` on every task."""
        try:
            import ray
            from ray.exceptions import RayError
        except ImportError as exc:
            raise MissingDependencyError(
                'the Ray executor needs ray: pip install "trajbench[ray]"'
            ) from exc
        started_here = not ray.is_initialized()
        if started_here:
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                         "configure_logging": False}  # fmt: skip
            address = self.address or os.environ.get("RAY_ADDRESS")
            if address:  # a cluster sizes itself: no num_cpus (Ray refuses it with an address)
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = self.workers or multiprocessing.cpu_count()
            ray.init(**kwargs)
        try:
            remote = ray.remote(num_cpus=1, max_retries=self.max_retries)(fn)
            pending = {remote.remote(task): task for task in tasks}
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    task = pending.pop(ref)
                    try:
                        result: R | WorkerDied = ray.get(ref)
                    except RayError as exc:  # the worker died on every attempt
                        result = WorkerDied(self.max_retries + 1, type(exc).__name__)
                    yield task, result
        finally:
            if started_here:
                ray.shutdown()


def make_executor(kind: str, *, workers: int = 1, address: str | None = None) -> Executor:
    """An executor by name: ``local`` (worker processes, even for one worker) or ``ray``.

    Raises:
        InputError: for another name, or ``address`` with the local executor.
    """
    if kind == "local":
        if address:
            raise InputError(
                "--ray-address needs --executor ray", field="ray_address", value=address
            )
        return LocalExecutor(workers, isolated=True)
    if kind == "ray":
        return RayExecutor(workers, address=address)
    raise InputError(f"unknown executor {kind!r}; valid: local, ray", field="executor", value=kind)
