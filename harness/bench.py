"""Benchmarks of the plant FMU (run by hand: ``wallmo bench``); they print figures and assert nothing.

Timings are medians over repeats, with the variants run side by side in the same process, since this machine's
timings wander from run to run.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

from .plant import INPUTS, REAL_OUTPUTS, TAU_HOLD, Plant


def _median_seconds(run: Callable[[], None], repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def internal_step_ns(h_int: float = 1e-5, span: float = 0.2, repeats: int = 7) -> float:
    """Nanoseconds per internal Runge-Kutta step of the C model: one doStep over ``span`` seconds takes
    span / h_int substeps, so the Python call's own cost is spread over thousands of them."""
    with Plant(parameters={"h_int": h_int}) as plant:
        hold = [plant.real[TAU_HOLD + i] for i in range(3)]
        plant.set_tau_cmd(*hold)
        substeps = round(span / h_int)
        return _median_seconds(lambda: plant.step(span), repeats) / substeps * 1e9


def do_step_us(steps: int = 20000, h: float = 1e-4, repeats: int = 5) -> tuple[float, float]:
    """Microseconds per set-inputs/doStep/get-outputs cycle through fmpy: (with fmpy's list-taking methods,
    with the harness's prepared ctypes arrays).  Each step is one internal substep (h = h_int)."""
    with Plant() as plain, Plant() as prepared:
        hold = [prepared.real[TAU_HOLD + i] for i in range(3)]
        fmu = plain._fmu
        in_vr = [plain.variables[n].valueReference for n in INPUTS]
        out_vr = [plain.variables[n].valueReference for n in REAL_OUTPUTS]

        def with_lists() -> None:
            t = plain.time
            for _ in range(steps):
                fmu.setReal(in_vr, hold)
                fmu.doStep(t, h)
                t += h
                fmu.getReal(out_vr)
            plain.time = t

        def with_arrays() -> None:
            for _ in range(steps):
                prepared.set_tau_cmd(hold[0], hold[1], hold[2])
                prepared.step(h)

        lists, arrays = [], []
        for _ in range(repeats):  # interleaved, so drifts of the machine hit both alike
            lists.append(_median_seconds(with_lists, 1))
            arrays.append(_median_seconds(with_arrays, 1))
        return statistics.median(lists) / steps * 1e6, statistics.median(arrays) / steps * 1e6


def report(quick: bool = False) -> str:
    """Run the plant benchmarks and return the figures as text (``quick`` for a smoke run)."""
    ns = internal_step_ns(span=0.01 if quick else 0.2, repeats=3 if quick else 7)
    lists, arrays = do_step_us(steps=200 if quick else 20000, repeats=2 if quick else 5)
    return "\n".join(
        [
            f"C model, one internal RK4 step (median):           {ns:8.1f} ns",
            f"doStep cycle through fmpy, list-taking methods:     {lists:8.2f} us",
            f"doStep cycle through fmpy, prepared ctypes arrays:  {arrays:8.2f} us",
            f"prepared arrays speed-up:                           {lists / arrays:8.2f} x",
        ]
    )
