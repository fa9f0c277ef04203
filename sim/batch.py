"""Run tasks of one module-level function over a local process pool or a Ray cluster.

A :class:`Batch` runs picklable tasks on a local ``multiprocessing`` spawn pool (the
default) or as Ray tasks (``ray_address``: ``local`` starts a Ray here with ``workers``
CPUs, ``HOST:PORT`` joins a running cluster; a Ray already connected in this process is
used as it is), started on the batch's first tasks. Each worker process runs
``initializer(*initargs)`` once before its first task of the batch: the pool's when it
starts, a Ray worker lazily on that task. Results come back to the caller as objects
(no shared file system is assumed), so the caller writes every file. A Ray task whose
worker process dies is retried (:data:`TASK_RETRIES` times). Ray is an optional
dependency (the ``cluster`` extra), imported only when asked for.
"""

from __future__ import annotations

import argparse
import multiprocessing
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from types import ModuleType, TracebackType
from typing import Any, TypeVar

LOCAL_RAY = "local"
TASK_RETRIES = 3

T = TypeVar("T")
R = TypeVar("R")

Initializer = Callable[..., None] | None

_initialised_batch: str | None = None  # in a Ray worker: the batch its initializer last ran for


class RayMissingError(RuntimeError):
    """``--ray`` was asked for but Ray is not installed."""


def add_ray_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--ray ADDRESS`` to a command's parser."""
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        help=f"run on Ray: '{LOCAL_RAY}' starts one here with --workers CPUs, HOST:PORT "
        "joins a running cluster (needs the cluster extra)",
    )


def require_ray() -> ModuleType:
    """The ``ray`` module.

    Raises:
        RayMissingError: Ray is not installed (the message says how to install it).
    """
    try:
        import ray
    except ImportError:
        raise RayMissingError(
            '--ray needs the cluster extra: pip install -e ".[cluster]"'
        ) from None
    return ray


def _in_ray_worker(
    init: tuple[str, Initializer, Sequence[Any]], function: Callable[[T], R], task: T
) -> R:
    """One Ray task: the batch's initializer first if this process has not run it yet."""
    global _initialised_batch
    batch_id, initializer, initargs = init
    if _initialised_batch != batch_id:
        if initializer is not None:
            initializer(*initargs)
        _initialised_batch = batch_id
    return function(task)


class Batch:
    """A context manager that runs tasks of module-level functions (see the module's text)."""

    def __init__(
        self,
        workers: int,
        initializer: Initializer = None,
        initargs: Sequence[Any] = (),
        ray_address: str | None = None,
    ) -> None:
        self._workers = workers
        self._initializer = initializer
        self._initargs = tuple(initargs)
        self._ray_address = ray_address
        self._pool: Any = None
        self._remote: Any = None
        self._init_ref: Any = None

    def __enter__(self) -> Batch:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def _start(self) -> None:
        """Start the pool, or connect to Ray, on the batch's first tasks."""
        if self._pool is not None or self._init_ref is not None:
            return
        if self._ray_address is None:
            context = multiprocessing.get_context("spawn")
            self._pool = context.Pool(self._workers, self._initializer, self._initargs)
            return
        ray = require_ray()
        if not ray.is_initialized():
            if self._ray_address == LOCAL_RAY:
                ray.init(num_cpus=self._workers)
            else:
                ray.init(address=self._ray_address)
        self._remote = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(_in_ray_worker)
        self._init_ref = ray.put((uuid.uuid4().hex, self._initializer, self._initargs))

    def imap_unordered(self, function: Callable[[T], R], tasks: Iterable[T]) -> Iterator[R]:
        """``function(task)`` for every task, yielded as each finishes."""
        self._start()
        if self._pool is not None:
            yield from self._pool.imap_unordered(function, tasks)
            return
        ray = require_ray()
        pending = [self._remote.remote(self._init_ref, function, task) for task in tasks]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        finally:
            for ref in pending:  # the caller stopped early: the rest is not wanted
                ray.cancel(ref)

    def map(self, function: Callable[[T], R], tasks: Iterable[T]) -> list[R]:
        """``function(task)`` for every task, in the tasks' order."""
        self._start()
        if self._pool is not None:
            return list(self._pool.map(function, tasks))
        ray = require_ray()
        return list(ray.get([self._remote.remote(self._init_ref, function, t) for t in tasks]))
