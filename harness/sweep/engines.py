"""Where a sweep's cases run: local worker processes, or a Dask distributed cluster.

Both engines take the cases still to run and hand every finished row to ``on_row`` as it arrives, in the order
they finish.  A case gives the same row on either (the same code on a reset FMU instance; only ``wall_time``
differs), so a sweep's results do not depend on where it ran.

* :func:`run_local`: ``workers`` processes (spawned, so nothing of the parent's state is shared), each a loop over
  the cases it is sent on one :class:`~harness.sweep.worker.CaseRunner`.  Each worker has a pipe of its own, so
  the parent knows which case each one runs: a worker still busy :data:`KILL_GRACE` s after its case's time limit
  (stuck inside one FMU call) is killed and replaced and the case recorded as a timeout; a worker that dies (killed
  from outside) is replaced and its case run again, once (as Dask reschedules a lost worker's tasks); a case whose
  worker dies twice is an error.
* :func:`run_dask`: every case submitted to a ``distributed.Client`` (an existing scheduler, or a LocalCluster);
  Dask reschedules the tasks of a lost worker on the others, and a case it gives up on becomes an error row.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from collections import deque
from collections.abc import Callable, Iterable
from multiprocessing.connection import Connection, wait
from typing import Any

from .spec import Case
from .worker import CaseRunner, error_row, run_in_dask_worker

__all__ = ["KILL_GRACE", "DaskMissingError", "dask_client", "run_dask", "run_local"]

KILL_GRACE = 30.0
"""Seconds past a case's time limit after which the local engine kills its worker process."""

Row = dict[str, Any]


def _worker_main(conn: Connection, timeout: float, keep_dir: str | None) -> None:
    """A local worker: run each case it is sent, send back its row; None ends it."""
    runner = CaseRunner()
    try:
        while True:
            try:
                case = conn.recv()
            except (EOFError, KeyboardInterrupt):
                break
            if case is None:
                break
            conn.send(runner.run(case, timeout, keep_dir))
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group; the parent handles it
        pass
    finally:
        runner.close()


class _Worker:
    def __init__(self, ctx: Any, timeout: float, keep_dir: str | None) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, timeout, keep_dir), daemon=True)
        self.process.start()
        child.close()
        self.case: Case | None = None
        self.started = 0.0

    def send(self, case: Case) -> None:
        self.case, self.started = case, time.monotonic()
        self.conn.send(case)

    def stop(self, kill: bool = False) -> None:
        if kill:
            self.process.kill()
        else:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self.process.join(timeout=5.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def run_local(
    cases: Iterable[Case], workers: int, timeout: float, on_row: Callable[[Row], None], keep_dir: str | None = None
) -> None:
    """Run ``cases`` on ``workers`` local processes (module docstring)."""
    ctx = mp.get_context("spawn")
    todo = deque(cases)
    retried: set[int] = set()
    pool = [_Worker(ctx, timeout, keep_dir) for _ in range(max(1, min(workers, len(todo))))] if todo else []
    try:
        while todo or any(w.case is not None for w in pool):
            for w in pool:
                if w.case is None and todo:
                    w.send(todo.popleft())
            busy = [w for w in pool if w.case is not None]
            now = time.monotonic()
            waits = [w.started + timeout + KILL_GRACE - now for w in busy]
            ready = wait([w.conn for w in busy], timeout=max(0.0, min(waits)) if math.isfinite(min(waits)) else None)
            for w in busy:
                case = w.case
                assert case is not None
                if w.conn in ready:
                    try:
                        row = w.conn.recv()
                    except (EOFError, OSError):
                        code = w.process.exitcode
                        pool[pool.index(w)] = _replace(w, ctx, timeout, keep_dir, kill=True)
                        if case.index not in retried:  # a worker killed from outside: the case runs again once
                            retried.add(case.index)
                            todo.appendleft(case)
                            continue
                        row = error_row(case, "error", f"the worker process died twice (exit code {code}) running it")
                    else:
                        w.case = None
                    on_row(row)
                elif time.monotonic() > w.started + timeout + KILL_GRACE:
                    on_row(error_row(case, "timeout", f"over the time limit of {timeout:g} s; its worker was killed"))
                    pool[pool.index(w)] = _replace(w, ctx, timeout, keep_dir, kill=True)
    finally:
        for w in pool:
            w.stop(kill=w.case is not None)


def _replace(w: _Worker, ctx: Any, timeout: float, keep_dir: str | None, kill: bool) -> _Worker:
    w.case = None
    w.stop(kill=kill)
    return _Worker(ctx, timeout, keep_dir)


class DaskMissingError(RuntimeError):
    """Dask's distributed scheduler is not installed."""


def dask_client(scheduler: str | None, local_workers: int | None) -> Any:
    """A ``distributed.Client`` of the scheduler at ``scheduler``, or of a new LocalCluster of ``local_workers``
    single-threaded worker processes."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise DaskMissingError(
            "running on Dask needs dask and distributed: pip install 'wallmo[cluster]' (or '.[cluster]' in a "
            "checkout); without them the local engine (--workers N) runs the sweep"
        ) from None
    if scheduler is not None:
        return Client(scheduler, timeout="30s")
    cluster = LocalCluster(n_workers=local_workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster)


def run_dask(
    cases: Iterable[Case], client: Any, timeout: float, on_row: Callable[[Row], None], keep_dir: str | None = None
) -> None:
    """Run ``cases`` on the Dask cluster of ``client`` (module docstring)."""
    from distributed import as_completed

    futures = {}
    for case in cases:
        key = f"wallmo-{case.name}-{id(case)}"
        fut = client.submit(run_in_dask_worker, case, timeout, keep_dir, pure=False, key=key)
        futures[fut] = case
    try:
        for fut in as_completed(futures):
            case = futures[fut]
            try:
                row = fut.result()
            except Exception as e:  # the cluster gave up on the case (e.g. its workers kept dying)
                row = error_row(case, "error", f"Dask: {type(e).__name__}: {e}")
            on_row(row)
    finally:
        client.cancel([f for f in futures if not f.done()])
