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
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .controllers import JointPIDs, PIDGains, operational_space
from .deviation import path_deviation
from .generators import PathGenerator
from .joystick import MODES
from .kinematics import Geometry
from .plant import POSE, QD, TAU, TAU_HOLD, Plant
from .primitives import Primitive, make_primitive
from .scenario import Scenario

COLUMNS = (
    "t", "mode", "alpha", "s", "sd", "i_star",
    "x_ref", "y_ref", "theta_ref", "x", "y", "theta",
    "q1", "q2", "q3", "qd1", "qd2", "qd3", "qd_ref1", "qd_ref2", "qd_ref3",
    "tau_cmd1", "tau_cmd2", "tau_cmd3", "tau1", "tau2", "tau3", "sat1", "sat2", "sat3",
)  # fmt: skip
"""The recorded signals, one column each (mode as an index into MODES, i* 0 for the joystick)."""
_COL = {name: k for k, name in enumerate(COLUMNS)}


@dataclass
class PrimitiveRun:
    """A stretch of the run with one primitive: rows [start, stop) of the recording."""

    mode: str
    start: int
    stop: int
    primitive: Primitive


@dataclass
class Recording:
    """Every signal of a run, plus the path deviation of each row from its segment's primitive."""

    data: np.ndarray
    segments: list[PrimitiveRun]
    deviation: np.ndarray = field(init=False)
    orientation_error: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.deviation = np.zeros(len(self.data))
        self.orientation_error = np.zeros(len(self.data))
        for seg in self.segments:
            rows = slice(seg.start, seg.stop)
            d, o = path_deviation(
                seg.primitive, self["x"][rows], self["y"][rows], self["theta"][rows], self["s"][rows]
            )
            self.deviation[rows] = d
            self.orientation_error[rows] = o

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, _COL[name]]

    def __len__(self) -> int:
        return len(self.data)

    def write_csv(self, path: Path) -> None:
        """All columns, the mode by name, plus the path deviation and orientation error."""
        with Path(path).open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow([*COLUMNS, "deviation", "orientation_error"])
            mode_col = _COL["mode"]
            int_cols = {_COL["i_star"], _COL["sat1"], _COL["sat2"], _COL["sat3"]}
            for row, d, o in zip(self.data, self.deviation, self.orientation_error, strict=True):
                out = []
                for k, v in enumerate(row):
                    if k == mode_col:
                        out.append(MODES[int(v)])
                    elif k in int_cols:
                        out.append(str(int(v)))
                    else:
                        out.append(repr(float(v)))
                w.writerow([*out, repr(float(d)), repr(float(o))])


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
    segment (in order; missing ones unlimited), the operational-space gain and the PID gains."""

    rule: str
    s_bar: dict[str, float]
    P: Sequence[float]
    gains: PIDGains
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
) -> Recording:
    """Co-simulate ``len(alpha)`` steps of size h from the plant's current state (at rest) with the joystick
    sampled at each step (``modes`` as indices into MODES, ``alpha`` in [-1, 1])."""
    n = len(alpha)
    if len(modes) != n:
        raise ValueError(f"{len(modes)} joystick modes for {n} alpha samples")
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f"communication step h = {h!r} must be a positive number")
    geom = Geometry.from_model_description(plant.model_description)
    r, flags = plant.real, plant.flags
    lo, hi = tau_bounds(plant)
    pid = JointPIDs(control.gains, h, (r[TAU_HOLD], r[TAU_HOLD + 1], r[TAU_HOLD + 2]), lo, hi)
    P = tuple(control.P)
    data = np.empty((n, len(COLUMNS)))
    segments: list[PrimitiveRun] = []
    bar = Progress(n, progress)
    wall0 = time.perf_counter()
    t0 = plant.time
    mode = -1
    gen = prim = None
    for k in range(n):
        if modes[k] != mode:
            mode = int(modes[k])
            if segments:
                segments[-1].stop = k
            name = MODES[mode]
            prim = make_primitive(name, geom, (r[POSE], r[POSE + 1], r[POSE + 2]))
            gen = PathGenerator(control.rule, prim, control.s_bar[name], h, control.path_range(len(segments)))
            segments.append(PrimitiveRun(name, k, n, prim))
        q = (r[0], r[1], r[2])
        qd = (r[QD], r[QD + 1], r[QD + 2])
        pose = (r[POSE], r[POSE + 1], r[POSE + 2])
        a = float(alpha[k])
        s, sd, i_star = gen.step(a, q, qd, (flags[0], flags[1], flags[2]))
        x_ref = prim.beta(s)
        db = prim.dbeta_ds(s)
        qd_ref = operational_space(geom, q, pose, x_ref, (db[0] * sd, db[1] * sd, db[2] * sd), P)
        u = pid.update(qd_ref[0] - qd[0], qd_ref[1] - qd[1], qd_ref[2] - qd[2], -qd[0], -qd[1], -qd[2])
        plant.set_tau_cmd(u[0], u[1], u[2])
        plant.step(h)
        data[k] = (
            t0 + k * h, mode, a, s, sd, i_star, *x_ref, *pose, *q, *qd, *qd_ref, *u,
            r[TAU], r[TAU + 1], r[TAU + 2], flags[0], flags[1], flags[2],
        )  # fmt: skip
        if progress and k % bar.every == 0:
            bar.update(k)
        if realtime and k % 64 == 0:
            ahead = (k + 1) * h - (time.perf_counter() - wall0)
            if ahead > 0.0:
                time.sleep(ahead)
        if on_step is not None:
            on_step(k)
    bar.update(n)
    return Recording(data, segments)


def run_scenario(
    scenario: Scenario, rule: str | None = None, progress: bool = False, realtime: bool = False
) -> Recording:
    """Co-simulate a scenario from rest (``rule`` overrides its generator)."""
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
    with Plant(parameters=parameters) as plant:
        return simulate(plant, control, modes, alpha, scenario.step, progress=progress, realtime=realtime)
