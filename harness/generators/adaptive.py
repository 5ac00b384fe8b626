"""The adaptive rule (experimental): the edge-aware rule with the path accelerations learned online from the
effort margins, and the path stopped where the arm could no longer be held.

Model-free at run time: no dynamic model and no payload.  It uses what a real robot measures: the joint positions
and velocities, the applied efforts and the actuator bounds (the same numbers the PIDs' anti-windup uses), and
the kinematics the operational-space control already uses.

Along a path q(s) the effort of joint i is affine in the path acceleration (Section 5.1 with q = q(s)):

    tau_i = m_i(s) sdd + r_i(s, sd),   m_i = (M(q) dq/ds)_i,   r_i = (M q'' sd^2 + C qd + g + kf qd)_i.

The rule does not know m_i or r_i; :class:`Capability` estimates both per joint from the measured path
acceleration and the applied effort (exponentially weighted least squares over the last ~50 ms, updated once per
millisecond), and the actuator bounds then give the path accelerations the joints can follow now:
tau_min_i <= m_i sdd + r_i <= tau_max_i for every joint is an interval [A_lo, A_hi] of sdd.  What each piece
fixes (docs/trajectory_generation.md has the experiments):

1. **Rates learned, not fixed.**  The repaired rule's A_RATE = A_BRAKE = 2 made it 1.5-2.5 times slower than the
   time-optimal traversal.  Here the path speeds up at A_hi (at the bound of the limiting joint: where that is
   optimistic the joint saturates and eq. 6 lets it set the path, as the paper intends), slows down at
   KAPPA_RATE A_lo and brakes toward an end at KAPPA_BRAKE of what the joints give.  Before anything is learned
   (the first milliseconds of a motion) it runs at the repaired rule's 2 m/s^2.
2. **Kinematic edges** (:mod:`harness.generators.edges`): the ends of the range are moved in to where a joint
   would leave its Table 3 range; the envelope then stops the path there as at a target.
3. **Holding edge**: where r_i drifts toward a bound along the path (the holding torque grows as the arm
   reaches out), its slope along s extrapolates where the joint could no longer hold the arm within
   HOLD_MARGIN of its bound, and that point becomes the end.  The margin shrinks before it is gone, so the rule
   knows in time.
4. Everything else is the repaired rule: the saturated joint that lags (or overruns while braking) sets the path
   (eqs. 6-10, :func:`harness.generators.base.select`), sd stays continuous, and nothing runs away at rest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..primitives import Primitive
from .base import Edge, Triple
from .edge_aware import EdgeAware
from .repaired import A_RATE

BLOCK = 1e-3
"""The estimator's sampling period (s): one update per millisecond, a rate a real controller runs at."""
T_LEARN = 0.05
"""Memory of the estimator (s): old samples weigh exp(-age / T_LEARN)."""
VAR_MIN = 0.05
"""Least variance of the path acceleration ((m/s^2)^2 or (rad/s^2)^2) over the memory for the slopes m_i to be
re-estimated; below it they keep their last value and only r_i follows the efforts."""
A_FLOOR = 0.5
"""The least path acceleration the rule allows itself either way (units of s per s^2), so that a pessimistic
estimate cannot freeze the path."""
A_CAP = 40.0
"""The largest path acceleration the rule asks for, whatever the estimate says."""
BRAKE_CAP = 6.0
"""The largest path deceleration the rule plans with (units of s per s^2)."""
RECOVER = 1.05
"""Largest growth of a learned rate per estimator period (a factor)."""
KAPPA_RATE = 0.9
"""Fraction of the learned deceleration used when the stick asks for less speed."""
KAPPA_BRAKE = 0.6
"""Fraction of the learned deceleration the braking envelope toward an end plans with: the capability changes
along the remaining path, and the envelope commits to it in advance."""
HOLD_MARGIN = 0.01
"""How close (fraction of the actuator range) to a bound the holding effort may come where the path stops."""
HOLD_DS = 0.01
"""Path distance (m or rad) over which the drift of r_i along s is measured."""
HOLD_WATCH = 0.12
"""Only a joint whose effort r_i is within this fraction of its actuator range of a bound is watched for the
holding edge: farther out, extrapolating a slope measured over HOLD_DS predicts edges that are not there (a
transient of the estimate read as a drift stopped a Move 4 mm ahead at full speed)."""
SETTLE = 0.05
"""How long (s) the estimator must have run before its r_i is used for the holding edge."""
M_MIN = 1e-3
"""A joint whose effort changes by less than this fraction of its actuator range per unit path acceleration does
not limit it."""


class Capability:
    """Per joint, the affine map tau_i = m_i sdd + r_i along the path, estimated online (module docstring), and
    the interval of path accelerations [a_lo, a_hi] the actuator bounds allow with it."""

    def __init__(self, tau_min: Triple, tau_max: Triple, period: float) -> None:
        self.tau_min, self.tau_max = tau_min, tau_max
        self.forget = math.exp(-period / T_LEARN)
        self.w = self.wx = self.wxx = 0.0
        self.wy = [0.0, 0.0, 0.0]
        self.wxy = [0.0, 0.0, 0.0]
        self.m: list[float] | None = None
        self.r = [0.0, 0.0, 0.0]

    def update(self, x: float, y: Sequence[float]) -> None:
        """One sample: the path acceleration x over the last period and the mean applied efforts y over it."""
        f = self.forget
        self.w = f * self.w + 1.0
        self.wx = f * self.wx + x
        self.wxx = f * self.wxx + x * x
        for i in range(3):
            self.wy[i] = f * self.wy[i] + y[i]
            self.wxy[i] = f * self.wxy[i] + x * y[i]
        mean_x = self.wx / self.w
        var = self.wxx / self.w - mean_x * mean_x
        if var >= VAR_MIN:
            self.m = [(self.wxy[i] / self.w - mean_x * self.wy[i] / self.w) / var for i in range(3)]
        if self.m is not None:
            # The weighted fit's intercept: r over the memory, steadier than one sample's y - m x (the finite
            # difference of the path speed and the mean effort are not quite simultaneous).
            self.r = [(self.wy[i] - self.m[i] * self.wx) / self.w for i in range(3)]

    def interval(self) -> tuple[float, float] | None:
        """[a_lo, a_hi]: the path accelerations every joint can give now (None before the slopes are known)."""
        if self.m is None:
            return None
        a_lo, a_hi = -math.inf, math.inf
        for i in range(3):
            lo, hi, m = self.tau_min[i], self.tau_max[i], self.m[i]
            if abs(m) < M_MIN * (hi - lo):
                continue
            e1 = (lo - self.r[i]) / m
            e2 = (hi - self.r[i]) / m
            if e1 > e2:
                e1, e2 = e2, e1
            a_lo = max(a_lo, e1)
            a_hi = min(a_hi, e2)
        return a_lo, a_hi


class Adaptive(EdgeAware):
    """The adaptive rule (module docstring).  ``tau_min`` / ``tau_max``: the actuator bounds (Table 3)."""

    name = "adaptive"
    reads_bounds = True
    summary = "experimental: the edge-aware rule with path accelerations learned from the effort margins"

    def __init__(
        self,
        primitive: Primitive,
        s_bar: float,
        h: float,
        s_range: tuple[float, float] = (-math.inf, math.inf),
        tau_min: Triple = (-1000.0, -3600.0, -412.0),
        tau_max: Triple = (1000.0, 3600.0, 412.0),
    ) -> None:
        super().__init__(primitive, s_bar, h, s_range)
        self._period = max(1, round(BLOCK / h))
        self.capability = Capability(tau_min, tau_max, self._period * h)
        self._count = 0
        self._tau_sum = [0.0, 0.0, 0.0]
        self._sigma = 0.0
        self._anchor: tuple[float, list[float]] | None = None
        self._slope = [0.0, 0.0, 0.0]
        self._heading = 0.0
        self._learned = 0
        self._saturated_seen = False
        self._up = self._down = A_RATE

    def _path_speed(self, q: Triple, qd: Triple) -> float:
        """The measured path speed: qd projected on dq/ds at the reference point (least squares)."""
        dq = self.primitive.dq_ds(self.state.s)
        num = dq[0] * qd[0] + dq[1] * qd[1] + dq[2] * qd[2]
        den = dq[0] * dq[0] + dq[1] * dq[1] + dq[2] * dq[2]
        return num / den if den > 0.0 else 0.0

    def _learn(self, q: Triple, qd: Triple) -> None:
        """Once per BLOCK: a sample for the estimator, the rates it allows, and the holding edge."""
        n = self._count
        period = n * self.h
        sigma = self._path_speed(q, qd)
        x = (sigma - self._sigma) / period
        self._sigma = sigma
        cap = self.capability
        if not self._saturated_seen:
            # A saturated actuator pulls the tool off the path, where qdd is no longer q' sdd and the samples
            # do not fit the model: learning from them read joint 3's slope as 1 instead of 23 N m s^2/rad.
            cap.update(x, [v / n for v in self._tau_sum])
        self._count = 0
        self._tau_sum = [0.0, 0.0, 0.0]
        self._saturated_seen = False
        interval = cap.interval()
        if interval is None:
            return
        a_lo, a_hi = interval
        # Rates fall at once and recover by at most RECOVER a period, so one optimistic sample cannot raise them.
        up = min(max(a_hi, A_FLOOR), A_CAP, self._up * RECOVER)
        down = min(max(-a_lo, A_FLOOR), A_CAP, self._down * RECOVER)
        if self.state.sd < 0.0:  # moving backward: speeding up is sdd < 0, braking sdd > 0
            up = min(up, BRAKE_CAP)
        else:
            down = min(down, BRAKE_CAP)
        self._up, self._down = up, down
        self._hold_edge(cap)
        self.set_rates(KAPPA_RATE * down, up, KAPPA_BRAKE * down, KAPPA_BRAKE * up)

    def _hold_edge(self, cap: Capability) -> None:
        """Move the end ahead to where the drift of r_i along s would bring a joint within HOLD_MARGIN of a
        bound (the arm could no longer be held there)."""
        s = self.state.s
        r = list(cap.r)
        self._learned += 1
        if self._learned * BLOCK < SETTLE:
            return
        if self._anchor is None:
            self._anchor = (s, r)
            return
        s_a, r_a = self._anchor
        ds = s - s_a
        if abs(ds) >= HOLD_DS:
            self._slope = [(r[i] - r_a[i]) / ds for i in range(3)]
            self._anchor = (s, r)
            self._heading = 1.0 if ds > 0.0 else -1.0
        d = self._heading
        if d == 0.0:
            return
        reach = math.inf
        why = ""
        for i in range(3):
            lo, hi = cap.tau_min[i], cap.tau_max[i]
            if min(hi - r[i], r[i] - lo) > HOLD_WATCH * (hi - lo):
                continue
            room = HOLD_MARGIN * (hi - lo)
            g = self._slope[i] * d  # drift of r_i per unit of path in the direction of motion
            if g > 0.0:
                x = (hi - room - r[i]) / g
            elif g < 0.0:
                x = (r[i] - lo - room) / -g
            else:
                continue
            if x < reach:
                reach, why = x, f"joint {i + 1} could not hold the arm beyond it (effort near its bound)"
        lo_edge, hi_edge = self._kin
        self._lo_end, self._edge_lo = self._base_lo, lo_edge
        self._hi_end, self._edge_hi = self._base_hi, hi_edge
        if not math.isfinite(reach):
            return
        end = s + d * max(reach, 0.0)
        # Re-estimated at every anchor: a pessimistic early guess does not keep the path from a reachable target.
        if d > 0.0 and end < self._base_hi:
            self._hi_end, self._edge_hi = end, Edge(end, why)
        elif d < 0.0 and end > self._base_lo:
            self._lo_end, self._edge_lo = end, Edge(end, why)

    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        t = self._tau_sum
        t[0] += tau[0]
        t[1] += tau[1]
        t[2] += tau[2]
        self._count += 1
        if saturated[0] or saturated[1] or saturated[2]:
            self._saturated_seen = True
        if self._count == self._period:
            self._learn(q, qd)
        return super().step(alpha, q, qd, saturated, tau)
