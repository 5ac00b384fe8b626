"""The master loop as a specification: the control chain of :func:`harness.master.simulate` written to be read, not
to be fast.  tests/test_master.py holds the fast loop to it bit for bit on every shipped scenario.

One communication step k, each stage a short function named after what it computes (the arithmetic in the order
the fast code does it, so that the floats agree exactly):

1. :func:`measure`: the FMU's outputs at t_k, through fmpy's own list-taking methods (Plant.outputs);
2. the path generator (Section 5.2, eqs. 6-10): s, sd, i* from alpha, q, qd, the saturation flags of the last
   command and the efforts applied over the last step.  The default rule runs as its plain version,
   :class:`harness.generators.reference.PlainAdaptive`; the other rules have no plain version yet and run as
   their classes in harness.generators;
3. :func:`path_reference`: x_ref = beta(s) and xd_ref = dbeta/ds sd (Section 4 and 5.1; :func:`beta`,
   :func:`dbeta_ds`);
4. :func:`operational_space`: qd_ref = J(q)^-1 (xd_ref + P (x_ref - x)) (Fig. 7; :func:`solve_jacobian`);
5. :class:`PlainPIDs`: tau_cmd from e = qd_ref - qd (Table 5; the derivative through its filter, the
   anti-windup), their gains looked up at q first for a gain schedule (:func:`scheduled_constants`, bumpless),
   in the payload class the integrators' held efforts give (:class:`PayloadClass`);
6. :func:`actuate`: tau_cmd set, doStep from t_k over h (the FMU holds tau_cmd over the step).

At a mode switch a new primitive starts from the tool pose the arm has then (:func:`harness.primitives`'s
gamma_i is the generator's, so the generator gets its primitive).  What is shared with the fast loop: the FMU
(read by name, its parameters from the instance, not the model description's starts), the generator rules other
than the default, and the primitives' gamma_i inside the generator.  The result is a table of plain floats by
column name, one row per step, and the end row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .controllers import PIDGains
from .generators import DEFAULT_GENERATOR, make_generator
from .generators.reference import PlainAdaptive
from .joystick import MODES
from .kinematics import Geometry
from .plant import Plant
from .primitives import make_primitive
from .schedule import REST_SPEED, GainSchedule

__all__ = [
    "PayloadClass",
    "PlainPIDs",
    "SpecRun",
    "actuate",
    "actuator_bound",
    "beta",
    "dbeta_ds",
    "measure",
    "operational_space",
    "path_reference",
    "scheduled_constants",
    "simulate",
    "solve_jacobian",
]

Triple = tuple[float, float, float]
JOINTS = (1, 2, 3)


def measure(plant: Plant) -> dict[str, float]:
    """The FMU's outputs by name (q[i], qd[i], tau[i], tau_hold[i], x, y, theta, saturated[i], at_limit[i])."""
    return plant.outputs()


def joints(out: dict[str, float], name: str) -> Triple:
    """The three values of output ``name`` (q, qd, tau, saturated, ...)."""
    return (out[f"{name}[1]"], out[f"{name}[2]"], out[f"{name}[3]"])


def beta(primitive: str, xe0: Triple, panel_height: float, s: float) -> Triple:
    """beta(s, x_e0) of Section 4: Move (x0 + s, y0, theta0), Lift (x0, y0 + s, theta0), Slide (x0,
    y0 + h (cos(theta0 + s) - cos theta0), theta0 + s) with h the panel height."""
    x0, y0, th0 = xe0
    if primitive == "move":
        return (x0 + s, y0, th0)
    if primitive == "lift":
        return (x0, y0 + s, th0)
    th = th0 + s
    return (x0, y0 + panel_height * (math.cos(th) - math.cos(th0)), th)


def dbeta_ds(primitive: str, xe0: Triple, panel_height: float, s: float) -> Triple:
    """d beta / ds: Move (1, 0, 0), Lift (0, 1, 0), Slide (0, -h sin(theta0 + s), 1)."""
    if primitive == "move":
        return (1.0, 0.0, 0.0)
    if primitive == "lift":
        return (0.0, 1.0, 0.0)
    return (0.0, -panel_height * math.sin(xe0[2] + s), 1.0)


def path_reference(primitive: str, xe0: Triple, panel_height: float, s: float, sd: float) -> tuple[Triple, Triple]:
    """x_ref = beta(s) and xd_ref = dbeta/ds sd (Section 5.1)."""
    d = dbeta_ds(primitive, xe0, panel_height, s)
    return beta(primitive, xe0, panel_height, s), (d[0] * sd, d[1] * sd, d[2] * sd)


@dataclass(frozen=True)
class Dimensions:
    """Table 2's a2, delta_x, delta_y as the FMU instance has them."""

    a2: float
    delta_x: float
    delta_y: float


def solve_jacobian(dims: Dimensions, q: Triple, v: Triple) -> Triple:
    """qd with J(q) qd = v (eq. 4 differentiated): the third row gives qd3 = v3 - qd1; the first two, with the
    wrist point (x~, y~) = (a2 s1 + q2 c1, q2 s1 - a2 c1) and det = -q2, give qd1 = (c1 r2 - s1 r1) / q2 and
    qd2 = (x~ r1 + y~ r2) / q2, where r = v_12 - (d/dtheta of the tool offset) v3."""
    q1, q2, q3 = q
    s1, c1 = math.sin(q1), math.cos(q1)
    s13, c13 = math.sin(q1 + q3), math.cos(q1 + q3)
    r1 = v[0] - (dims.delta_x * c13 - dims.delta_y * s13) * v[2]
    r2 = v[1] - (dims.delta_x * s13 + dims.delta_y * c13) * v[2]
    x_wrist = dims.a2 * s1 + q2 * c1
    y_wrist = q2 * s1 - dims.a2 * c1
    qd1 = (c1 * r2 - s1 * r1) / q2
    return (qd1, (x_wrist * r1 + y_wrist * r2) / q2, v[2] - qd1)


def operational_space(dims: Dimensions, q: Triple, pose: Triple, x_ref: Triple, xd_ref: Triple,
                      P: Sequence[float]) -> Triple:  # fmt: skip
    """qd_ref = J(q)^-1 (xd_ref + P (x_ref - x)), Fig. 7."""
    v = tuple(xd_ref[i] + P[i] * (x_ref[i] - pose[i]) for i in range(3))
    return solve_jacobian(dims, q, v)  # type: ignore[arg-type]


@dataclass
class PlainPIDs:
    """The three velocity PIDs of Table 5, one loop over the joints: D = a D + b (d - d_last) (d = -qd or e),
    u = kp e + I + D, I += ki h e unless the anti-windup holds it (u at a bound and the step pushing further)."""

    gains: PIDGains
    h: float
    integral: list[float]
    tau_min: Triple
    tau_max: Triple
    a: float = field(init=False)
    b: list[float] = field(init=False)
    kp: list[float] = field(init=False)
    ki_h: list[float] = field(init=False)
    derivative: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    last: list[float] | None = None

    def __post_init__(self) -> None:
        n = self.gains.derivative_filter
        self.a = 0.0 if math.isinf(n) else 1.0 / (1.0 + n * self.h)
        self.b = [d / self.h * (1.0 - self.a) for d in self.gains.kd]
        self.kp = list(self.gains.kp)
        self.ki_h = [k * self.h for k in self.gains.ki]

    def update(self, e: Triple, qd: Triple) -> Triple:
        """tau_cmd for the velocity errors e at the measured joint rates qd."""
        d = tuple(-v for v in qd) if self.gains.derivative_on_measurement else e
        last = self.last if self.last is not None else d
        u = []
        for i in range(3):
            self.derivative[i] = self.a * self.derivative[i] + self.b[i] * (d[i] - last[i])
            u.append(self.kp[i] * e[i] + self.integral[i] + self.derivative[i])
            step = self.ki_h[i] * e[i]
            held = (u[i] >= self.tau_max[i] and step > 0.0) or (u[i] <= self.tau_min[i] and step < 0.0)
            if not (self.gains.anti_windup and held):
                self.integral[i] += step
        self.last = list(d)
        return (u[0], u[1], u[2])


def scheduled_constants(schedule: GainSchedule, h: float, a: float, q: Triple,
                        payload_class: int = 0) -> tuple[list[float], ...]:  # fmt: skip
    """(b, kp, ki h) of a gain schedule at q in a payload class: each node's constants (b = kd (1 - a) / h)
    weighted by the multilinear interpolation at q (q clamped to the grid), summed over the nodes in the schedule's
    order."""
    b, kp, ki_h = [0.0] * 3, [0.0] * 3, [0.0] * 3
    off = payload_class * schedule.n_nodes
    for k, w in schedule.weights(q):
        for i in range(3):
            b[i] += w * (schedule.kd[off + k][i] / h * (1.0 - a))
            kp[i] += w * schedule.kp[off + k][i]
            ki_h[i] += w * (schedule.ki[off + k][i] * h)
    return b, kp, ki_h


@dataclass
class PayloadClass:
    """The payload class a schedule's controller runs in: taken from the efforts its integrators hold at the
    start, and again after ``schedule.settle`` s at rest (every joint slower than REST_SPEED at each lookup)."""

    schedule: GainSchedule
    h: float
    current: int
    at_rest: int = 0

    def update(self, q: Triple, qd: Triple, integral: Sequence[float]) -> None:
        """At a lookup: count it if the arm is at rest, and after settle s of rest take the class again."""
        settle = math.ceil(self.schedule.settle / (self.h * self.schedule.every))
        self.at_rest = self.at_rest + 1 if all(abs(v) < REST_SPEED for v in qd) else 0
        if self.at_rest >= max(1, settle):
            self.at_rest = 0
            self.current = self.schedule.payload_class(q, (integral[0], integral[1]))


def retune(pids: PlainPIDs, schedule: GainSchedule, q: Triple, e: Triple, payload_class: int = 0) -> None:
    """A schedule's gains at q, bumpless: I += (kp_old - kp_new) e, so the command is the same with either."""
    b, kp, ki_h = scheduled_constants(schedule, pids.h, pids.a, q, payload_class)
    for i in range(3):
        pids.integral[i] += (pids.kp[i] - kp[i]) * e[i]
    pids.b, pids.kp, pids.ki_h = b, kp, ki_h


def actuate(plant: Plant, t: float, h: float, tau_cmd: Triple) -> None:
    """Set tau_cmd and step the FMU from t over h."""
    plant.set_inputs({f"tau_cmd[{i}]": tau_cmd[i - 1] for i in JOINTS})
    plant.do_step(t, h)


@dataclass
class SpecRun:
    """What the specification loop recorded: one dict of columns per step (``rows``), the end row (the state at
    t_n, the controller's columns held from the last step) and the (mode, start, stop) of each primitive."""

    rows: list[dict[str, float]]
    end: dict[str, float] | None
    segments: list[tuple[str, int, int]]

    def column(self, name: str) -> np.ndarray:
        """One column over the steps."""
        return np.array([row[name] for row in self.rows], dtype=float)


def _measured_columns(out: dict[str, float]) -> dict[str, float]:
    """The columns of a row that are the FMU's outputs at t_k."""
    cols = {"x": out["x"], "y": out["y"], "theta": out["theta"]}
    for i in JOINTS:
        cols[f"q{i}"] = out[f"q[{i}]"]
        cols[f"qd{i}"] = out[f"qd[{i}]"]
    return cols


def simulate(plant: Plant, rule: str, s_bar: dict[str, float], path_ranges: Sequence[tuple[float, float]],
             P: Sequence[float], gains: PIDGains | GainSchedule, modes: Sequence[int], alpha: Sequence[float],
             h: float) -> SpecRun:  # fmt: skip
    """Co-simulate ``len(alpha)`` steps of size h from the plant's state at rest: the chain of the module
    docstring, one stage after the other, every step."""
    dims = Dimensions(*plant.get(["a2", "delta_x", "delta_y"]))
    geom = plant.geometry()  # what the primitives' gamma_i take
    bounds = (actuator_bound(plant, "tau_min"), actuator_bound(plant, "tau_max"))
    out = measure(plant)
    schedule = gains if isinstance(gains, GainSchedule) else None
    held = joints(out, "tau_hold")
    payload = PayloadClass(schedule, h, schedule.payload_class(joints(out, "q"), held)) if schedule else None
    pids = PlainPIDs(schedule.gains_at(joints(out, "q"), payload.current) if schedule and payload else gains, h,
                     list(held), *bounds)  # fmt: skip
    rows: list[dict[str, float]] = []
    segments: list[tuple[str, int, int]] = []
    t = t0 = plant.time
    mode, gen, xe0 = -1, None, (0.0, 0.0, 0.0)
    for k in range(len(alpha)):
        q, qd, pose = joints(out, "q"), joints(out, "qd"), (out["x"], out["y"], out["theta"])
        if modes[k] != mode:  # a new primitive from the pose the arm has now
            mode, xe0 = int(modes[k]), pose
            segments.append((MODES[mode], k, len(alpha)))
            gen = _generator(rule, MODES[mode], geom, xe0, s_bar, h, path_ranges, len(segments) - 1, bounds)
            if len(segments) > 1:
                segments[-2] = (*segments[-2][:2], k)
        s, sd, i_star = gen.step(alpha[k], q, qd, joints(out, "saturated"), joints(out, "tau"))
        x_ref, xd_ref = path_reference(MODES[mode], xe0, dims.delta_y, s, sd)
        qd_ref = operational_space(dims, q, pose, x_ref, xd_ref, P)
        e = (qd_ref[0] - qd[0], qd_ref[1] - qd[1], qd_ref[2] - qd[2])
        if schedule is not None and payload is not None and k % schedule.every == 0:
            if schedule.payload:
                payload.update(q, qd, pids.integral)
            retune(pids, schedule, q, e, payload.current)
        u = pids.update(e, qd)
        actuate(plant, t, h, u)
        t += h
        after = measure(plant)
        rows.append({
            "t": t0 + k * h, "mode": mode, "alpha": float(alpha[k]), "s": s, "sd": sd, "i_star": i_star,
            "x_ref": x_ref[0], "y_ref": x_ref[1], "theta_ref": x_ref[2], **_measured_columns(out),
            **{f"qd_ref{i}": qd_ref[i - 1] for i in JOINTS}, **{f"tau_cmd{i}": u[i - 1] for i in JOINTS},
            **{f"tau{i}": after[f"tau[{i}]"] for i in JOINTS}, **{f"sat{i}": after[f"saturated[{i}]"] for i in JOINTS},
        })  # fmt: skip
        out = after
    plant.time = t
    end = {**rows[-1], "t": t0 + len(alpha) * h, **_measured_columns(out)} if rows else None
    return SpecRun(rows, end, segments)


def actuator_bound(plant: Plant, name: str) -> Triple:
    """Table 3's actuator bound ``name`` (tau_min or tau_max) of the three joints, as the FMU instance has it."""
    a, b, c = plant.get([f"{name}[{i}]" for i in JOINTS])
    return (a, b, c)


def _generator(rule: str, mode: str, geom: Geometry, xe0: Triple, s_bar: dict[str, float], h: float,
               path_ranges: Sequence[tuple[float, float]], segment: int,
               bounds: tuple[Triple, Triple]) -> PlainAdaptive | object:  # fmt: skip
    """The path generator of one primitive: the default rule's plain version, another rule's class."""
    primitive = make_primitive(mode, geom, xe0)
    s_range = path_ranges[segment] if segment < len(path_ranges) else (-math.inf, math.inf)
    if rule == DEFAULT_GENERATOR:
        return PlainAdaptive(primitive, s_bar[mode], h, s_range, tau_min=bounds[0], tau_max=bounds[1])
    return make_generator(rule, primitive, s_bar[mode], h, s_range, bounds)
