"""Benchmarks of the plant FMU and of the closed loop (run by hand: ``wallmo bench``); they print figures and
assert nothing.

Timings are medians over repeats, with the variants interleaved in the same process (one of each per repeat),
since this machine's timings wander from run to run.

The closed-loop figure (:func:`closed_loop`) is the whole of :func:`harness.master.simulate` on a shipped
scenario (default: Lift at its step, 5e-5 s), divided by the number of communication steps; it includes the
per-run set-up and the assembly of the Recording (path deviation too), not the loading of the FMU.  Its split is
measured, not estimated: each repeat also replays the run's recorded commands into a fresh plant through the
loop's own FMU I/O, a :class:`harness.plant.Stepper` (set tau_cmd, doStep, get the Real outputs and the flags into
its buffers, each status checked, the measured signals handed back) and nothing else.  That replay's time per step
is the FMU share; the loop's time less the replay's, taken per repeat and then the median, is the Python share
(the generator, primitive, operational-space control, PIDs, recording and loop overhead).  The replay drives the FMU
along the very same trajectory (the report says whether its outputs equal the run's bit for bit), so the C model
does the same work in both.

The Python share is split further (:func:`python_split`): each stage of the chain (path generator, primitive,
operational-space control, PIDs) is replayed alone in a tight loop on the run's recorded inputs; the generator's
replay must give the run's s, sd and i* bit for bit.  What the stages cost alone is a lower bound of what they cost
in the loop: the rest of the Python share is the loop body's own work (reading the outputs, recording) and the
stages running slower between the FMU calls than alone (caches).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .controllers import JointPIDs, operational_space
from .generators import make_generator
from .kinematics import Geometry
from .master import Control, Recording, scenario_inputs, simulate, tau_bounds
from .plant import INPUTS, REAL_OUTPUTS, Plant, Stepper
from .scenario import Scenario, shipped

__all__ = [
    "ClosedLoop",
    "PythonSplit",
    "StepSpeedup",
    "closed_loop",
    "do_step_us",
    "internal_step_ns",
    "python_split",
    "report",
    "step_speedup",
]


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
        plant.set_tau_cmd(*(plant.output(f"tau_hold[{i}]") for i in (1, 2, 3)))
        substeps = round(span / h_int)
        return _median_seconds(lambda: plant.step(span), repeats) / substeps * 1e9


def do_step_us(steps: int = 20000, h: float = 1e-4, repeats: int = 5) -> tuple[float, float, float]:
    """Microseconds per set-inputs/doStep/get-outputs cycle, three ways: (fmpy's list-taking methods, fmpy's
    ``fmi2*`` functions with prepared ctypes arrays, the raw C functions as Plant.set_tau_cmd and Plant.step call
    them).  Each step is one internal substep (h = h_int)."""
    with Plant() as plain, Plant() as wrapped, Plant() as raw:
        hold = [raw.output(f"tau_hold[{i}]") for i in (1, 2, 3)]
        fmu = plain.fmu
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

        w = wrapped.fmu
        c, input_refs, real_refs, flag_refs = w.component, wrapped.input_refs, wrapped.real_refs, wrapped.flag_refs
        set_real, do_step, get_real, get_boolean = w.fmi2SetReal, w.fmi2DoStep, w.fmi2GetReal, w.fmi2GetBoolean
        tau, real, flags = wrapped.tau_cmd, wrapped.real, wrapped.flags

        def with_fmpy_functions() -> None:
            t = wrapped.time
            for _ in range(steps):
                tau[0], tau[1], tau[2] = hold
                set_real(c, input_refs, 3, tau)
                do_step(c, t, h, 1)
                t += h
                get_real(c, real_refs, len(REAL_OUTPUTS), real)
                get_boolean(c, flag_refs, len(flags), flags)
            wrapped.time = t

        def with_raw_calls() -> None:
            for _ in range(steps):
                raw.set_tau_cmd(hold[0], hold[1], hold[2])
                raw.step(h)

        a, b, r = (t / steps * 1e6 for t in _interleaved((with_lists, with_fmpy_functions, with_raw_calls), repeats))
        return a, b, r


@dataclass(frozen=True)
class ClosedLoop:
    """Closed-loop figures: medians per communication step (us) of the whole loop, of its FMU calls alone and
    of the rest (Python), and whether the FMU-only replay reproduced the run's outputs bit for bit."""

    scenario: str
    rule: str
    fmi_version: int
    h: float
    steps: int
    total_us: float
    fmu_us: float
    python_us: float
    replay_identical: bool
    split: PythonSplit

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.h / (self.total_us * 1e-6)


def _replay_fmu_calls(plant: Plant, commands: list[tuple[float, float, float]], h: float) -> Stepper:
    """The loop's FMU I/O alone (the :class:`harness.plant.Stepper` that master.simulate steps), with recorded
    commands; returns the stepper, its history the outputs after each step."""
    stepper = Stepper(plant, len(commands), h)
    advance = stepper.advance
    for u in commands:
        advance(u)
    stepper.sync()
    return stepper


def closed_loop(
    scenario: str | Scenario = "lift",
    rule: str | None = None,
    steps: int | None = None,
    repeats: int = 7,
    fmi_version: int = 2,
) -> ClosedLoop:
    """Time :func:`harness.master.simulate` on a scenario (a shipped one by name) from rest, its first ``steps``
    steps (default all), against an FMU-only replay of the same run (module docstring); one warm-up pair first.
    ``fmi_version`` picks the FMU (:func:`harness.plant.fmu_path`)."""
    sc = scenario if isinstance(scenario, Scenario) else Scenario.load(shipped(scenario))
    parameters, control, modes, alpha = scenario_inputs(sc, rule)
    n = len(alpha) if steps is None else min(steps, len(alpha))
    modes, alpha = modes[:n], alpha[:n]
    h = sc.step
    loop_s: list[float] = []
    fmu_s: list[float] = []
    identical = True
    for rep in range(repeats + 1):
        with Plant(fmi_version=fmi_version, parameters=parameters) as plant:
            t0 = time.perf_counter()
            rec = simulate(plant, control, modes, alpha, h)
            loop = time.perf_counter() - t0
        commands = list(zip(rec["tau_cmd1"].tolist(), rec["tau_cmd2"].tolist(), rec["tau_cmd3"].tolist(), strict=True))
        with Plant(fmi_version=fmi_version, parameters=parameters) as plant:
            t0 = time.perf_counter()
            replay = _replay_fmu_calls(plant, commands, h)
            fmu = time.perf_counter() - t0
        for name in (*(f"q{i}" for i in (1, 2, 3)), *(f"qd{i}" for i in (1, 2, 3))):
            output = f"{name[:-1]}[{name[-1]}]"
            identical = identical and bool(np.array_equal(replay.history(output)[:n], rec[name]))
        if rep > 0:  # the first pair warms up caches and allocators
            loop_s.append(loop)
            fmu_s.append(fmu)
    with Plant(fmi_version=fmi_version, parameters=parameters) as plant:
        at_rest = tuple(bool(plant.output(f"saturated[{i}]")) for i in (1, 2, 3))
        tau0 = tuple(plant.output(f"tau[{i}]") for i in (1, 2, 3))
        split = python_split(plant, control, rec, h, at_rest, tau0, repeats)
    per_step = 1e6 / n
    return ClosedLoop(
        scenario=sc.name,
        rule=control.rule,
        fmi_version=fmi_version,
        h=h,
        steps=n,
        total_us=statistics.median(loop_s) * per_step,
        fmu_us=statistics.median(fmu_s) * per_step,
        python_us=statistics.median(a - b for a, b in zip(loop_s, fmu_s, strict=True)) * per_step,
        replay_identical=identical,
        split=split,
    )


@dataclass(frozen=True)
class PythonSplit:
    """Where the Python share of a closed-loop step goes: medians per step (us) of each stage of the control
    chain replayed alone on the run's recorded inputs, in the loop's order, and whether the replayed generator
    gave the run's s, sd and i* bit for bit (so it took the same branches)."""

    generator_us: float
    primitive_us: float
    operational_space_us: float
    pids_us: float
    generator_identical: bool

    @property
    def total_us(self) -> float:
        """The four stages together: what the chain costs with no loop around it."""
        return self.generator_us + self.primitive_us + self.operational_space_us + self.pids_us


def _columns(rec: Recording, *names: str) -> list[tuple[float, ...]]:
    return list(zip(*(rec[name].tolist() for name in names), strict=True))


@dataclass(frozen=True)
class _Inputs:
    """What each stage of the chain was fed in a run, per step (the generator: the flags and applied efforts of
    the step before)."""

    alpha: list[float]
    q: list[tuple[float, ...]]
    qd: list[tuple[float, ...]]
    flags: list[tuple[bool, ...]]
    tau: list[tuple[float, ...]]
    s: list[float]
    pose: list[tuple[float, ...]]
    x_ref: list[tuple[float, ...]]
    xd_ref: list[tuple[float, float, float]]
    qd_ref: list[tuple[float, ...]]

    @classmethod
    def of(cls, rec: Recording, initial_flags: tuple[bool, ...], initial_tau: tuple[float, ...]) -> _Inputs:
        s, sd = rec["s"].tolist(), rec["sd"].tolist()
        xd_ref = []
        for seg in rec.segments:
            for k in range(seg.start, seg.stop):
                b1, b2, b3 = seg.primitive.dbeta_ds(s[k])
                xd_ref.append((b1 * sd[k], b2 * sd[k], b3 * sd[k]))
        sat = [tuple(bool(v) for v in row) for row in _columns(rec, "sat1", "sat2", "sat3")]
        return cls(
            alpha=rec["alpha"].tolist(), q=_columns(rec, "q1", "q2", "q3"), qd=_columns(rec, "qd1", "qd2", "qd3"),
            flags=[initial_flags, *sat[:-1]], tau=[initial_tau, *_columns(rec, "tau1", "tau2", "tau3")[:-1]], s=s,
            pose=_columns(rec, "x", "y", "theta"), x_ref=_columns(rec, "x_ref", "y_ref", "theta_ref"), xd_ref=xd_ref,
            qd_ref=_columns(rec, "qd_ref1", "qd_ref2", "qd_ref3"),
        )  # fmt: skip


def _generator_stage(
    rec: Recording, inputs: _Inputs, control: Control, h: float, bounds: tuple[tuple[float, ...], ...],
    paths: list[tuple[float, float, int]],
) -> Callable[[], None]:  # fmt: skip
    """The generators of each segment on the run's inputs, their paths left in ``paths``."""
    i = inputs

    def generators() -> None:
        paths.clear()
        for j, seg in enumerate(rec.segments):
            step = make_generator(
                control.rule, seg.primitive, control.s_bar[seg.mode], h, control.path_range(j), bounds
            ).step
            paths.extend(step(i.alpha[k], i.q[k], i.qd[k], i.flags[k], i.tau[k]) for k in range(seg.start, seg.stop))

    return generators


def _primitive_stage(rec: Recording, s: list[float]) -> Callable[[], None]:
    """beta and dbeta/ds of each segment's primitive at the run's s."""

    def primitives() -> None:
        for seg in rec.segments:
            beta, dbeta_ds = seg.primitive.beta, seg.primitive.dbeta_ds
            for k in range(seg.start, seg.stop):
                beta(s[k])
                dbeta_ds(s[k])

    return primitives


def _osc_stage(geom: Geometry, inputs: _Inputs, P: tuple[float, ...]) -> Callable[[], None]:
    """The operational-space law on the run's signals."""
    i = inputs

    def osc() -> None:
        for k in range(len(i.q)):
            operational_space(geom, i.q[k], i.pose[k], i.x_ref[k], i.xd_ref[k], P)

    return osc


def _pid_stage(
    control: Control, h: float, u0: tuple[float, float, float], bounds: tuple[tuple[float, ...], ...],
    inputs: _Inputs,
) -> Callable[[], None]:  # fmt: skip
    """The PIDs on the run's velocity errors."""
    lo, hi = bounds

    def pids() -> None:
        update = JointPIDs(control.gains, h, u0, lo, hi).update  # type: ignore[arg-type]
        for (w1, w2, w3), (v1, v2, v3) in zip(inputs.qd_ref, inputs.qd, strict=True):
            update(w1 - v1, w2 - v2, w3 - v3, -v1, -v2, -v3)

    return pids


def _interleaved(variants: Sequence[Callable[[], None]], repeats: int) -> list[float]:
    """The median seconds of each variant over ``repeats`` rounds of one run each, interleaved, so that drifts of
    the machine hit all alike."""
    samples: list[list[float]] = [[] for _ in variants]
    for _ in range(repeats):
        for run, out in zip(variants, samples, strict=True):
            out.append(_median_seconds(run, 1))
    return [statistics.median(x) for x in samples]


def python_split(
    plant: Plant,
    control: Control,
    rec: Recording,
    h: float,
    initial_flags: tuple[bool, bool, bool],
    initial_tau: tuple[float, float, float],
    repeats: int,
) -> PythonSplit:
    """Time each stage of :func:`harness.master.simulate`'s chain alone, fed what it was fed in ``rec`` (a run
    from rest on ``plant``'s parameters): the generators of each segment (alpha, q, qd and the flags the FMU
    reported after the step before, ``initial_flags`` at the start, and the efforts applied over the step before,
    ``initial_tau`` at the start), beta and dbeta/ds at the run's s, the
    operational-space law and the PIDs on the run's signals."""
    inputs = _Inputs.of(rec, initial_flags, initial_tau)
    bounds = tau_bounds(plant)
    u0 = (plant.output("tau_hold[1]"), plant.output("tau_hold[2]"), plant.output("tau_hold[3]"))
    paths: list[tuple[float, float, int]] = []
    stages = (
        _generator_stage(rec, inputs, control, h, bounds, paths),
        _primitive_stage(rec, inputs.s),
        _osc_stage(plant.geometry(), inputs, tuple(control.P)),
        _pid_stage(control, h, u0, bounds, inputs),
    )
    g, p, o, c = (t / len(rec) * 1e6 for t in _interleaved(stages, repeats))
    recorded = list(zip(inputs.s, rec["sd"].tolist(), rec["i_star"].astype(int).tolist(), strict=True))
    return PythonSplit(g, p, o, c, generator_identical=paths == recorded)


@dataclass(frozen=True)
class StepSpeedup:
    """Medians (s) of a scenario at a long step against the same scenario at the default step: the whole run
    (``wallmo run``'s work: loading the FMU, the step check, the loop, the recording) and the loop alone
    (:func:`harness.master.simulate` on an instantiated plant)."""

    fast: str
    reference: str
    fast_run: float
    reference_run: float
    fast_loop: float
    reference_loop: float

    @property
    def run(self) -> float:
        """Speed-up of the whole run."""
        return self.reference_run / self.fast_run

    @property
    def loop(self) -> float:
        """Speed-up of the loop alone."""
        return self.reference_loop / self.fast_loop


def step_speedup(repeats: int = 5, fast: str = "lift_1ms", reference: str = "lift") -> StepSpeedup:
    """Two shipped scenarios (by default the Lift with the 1 ms gain schedule against the Lift at the default 5e-5 s
    step), timed whole and loop alone, medians of interleaved runs."""
    from .master import run_scenario

    a, b = Scenario.load(shipped(fast)), Scenario.load(shipped(reference))

    def loop(sc: Scenario) -> float:
        parameters, control, modes, alpha = scenario_inputs(sc, None)
        with Plant(parameters=parameters) as plant:
            t0 = time.perf_counter()
            simulate(plant, control, modes, alpha, sc.step)
            return time.perf_counter() - t0

    runs: dict[str, list[float]] = {"fr": [], "rr": [], "fl": [], "rl": []}
    for _ in range(repeats):
        runs["fr"].append(_median_seconds(lambda: run_scenario(a), 1))
        runs["rr"].append(_median_seconds(lambda: run_scenario(b), 1))
        runs["fl"].append(loop(a))
        runs["rl"].append(loop(b))
    med = {k: statistics.median(v) for k, v in runs.items()}
    return StepSpeedup(fast, reference, med["fr"], med["rr"], med["fl"], med["rl"])


def report(quick: bool = False) -> str:
    """Run the plant and closed-loop benchmarks and return the figures as text (``quick`` for a smoke run)."""
    ns = internal_step_ns(span=0.01 if quick else 0.2, repeats=3 if quick else 7)
    lists, wrapped, raw = do_step_us(steps=200 if quick else 20000, repeats=2 if quick else 5)
    cl = closed_loop(steps=500 if quick else None, repeats=1 if quick else 7)
    cl3 = closed_loop(steps=500 if quick else None, repeats=1 if quick else 7, fmi_version=3)
    sp = step_speedup(repeats=1 if quick else 5)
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
            f"{'    of which, each stage alone on the run inputs:':<60}{cl.split.total_us:8.2f} us"
            f"  (generator replay identical: {'yes' if cl.split.generator_identical else 'NO'})",
            f"{f'      path generator ({cl.rule}):':<60}{cl.split.generator_us:8.2f} us",
            f"{'      primitive (beta, dbeta/ds):':<60}{cl.split.primitive_us:8.2f} us",
            f"{'      operational-space control:':<60}{cl.split.operational_space_us:8.2f} us",
            f"{'      joint PIDs:':<60}{cl.split.pids_us:8.2f} us",
            f"{'    the rest (loop body; stages slower in the loop):':<60}{cl.python_us - cl.split.total_us:8.2f} us",
            f"  real-time factor (simulated s per wall s):                {cl.realtime_factor:8.1f} x",
            f"{'the same on the FMI 3.0 FMU, per step:':<60}{cl3.total_us:8.2f} us"
            f"  (FMU calls {cl3.fmu_us:.2f} us, Python {cl3.python_us:.2f} us)",
            f"{sp.fast} against {sp.reference} (schedule at 1 ms against 5e-5 s), whole run: {sp.run:8.1f} x faster"
            f" ({1e3 * sp.fast_run:.1f} ms against {1e3 * sp.reference_run:.1f} ms)",
            f"{'  the loop alone (simulate):':<60}{sp.loop:8.1f} x faster"
            f" ({1e3 * sp.fast_loop:.1f} ms against {1e3 * sp.reference_loop:.1f} ms)",
        ]
    )
