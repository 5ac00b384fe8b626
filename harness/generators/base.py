"""What every path-parameter rule shares: the state it hands on, eq. (7) for the saturated joints, and the
direction-aware choice between lagging and overrunning joints that the repaired and adaptive rules make.

A rule turns the joystick alpha and the measured joints into the path parameter s and its rate sd once per
communication step h; the primitive then gives x_ref = beta(s) and xd_ref = dbeta/ds sd (Section 5.1).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

from ..primitives import NotParameterizableError, OffPathError, Primitive

__all__ = [
    "Candidate",
    "Edge",
    "PathState",
    "Rule",
    "Triple",
    "envelope",
    "rate_limited",
    "select",
]

Triple = tuple[float, float, float]
Candidate = tuple[float, float, int, float]
"""A saturated joint's bid for the path: (sd_i, sdd_i, i, s_i): its path speed (eq. 7), its acceleration in path
units (only the sign is used), its index and where on the path it is, s_i = gamma_i(q_i)."""


@dataclass
class PathState:
    """What a generator hands on each step: s, sd and i* (0: the joystick sets the speed, 1-3: that joint)."""

    s: float = 0.0
    sd: float = 0.0
    i_star: int = 0


@dataclass(frozen=True)
class Edge:
    """Where a path ends short of its target, and why: the end the generator brakes to instead of the target."""

    s: float
    """The path parameter of the stop (m or rad)."""
    reason: str
    """In words, e.g. "joint 2 would leave its range (q2 = 0.702 m)"."""


class Rule(ABC):
    """One primitive's path parameter over a run, stepped once per communication step h.

    ``s_range`` = (s_min, s_max) is the primitive's target range (a target the path stops at); subclasses say
    how they treat it.  ``options`` are the rule's own settings (each subclass names its keywords).
    """

    name: ClassVar[str]
    """The rule's name in scenarios and on the command line."""
    summary: ClassVar[str]
    """One line for help texts."""
    reads_bounds: ClassVar[bool] = False
    """Whether the rule takes the actuator bounds (keywords ``tau_min``, ``tau_max``)."""

    def __init__(
        self,
        primitive: Primitive,
        s_bar: float,
        h: float,
        s_range: tuple[float, float] = (-math.inf, math.inf),
    ) -> None:
        if not (s_bar > 0.0 and math.isfinite(s_bar)):
            raise ValueError(f"s_bar = {s_bar!r} must be a positive number")
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"communication step h = {h!r} must be a positive number")
        if not (s_range[0] <= 0.0 <= s_range[1]):
            raise ValueError(f"the path range {s_range!r} must contain the start s = 0")
        self.primitive = primitive
        self.s_bar = s_bar
        self.h = h
        self.s_min, self.s_max = s_range
        self.state = PathState()
        # Joints that cannot parameterize this primitive (dq_i/ds = 0) never set its speed.
        self._joints = primitive.parameterizing_joints

    @property
    def edge(self) -> Edge | None:
        """The edge the path was stopped at, short of its target (None: it was not; rules that do not look for
        edges never report one)."""
        return None

    @abstractmethod
    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        """(s, sd, i*) for this step's reference from the stick alpha, the measured joints q, qd, the FMU's
        saturation flags and the applied efforts tau of the last step; advances s by one step h (eq. 8)."""

    def joint_speeds(self, q: Sequence[float], qd: Sequence[float], saturated: Sequence[bool]) -> list:
        """(sd_i, i, s_i, dgamma_i/dq_i) for every saturated joint that parameterizes the path: its path speed
        (eq. 7), where on the path it is, s_i = gamma_i(q_i) (what eq. 8 sets s to if the joint wins), and the
        slope that turns its rates into path units."""
        out = []
        prim = self.primitive
        for i in self._joints:
            if saturated[i - 1]:
                try:
                    s_i, slope = prim.gamma_slope(i, q[i - 1])
                    out.append((slope * qd[i - 1], i, s_i, slope))
                except (NotParameterizableError, OffPathError):
                    # Joint i has left the branch of gamma_i through the start (or stands at its turning
                    # point): it cannot tell where on the path the tool is, so it cannot set the speed.
                    continue
        return out

    def clip(self, s: float, sd: float) -> tuple[float, float]:
        """s held inside [s_min, s_max], sd zeroed where it would leave (the hard clip of nominal and paper)."""
        if s >= self.s_max:
            return self.s_max, min(sd, 0.0)
        if s <= self.s_min:
            return self.s_min, max(sd, 0.0)
        return s, sd


def select(candidates: Sequence[Candidate], sd_cmd: float, sd_last: float) -> Candidate | None:
    """The saturated joint that sets the path, or None for the joystick (the repaired rule's steps 3-4, shared by
    the adaptive rule), among the candidates (sd_i, sdd_i, i, s_i) of eq. (7).

    With d the direction of motion (the sign of sd_cmd, or of the last sd when nothing is asked), a joint *lags*
    if d sd_i < d sd_cmd (eq. 6 in the direction of motion: the slowest lagging joint wins) and *overruns* if
    d sd_i > d sd_cmd while it decelerates, d sdd_i < 0 (it brakes at its bound and still cannot slow down as
    asked: the fastest overrunning joint wins).  A saturated joint that is faster than asked and still speeding up
    is pushing at its bound in the direction of motion; it gets the joystick's speed, which tells it to slow down
    (as eq. 6 does).
    """
    lead = sd_cmd if sd_cmd != 0.0 else sd_last
    if lead > 0.0:
        d = 1.0
    elif lead < 0.0:
        d = -1.0
    else:
        return None
    # One pass (a step has one or two candidates): the first of the slowest lagging joints, else the first of the
    # fastest overrunning ones, as min and max with key d sd_i would pick them.
    lag = over = None
    lag_v = over_v = 0.0
    v_cmd = d * sd_cmd
    for c in candidates:
        v = d * c[0]
        if v < v_cmd:
            if lag is None or v < lag_v:
                lag, lag_v = c, v
        elif lag is None and v > v_cmd and d * c[1] < 0.0 and (over is None or v > over_v):
            over, over_v = c, v
    return lag if lag is not None else over


def rate_limited(sd_req: float, sd_last: float, dv_down: float, dv_up: float) -> float:
    """sd_req, moved from sd_last by at least -dv_down and at most dv_up (min(max(...)) written out: hot path)."""
    lo = sd_last - dv_down
    if sd_req < lo:
        return lo
    hi = sd_last + dv_up
    return hi if hi < sd_req else sd_req


def envelope(two_a: float, d: float, h: float) -> float:
    """The fastest speed from which the path stops within d at deceleration a, sqrt(2 a d), and at most d / h so
    that the last step lands on the end instead of chattering over it."""
    e = math.sqrt(two_a * d)
    last = d / h
    return last if last < e else e
