"""Sweeps: many co-simulations of one base scenario over axes of its fields, on local cores or a Dask cluster.

Along the data flow: :mod:`.spec` (sweep files, expanded into cases), :mod:`.worker` (one case: the run, its
verdict, a time limit), :mod:`.engines` (local worker processes or Dask), :mod:`.results` (results.csv written a
row at a time, resumed after a kill), :mod:`.summary` (summary.md and plots).  :func:`run_sweep` ties them together;
``wallmo sweep`` is its command line.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from ..files import replacing
from ..plant import fmu_path
from .engines import dask_client, run_dask, run_local
from .results import ResultsFile
from .spec import SweepSpec, check_cases, load_sweep
from .summary import versions, write_plots, write_summary
from .worker import columns

__all__ = ["SweepOutcome", "load_sweep", "run_sweep"]


@dataclass
class SweepOutcome:
    """What a sweep left: how many cases there are, ran before (resumed), ran now, passed; the summary's text."""

    total: int
    resumed: int
    ran: int
    passed: int
    not_ok: int
    summary: str
    folder: Path

    @property
    def all_passed(self) -> bool:
        return self.passed == self.total


class _Progress:
    """Cases done, failed, and time to go, on stderr: redrawn in place on a terminal, a line every 10 s else."""

    def __init__(self, total: int, done: int, failed: int, enabled: bool) -> None:
        self.total, self.done, self.failed = total, done, failed
        self.start_done = done
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.t0 = self.last = time.monotonic()

    def update(self, passed: bool) -> None:
        self.done += 1
        self.failed += not passed
        now = time.monotonic()
        if not self.enabled or (not self.tty and now - self.last < 10.0 and self.done < self.total):
            return
        self.last = now
        ran = self.done - self.start_done
        elapsed = now - self.t0
        eta = elapsed / ran * (self.total - self.done) if ran else 0.0
        frac = self.done / self.total
        bar = "#" * int(30 * frac)
        text = (f"[{bar:<30}] {self.done}/{self.total} cases, {self.failed} failed, {elapsed:.0f} s elapsed, "
                f"{eta:.0f} s to go")  # fmt: skip
        sys.stderr.write(("\r" + text + ("\n" if self.done == self.total else "")) if self.tty else text + "\n")
        sys.stderr.flush()


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    dask_local: int | None = None,
    timeout: float = 600.0,
    keep_runs: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = lambda line: None,
) -> SweepOutcome:
    """Run every case of ``spec`` not yet in ``out/results.csv`` and summarise them all.

    The engine: ``scheduler`` (an address) or ``dask_local`` (a LocalCluster of that many workers) for Dask, else
    ``workers`` local processes (default: one per core).  ``timeout``: each case's time limit (s)."""
    from ..tuning.stable_step import StepLimits

    cases = check_cases(spec, StepLimits())  # a bad case fails here, before anything runs
    cols = columns(spec.axis_keys)
    md = read_model_description(str(fmu_path()))
    identity: dict[str, Any] = {
        "name": spec.name, "description": spec.description, "source": spec.source, "digest": spec.digest,
        "seed": spec.seed, "cases": len(cases), "fmu": fmu_path().name, "guid": md.guid,
    }  # fmt: skip
    identity["versions"] = versions()
    # The same file and seed give the same cases with the same packages: a folder resumes only under those.
    results = ResultsFile.open(out, cols, {k: identity[k] for k in ("name", "digest", "cases", "guid", "versions")})
    todo = [c for c in cases if c.index not in results.done]
    resumed = len(cases) - len(todo)
    keep_dir = None
    if keep_runs:
        keep_dir = str((out / "runs").resolve())
        os.makedirs(keep_dir, exist_ok=True)
    cases_dir = out / "cases"
    cases_dir.mkdir(exist_ok=True)
    _write_cases(cases_dir, cases)  # before the run, so an interrupted sweep's worst cases can be reproduced
    failed_before = sum(r["passed"] != "true" for r in results.done.values())
    bar = _Progress(len(cases), resumed, failed_before, progress)
    if resumed:
        log(f"resuming {out}: {resumed} of {len(cases)} cases already done")

    def on_row(row: dict[str, Any]) -> None:
        results.append(row)
        bar.update(row["passed"] is True)

    try:
        if todo:
            if scheduler is not None or dask_local is not None:
                client = dask_client(scheduler, dask_local)
                try:
                    run_dask(todo, client, timeout, on_row, keep_dir)
                finally:
                    cluster = getattr(client, "cluster", None)
                    client.close()
                    if cluster is not None and dask_local is not None:
                        cluster.close()
            else:
                run_local(todo, workers or os.cpu_count() or 1, timeout, on_row, keep_dir)
    except BaseException:
        results.close()
        raise
    results.finish()
    rows = [results.done[k] for k in sorted(results.done)]
    text = write_summary(out, rows, spec.axis_keys, identity, len(cases))
    write_plots(out, rows, spec.axis_keys)
    passed = sum(r["passed"] == "true" for r in rows)
    return SweepOutcome(len(cases), resumed, len(todo), passed, sum(r["status"] != "ok" for r in rows), text, out)


def _write_cases(folder: Path, cases: list[Any]) -> None:
    """Each case's scenario as a TOML file (what ``wallmo run`` reproduces it from), relative files made absolute."""
    import tomli_w

    for case in cases:
        data = dict(case.data)
        data["name"] = case.name
        data["description"] = "; ".join(f"{k} = {v}" for k, v in case.axes.items())
        _absolute_files(data, Path(case.base_dir))
        path = folder / f"{case.name}.toml"
        with replacing(path) as tmp:
            tmp.write_text(tomli_w.dumps(data), encoding="utf-8")


def _absolute_files(data: dict[str, Any], base: Path) -> None:
    control = data.get("control")
    if isinstance(control, dict) and isinstance(control.get("gains"), str):
        data["control"] = {**control, "gains": str((base / control["gains"]).resolve())}
    joystick = data.get("joystick")
    if isinstance(joystick, dict):
        prof = joystick.get("profile")
        if isinstance(prof, str):
            data["joystick"] = {**joystick, "profile": str((base / prof).resolve())}
        elif isinstance(prof, dict) and isinstance(prof.get("file"), str):
            data["joystick"] = {**joystick, "profile": {**prof, "file": str((base / prof["file"]).resolve())}}
