"""Run independent tasks in parallel: a local process pool by default, Ray when asked.

Each task's outcome comes back as soon as it finishes, so callers can write it at once.
A task that raises is returned as a failure with its traceback; it never stops the others.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Generic, TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class Outcome(Generic[T]):
    """One task's result, or the error that ended it."""

    task: T
    value: Any = None
    error: str | None = None
    """Traceback text when the task raised, else None."""

    @property
    def ok(self) -> bool:
        return self.error is None


def _single_thread() -> None:
    """Pool initializer: one torch/BLAS thread per worker, so workers don't oversubscribe cores."""
    os.environ["OMP_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)


def _guarded(fn: Callable[[T], Any], task: T) -> Outcome[T]:
    try:
        return Outcome(task, value=fn(task))
    except Exception:  # recorded, never raised: one crash must not stop a sweep
        return Outcome(task, error=traceback.format_exc())


def run_parallel(fn: Callable[[T], Any], tasks: Iterable[T], workers: int = 1,
                 ray_address: str | None = None) -> Iterator[Outcome[T]]:
    """Yield ``Outcome(task, fn(task))`` for every task, in completion order.

    ``fn`` must be a module-level function (it is sent to other processes).
    ``workers`` is the pool size (1 runs in this process, with one torch thread like a pool
    worker, restored afterwards); ``ray_address`` is ``None`` for the
    pool, ``"local"`` to start a local Ray with ``workers`` CPUs, or ``"auto"`` / an address to
    join a running Ray cluster.
    """
    tasks = list(tasks)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if ray_address is not None:
        yield from _run_ray(fn, tasks, workers, ray_address)
    elif workers == 1:
        import torch

        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # as in a pool worker: torch threads starve on a busy machine
        try:
            for task in tasks:
                yield _guarded(fn, task)
        finally:
            torch.set_num_threads(threads)
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                 initializer=_single_thread) as pool:
            futures = {pool.submit(_guarded, fn, t): t for t in tasks}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    try:
                        yield fut.result()
                    except Exception:  # the worker process died (BrokenProcessPool)
                        yield Outcome(futures[fut], error=traceback.format_exc())


def _run_ray(fn: Callable[[T], Any], tasks: list[T], workers: int,
             address: str) -> Iterator[Outcome[T]]:
    try:
        import ray
    except ImportError:
        raise RuntimeError("Ray is not installed: pip install 'cspace-geodesic[cluster]'") from None
    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(_ray_task)
    try:
        refs = {remote.remote(fn, t): t for t in tasks}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    yield ray.get(ref)
                except Exception:  # the worker process itself died
                    yield Outcome(refs[ref], error=traceback.format_exc())
    finally:
        if started:
            ray.shutdown()


def _ray_task(fn: Callable[[T], Any], task: T) -> Outcome[T]:
    _single_thread()
    return _guarded(fn, task)
