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
import ctypes
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .controllers import JointPIDs, PIDGains, operational_space
from .deviation import path_deviation
from .files import replacing
from .generators import Edge, Rule, make_generator
from .joystick import MODES
from .kinematics import JOINT_UNITS, Geometry
from .plant import POSE, QD, TAU, TAU_HOLD, Plant, Q, fmi2Real
from .primitives import Primitive, make_primitive
from .scenario import Scenario
from .schedule import GainSchedule, ScheduledPIDs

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


def output_buffers(plant: Plant, n: int) -> tuple[ctypes.Array, ctypes.Array]:
    """Buffers for n steps' outputs, laid out as ``plant.real`` and ``plant.flags``: row j holds those after j steps,
    row 0 the plant's current ones."""
    outs = (fmi2Real * len(plant.real) * (n + 1))()
    flg = (plant.flags._type_ * len(plant.flags) * (n + 1))()
    ctypes.memmove(outs, plant.real, ctypes.sizeof(plant.real))
    ctypes.memmove(flg, plant.flags, ctypes.sizeof(plant.flags))
    return outs, flg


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

    The loop is the hot path of the co-simulation, written for speed with the same arithmetic as the plain
    version (tests/test_master.py checks the Recording bit for bit against one):

    * the FMU's C functions are called directly with prepared ctypes arguments (Plant.calls);
    * fmi2GetReal and fmi2GetBoolean write each step's outputs straight into row k + 1 of two preallocated ctypes
      buffers, so the measured signals (row k: the outputs at t_k; applied tau and flags: those after step k) are
      recorded without any Python work and copied into the Recording's columns by numpy at the end;
    * the controller's own signals (s, sd, i*, x_ref, qd_ref, tau_cmd) are appended to one flat list, time,
      mode and alpha are filled in by numpy at the end;
    * a mode switch ends an inner loop, so the per-step body does not test for one;
    * everything the body uses is bound to a local.
    """
    n = len(alpha)
    if len(modes) != n:
        raise ValueError(f"{len(modes)} joystick modes for {n} alpha samples")
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f"communication step h = {h!r} must be a positive number")
    geom = Geometry.from_model_description(plant.model_description)
    r0 = plant.real
    lo, hi = tau_bounds(plant)
    u0 = (r0[TAU_HOLD], r0[TAU_HOLD + 1], r0[TAU_HOLD + 2])
    # A schedule's PIDs also take the measured q (ScheduledPIDs.step); fixed gains keep JointPIDs.update.
    if isinstance(control.gains, GainSchedule):
        spid = ScheduledPIDs(control.gains, h, (r0[Q], r0[Q + 1], r0[Q + 2]), u0, lo, hi)
        pid, pid_step = spid, spid.step
    else:
        pid, pid_step = JointPIDs(control.gains, h, u0, lo, hi), None
    scheduled = pid_step is not None
    P = tuple(control.P)
    alphas: list[float] = np.asarray(alpha, dtype=float).tolist()
    # One primitive per run of equal modes: (start, stop, mode) of each.
    mode_arr = np.asarray(modes)
    starts = [0, *(np.flatnonzero(mode_arr[1:] != mode_arr[:-1]) + 1).tolist()] if n else []
    runs = [(a, b, int(mode_arr[a])) for a, b in zip(starts, [*starts[1:], n][: len(starts)], strict=True)]

    outs, flg = output_buffers(plant, n)
    trace: list[float] = []  # per step: s, sd, i*, x_ref (3), qd_ref (3), tau_cmd (3)
    record = trace.extend

    comp, set_real, do_step, get_real, get_boolean, input_vr, n_in, real_vr, n_r, flag_vr, n_f, check = plant.calls
    tau_cmd = plant.tau_cmd
    c_time, c_h = fmi2Real(), fmi2Real(h)
    pid_update = pid.update
    if ordering != "gauss-seidel":
        pid_update, pid_step = _reordered(ordering, u0, pid_update, pid_step)
    path_range = control.path_range

    bar = Progress(n, progress)
    every = bar.every
    slow = progress or realtime or on_step is not None
    wall0 = time.perf_counter()
    t0 = t = plant.time
    segments: list[PrimitiveRun] = []
    done = 0  # steps completed, for the plant's state if the loop stops early
    try:
        for start, stop, mode in runs:
            name = MODES[mode]
            r = outs[start]
            prim = make_primitive(name, geom, (r[POSE], r[POSE + 1], r[POSE + 2]))
            gen = make_generator(control.rule, prim, control.s_bar[name], h, path_range(len(segments)), (lo, hi))
            gen_step = gen.step
            segments.append(PrimitiveRun(name, start, stop, prim, gen))
            beta, dbeta_ds = prim.beta, prim.dbeta_ds
            f = flg[start]
            for k in range(start, stop):
                # The outputs at t_k (offsets Q = 0, QD = 3, TAU = 6, POSE = 12 of REAL_OUTPUTS; checked at import): tau
                # is the effort applied over the last step.
                q = (r[0], r[1], r[2])
                v1 = r[3]
                v2 = r[4]
                v3 = r[5]
                qd = (v1, v2, v3)
                pose = (r[12], r[13], r[14])
                path = gen_step(alphas[k], q, qd, (f[0], f[1], f[2]), (r[6], r[7], r[8]))
                s, sd, _ = path
                x_ref = beta(s)
                b1, b2, b3 = dbeta_ds(s)
                qd_ref = operational_space(geom, q, pose, x_ref, (b1 * sd, b2 * sd, b3 * sd), P)
                w1, w2, w3 = qd_ref
                if scheduled:
                    u = pid_step(r[0], r[1], r[2], w1 - v1, w2 - v2, w3 - v3, -v1, -v2, -v3)
                else:
                    u = pid_update(w1 - v1, w2 - v2, w3 - v3, -v1, -v2, -v3)
                tau_cmd[0], tau_cmd[1], tau_cmd[2] = u
                status = set_real(comp, input_vr, n_in, tau_cmd)
                if status:
                    check(status, "fmi2SetReal")
                c_time.value = t
                status = do_step(comp, c_time, c_h, 1)
                if status:
                    check(status, "fmi2DoStep")
                t += h
                r = outs[k + 1]
                f = flg[k + 1]
                status = get_real(comp, real_vr, n_r, r)
                if status:
                    check(status, "fmi2GetReal")
                status = get_boolean(comp, flag_vr, n_f, f)
                if status:
                    check(status, "fmi2GetBoolean")
                record(path)
                record(x_ref)
                record(qd_ref)
                record(u)
                done = k + 1
                if slow:
                    _sync(plant, r, f, t)
                    if progress and k % every == 0:
                        bar.update(k)
                    if realtime and k % 64 == 0:
                        ahead = (k + 1) * h - (time.perf_counter() - wall0)
                        if ahead > 0.0:
                            time.sleep(ahead)
                    if on_step is not None:
                        on_step(k)
    finally:
        _sync(plant, outs[done], flg[done], t)
    bar.update(n)
    data, end = _assemble(n, t0, h, alphas, runs, trace, outs, flg)
    return Recording(data, segments, end)


Triple = tuple[float, float, float]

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


def _reordered(
    ordering: str, u0: Triple, pid_update: Callable[..., Triple], pid_step: Callable[..., Triple] | None
) -> tuple[Callable[..., Triple], Callable[..., Triple] | None]:
    """The PID calls of :func:`simulate`'s loop for an ``ordering`` other than its own (ValueError for an unknown
    one), so that the loop itself does not branch on it."""
    if ordering != "jacobi":
        raise ValueError(f"ordering {ordering!r}: choose one of {', '.join(ORDERINGS)}")
    return one_step_late(pid_update, u0), None if pid_step is None else one_step_late(pid_step, u0)


if (Q, QD, TAU, POSE) != (0, 3, 6, 12):  # simulate's loop indexes the outputs with these offsets written out
    raise ImportError(
        f"harness.plant's output layout changed (Q, QD, TAU, POSE = {Q}, {QD}, {TAU}, {POSE}); update simulate"
    )

_N_TRACE = 12
"""Values the loop records per step (s, sd, i*, x_ref, qd_ref, tau_cmd)."""


def _sync(plant: Plant, real: ctypes.Array, flags: ctypes.Array, t: float) -> None:
    """Bring the plant's ``real``, ``flags`` and ``time`` up to the outputs the loop has read."""
    ctypes.memmove(plant.real, real, ctypes.sizeof(plant.real))
    ctypes.memmove(plant.flags, flags, ctypes.sizeof(plant.flags))
    plant.time = t


def _assemble(
    n: int,
    t0: float,
    h: float,
    alphas: list[float],
    runs: list[tuple[int, int, int]],
    trace: list[float],
    outs: ctypes.Array,
    flg: ctypes.Array,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The Recording's data, one row of COLUMNS per step, and its end row, from what the loop left in its
    buffers."""
    out = np.frombuffer(outs, dtype=np.float64).reshape(n + 1, -1)
    flags = np.frombuffer(flg, dtype=np.dtype(f"i{ctypes.sizeof(flg._type_._type_)}")).reshape(n + 1, -1)
    tr = np.array(trace, dtype=np.float64).reshape(n, _N_TRACE)
    data = np.empty((n, len(COLUMNS)))
    c = _COL
    data[:, c["t"]] = t0 + np.arange(n) * h
    for start, stop, mode in runs:
        data[start:stop, c["mode"]] = mode
    data[:, c["alpha"]] = alphas
    for j, name in enumerate(("s", "sd", "i_star", "x_ref", "y_ref", "theta_ref")):
        data[:, c[name]] = tr[:, j]
    for j, name in enumerate(("qd_ref1", "qd_ref2", "qd_ref3", "tau_cmd1", "tau_cmd2", "tau_cmd3")):
        data[:, c[name]] = tr[:, 6 + j]
    for j, name in enumerate(("x", "y", "theta")):
        data[:, c[name]] = out[:n, POSE + j]
    for j in range(3):
        data[:, c[f"q{j + 1}"]] = out[:n, Q + j]
        data[:, c[f"qd{j + 1}"]] = out[:n, QD + j]
        data[:, c[f"tau{j + 1}"]] = out[1:, TAU + j]  # applied over step k: read after it
        data[:, c[f"sat{j + 1}"]] = flags[1:, j]
    if n == 0:
        return data, None
    end = data[-1].copy()
    end[c["t"]] = t0 + n * h
    for j, name in enumerate(("x", "y", "theta")):
        end[c[name]] = out[n, POSE + j]
    for j in range(3):
        end[c[f"q{j + 1}"]] = out[n, Q + j]
        end[c[f"qd{j + 1}"]] = out[n, QD + j]
    return data, end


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
