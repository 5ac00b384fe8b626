"""The edge-aware rule: the repaired rule, stopped at the kinematic edges of the workspace.

Today's repaired rule brakes only toward a target; where the path leaves the joint ranges of Table 3 before it
gets there, it drives the arm into the end stops (Move -0.1 m from q = (1.0, 0.75, 0.5708), where q2 reaches its
lower limit after -0.07 m: 2179 mm off the path, every joint saturated).  This rule moves the ends of the range in
to the kinematic edges (:mod:`harness.generators.edges`: from the kinematics alone, eq. 4, a margin inside each
joint's range), so its braking envelope stops the path there as at a target: the same Move stops at
s = -0.0669 m, 0.010 mm off the path, at rest, and the run reports where and why (:attr:`Rule.edge`).

It also refuses a saturated joint whose path speed (eq. 7) is beyond twice s_bar: near a turning point of
gamma_i the slope dgamma_i/dq_i grows without bound and eq. (7) reads a slow joint as a path speed of hundreds
of m/s (following it ran a Move away at sd = 650 m/s in a trial of the adaptive rule).  And it refuses a saturated
joint that stands more than 5 mm (or 5 mrad) from s: eq. (8) puts s at gamma_i(q_i) on the premise that the tool
is on the path, where every joint reads the same s to within the tracking error (hundredths of a millimetre); a
joint that reads another s is off it because the others are, and following it throws the reference (acceptance
sweep case 61, a 1 cm Move at 85 kg: joint 3 saturated in the loops' swing read s = 0.62 m with the path at
0.07 m, the reference jumped there and back every few milliseconds and the arm ran into its end stops).

Everything else, the fixed rates A_RATE = A_BRAKE = 2 included, is the repaired rule's, so every shipped
scenario and every acceptance figure of the repaired rule holds under it.  It does not see the holding edge
(a configuration the actuators cannot hold): that needs the effort margins (:mod:`harness.generators.adaptive`).
"""

from __future__ import annotations

import math

from ..primitives import Primitive
from .base import Edge
from .edges import kinematic_edges
from .repaired import A_BRAKE, A_RATE, Repaired

__all__ = [
    "AT_EDGE",
    "EdgeAware",
]

AT_EDGE = 1e-3
"""How close (m or rad of s) the path must be to an edge for the run to count as stopped there."""


class EdgeAware(Repaired):
    """The repaired rule with the ends of its range moved in to the kinematic edges (module docstring)."""

    name = "edge"
    summary = "the repaired rule, stopped at the edges of the joint ranges"
    max_joint_speed = 2.0
    max_jump = 5e-3

    def __init__(
        self,
        primitive: Primitive,
        s_bar: float,
        h: float,
        s_range: tuple[float, float] = (-math.inf, math.inf),
        a_brake: float = A_BRAKE,
        a_rate: float = A_RATE,
    ) -> None:
        super().__init__(primitive, s_bar, h, s_range, a_brake, a_rate)
        lo_edge, hi_edge = kinematic_edges(primitive, s_range)
        self._kin = (lo_edge, hi_edge)
        self._edge_lo, self._edge_hi = lo_edge, hi_edge
        # The ends: the target range, moved in to the kinematic edges.
        self._base_lo = lo_edge.s if lo_edge else self.s_min
        self._base_hi = hi_edge.s if hi_edge else self.s_max
        self._lo_end, self._hi_end = self._base_lo, self._base_hi
        self.set_rates(a_rate, a_rate, a_brake, a_brake)

    @property
    def ends(self) -> tuple[float, float]:
        """The (lower, upper) ends the path brakes to now."""
        return self._lo_end, self._hi_end

    @property
    def edge(self) -> Edge | None:
        s = self.state.s
        for e, end in ((self._edge_hi, self.s_max), (self._edge_lo, self.s_min)):
            if e is not None and abs(s - e.s) <= AT_EDGE and abs(e.s) < abs(end):
                return e
        return None
