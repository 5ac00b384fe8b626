"""Benchmark of the sweep engines (``wallmo bench --sweep``): cases per second, scaling, overhead per case.

The cases are the shipped ``lift`` scenario (1 s at 5e-5 s) with the glass mass varied slightly, so every case is
the same work.  A sweep of n cases on one engine takes T(n) = T0 + n c: T0 the engine's start (processes spawned,
the cluster up, the FMU loaded), c the cost of a case.  Two sweeps of n1 and n2 cases give c = (T(n2) - T(n1)) /
(n2 - n1); the overhead per case is a worker's share of it, c times the workers, minus the case's own time in that
worker (results.csv's wall_time: parse, co-simulation on the reset instance, verdict): the pipe or the scheduler
and the row written.  The co-simulation of one case is also timed alone in this process, for scale.
Every figure is the median of ``repeats`` interleaved runs; the machine is shared, so read the ratios.
"""

from __future__ import annotations

import csv
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ..master import run_scenario
from ..plant import Plant
from ..scenario import Scenario, shipped
from ..verdict import judge
from . import run_sweep
from .spec import SweepSpec, parse_sweep

__all__ = ["report"]


def _spec(n: int) -> SweepSpec:
    payloads = np.linspace(70.0, 90.0, n).tolist()
    return parse_sweep({"name": f"bench{n}", "base": "lift", "axis": [{"key": "payload", "values": payloads}]},
                       Path("."), "bench", f"bench{n}")  # fmt: skip


def _sweep_time(spec: SweepSpec, **engine: object) -> tuple[float, list[float]]:
    """The sweep's wall time and each case's own time in its worker (results.csv's wall_time)."""
    with tempfile.TemporaryDirectory(prefix="wallmo-bench-") as folder:
        t0 = time.perf_counter()
        run_sweep(spec, Path(folder) / "out", progress=False, **engine)  # type: ignore[arg-type]
        total = time.perf_counter() - t0
        with (Path(folder) / "out" / "results.csv").open(newline="") as f:
            return total, [float(r["wall_time"]) for r in csv.DictReader(f)]


def _case_work(repeats: int) -> tuple[float, float]:
    """(co-simulation, verdict) of one lift case in this process on a reused instance, medians, s."""
    from ..tuning.linearise import Linearizer

    scenario = Scenario.load(shipped("lift"))
    sims, verdicts = [], []
    holding = Linearizer()
    with Plant() as plant:
        for _ in range(repeats):
            t0 = time.perf_counter()
            rec = run_scenario(scenario, plant=plant)
            t1 = time.perf_counter()
            judge(rec, scenario, holding=holding)
            sims.append(t1 - t0)
            verdicts.append(time.perf_counter() - t1)
    holding.close()
    return statistics.median(sims), statistics.median(verdicts)


def report(quick: bool = False) -> str:
    """The benchmark's table (Markdown)."""
    n1, n2, repeats = (2, 6, 1) if quick else (8, 40, 3)
    engines = {
        "local, 1 worker": {"workers": 1},
        "local, 2 workers": {"workers": 2},
        "Dask LocalCluster, 2 workers": {"dask_local": 2},
    }
    small, big = _spec(n1), _spec(n2)
    times: dict[str, dict[int, list[float]]] = {name: {n1: [], n2: []} for name in engines}
    in_worker: dict[str, list[float]] = {name: [] for name in engines}
    for _ in range(repeats):  # interleaved, so a busy moment hits every engine alike
        for name, engine in engines.items():
            for spec in (small, big):
                total, cases = _sweep_time(spec, **engine)
                times[name][len(cases)].append(total)
                in_worker[name] += cases
    sim, verdict = _case_work(max(3, repeats * 2))
    lines = [
        f"One case: the shipped `lift` (1 s at 5e-5 s): co-simulation {sim:.3f} s, its verdict {verdict:.3f} s "
        f"(medians in this process, FMU instance reused).",
        "",
        f"| engine | {n2} cases [s] | cases per second | start-up T0 [s] | per case c [s] | a case in its worker [s] "
        "| overhead per case | overhead / co-simulation | scaling efficiency |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    rate1 = None
    for name in engines:
        t_small = statistics.median(times[name][n1])
        t_big = statistics.median(times[name][n2])
        workers = 1 if name.endswith("1 worker") else 2
        c = (t_big - t_small) / (n2 - n1)
        t0 = t_small - n1 * c
        rate = n2 / t_big
        # c is the time between cases of the whole engine, so a worker spends c * workers on one; of that, the
        # case itself (parse, co-simulation, verdict) took the wall_time its worker measured.
        work = statistics.median(in_worker[name])
        overhead = c * workers - work
        if rate1 is None:
            rate1 = 1.0 / c
        efficiency = (1.0 / c) / (workers * rate1)
        lines.append(
            f"| {name} | {t_big:.2f} | {rate:.2f} | {t0:.2f} | {c:.3f} | {work:.3f} | {1e3 * overhead:.1f} ms | "
            f"{100 * overhead / sim:.1f} % | {100 * efficiency:.0f} % |"
        )
    lines += [
        "",
        "Scaling efficiency: the per-case rate 1 / c against the 1-worker engine's times the workers; overhead per "
        "case: a worker's time per case, c times the workers, beyond the case's own time in the worker (parse, "
        "co-simulation, verdict): transport, scheduling, the row written; against the co-simulation measured here. "
        f"Medians of {repeats} interleaved run(s) of {n1} and {n2} cases.",
    ]
    return "\n".join(lines)
