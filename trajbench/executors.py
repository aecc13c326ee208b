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
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from trajbench.errors import InputError, MissingDependencyError
from trajbench.interrupts import die_with_parent

PREFETCH_PER_WORKER = 1
"""Tasks queued per pool worker beyond the one it runs, so that none waits for the next."""

WORKER_STOP_S = 5.0
"""How long an interrupted pool waits for each terminated worker to exit [s]."""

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


def init_worker() -> None:
    """Pool initializer: the worker dies with its parent and leaves Ctrl-C to it
    (:func:`trajbench.interrupts.die_with_parent`), and uses one BLAS/OpenMP thread (a worker is
    a core) unless the user set these variables; runs before a task imports numpy's or torch's
    kernels. Ray does the same for its workers."""
    die_with_parent()
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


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
        pool = cf.ProcessPoolExecutor(width, mp_context=ctx, initializer=init_worker)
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
        """Run queued tasks on a pool until the queue is empty or a worker dies; the tasks in
        flight when one dies go to ``suspects``."""
        depth = self.workers * (1 + PREFETCH_PER_WORKER)
        with self._pool(self.workers) as pool:
            running: dict[cf.Future[R], tuple[int, T]] = {}

            def refill() -> bool:
                """Keep ``depth`` tasks in the pool; False once the pool is broken."""
                while queue and len(running) < depth:
                    try:
                        running[pool.submit(fn, queue[-1][1])] = queue[-1]
                    except BrokenProcessPool:  # died since the last check: not submitted
                        return False
                    queue.pop()
                return True

            broken = not refill()
            while running:
                done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                finished: list[tuple[T, R | WorkerDied]] = []
                for fut in done:
                    item = running.pop(fut)
                    try:
                        finished.append((item[1], fut.result()))
                    except BrokenProcessPool:
                        broken = True
                        suspects.append(item)
                # refill before handing results back, so that no worker waits on the caller
                broken = broken or not refill()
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
        workers: CPUs of a local Ray instance (ignored with ``address``).
        address: an existing cluster (``ray://host:10001`` or ``auto``); None starts a local one.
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
            if self.address:
                kwargs["address"] = self.address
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
