"""A plain, slow version of the default rule (:class:`harness.generators.edge_aware.EdgeAware`), written to be read
against its specification, not to be fast: every step runs the whole rule, with no precomputed thresholds, no
shortcut for the common unsaturated step and no shared helpers.  tests/test_generators.py holds the fast rule to
it bit for bit.

One step, in the order of the repaired rule's docstring (harness/generators/repaired.py), with the ends of the
range moved in to the kinematic edges (harness/generators/edges.py):

1. sd_req = alpha s_bar inside the braking envelope sqrt(2 a_brake d) (and d / h) of both ends;
2. sd_cmd = sd_req moved at most a_rate h from the last sd;
3. d = the sign of sd_req (of the last sd when sd_req = 0);
4. every saturated joint that parameterizes the path and is slower than 2 s_bar bids sd_i (eq. 7): the slowest
   lagging one wins (eq. 6 in the direction of motion), else the fastest overrunning one that decelerates;
5. a winner sets s = gamma_i(q_i) and sd = sd_i (eqs. 8, 10), else sd = sd_cmd;
6. the step's reference uses s; the next step starts from s + h sd.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..primitives import NotParameterizableError, OffPathError, Primitive
from .edge_aware import EdgeAware
from .edges import kinematic_edges
from .repaired import A_BRAKE, A_RATE

Triple = tuple[float, float, float]


class PlainEdgeAware:
    """The edge-aware rule, plainly (module docstring); the same constructor and step as the fast class."""

    def __init__(
        self,
        primitive: Primitive,
        s_bar: float,
        h: float,
        s_range: tuple[float, float] = (-math.inf, math.inf),
        a_brake: float = A_BRAKE,
        a_rate: float = A_RATE,
    ) -> None:
        self.primitive, self.s_bar, self.h = primitive, s_bar, h
        self.a_brake, self.a_rate = a_brake, a_rate
        lower, upper = kinematic_edges(primitive, s_range)
        self.lo_end = lower.s if lower else s_range[0]
        self.hi_end = upper.s if upper else s_range[1]
        self.s = 0.0
        self.sd = 0.0
        self.last_qd: Triple = (0.0, 0.0, 0.0)

    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        h, s, sd_last = self.h, self.s, self.sd
        # 1. the request inside the braking envelopes of both ends
        sd_req = alpha * self.s_bar
        if math.isfinite(self.hi_end):
            d = self.hi_end - s
            brake = min(math.sqrt(2.0 * self.a_brake * abs(d)), abs(d) / h)
            sd_req = min(sd_req, math.copysign(brake, d))
        if math.isfinite(self.lo_end):
            d = s - self.lo_end
            brake = min(math.sqrt(2.0 * self.a_brake * abs(d)), abs(d) / h)
            sd_req = max(sd_req, -math.copysign(brake, d))
        # 2. bumpless: at most a_rate h from the last speed
        sd_cmd = min(max(sd_req, sd_last - self.a_rate * h), sd_last + self.a_rate * h)
        # 3. the direction of motion
        lead = sd_req if sd_req != 0.0 else sd_last
        direction = 0.0 if lead == 0.0 else math.copysign(1.0, lead)
        # 4. the saturated joints' bids (eq. 7) and the choice among them (eq. 6 in the direction of motion)
        bids = []
        for i in self.primitive.parameterizing_joints:
            if not saturated[i - 1]:
                continue
            try:
                s_i, slope = self.primitive.gamma_slope(i, q[i - 1])
            except (NotParameterizableError, OffPathError):
                continue
            sd_i = slope * qd[i - 1]
            if abs(sd_i) > EdgeAware.max_joint_speed * self.s_bar:
                continue
            accel = (slope if qd[i - 1] != 0.0 else 0.0) * (qd[i - 1] - self.last_qd[i - 1]) / h
            bids.append((sd_i, accel, i, s_i))
        self.last_qd = (qd[0], qd[1], qd[2])
        winner = None
        if direction != 0.0:
            lagging = [b for b in bids if direction * b[0] < direction * sd_req]
            overrunning = [b for b in bids if direction * b[0] > direction * sd_req and direction * b[1] < 0.0]
            if lagging:
                winner = min(lagging, key=lambda b: direction * b[0])
            elif overrunning:
                winner = max(overrunning, key=lambda b: direction * b[0])
        # 5. the winner sets the path (eqs. 8, 10), else the joystick does
        if winner is None:
            i_star, self.sd = 0, sd_cmd
        else:
            self.sd, _, i_star, self.s = winner
        # 6. this step's reference, and the integral of eq. (8) for the next
        out = (self.s, self.sd, i_star)
        self.s += h * self.sd
        return out
