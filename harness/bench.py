"""Benchmarks of the plant FMU and of the closed loop (run by hand: ``wallmo bench``); they print figures and
assert nothing.

Timings are medians over repeats, with the variants interleaved in the same process (one of each per repeat),
since this machine's timings wander from run to run.

The closed-loop figure (:func:`closed_loop`) is the whole of :func:`harness.master.simulate` on a shipped
scenario (default: Lift at its step, 5e-5 s), divided by the number of communication steps; it includes the
per-run set-up and the assembly of the Recording (path deviation too), not the loading of the FMU.  Its split is
measured, not estimated: each repeat also replays the run's recorded commands into a fresh plant with exactly the
loop's FMU calls (fmi2SetReal of tau_cmd, fmi2DoStep, fmi2GetReal and fmi2GetBoolean into the same kind of
preallocated output buffers, each status checked) and nothing else.  That replay's time per step is the FMU
share; the loop's time less the replay's, taken per repeat and then the median, is the Python share (the
generator, primitive, operational-space control, PIDs, recording and loop overhead).  The replay drives the FMU
along the very same trajectory (the report says whether its outputs equal the run's bit for bit), so the C model
does the same work in both.
"""

from __future__ import annotations

import ctypes
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .master import COLUMNS, scenario_inputs, simulate
from .plant import INPUTS, REAL_OUTPUTS, TAU_HOLD, Plant, fmi2Boolean, fmi2Real
from .scenario import Scenario, shipped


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


def do_step_us(steps: int = 20000, h: float = 1e-4, repeats: int = 5) -> tuple[float, float, float]:
    """Microseconds per set-inputs/doStep/get-outputs cycle, three ways: (fmpy's list-taking methods, fmpy's
    ``fmi2*`` functions with prepared ctypes arrays, the raw C functions as Plant.set_tau_cmd and Plant.step call
    them).  Each step is one internal substep (h = h_int)."""
    with Plant() as plain, Plant() as wrapped, Plant() as raw:
        hold = [raw.real[TAU_HOLD + i] for i in range(3)]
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

        w = wrapped._fmu
        c, calls = w.component, wrapped.calls
        set_real, do_step, get_real, get_boolean = w.fmi2SetReal, w.fmi2DoStep, w.fmi2GetReal, w.fmi2GetBoolean
        tau, real, flags = wrapped.tau_cmd, wrapped.real, wrapped.flags

        def with_fmpy_functions() -> None:
            t = wrapped.time
            for _ in range(steps):
                tau[0], tau[1], tau[2] = hold
                set_real(c, calls.input_vr, 3, tau)
                do_step(c, t, h, 1)
                t += h
                get_real(c, calls.real_vr, len(REAL_OUTPUTS), real)
                get_boolean(c, calls.flag_vr, len(flags), flags)
            wrapped.time = t

        def with_raw_calls() -> None:
            for _ in range(steps):
                raw.set_tau_cmd(hold[0], hold[1], hold[2])
                raw.step(h)

        variants = (with_lists, with_fmpy_functions, with_raw_calls)
        samples: list[list[float]] = [[] for _ in variants]
        for _ in range(repeats):  # interleaved, so drifts of the machine hit all alike
            for run, out in zip(variants, samples, strict=True):
                out.append(_median_seconds(run, 1))
        a, b, r = (statistics.median(s) / steps * 1e6 for s in samples)
        return a, b, r


@dataclass(frozen=True)
class ClosedLoop:
    """Closed-loop figures: medians per communication step (us) of the whole loop, of its FMU calls alone and
    of the rest (Python), and whether the FMU-only replay reproduced the run's outputs bit for bit."""

    scenario: str
    rule: str
    h: float
    steps: int
    total_us: float
    fmu_us: float
    python_us: float
    replay_identical: bool

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.h / (self.total_us * 1e-6)


def _replay_fmu_calls(plant: Plant, commands: list[tuple[float, float, float]], h: float) -> ctypes.Array:
    """The loop's FMU calls alone (as master.simulate makes them), with recorded commands; returns the outputs
    buffer (row k: the real outputs after k steps)."""
    n = len(commands)
    outs = (fmi2Real * len(plant.real) * (n + 1))()
    flg = (fmi2Boolean * len(plant.flags) * (n + 1))()
    ctypes.memmove(outs, plant.real, ctypes.sizeof(plant.real))
    ctypes.memmove(flg, plant.flags, ctypes.sizeof(plant.flags))
    calls = plant.calls
    comp, set_real, do_step, get_real, get_boolean = (
        calls.component, calls.set_real, calls.do_step, calls.get_real, calls.get_boolean,
    )  # fmt: skip
    input_vr, n_in, real_vr, n_r, flag_vr, n_f = (
        calls.input_vr, calls.n_inputs, calls.real_vr, calls.n_real, calls.flag_vr, calls.n_flags,
    )  # fmt: skip
    check = calls.check
    tau_cmd = plant.tau_cmd
    c_time, c_h = fmi2Real(), fmi2Real(h)
    t = plant.time
    for k in range(n):
        tau_cmd[0], tau_cmd[1], tau_cmd[2] = commands[k]
        status = set_real(comp, input_vr, n_in, tau_cmd)
        if status:
            check(status, "fmi2SetReal")
        c_time.value = t
        status = do_step(comp, c_time, c_h, 1)
        if status:
            check(status, "fmi2DoStep")
        t += h
        status = get_real(comp, real_vr, n_r, outs[k + 1])
        if status:
            check(status, "fmi2GetReal")
        status = get_boolean(comp, flag_vr, n_f, flg[k + 1])
        if status:
            check(status, "fmi2GetBoolean")
    plant.time = t
    return outs


def closed_loop(
    scenario: str | Scenario = "lift", rule: str | None = None, steps: int | None = None, repeats: int = 7
) -> ClosedLoop:
    """Time :func:`harness.master.simulate` on a scenario (a shipped one by name) from rest, its first ``steps``
    steps (default all), against an FMU-only replay of the same run (module docstring); one warm-up pair first."""
    sc = scenario if isinstance(scenario, Scenario) else Scenario.load(shipped(scenario))
    parameters, control, modes, alpha = scenario_inputs(sc, rule)
    n = len(alpha) if steps is None else min(steps, len(alpha))
    modes, alpha = modes[:n], alpha[:n]
    h = sc.step
    loop_s: list[float] = []
    fmu_s: list[float] = []
    identical = True
    for rep in range(repeats + 1):
        with Plant(parameters=parameters) as plant:
            t0 = time.perf_counter()
            rec = simulate(plant, control, modes, alpha, h)
            loop = time.perf_counter() - t0
        commands = list(zip(rec["tau_cmd1"].tolist(), rec["tau_cmd2"].tolist(), rec["tau_cmd3"].tolist(), strict=True))
        with Plant(parameters=parameters) as plant:
            t0 = time.perf_counter()
            outs = _replay_fmu_calls(plant, commands, h)
            fmu = time.perf_counter() - t0
        replayed = np.frombuffer(outs, dtype=np.float64).reshape(n + 1, -1)
        measured = rec.data[:, [COLUMNS.index(c) for c in ("q1", "q2", "q3", "qd1", "qd2", "qd3")]]
        identical = identical and bool(np.array_equal(replayed[:n, :6], measured))
        if rep > 0:  # the first pair warms up caches and allocators
            loop_s.append(loop)
            fmu_s.append(fmu)
    per_step = 1e6 / n
    return ClosedLoop(
        scenario=sc.name,
        rule=control.rule,
        h=h,
        steps=n,
        total_us=statistics.median(loop_s) * per_step,
        fmu_us=statistics.median(fmu_s) * per_step,
        python_us=statistics.median(a - b for a, b in zip(loop_s, fmu_s, strict=True)) * per_step,
        replay_identical=identical,
    )


def step_speedup(repeats: int = 5, fast: str = "lift_1ms", reference: str = "lift") -> tuple[float, float]:
    """Wall seconds of two shipped scenarios (by default the Lift with the tuned 1 ms gains against the Lift at the
    default 5e-5 s step), medians of interleaved runs: (fast, reference)."""
    from .master import run_scenario
    from .scenario import Scenario, shipped

    a, b = Scenario.load(shipped(fast)), Scenario.load(shipped(reference))
    fast_s, ref_s = [], []
    for _ in range(repeats):
        fast_s.append(_median_seconds(lambda: run_scenario(a), 1))
        ref_s.append(_median_seconds(lambda: run_scenario(b), 1))
    return statistics.median(fast_s), statistics.median(ref_s)


def report(quick: bool = False) -> str:
    """Run the plant and closed-loop benchmarks and return the figures as text (``quick`` for a smoke run)."""
    ns = internal_step_ns(span=0.01 if quick else 0.2, repeats=3 if quick else 7)
    lists, wrapped, raw = do_step_us(steps=200 if quick else 20000, repeats=2 if quick else 5)
    cl = closed_loop(steps=500 if quick else None, repeats=1 if quick else 7)
    fast, ref = step_speedup(repeats=1 if quick else 5)
    return "\n".join(
        [
            f"C model, one internal RK4 step (median):                   {ns:8.1f} ns",
            f"doStep cycle through fmpy, list-taking methods:             {lists:8.2f} us",
            f"doStep cycle through fmpy, prepared ctypes arrays:          {wrapped:8.2f} us",
            f"doStep cycle, raw C functions (Plant.set_tau_cmd, step):    {raw:8.2f} us",
            f"raw C functions speed-up over list-taking methods:          {lists / raw:8.2f} x",
            f"closed loop {cl.scenario} ({cl.rule}, h = {cl.h:g} s, {cl.steps} steps), per step: {cl.total_us:8.2f} us",
            f"  FMU calls (set inputs, doStep, get outputs; replayed):    {cl.fmu_us:8.2f} us"
            f"  (replay identical: {'yes' if cl.replay_identical else 'NO'})",
            f"  Python (loop less replay):                                {cl.python_us:8.2f} us",
            f"  real-time factor (simulated s per wall s):                {cl.realtime_factor:8.1f} x",
            f"lift_1ms (tuned gains, h = 1 ms) against lift (h = 5e-5 s): {ref / fast:8.1f} x faster"
            f" ({1e3 * fast:.1f} ms against {1e3 * ref:.1f} ms)",
        ]
    )
