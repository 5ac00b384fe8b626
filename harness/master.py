"""The master algorithm: one fixed communication step h, the paper's control chain, every signal recorded.

One step k, in the order of the data flow (docs/architecture.md):

    measured q, qd, pose, saturation flags (FMU outputs at t_k)
    -> path generator: s, sd, i*            (Fig. 6 / eqs. 6-10)
    -> primitive: x_ref = beta(s), xd_ref = dbeta/ds sd
    -> operational-space control: qd_ref    (Fig. 7)
    -> joint velocity PIDs: tau_cmd          (Table 5)
    -> FMU: set tau_cmd, doStep(t_k, h)      (the FMU holds tau_cmd over the step)

The saturation flags that reach the generator at t_k are those of the command of step k-1: the FMU reports
which command it clamped.  At a mode switch (the joystick selects another primitive) a new primitive starts from
the tool pose the arm has then.
"""

from __future__ import annotations

import csv
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .controllers import JointPIDs, PIDGains, Triple, operational_space
from .deviation import path_deviation
from .files import replacing
from .generators import Edge, Rule, make_generator
from .joystick import MODES
from .kinematics import JOINT_UNITS, Geometry
from .plant import Measured, Plant, Stepper
from .primitives import Primitive, make_primitive
from .scenario import Scenario
from .schedule import GainSchedule, ScheduledPIDs

__all__ = [
    "COLUMNS",
    "CSV_COLUMNS",
    "ORDERINGS",
    "UNITS",
    "Control",
    "PrimitiveRun",
    "Progress",
    "Recording",
    "csv_header",
    "one_step_late",
    "read_csv",
    "run_scenario",
    "scenario_inputs",
    "simulate",
    "tau_bounds",
]

COLUMNS = (
    "t", "mode", "alpha", "s", "sd", "i_star",
    "x_ref", "y_ref", "theta_ref", "x", "y", "theta",
    "q1", "q2", "q3", "qd1", "qd2", "qd3", "qd_ref1", "qd_ref2", "qd_ref3",
    "tau_cmd1", "tau_cmd2", "tau_cmd3", "tau1", "tau2", "tau3", "sat1", "sat2", "sat3",
)  # fmt: skip
"""The recorded signals, one column each (mode as an index into MODES, i* 0 for the joystick)."""
_COL = {name: k for k, name in enumerate(COLUMNS)}


def _units() -> dict[str, str]:
    """The unit of each column of a run's CSV (empty: none); the path parameter's depends on the primitive."""
    units = {"t": "s", "s": "m|rad", "sd": "m/s|rad/s", "x_ref": "m", "y_ref": "m", "theta_ref": "rad", "x": "m",
             "y": "m", "theta": "rad", "deviation": "m", "orientation_error": "rad", "tracking_error": "m"}  # fmt: skip
    for i, unit in enumerate(JOINT_UNITS, start=1):
        effort = "N.m" if unit == "rad" else "N"
        units |= {f"q{i}": unit, f"qd{i}": f"{unit}/s", f"qd_ref{i}": f"{unit}/s", f"tau_cmd{i}": effort,
                  f"tau{i}": effort}  # fmt: skip
    return units


UNITS = _units()
"""The unit of each CSV column (:meth:`Recording.write_csv`); columns without one are not listed."""

CSV_COLUMNS = (*COLUMNS, "deviation", "orientation_error", "tracking_error")
"""The columns of a run's CSV file: the recorded signals, the path deviation, the orientation error and the tracking
error (:class:`Recording`)."""


def csv_header(name: str) -> str:
    """A CSV column's header: the name and its unit in brackets, ``q2 [m]``."""
    unit = UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


@dataclass
class PrimitiveRun:
    """A stretch of the run with one primitive: rows [start, stop) of the recording."""

    mode: str
    start: int
    stop: int
    primitive: Primitive
    generator: Rule | None = None
    """The path generator that ran the stretch (it says whether it stopped the path at an edge)."""

    @property
    def edge(self) -> Edge | None:
        """Where the generator stopped the path short of its target at the end of the stretch, if it did."""
        return self.generator.edge if self.generator is not None else None


@dataclass
class Recording:
    """Every signal of a run, plus the path deviation of each row from its segment's primitive.

    ``data`` has one row per step k: the measured outputs at t_k and what the controller did with them.  ``end``,
    if given, is the row of the state at the end of the run, t_n: the measured outputs there, the controller's
    columns (joystick, path, references, commands) held from the last step, whose command the FMU held to t_n."""

    data: np.ndarray
    segments: list[PrimitiveRun]
    end: np.ndarray | None = None
    deviation: np.ndarray = field(init=False)
    """Distance of the tool from its segment's path (across it), m."""
    orientation_error: np.ndarray = field(init=False)
    """theta against the path's orientation, rad."""
    tracking_error: np.ndarray = field(init=False)
    """Distance of the tool from the reference point (x_ref, y_ref) (along the path too), m: a tool that stays on the
    path line but lags its reference shows here, not in the deviation."""

    def __post_init__(self) -> None:
        self.tracking_error = np.hypot(self["x"] - self["x_ref"], self["y"] - self["y_ref"])
        self.deviation = np.zeros(len(self.data))
        self.orientation_error = np.zeros(len(self.data))
        for seg in self.segments:
            rows = slice(seg.start, seg.stop)
            d, o = path_deviation(seg.primitive, self["x"][rows], self["y"][rows], self["theta"][rows])
            self.deviation[rows] = d
            self.orientation_error[rows] = o

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, _COL[name]]

    def __len__(self) -> int:
        return len(self.data)

    def columns(self, every: int = 1) -> dict[str, np.ndarray]:
        """:data:`CSV_COLUMNS` by name: every ``every``-th step's row, then the end row (if there is one)."""
        if not (isinstance(every, int) and not isinstance(every, bool) and every >= 1):
            raise ValueError(f"every = {every!r}: record every N-th step needs a whole number N >= 1")
        table = np.column_stack([self.data, self.deviation, self.orientation_error, self.tracking_error])[::every]
        if self.end is not None and self.segments:
            e = self.end
            x, y = e[_COL["x"]], e[_COL["y"]]
            d, o = path_deviation(self.segments[-1].primitive, x, y, e[_COL["theta"]])
            track = math.hypot(x - e[_COL["x_ref"]], y - e[_COL["y_ref"]])
            table = np.vstack([table, [*e, float(d), float(o), track]])
        return {name: table[:, j] for j, name in enumerate(CSV_COLUMNS)}

    def write_csv(self, path: Path, every: int = 1) -> None:
        """:meth:`columns` as CSV, the units in the header (:func:`csv_header`), the mode by name; written whole
        or not at all (:func:`harness.files.replacing`)."""
        columns = self.columns(every)
        table = np.column_stack(list(columns.values()))
        mode_col = _COL["mode"]
        int_cols = {_COL["i_star"], _COL["sat1"], _COL["sat2"], _COL["sat3"]}
        with replacing(path) as tmp, tmp.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow([csv_header(c) for c in CSV_COLUMNS])
            for row in table:
                out = []
                for k, v in enumerate(row):
                    if k == mode_col:
                        out.append(MODES[int(v)])
                    elif k in int_cols:
                        out.append(str(int(v)))
                    else:
                        out.append(repr(float(v)))
                w.writerow(out)


def read_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """A run's CSV file (:meth:`Recording.write_csv`) as columns by name (units stripped from the header; the mode
    as an index into MODES).  ValueError naming the file for a file that is not one."""
    path = Path(path)
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{path}: empty file, expected a run's CSV with the header {','.join(CSV_COLUMNS)}")
        names = [h.split(" [", 1)[0].strip() for h in header]
        missing = [c for c in CSV_COLUMNS if c not in names]
        if missing:
            raise ValueError(f"{path}: not a run's CSV: no column {missing[0]!r} in the header")
        mode_col = names.index("mode")
        rows = []
        for line, row in enumerate(reader, start=2):
            if len(row) != len(names):
                raise ValueError(f"{path}, line {line}: {len(row)} fields, the header has {len(names)}")
            try:
                rows.append([MODES.index(v) if j == mode_col else float(v) for j, v in enumerate(row)])
            except ValueError:
                raise ValueError(f"{path}, line {line}: not a number or a mode: {row}") from None
    if not rows:
        raise ValueError(f"{path}: no rows")
    table = np.array(rows, dtype=float)
    return {name: table[:, j] for j, name in enumerate(names)}


class Progress:
    """A one-line progress bar on stderr, redrawn at most every 1 % of the run."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled and total > 0 and sys.stderr.isatty()
        self.every = max(1, total // 100)
        self.t0 = time.perf_counter()

    def update(self, k: int) -> None:
        if not self.enabled:
            return
        frac = k / self.total
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r[{bar:<30}] {100 * frac:5.1f} %  {elapsed:6.1f} s elapsed, {eta:6.1f} s to go")
        if k >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


@dataclass(frozen=True)
class Control:
    """The controller settings of a run: the generator rule, s_bar per mode, the path range of each joystick
    segment (in order; missing ones unlimited), the operational-space gain and the PID gains (fixed, or a schedule
    over q)."""

    rule: str
    s_bar: dict[str, float]
    P: Sequence[float]
    gains: PIDGains | GainSchedule
    ranges: tuple[tuple[float, float], ...] = ()

    def path_range(self, segment: int) -> tuple[float, float]:
        """The (s_min, s_max) of the segment-th primitive of the run."""
        return self.ranges[segment] if segment < len(self.ranges) else (-math.inf, math.inf)


def tau_bounds(plant: Plant) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The actuator bounds (Table 3), read from the FMU's parameters (for the PIDs' anti-windup)."""
    lo = plant.get([f"tau_min[{i}]" for i in (1, 2, 3)])
    hi = plant.get([f"tau_max[{i}]" for i in (1, 2, 3)])
    return (lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2])


def simulate(
    plant: Plant,
    control: Control,
    modes: np.ndarray,
    alpha: np.ndarray,
    h: float,
    progress: bool = False,
    realtime: bool = False,
    on_step: Callable[[int], None] | None = None,
    ordering: str = "gauss-seidel",
) -> Recording:
    """Co-simulate ``len(alpha)`` steps of size h from the plant's current state (at rest) with the joystick
    sampled at each step (``modes`` as indices into MODES, ``alpha`` in [-1, 1]).

    ``on_step(k)`` is called after step k with the plant's ``time``, ``real`` and ``flags`` brought up to date;
    without it (and without progress or realtime) the loop leaves them alone until the end of the run.

    ``ordering`` (:data:`ORDERINGS`) is the order of controller and plant within a step: "gauss-seidel" (the
    master's) hands the plant the command computed from its outputs at t_k; "jacobi" steps both from the values of
    the last exchange, so the plant holds the command of step k-1 over step k (the holding effort over step 0), as
    a master that steps the controller FMU and the plant FMU in parallel does (libcosim; :func:`one_step_late`);
    the Recording's tau_cmd is then the command the plant held.

    The loop is the hot path of the co-simulation, written for speed with the same arithmetic as its
    specification, :func:`harness.reference.simulate` (tests/test_master.py checks the Recording bit for bit
    against it on every shipped scenario):

    * the FMU I/O is a :class:`harness.plant.Stepper`: it calls the FMU's C functions with prepared ctypes
      arguments and leaves each step's outputs in a preallocated buffer, so the measured signals are recorded
      without any Python work and copied into the Recording's columns by numpy at the end;
    * the controller's own signals (s, sd, i*, x_ref, qd_ref, tau_cmd) are appended to one flat list, time,
      mode and alpha are filled in by numpy at the end;
    * a mode switch ends an inner loop (:func:`_segment`), so the per-step body does not test for one;
    * everything the body uses is bound to a local.
    """
    n = len(alpha)
    if len(modes) != n:
        raise ValueError(f"{len(modes)} joystick modes for {n} alpha samples")
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f"communication step h = {h!r} must be a positive number")
    geom = plant.geometry()
    bounds = tau_bounds(plant)
    pids = _pids(plant, control.gains, h, bounds, ordering)
    alphas: list[float] = np.asarray(alpha, dtype=float).tolist()
    runs = _mode_runs(np.asarray(modes))
    stepper = Stepper(plant, n, h)
    trace: list[float] = []  # per step: s, sd, i*, x_ref (3), qd_ref (3), tau_cmd (3)
    bar = Progress(n, progress)
    pace = _pace(stepper, bar, h, realtime, on_step) if progress or realtime or on_step is not None else None
    t0 = plant.time
    segments: list[PrimitiveRun] = []
    measured = stepper.measured()
    try:
        for start, stop, mode in runs:
            name = MODES[mode]
            _, _, _, pose, _ = measured  # a new primitive from the tool pose the arm has now
            prim = make_primitive(name, geom, pose)
            gen = make_generator(control.rule, prim, control.s_bar[name], h, control.path_range(len(segments)), bounds)
            segments.append(PrimitiveRun(name, start, stop, prim, gen))
            loop = _Loop(stepper.advance, gen.step, prim, geom, tuple(control.P), pids, trace.extend, pace)
            measured = _segment(loop, measured, alphas, start, stop)
    finally:
        stepper.sync()
    bar.update(n)
    data, end = _assemble(stepper, t0, h, alphas, runs, trace)
    return Recording(data, segments, end)


def _mode_runs(modes: np.ndarray) -> list[tuple[int, int, int]]:
    """(start, stop, mode) of each run of equal modes: one primitive each."""
    n = len(modes)
    starts = [0, *(np.flatnonzero(modes[1:] != modes[:-1]) + 1).tolist()] if n else []
    return [(a, b, int(modes[a])) for a, b in zip(starts, [*starts[1:], n][: len(starts)], strict=True)]


def _pids(
    plant: Plant, gains: PIDGains | GainSchedule, h: float, bounds: tuple[Triple, Triple], ordering: str
) -> tuple[Callable[..., Triple], bool]:
    """The PIDs' step function, started at the holding torque, and whether it takes the measured q first (a
    schedule's PIDs, ScheduledPIDs.step) or not (fixed gains, JointPIDs.update); for the "jacobi" ``ordering``
    their command reaches the plant one step late (:func:`one_step_late`), so the loop itself does not branch on
    the ordering.  ValueError for an unknown ordering."""
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering {ordering!r}: choose one of {', '.join(ORDERINGS)}")
    u0 = (plant.output("tau_hold[1]"), plant.output("tau_hold[2]"), plant.output("tau_hold[3]"))
    lo, hi = bounds
    if isinstance(gains, GainSchedule):
        q0 = (plant.output("q[1]"), plant.output("q[2]"), plant.output("q[3]"))
        pid, scheduled = ScheduledPIDs(gains, h, q0, u0, lo, hi).step, True
    else:
        pid, scheduled = JointPIDs(gains, h, u0, lo, hi).update, False
    return (one_step_late(pid, u0) if ordering == "jacobi" else pid), scheduled


ORDERINGS = ("gauss-seidel", "jacobi")
"""The orders of controller and plant within a step that :func:`simulate` offers."""


def one_step_late(update: Callable[..., Triple], u0: Triple) -> Callable[..., Triple]:
    """``update`` (a PID step) whose result reaches the plant one step later: each call returns the command of the
    call before, the first ``u0``.  The PIDs themselves run as before; only the plant sees their command late."""
    held = [u0]

    def late(*args: float) -> Triple:
        u = held[0]
        held[0] = update(*args)
        return u

    return late


def _pace(
    stepper: Stepper, bar: Progress, h: float, realtime: bool, on_step: Callable[[int], None] | None
) -> Callable[[int], None]:
    """What the loop does after step k when someone watches: the plant brought up to date, the progress bar,
    the real-time pace (a sleep every 64 steps while ahead of the wall clock), ``on_step``."""
    wall0 = time.perf_counter()
    every = bar.every

    def pace(k: int) -> None:
        stepper.sync()
        if bar.enabled and k % every == 0:
            bar.update(k)
        if realtime and k % 64 == 0:
            ahead = (k + 1) * h - (time.perf_counter() - wall0)
            if ahead > 0.0:
                time.sleep(ahead)
        if on_step is not None:
            on_step(k)

    return pace


class _Loop(NamedTuple):
    """What one segment's loop runs: the plant's step, the generator's, the primitive, the operational-space
    law's geometry and gain, the PIDs (and whether they take q), the recorder and the pace (None: nobody
    watches)."""

    advance: Callable[[Triple], Measured]
    generator: Callable[..., tuple[float, float, int]]
    primitive: Primitive
    geom: Geometry
    P: tuple[float, ...]
    pids: tuple[Callable[..., Triple], bool]
    record: Callable[[Sequence[float]], None]
    pace: Callable[[int], None] | None


def _segment(loop: _Loop, measured: Measured, alphas: list[float], start: int, stop: int) -> Measured:
    """Steps start .. stop - 1 with one primitive (the body of :func:`simulate`); returns the last measurement."""
    advance, gen_step, prim, geom, P, (pid, scheduled), record, pace = loop
    beta, dbeta_ds = prim.beta, prim.dbeta_ds
    q, qd, tau, pose, sat = measured
    for k in range(start, stop):
        # The outputs at t_k: tau is the effort applied over the last step, sat the flags of its command.
        s, sd, i_star = gen_step(alphas[k], q, qd, sat, tau)
        x_ref = beta(s)
        b1, b2, b3 = dbeta_ds(s)
        qd_ref = operational_space(geom, q, pose, x_ref, (b1 * sd, b2 * sd, b3 * sd), P)
        w1, w2, w3 = qd_ref
        v1, v2, v3 = qd
        if scheduled:
            u = pid(q[0], q[1], q[2], w1 - v1, w2 - v2, w3 - v3, -v1, -v2, -v3)
        else:
            u = pid(w1 - v1, w2 - v2, w3 - v3, -v1, -v2, -v3)
        q, qd, tau, pose, sat = advance(u)
        r1, r2, r3 = x_ref
        u1, u2, u3 = u
        record((s, sd, i_star, r1, r2, r3, w1, w2, w3, u1, u2, u3))  # one call: the trace's order (_TRACED)
        if pace is not None:
            pace(k)
    return q, qd, tau, pose, sat


_N_TRACE = 12
"""Values the loop records per step (s, sd, i*, x_ref, qd_ref, tau_cmd)."""


def _assemble(
    stepper: Stepper, t0: float, h: float, alphas: list[float], runs: list[tuple[int, int, int]], trace: list[float]
) -> tuple[np.ndarray, np.ndarray | None]:
    """The Recording's data, one row of COLUMNS per step, and its end row, from what the loop recorded and the
    stepper's output history."""
    n = len(alphas)
    tr = np.array(trace, dtype=np.float64).reshape(n, _N_TRACE)
    data = np.empty((n, len(COLUMNS)))
    c = _COL
    data[:, c["t"]] = t0 + np.arange(n) * h
    for start, stop, mode in runs:
        data[start:stop, c["mode"]] = mode
    data[:, c["alpha"]] = alphas
    for j, name in enumerate(_TRACED):
        data[:, c[name]] = tr[:, j]
    measured = {column: stepper.history(output) for column, output in _MEASURED.items()}
    for column, values in measured.items():
        # the applied efforts and the flags of step k are read after it; the rest at t_k
        data[:, c[column]] = values[1:] if column in _AFTER_STEP else values[:n]
    if n == 0:
        return data, None
    end = data[-1].copy()
    end[c["t"]] = t0 + n * h
    for column, values in measured.items():
        if column not in _AFTER_STEP:
            end[c[column]] = values[n]
    return data, end


_TRACED = ("s", "sd", "i_star", "x_ref", "y_ref", "theta_ref", "qd_ref1", "qd_ref2", "qd_ref3",
           "tau_cmd1", "tau_cmd2", "tau_cmd3")  # fmt: skip
"""The columns of the loop's trace, in its order."""
_MEASURED = {
    "x": "x", "y": "y", "theta": "theta",
    **{f"{name}{i}": f"{output}[{i}]" for i in (1, 2, 3)
       for name, output in (("q", "q"), ("qd", "qd"), ("tau", "tau"), ("sat", "saturated"))},
}  # fmt: skip
"""The recorded columns that are FMU outputs, and the output each is."""
_AFTER_STEP = {"tau1", "tau2", "tau3", "sat1", "sat2", "sat3"}
"""Measured columns of row k read after step k: the effort applied over it and the flags of its command."""


def scenario_inputs(
    scenario: Scenario, rule: str | None = None
) -> tuple[dict[str, float], Control, np.ndarray, np.ndarray]:
    """What :func:`run_scenario` hands the plant and :func:`simulate`: (FMU parameters, control, joystick modes,
    alpha), ``rule`` overriding the scenario's generator."""
    times = scenario.times()[:-1]
    modes, alpha = scenario.joystick.sample(times)
    parameters = dict(scenario.fmu_parameters())
    parameters.setdefault("h_int", min(scenario.step, 1e-4))
    control = Control(
        rule=rule or scenario.generator,
        s_bar={m: scenario.joystick.s_bar[m] for m in scenario.joystick.modes},
        P=scenario.P,
        gains=scenario.pid,
        ranges=tuple(scenario.path_range(k) for k in range(len(scenario.segments()))),
    )
    return parameters, control, modes, alpha


def run_scenario(
    scenario: Scenario,
    rule: str | None = None,
    progress: bool = False,
    realtime: bool = False,
    fmi_version: int = 2,
    plant: Plant | None = None,
    ordering: str = "gauss-seidel",
) -> Recording:
    """Co-simulate a scenario from rest (``rule`` overrides its generator) on the FMU of ``fmi_version``
    (2: WallMo.fmu, 3: WallMo3.fmu; :func:`harness.plant.fmu_path`), or on ``plant``, an open instance that is
    reset for the run (:meth:`Plant.reset`) and left open; ``ordering`` as in :func:`simulate`."""
    parameters, control, modes, alpha = scenario_inputs(scenario, rule)
    if plant is not None:
        plant.reset(parameters)
        return simulate(plant, control, modes, alpha, scenario.step, progress=progress, realtime=realtime,
                        ordering=ordering)
    with Plant(fmi_version=fmi_version, parameters=parameters) as plant:
        return simulate(plant, control, modes, alpha, scenario.step, progress=progress, realtime=realtime,
                        ordering=ordering)
