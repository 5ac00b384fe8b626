"""Running one case: the co-simulation, its verdict, a time limit, and a row of results.

A :class:`CaseRunner` lives as long as its worker (a local worker process, or a Dask worker's thread) and keeps
its FMU instance across cases: a new case resets it (:meth:`harness.plant.Plant.reset`, about 0.4 ms) instead of
loading the FMU again (about 9 ms).  A case that raises becomes ``status = error`` with its message; a case over
its time limit ``status = timeout``: a watchdog thread raises :class:`CaseTimeoutError` in the thread that runs the case
(the step loop is Python, so it is interrupted between two FMU calls).  A case stuck inside one FMU call is not
interrupted that way; the local engine kills such a worker process from outside (harness.sweep.engines).
"""

from __future__ import annotations

import ctypes
import math
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import Any

from ..master import run_scenario
from ..plant import Plant
from ..verdict import METRICS, judge
from .spec import Case, as_json

__all__ = ["CaseRunner", "CaseTimeoutError", "columns", "error_row", "run_in_dask_worker"]

STATUSES = ("ok", "error", "timeout")


class CaseTimeoutError(Exception):
    """Raised in a case's thread when it runs over its time limit."""


BOUND_COLUMNS = ("optimal_time", "time_ratio")
"""The time-optimal bound of a case with a target (harness.optimal; NaN without one, or without toppra) and the
case's time to target over it."""


def columns(axis_keys: tuple[str, ...]) -> list[str]:
    """The columns of results.csv: case, status, passed, message, each axis, the start joints, the metrics, the
    time-optimal bound."""
    return [
        "case", "status", "passed", "message", *axis_keys, "q_start1", "q_start2", "q_start3", *METRICS,
        *BOUND_COLUMNS,
    ]  # fmt: skip


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def error_row(case: Case, status: str, message: str) -> dict[str, Any]:
    """The row of a case that did not give a verdict."""
    row: dict[str, Any] = {"case": case.index, "status": status, "passed": False, "message": _one_line(message)}
    row.update({k: as_json(v) for k, v in case.axes.items()})
    return row


class _Watchdog:
    """Raise CaseTimeoutError in the current thread after ``limit`` s, unless the block ends first."""

    def __init__(self, limit: float) -> None:
        self.limit = limit
        self._lock = threading.Lock()
        self._armed = False
        self._thread = threading.get_ident()
        self._timer = threading.Timer(limit, self._fire)
        self._timer.daemon = True

    def _fire(self) -> None:
        with self._lock:
            if self._armed:
                exc = ctypes.py_object(CaseTimeoutError)
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread), exc)

    def __enter__(self) -> _Watchdog:
        if math.isfinite(self.limit):
            self._armed = True
            self._timer.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        # Disarmed under the lock: once this returns no exception can be raised in this thread any more; one
        # raised before lands inside the caller's try, which catches CaseTimeoutError.
        with self._lock:
            self._armed = False
        self._timer.cancel()


class CaseRunner:
    """Runs cases one after the other on one reused FMU instance (module docstring)."""

    def __init__(self) -> None:
        self._plant: Plant | None = None
        self._holding: Any = None

    def run(self, case: Case, timeout: float = math.inf, keep_dir: str | None = None) -> dict[str, Any]:
        """The results row of ``case`` (:func:`columns`); never raises for a case that fails."""
        t0 = time.perf_counter()
        try:
            # The worker's one-time start-up (loading the FMU twice) is not the case's: outside its time limit.
            if self._plant is None:
                self._plant = Plant()
            if self._holding is None:
                from ..tuning.linearise import Linearizer

                self._holding = Linearizer()
            with _Watchdog(timeout):
                scenario = case.scenario()
                rec = run_scenario(scenario, plant=self._plant)
                verdict = judge(rec, scenario, holding=self._holding)
                bound = self._bound(scenario) if verdict.target_reached else math.nan
                if keep_dir is not None:
                    rec.write_csv(Path(keep_dir) / f"{case.name}.csv")
                q0 = scenario.start_joints()
        except CaseTimeoutError:
            self._drop_plant()
            return error_row(case, "timeout", f"over the time limit of {timeout:g} s")
        except Exception as e:
            self._drop_plant()
            return error_row(case, "error", f"{type(e).__name__}: {e}")
        verdict.wall_time = time.perf_counter() - t0
        row: dict[str, Any] = {
            "case": case.index,
            "status": "ok",
            "passed": verdict.passed,
            "message": _one_line("; ".join(verdict.failures)),
        }
        row.update({k: as_json(v) for k, v in case.axes.items()})
        row.update({"q_start1": q0[0], "q_start2": q0[1], "q_start3": q0[2]})
        row.update(verdict.metrics())
        row.update({"optimal_time": bound, "time_ratio": verdict.time_to_target / bound})
        return row

    def _bound(self, scenario: Any) -> float:
        """The time-optimal traversal's time to the case's target (NaN without toppra or without a bound)."""
        try:
            from ..optimal import ToppraMissingError, optimal_traversal
        except ImportError:
            return math.nan
        try:
            return optimal_traversal(scenario, linearizer=self._holding).time
        except ToppraMissingError:
            return math.nan

    def _drop_plant(self) -> None:
        """After a failure the instance may be in any state: the next case gets a new one."""
        if self._plant is not None:
            try:
                self._plant.close()
            except Exception:
                pass
            self._plant = None

    def close(self) -> None:
        self._drop_plant()
        if self._holding is not None:
            self._holding.close()
            self._holding = None


_DASK_RUNNERS = threading.local()
"""One CaseRunner per Dask worker thread: a task has no other place to keep an FMU instance for the next one."""


def run_in_dask_worker(case: Case, timeout: float, keep_dir: str | None) -> dict[str, Any]:
    """A case on a Dask worker, on that worker thread's CaseRunner."""
    runner = getattr(_DASK_RUNNERS, "runner", None)
    if runner is None:
        runner = _DASK_RUNNERS.runner = CaseRunner()
    return runner.run(case, timeout, keep_dir)
