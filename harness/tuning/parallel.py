"""Point-wise work of the grid analysis and the tuner on this machine's cores.

The tuner and the grid analysis evaluate one function at every operating point of a grid (a joint loop's margins,
a pass/fail check of candidate gains), again and again with new gains.  :class:`PointPool` keeps the points in
``workers`` processes and maps such a function over point indices in chunks; ``workers = 1`` does the same in this
process.  Each worker receives the points once, when it starts, and keeps what it derives from them alone (the ZOH
plant, its modal form: :func:`harness.tuning.loops.memo`) across calls.  Both ways run the same function on the
same point, so the results are the same (tests/test_tuning.py compares them bit for bit).

The workers are spawned (nothing of the parent's state is shared, as in harness/sweep/engines.py) with numpy's
BLAS single-threaded (``OPENBLAS_NUM_THREADS=1`` and the like, set in the environment each worker starts with,
since BLAS reads them when it loads).  The matrices here are 6 x 6 to 15 x 15, where a second BLAS thread only
spins on the other core: the serial ``wallmo tune`` ran at 180 % CPU, and with the machine loaded scipy's ``expm``
of a 9 x 9 took 4.8 ms with BLAS threads against 13 us without.  Workers ignore SIGINT: Ctrl-C reaches the parent,
which cancels what is queued and stops them.
"""

from __future__ import annotations

import math
import os
import signal
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from multiprocessing.context import SpawnContext, SpawnProcess
from typing import Any, Protocol, TypeVar

from .linearise import OperatingPoint

__all__ = [
    "CHUNKS_PER_WORKER",
    "SINGLE_THREADED_BLAS",
    "Advance",
    "PointPool",
    "default_workers",
]

T = TypeVar("T")

SINGLE_THREADED_BLAS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""The environment of a worker: one BLAS thread (OpenBLAS, OpenMP builds, MKL)."""

CHUNKS_PER_WORKER = 8
"""A pass over the points is cut into about this many chunks per worker: small enough that an early stop
(:meth:`PointPool.first_failure`) wastes little, large enough that sending a chunk (~0.2 ms) is negligible."""


class Advance(Protocol):
    """What the pool reports progress to (:class:`harness.tuning.progress.Progress`)."""

    def advance(self, n: int = 1) -> None:
        """``n`` more points evaluated."""

    def skip(self, n: int) -> None:
        """``n`` points of the planned work will not be evaluated (a pass stopped at a failure)."""


def default_workers() -> int:
    """The number of cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _WorkerProcess(SpawnProcess):
    """A spawned process that starts with :data:`SINGLE_THREADED_BLAS` in its environment (the parent's own
    environment is restored once the child has started)."""

    def start(self) -> None:
        with _environment(SINGLE_THREADED_BLAS):
            super().start()


class _WorkerContext(SpawnContext):
    Process = _WorkerProcess


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` spawned workers with single-threaded BLAS that ignore SIGINT, for work that
    is not a pass over fixed points (the gain schedule's nodes and configurations: harness/tuning/schedule.py)."""
    return ProcessPoolExecutor(workers, mp_context=_WorkerContext(), initializer=_ignore_sigint)


# A worker process's copy of the points, set once by _start_worker: the executor's initializer is the only way to
# give every worker the same data before its first task.
_POINTS: list[OperatingPoint] = []


def _start_worker(points: list[OperatingPoint]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _POINTS[:] = points


def _map_chunk(points: Sequence[OperatingPoint], fn: Callable[..., T], indices: Sequence[int],
               args: tuple[Any, ...]) -> list[T]:
    return [fn(points[i], *args) for i in indices]


def _first_failure_chunk(points: Sequence[OperatingPoint], fn: Callable[..., bool], indices: Sequence[int],
                         args: tuple[Any, ...]) -> int | None:
    for k, i in enumerate(indices):
        if not fn(points[i], *args):
            return k
    return None


def _worker_map(fn: Callable[..., T], indices: Sequence[int], args: tuple[Any, ...]) -> list[T]:
    return _map_chunk(_POINTS, fn, indices, args)


def _worker_first_failure(fn: Callable[..., bool], indices: Sequence[int], args: tuple[Any, ...]) -> int | None:
    return _first_failure_chunk(_POINTS, fn, indices, args)


def _worker_call(fn: Callable[..., T], indices: Sequence[int], args: tuple[Any, ...]) -> T:
    return fn([_POINTS[i] for i in indices], *args)


def _chunks(items: Sequence[int], size: int) -> list[Sequence[int]]:
    return [items[k:k + size] for k in range(0, len(items), size)]


class PointPool:
    """Operating points and the processes that evaluate functions on them (module docstring).

    The functions given to :meth:`map`, :meth:`first_failure` and :meth:`call` must be module-level (they are sent
    to the workers by name) and take the point (or the list of points) first, then ``args``.
    """

    def __init__(self, points: Sequence[OperatingPoint], workers: int = 1) -> None:
        """Hold ``points``; ``workers`` > 1 starts that many worker processes (each gets a copy of the points)."""
        self.points = list(points)
        self.workers = max(1, int(workers))
        self._index = {id(op): k for k, op in enumerate(self.points)}
        self._executor: ProcessPoolExecutor | None = None
        if self.workers > 1 and self.points:
            self._executor = ProcessPoolExecutor(self.workers, mp_context=_WorkerContext(),
                                                 initializer=_start_worker, initargs=(self.points,))

    def __enter__(self) -> PointPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers (what is still queued is cancelled)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def indices(self, points: Sequence[OperatingPoint]) -> list[int]:
        """The pool's indices of ``points`` (the same objects, not equal copies)."""
        try:
            return [self._index[id(op)] for op in points]
        except KeyError:
            raise ValueError("an operating point that is not in the pool") from None

    def _chunk_size(self, n: int) -> int:
        return max(1, math.ceil(n / (self.workers * CHUNKS_PER_WORKER)))

    def map(self, fn: Callable[..., T], indices: Sequence[int], args: tuple[Any, ...] = (),
            progress: Advance | None = None) -> list[T]:
        """[fn(point, *args) for each point of ``indices``], in that order."""
        if self._executor is None:
            out = []
            for i in indices:
                out.append(fn(self.points[i], *args))
                if progress:
                    progress.advance()
            return out
        futures = [(self._executor.submit(_worker_map, fn, chunk, args), len(chunk))
                   for chunk in _chunks(list(indices), self._chunk_size(len(indices)))]
        out = []
        try:
            for fut, n in futures:
                out.extend(fut.result())
                if progress:
                    progress.advance(n)
        finally:
            _cancel(f for f, _ in futures)
        return out

    def first_failure(self, fn: Callable[..., bool], order: Sequence[int], args: tuple[Any, ...] = (),
                      progress: Advance | None = None) -> int | None:
        """The position in ``order`` (point indices) of the first point, in that order, where fn(point, *args) is
        False, or None if it holds at every point.  Serially it stops at that point; in parallel the first point
        is tried alone (the caller puts the last failure there), then the rest in chunks, and the chunks after
        the first one that fails are cancelled."""
        order = list(order)
        if self._executor is None:
            return self._first_failure_here(fn, order, args, progress)
        if not order:
            return None
        first = self._executor.submit(_worker_first_failure, fn, order[:1], args).result()
        if progress:
            progress.advance()
        if first is not None:
            if progress:
                progress.skip(len(order) - 1)
            return 0
        return self._first_failure_in_chunks(fn, order, args, progress)

    def _first_failure_here(self, fn: Callable[..., bool], order: list[int], args: tuple[Any, ...],
                            progress: Advance | None) -> int | None:  # fmt: skip
        """:meth:`first_failure` in this process, stopping at the first failure."""
        for k, i in enumerate(order):
            ok = fn(self.points[i], *args)
            if progress:
                progress.advance()
            if not ok:
                if progress:
                    progress.skip(len(order) - k - 1)
                return k
        return None

    def _first_failure_in_chunks(self, fn: Callable[..., bool], order: list[int], args: tuple[Any, ...],
                                 progress: Advance | None) -> int | None:  # fmt: skip
        """:meth:`first_failure` on ``order[1:]`` in the workers, a chunk each, those after a failing one
        cancelled."""
        assert self._executor is not None
        size = self._chunk_size(len(order) - 1)
        starts = range(1, len(order), size)
        futures = [self._executor.submit(_worker_first_failure, fn, order[s:s + size], args) for s in starts]
        try:
            for s, fut in zip(starts, futures, strict=True):
                k = fut.result()
                if k is not None:
                    if progress:
                        progress.advance(k + 1)
                        progress.skip(len(order) - s - k - 1)
                    return s + k
                if progress:
                    progress.advance(len(order[s:s + size]))
        finally:
            _cancel(futures)
        return None

    def call(self, fn: Callable[..., T], indices: Sequence[int], args: tuple[Any, ...] = ()) -> T:
        """fn([the points of ``indices``], *args) as one task (in a worker if there are any)."""
        if self._executor is None:
            return fn([self.points[i] for i in indices], *args)
        return self._executor.submit(_worker_call, fn, list(indices), args).result()


def _cancel(futures: Iterable[Future[Any]]) -> None:
    """Cancel what has not started (a chunk already running finishes; its result is not used)."""
    for f in futures:
        f.cancel()
