"""One verdict for a run: the metrics a control engineer judges a co-simulation by, and whether it passed.

Every command that runs the closed loop judges it here (``wallmo run``, ``wallmo compare``, ``wallmo sweep``), so
"a good run" means one thing everywhere.  The metrics of a :class:`Verdict` (its :data:`METRICS`, in the order of
a sweep's results file):

* ``max_deviation_mm``: the tool's largest distance from the primitive's path (harness.deviation; the accuracy
  WallMo needs is :data:`ACCURACY` = 1.5 mm), and ``max_orientation_error_mrad`` beside it;
* ``max_tracking_error_mm`` / ``end_tracking_error_mm``: the tool position against the reference point x_ref(s)
  (the deviation says where the tool is across the path, the tracking error where it is along it);
* ``end_at_rest``: every |qd_i| below :data:`REST_SPEED` (0.01 rad/s or m/s) at the end of the run;
* ``target_reached``: for each joystick segment with a target, the tool within ACCURACY of the target pose
  beta(s_target) (pose space, the orientation weighted by the panel length as in harness.deviation) and at
  rest at the segment's end: judged on the tool, not on s.  ``time_to_target``: for the last such segment, the
  time from its first stick deflection until the tool is there and stays there to the segment's end;
* ``target_asked``: the operator's stick carries the nominal path (alpha s_bar integrated, stopped at the target)
  to the target by the segment's end; a stick that reverses or oscillates asks for somewhere else;
* ``target_reachable``: the primitive's path from the start to the target stays inside Table 3's joint ranges
  and the arm can hold every point of it at rest within the torque limits (:func:`reachable`);
* ``stopped_at_edge``: the generator stopped the path at an edge of the workspace short of the target and is
  there at the end (``edge_s``: where, in s; the verdict's ``edge`` says why, in words);
* ``follow_rms``: how closely the path speed followed the stick, the RMS of sd - alpha s_bar over the run
  (units of s per s; braking at targets and edges counts too); ``stop_distance``: how far the path went after the
  stick's last release (|s| travelled from the release to the end, m or rad; NaN if the stick is never released);
* ``peak_effort1..3``: the largest applied effort of each joint as a fraction of its bound in that direction
  (1.0: at tau_max or tau_min), ``saturated_time1..3``: how long each actuator was clamped (s);
* ``end_stop``: a joint left its Table 3 range (the arm is in an end stop); ``runaway``: the deviation exceeded
  :data:`RUNAWAY` (100 mm).

A run passes when its deviation is within ACCURACY, its final tracking error too, no end stop was touched, it
did not run away, it ends at rest, every target that the operator asked for and the arm can reach was reached,
and every such target it cannot reach or hold was stopped short of at an edge the generator reports (a safe
stop: on the path, at rest, out of the end stops, and said so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np
from fmpy.model_description import ModelDescription

from .kinematics import Geometry, KinematicsError, check_limits, forward
from .master import Recording
from .plant import start_values
from .primitives import Primitive, make_primitive
from .scenario import Scenario

if TYPE_CHECKING:  # the linearisation loads python-control: imported where a verdict needs it
    from .tuning.linearise import Linearizer

__all__ = [
    "ACCURACY",
    "METRICS",
    "REST_SPEED",
    "RUNAWAY",
    "Verdict",
    "judge",
    "reachable",
]

ACCURACY = 1.5e-3
"""The accuracy WallMo must keep (m): the rails take the panel with 1.5 mm to spare."""
REST_SPEED = 0.01
"""At rest: every joint slower than this (rad/s for joints 1 and 3, m/s for joint 2)."""
RUNAWAY = 0.1
"""A deviation beyond this (m) is a runaway, not an inaccuracy."""
_REACH_STEP = 2e-3
"""Spacing (m or rad of s) of the points at which :func:`reachable` checks a path."""


@dataclass
class Verdict:
    """The metrics of one run and whether it passed (module docstring).  ``failures`` names each check that
    failed, in words; ``passed`` is True when there are none.  ``wall_time`` is filled in by whoever timed the
    run (s; NaN if nobody did)."""

    max_deviation_mm: float
    max_orientation_error_mrad: float
    max_tracking_error_mm: float
    end_tracking_error_mm: float
    end_at_rest: bool
    target_reached: bool | None
    target_asked: bool | None
    target_reachable: bool | None
    stopped_at_edge: bool | None
    edge_s: float
    time_to_target: float
    follow_rms: float
    stop_distance: float
    peak_effort1: float
    peak_effort2: float
    peak_effort3: float
    saturated_time1: float
    saturated_time2: float
    saturated_time3: float
    end_stop: bool
    runaway: bool
    wall_time: float = math.nan
    failures: list[str] = field(default_factory=list)
    edge: str = ""
    """Where and why the generator stopped the path short of its target ("" if it did not)."""

    @property
    def passed(self) -> bool:
        return not self.failures

    def metrics(self) -> dict[str, float | bool | None]:
        """The metrics by name, in the order of :data:`METRICS`."""
        return {name: getattr(self, name) for name in METRICS}

    def summary(self) -> str:
        """One line: the verdict and the figures behind it."""
        reach = ""
        if self.target_reached is not None:
            if self.target_reached:
                reach = f", target reached after {self.time_to_target:.3f} s"
            elif self.stopped_at_edge:
                reach = f", target beyond the edge: stopped at {self.edge}"
            elif self.target_reachable is False:
                reach = ", target beyond what the arm can reach or hold: stopped short"
            else:
                reach = ", target not reached"
        peaks = " / ".join(f"{100 * p:.0f}" for p in (self.peak_effort1, self.peak_effort2, self.peak_effort3))
        head = "PASS" if self.passed else f"FAIL ({'; '.join(self.failures)})"
        return (
            f"{head}: max path deviation {self.max_deviation_mm:.3f} mm, orientation error "
            f"{self.max_orientation_error_mrad:.3f} mrad, tracking error {self.max_tracking_error_mm:.3f} mm at most "
            f"and {self.end_tracking_error_mm:.3f} mm at the end"
            f"{reach}, {'at rest' if self.end_at_rest else 'still moving'} at the end, peak efforts {peaks} % of "
            f"the bounds"
        )


METRICS: tuple[str, ...] = tuple(f.name for f in fields(Verdict) if f.name not in ("failures", "edge"))
"""The metrics of a Verdict in their order (a sweep's results columns)."""


def _bounds(md: ModelDescription) -> tuple[np.ndarray, np.ndarray]:
    start = start_values(md)
    lo = np.array([start[f"tau_min[{i}]"] for i in (1, 2, 3)])
    hi = np.array([start[f"tau_max[{i}]"] for i in (1, 2, 3)])
    return lo, hi


def _target_error(rec: Recording, prim: Primitive, rows: np.ndarray, s_target: float, weight: float) -> np.ndarray:
    """Pose-space distance (m) of the tool in ``rows`` from the target pose beta(s_target)."""
    xt, yt, tht = prim.beta(s_target)
    dth = np.arctan2(np.sin(rec["theta"][rows] - tht), np.cos(rec["theta"][rows] - tht))
    return np.sqrt((rec["x"][rows] - xt) ** 2 + (rec["y"][rows] - yt) ** 2 + (weight * dth) ** 2)


def judge(
    rec: Recording,
    scenario: Scenario,
    *,
    reachable_target: bool | None = None,
    holding: Linearizer | None = None,
    wall_time: float = math.nan,
) -> Verdict:
    """The verdict on a recording of ``scenario``.  ``reachable_target``: whether the targets can be reached;
    None computes it when the scenario has a target (:func:`reachable`, with ``holding``)."""
    md = scenario.resolved_model_description()
    geom = Geometry.from_model_description(md)
    lo, hi = _bounds(md)
    h = scenario.step
    n = len(rec)
    qd = np.column_stack([rec[f"qd{i}"] for i in (1, 2, 3)])
    q = np.column_stack([rec[f"q{i}"] for i in (1, 2, 3)])
    tau = np.column_stack([rec[f"tau{i}"] for i in (1, 2, 3)])
    sat = np.column_stack([rec[f"sat{i}"] for i in (1, 2, 3)]) != 0
    resting = np.all(np.abs(qd) < REST_SPEED, axis=1)
    track = rec.tracking_error
    peak = np.max(np.maximum(tau / hi, tau / lo), axis=0) if n else np.zeros(3)
    end_stop = bool(np.any(q < np.array(geom.q_min)) or np.any(q > np.array(geom.q_max)))
    max_dev = float(rec.deviation.max()) if n else 0.0

    if any(scenario.target(k) is not None for k in range(len(rec.segments))):
        if reachable_target is None:
            reachable_target = reachable(scenario, holding)
        target = _target_outcome(rec, scenario, geom, resting)
    else:
        reachable_target, target = None, _TargetOutcome()
    reached, asked, at_edge = target.reached, target.asked, target.at_edge

    follow, stop = _following(rec, scenario)
    v = Verdict(
        max_deviation_mm=1e3 * max_dev,
        max_orientation_error_mrad=1e3 * float(np.abs(rec.orientation_error).max()) if n else 0.0,
        max_tracking_error_mm=1e3 * float(track.max()) if n else 0.0,
        end_tracking_error_mm=1e3 * float(track[-1]) if n else 0.0,
        end_at_rest=bool(resting[-1]) if n else True,
        target_reached=reached,
        target_asked=asked,
        target_reachable=reachable_target,
        stopped_at_edge=at_edge,
        edge_s=target.edge_s,
        time_to_target=target.time_to_target,
        follow_rms=follow,
        stop_distance=stop,
        peak_effort1=float(peak[0]),
        peak_effort2=float(peak[1]),
        peak_effort3=float(peak[2]),
        saturated_time1=float(sat[:, 0].sum() * h),
        saturated_time2=float(sat[:, 1].sum() * h),
        saturated_time3=float(sat[:, 2].sum() * h),
        end_stop=end_stop,
        runaway=max_dev > RUNAWAY,
        wall_time=wall_time,
        edge=target.edge_text,
    )
    _add_failures(v, max_dev, finite=math.isfinite(max_dev) and bool(np.all(np.isfinite(rec.data))))
    return v


def _add_failures(v: Verdict, max_dev: float, finite: bool) -> None:
    """The verdict's failures, each "kind: detail" (summaries count the kinds); ``max_dev`` the largest deviation
    (m)."""
    reached, reachable_target, asked = v.target_reached, v.target_reachable, v.target_asked
    if not finite:
        v.failures.append("non-finite: signals that are NaN or infinite")
    if v.runaway:
        v.failures.append(f"runaway: {v.max_deviation_mm:.1f} mm off the path")
    elif max_dev > ACCURACY:
        v.failures.append(f"off the path: {v.max_deviation_mm:.3f} mm (more than {1e3 * ACCURACY:g} mm)")
    if v.end_tracking_error_mm > 1e3 * ACCURACY:
        v.failures.append(f"tracking: ends {v.end_tracking_error_mm:.3f} mm from its reference point")
    if v.end_stop:
        v.failures.append("end stop: a joint left its Table 3 range")
    if not v.end_at_rest:
        v.failures.append("moving: not at rest at the end")
    if reached is False and reachable_target and asked:
        v.failures.append("target: the operator asked for a reachable target and the tool did not get there")
    if reached is False and reachable_target is False and asked and not v.stopped_at_edge:
        v.failures.append("edge: the target is beyond what the arm can reach or hold and no edge was reported")


@dataclass(frozen=True)
class _TargetOutcome:
    """How a run did against its targets (None / nan / "": no target)."""

    reached: bool | None = None
    asked: bool | None = None
    at_edge: bool | None = None
    edge_s: float = math.nan
    edge_text: str = ""
    time_to_target: float = math.nan


def _target_outcome(rec: Recording, scenario: Scenario, geom: Geometry, resting: np.ndarray) -> _TargetOutcome:
    """Whether every targeted segment ended at rest at its target, whether the operator asked for it, where a
    generator stopped at an edge, and the time from the last targeted segment's first push to its staying at the
    target."""
    reached, asked, at_edge = True, True, False
    edge_s, edge_text, t_target = math.nan, "", math.nan
    for k, seg in enumerate(rec.segments):
        s_target = scenario.target(k)
        if s_target is None:
            continue
        rows = np.arange(seg.start, seg.stop)
        asked = asked and _asked(rec["alpha"][rows], scenario.joystick.s_bar[seg.mode] * scenario.step,
                                 scenario.path_range(k), float(s_target))  # fmt: skip
        there = (_target_error(rec, seg.primitive, rows, float(s_target), geom.delta_y) <= ACCURACY) & resting[rows]
        if not there[-1]:
            # an edge counts only short of the target: at its target a path can stand at an end the generator
            # reports (a joint saturated as the path came to rest there: acceptance case 200)
            if seg.edge is not None:
                at_edge, edge_s, edge_text = True, seg.edge.s, f"s = {seg.edge.s:.4f}: {seg.edge.reason}"
            reached, t_target = False, math.nan
            continue
        t_target = _time_to_target(rec, rows, there)
    return _TargetOutcome(reached, asked, at_edge, edge_s, edge_text, t_target)


def _time_to_target(rec: Recording, rows: np.ndarray, there: np.ndarray) -> float:
    """From the segment's first push of the stick (or its start) to the first row from which the tool stays at
    the target to the segment's end."""
    away = np.flatnonzero(~there)
    first = int(away[-1]) + 1 if len(away) else 0
    pushed = np.flatnonzero(rec["alpha"][rows] != 0.0)
    t0 = rec["t"][rows[pushed[0]]] if len(pushed) else rec["t"][rows[0]]
    return float(rec["t"][rows[first]] - t0)


def _following(rec: Recording, scenario: Scenario) -> tuple[float, float]:
    """(RMS of sd - alpha s_bar, path distance after the last release) of a recording (module docstring)."""
    if not len(rec):
        return math.nan, math.nan
    s_bar = np.zeros(len(rec))
    for seg in rec.segments:
        s_bar[seg.start : seg.stop] = scenario.joystick.s_bar[seg.mode]
    alpha = rec["alpha"]
    follow = float(np.sqrt(np.mean((rec["sd"] - alpha * s_bar) ** 2)))
    pushed = np.flatnonzero(alpha != 0.0)
    if not len(pushed) or pushed[-1] + 1 >= len(rec):
        return follow, math.nan
    release = int(pushed[-1]) + 1
    return follow, float(abs(rec["s"][-1] - rec["s"][release]))


def _asked(alpha: np.ndarray, ds: float, s_range: tuple[float, float], s_target: float) -> bool:
    """Whether the operator's stick carries the nominal path, sd = alpha s_bar integrated and stopped at the
    segment's range (Fig. 6), to the target by the segment's end: only then is reaching it the controller's job
    (a stick reversed or oscillating asks for somewhere else).  ``ds`` = s_bar h."""
    lo, hi = s_range
    s = 0.0
    for a in (alpha * ds).tolist():
        s += a
        if s > hi:
            s = hi
        elif s < lo:
            s = lo
    return abs(s - s_target) <= 1e-9 * max(1.0, abs(s_target))


def reachable(scenario: Scenario, holding: Linearizer | None = None) -> bool | None:
    """Whether every target of ``scenario`` can be reached: along each targeted segment's path, from where the
    segment starts (the run's start for the first; for later ones the previous target) to the target, every
    point lies inside Table 3's joint ranges and can be held at rest within the torque limits at the scenario's
    parameters (payload included).  None when the scenario has no target.

    ``holding`` is a :class:`harness.tuning.linearise.Linearizer` to reuse (its Model Exchange instance gives the
    holding torque exactly); by default one is made and closed here."""
    from .tuning.linearise import Linearizer

    segments = scenario.segments()
    if all(scenario.target(k) is None for k in range(len(segments))):
        return None
    md = scenario.resolved_model_description()
    geom = Geometry.from_model_description(md)
    lo, hi = _bounds(md)
    own = holding is None
    lin = Linearizer() if holding is None else holding
    params = dict(scenario.fmu_parameters())
    try:
        q = scenario.start_joints()
        for k, seg in enumerate(segments):
            prim = make_primitive(seg.mode, geom, forward(geom, q))
            s_t = scenario.target(k)
            if s_t is None:
                return True  # the path after an unlimited segment depends on the operator: judge what came before
            n = max(2, math.ceil(abs(s_t) / _REACH_STEP) + 1)
            for s in np.linspace(0.0, s_t, n):
                try:
                    qs = prim.q_of_s(float(s))
                    check_limits(geom, qs, tol=0.0)
                except KinematicsError:
                    return False
                tau = lin.holding_torque(qs, params)
                if not np.all((lo < tau) & (tau < hi)):
                    return False
            q = prim.q_of_s(float(s_t))
        return True
    finally:
        if own:
            lin.close()

