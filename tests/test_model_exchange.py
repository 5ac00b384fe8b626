"""Model Exchange at every solver tolerance (docs/dynamics.md, "End stops and bounds as events").

fmpy's CVode (BDF, root finding on the event indicators) from rtol 1e-3 to 1e-8 on the unpowered arm falling
from its start into the end stops (fmpy's simulate_fmu), and on a closed loop at 100 Hz that presses joint 2 into
its stop with the commands saturated at first (a master loop here around fmpy's CVode solver): no joint passes a
limit by more than 0.02 rad or 1 cm, and the runs agree with each other. An event-locating solver that is not
restarted after an event (as some importers run CVode) must run to the end too, and no indicator may be exactly 0
just after an event.
"""

from __future__ import annotations

from collections.abc import Callable
from ctypes import c_double
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model
from fmpy.model_description import ModelDescription
from fmpy.simulation import Input
from fmpy.sundials import CVodeSolver

from harness.plant import fmu_path, start_values, variables_by_name

TOLERANCES = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
PASS_LIMIT = np.array([0.02, 0.01, 0.02])
"""How far a joint may go past a limit (rad, m, rad) at any of the TOLERANCES."""
FALL_TIME = 2.0
"""The unpowered arm is at rest in its stops after 1.5 s."""
OUTPUT_INTERVAL = 1e-4
"""Fine enough that the sampled peak in a stop is the peak (the stops ring at 6 to 20 Hz)."""


def limits(md: ModelDescription) -> tuple[np.ndarray, np.ndarray]:
    """q_min and q_max from the model description's start values."""
    p = start_values(md)
    return (np.array([p[f"q_min[{i}]"] for i in (1, 2, 3)]), np.array([p[f"q_max[{i}]"] for i in (1, 2, 3)]))


def passed(q: np.ndarray, md: ModelDescription) -> np.ndarray:
    """How far each joint went past a limit over the run (0 where it stayed inside)."""
    lo, hi = limits(md)
    return np.maximum(np.maximum(q - hi, lo - q).max(axis=0), 0.0)


def joint_positions(result: np.ndarray) -> np.ndarray:
    """q as an (n, 3) array from an FMI 2.0 (q[1] ..) or FMI 3.0 (q) result."""
    if "q" in result.dtype.names:
        return np.asarray(result["q"], float)
    return np.stack([result[f"q[{i}]"] for i in (1, 2, 3)], axis=1)


def fall(fmi_version: int, rtol: float) -> np.ndarray:
    """The zero-input fall with CVode at rtol: q over FALL_TIME."""
    output = ["q"] if fmi_version == 3 else [f"q[{i}]" for i in (1, 2, 3)]
    result = simulate_fmu(str(fmu_path(fmi_version)), fmi_type="ModelExchange", solver="CVode",
                          relative_tolerance=rtol, stop_time=FALL_TIME, output_interval=OUTPUT_INTERVAL, output=output)
    return joint_positions(result)


def report(label: str, runs: dict[float, np.ndarray], md: ModelDescription) -> tuple[np.ndarray, np.ndarray]:
    """Print each tolerance's pass beyond the limits and final q; return the worst pass and the spread of the
    final positions over the tolerances."""
    for rtol, q in runs.items():
        print(f"{label} rtol {rtol:.0e}: past a limit {np.array2string(passed(q, md), precision=5)}, final q {q[-1]}")
    worst = np.max([passed(q, md) for q in runs.values()], axis=0)
    finals = np.array([q[-1] for q in runs.values()])
    spread = finals.max(axis=0) - finals.min(axis=0)
    print(f"{label}: worst pass beyond a limit {worst}, spread of the final positions {spread}")
    return worst, spread


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_zero_input_fall_stays_in_the_stops_at_every_tolerance(
    fmi_version: int, model_description: ModelDescription
) -> None:
    runs = {rtol: fall(fmi_version, rtol) for rtol in TOLERANCES}
    worst, spread = report(f"fall, FMI {fmi_version}", runs, model_description)
    assert np.all(worst < PASS_LIMIT)
    assert np.all(worst > 0.0), "the fall must reach every stop, or it tests nothing"
    assert np.all(spread < 1e-5)


def test_zero_input_fall_agrees_with_co_simulation(fmu_file: Path, model_description: ModelDescription) -> None:
    """Co-Simulation (Runge-Kutta steps of 1e-4 s) and Model Exchange (CVode at 1e-8, stopped at each event) give
    the same peaks in the stops, to the first-order error of a Runge-Kutta step across the stop's jump in effort
    (0.6 % of joint 3's), and the same rest."""
    names = [f"q[{i}]" for i in (1, 2, 3)]
    cs = simulate_fmu(str(fmu_file), fmi_type="CoSimulation", stop_time=FALL_TIME, step_size=OUTPUT_INTERVAL,
                      output_interval=OUTPUT_INTERVAL, output=names)
    q_cs, q_me = joint_positions(cs), fall(2, 1e-8)
    assert passed(q_cs, model_description) == pytest.approx(passed(q_me, model_description), rel=0.01)
    assert q_cs[-1] == pytest.approx(q_me[-1], abs=1e-6)


# ---------------------------------------------------------------------------------------------------- own loops


@dataclass
class Run:
    """q at every OUTPUT_INTERVAL, the state events the solver found, and the event indicators that were exactly 0
    right after one."""

    q: np.ndarray
    events: int
    zeros: int


Controller = Callable[[FMU2Model, dict[str, int]], None]


def drive(md: ModelDescription, rtol: float, stop_time: float, controller: Controller | None = None,
          restart: bool = True) -> Run:
    """The FMU (FMI 2.0) under fmpy's CVode, driven here as a master would: the controller, if any, sets tau_cmd
    every SAMPLE in Event Mode (an input event: the solver is restarted); at a state event the FMU's event
    iteration runs, and the solver is restarted only if ``restart`` (some importers go on without)."""
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu_path(2))),
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="drive")
    vr = {name: v.valueReference for name, v in variables_by_name(md).items()}
    nx, nz = md.numberOfContinuousStates, md.numberOfEventIndicators
    x, z = (c_double * nx)(), (c_double * nz)()
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    if controller:
        controller(fmu, vr)
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    solver = CVodeSolver(nx=nx, nz=nz, get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                         get_dx=fmu.getDerivatives, get_z=fmu.getEventIndicators,
                         get_nominals=fmu.getNominalsOfContinuousStates, set_time=fmu.setTime,
                         input=Input(fmu, md, None), startTime=0.0, maxStep=stop_time / 50, relativeTolerance=rtol)
    per_sample = round(SAMPLE / OUTPUT_INTERVAL)
    time, events, zeros, qs = 0.0, 0, 0, []
    for k in range(1, round(stop_time / OUTPUT_INTERVAL) + 1):
        t_next = k * OUTPUT_INTERVAL
        while time < t_next - 1e-12:
            event, _, time = solver.step(time, t_next)
            fmu.setTime(time)
            if event:
                events += 1
                fmu.enterEventMode()
                fmu.newDiscreteStates()
                fmu.enterContinuousTimeMode()
                fmu.getEventIndicators(z, nz)
                zeros += sum(v == 0.0 for v in z)
                if restart:
                    solver.reset(time)
        fmu.getContinuousStates(x, nx)
        qs.append(list(x[:3]))
        if controller and k % per_sample == 0:
            fmu.enterEventMode()
            controller(fmu, vr)
            fmu.newDiscreteStates()
            fmu.enterContinuousTimeMode()
            solver.reset(time)
    fmu.terminate()
    fmu.freeInstance()
    return Run(np.array(qs), events, zeros)


TARGET = np.array([0.2, 1.3, 0.9])
"""Joint 1 down by 0.4 rad, joint 2 pressed 0.1 m beyond q_max[2], joint 3 held: the commands saturate at first,
and with the slide out at its stop the arm needs more than joint 1's 1000 N m, so joint 1 sinks into its lower
stop and joint 3 into its own while joint 2 presses its upper one: every kind of event, several at once."""
KP, KD = np.array([5e3, 2e4, 2e3]), np.array([1.5e3, 4e3, 4e2])
"""PD gains about the holding effort."""
SAMPLE = 0.01
CLOSED_LOOP_TIME = 2.0


def pd_with_gravity(fmu: FMU2Model, vr: dict[str, int]) -> None:
    """tau_cmd = g(q) + KP (TARGET - q) - KD qd, from the FMU's q, qd and tau_hold, held until the next sample."""

    def refs(base: str) -> list[int]:
        return [vr[f"{base}[{i}]"] for i in (1, 2, 3)]

    q, qd, hold = (np.array(fmu.getReal(refs(base))) for base in ("q", "qd", "tau_hold"))
    fmu.setReal(refs("tau_cmd"), list(hold + KP * (TARGET - q) - KD * qd))


def test_closed_loop_into_a_stop_at_every_tolerance(model_description: ModelDescription) -> None:
    runs = {rtol: drive(model_description, rtol, CLOSED_LOOP_TIME, pd_with_gravity) for rtol in TOLERANCES}
    worst, spread = report("closed loop", {rtol: r.q for rtol, r in runs.items()}, model_description)
    assert np.all(worst < PASS_LIMIT)
    assert worst[1] > 1e-3, "joint 2 must press into its stop"
    assert all(r.events > 0 for r in runs.values())
    assert np.all(spread < 1e-4)


@pytest.mark.parametrize("rtol", [1e-5, 1e-8])
def test_events_without_solver_restart(model_description: ModelDescription, rtol: float) -> None:
    """CVode never re-initialised after a state event: the FMU's hysteresis alone keeps its root finder from
    finding the root it stopped at again; the run ends where the restarted one does."""
    run = drive(model_description, rtol, FALL_TIME, restart=False)
    assert run.events >= 3, "every joint reaches a stop"
    assert run.zeros == 0
    assert run.q[-1] == pytest.approx(fall(2, 1e-8)[-1], abs=1e-5)


def test_default_experiment_gives_a_tolerance(fmu_file: Path) -> None:
    """Both model descriptions suggest the tolerance the table above was measured at, and fmpy uses it."""
    for version in (2, 3):
        experiment = read_model_description(str(fmu_path(version))).defaultExperiment
        assert experiment.tolerance == "1e-6" or float(experiment.tolerance) == 1e-6
        assert float(experiment.stepSize) == 1e-4

