"""The repaired rule: eqs. (6)-(10) made safe in both directions with fixed path-acceleration constants.

Eq. (6) only handles a saturated joint that is *slower* than asked; the repaired rule also handles one that is
*faster* (it cannot brake: the operator let go, or the target is near), picks by the direction of motion (so
alpha < 0 is the mirror image of alpha > 0), and keeps sd continuous (docs/trajectory_generation.md gives the
experiments behind each piece):

1. requested speed sd_req = alpha s_bar, limited by a braking envelope toward the ends of the range,
   |sd_req| <= sqrt(2 a_brake |s_target - s|), so the path can stop at s_max / s_min at a_brake;
2. bumpless joystick speed sd_cmd: sd_req reached from the last sd at a rate of at most a_rate (no jump of the
   feedforward when a joint releases the path or the operator steps alpha);
3. direction of motion d = sign(sd_cmd), or sign(last sd) when sd_cmd = 0;
4. each saturated joint i that parameterizes the path gives sd_i (eq. 7); :func:`harness.generators.base.select`
   picks the slowest lagging joint or, failing that, the fastest overrunning one that is braking;
5. the joint i* that sets the path gives s = gamma_i*(q_i*) and sd = sd_i* (eqs. 8, 10); otherwise s integrates
   sd_cmd (eq. 8).  Once every joint is free and alpha = 0 the rate limit brings sd to 0: no runaway;
6. the range is not a hard clip: a saturated joint that cannot stop before the target carries s past it
   (s = gamma_i*(q_i*), still eq. 8) and the envelope of step 1, which points back toward the end, returns it.

Its constants (A_RATE = A_BRAKE = 2) were chosen to survive the abrupt scenarios; they make it 1.5-2.5 times
slower than the time-optimal traversal, and it does not see the edges of the workspace: the edge-aware rule stops
at the joint ranges' edges, and the adaptive one (the default) also where the learned effort margins run out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..primitives import Primitive
from .base import PathState, Rule, Triple, envelope, rate_limited, select

__all__ = [
    "A_BRAKE",
    "A_RATE",
    "Repaired",
]

A_BRAKE = 2.0
"""Default deceleration of the repaired rule's braking envelope toward a target (m/s^2 for Move and Lift,
rad/s^2 for Slide)."""
A_RATE = 2.0
"""Default largest rate of change of the repaired rule's joystick speed sd_cmd (bumpless transfer; m/s^2 or
rad/s^2).  It is the deceleration asked of the arm when the operator releases the stick at full speed: at 8 the
release of an abrupt Move (0.5 m/s) asked joint 3 to stop the 90 kg panel's turn faster than 412 N m can, two
joints then saturated in opposite senses and the loop diverged (move_abrupt.toml, > 1 m); 4 still left the path
(24 mm), 3 and 2 keep it (docs/trajectory_generation.md)."""


class Repaired(Rule):
    """The repaired rule (module docstring), with fixed braking deceleration ``a_brake`` and rate limit ``a_rate``
    (units of s per s^2)."""

    name = "repaired"
    summary = "eqs. 6-10 repaired, fixed path acceleration 2 m/s^2 (slow, blind to the workspace edge)"
    max_joint_speed: float = math.inf
    """A saturated joint whose path speed (eq. 7) exceeds this many s_bar cannot set the path (unlimited here)."""
    max_jump: float = math.inf
    """A saturated joint whose place on the path, gamma_i(q_i), is farther than this (m or rad) from s cannot set
    the path (unlimited here)."""
    speeding_up_rate_limited: bool = False
    """A joint that sets the path may speed it up (away from rest, either way) no faster than the rate limit of
    step 2 allows; slowing down is not limited (here it is not limited either way: eqs. 8, 10 as printed)."""
    braking_only_slows: bool = False
    """While the request is slower than the path in its direction of motion (the operator or an end asks it to
    slow down), a joint that sets the path may lower its speed but not raise it (here it may: eq. 10 as printed)."""

    def __init__(
        self,
        primitive: Primitive,
        s_bar: float,
        h: float,
        s_range: tuple[float, float] = (-math.inf, math.inf),
        a_brake: float = A_BRAKE,
        a_rate: float = A_RATE,
    ) -> None:
        super().__init__(primitive, s_bar, h, s_range)
        for name, v in (("a_brake", a_brake), ("a_rate", a_rate)):
            if not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} = {v!r} must be a positive number")
        self.a_brake = a_brake
        self.a_rate = a_rate
        self._last_qd: Triple = (0.0, 0.0, 0.0)
        # The rates the rule runs with: the largest change of sd per step down and up (step 2), and twice the
        # braking deceleration toward the upper and the lower end (step 1).  Fixed here; the edge-aware rule moves
        # the ends to the workspace's edges, and the adaptive one plans the braking toward them (set_rates).
        self._hi_end, self._lo_end = self.s_max, self.s_min
        self.set_rates(a_rate, a_rate, a_brake, a_brake)

    def set_rates(self, acc_down: float, acc_up: float, brake_up: float, brake_down: float) -> None:
        """The path accelerations the rule may ask for (> 0, units of s per s^2): ``acc_down`` / ``acc_up`` the
        largest decrease / increase of sd per second (step 2), ``brake_up`` / ``brake_down`` the deceleration of
        the envelope toward the upper / lower end of the range (step 1)."""
        h = self.h
        self._dv_down = acc_down * h
        self._dv_up = acc_up * h
        self._two_a_up = 2.0 * brake_up
        self._two_a_down = 2.0 * brake_down
        s_bar = self.s_bar
        # envelope(d) >= s_bar for every d >= free: farther from an end the envelope cannot bind.
        free_up = max(s_bar * s_bar / self._two_a_up, s_bar * h)
        free_down = max(s_bar * s_bar / self._two_a_down, s_bar * h)
        self._max_binds = self._hi_end - free_up if math.isfinite(self._hi_end) else math.inf
        self._min_binds = self._lo_end + free_down if math.isfinite(self._lo_end) else -math.inf

    def requested_speed(self, alpha: float, s: float) -> float:
        """Step 1: alpha s_bar inside the braking envelope |sd| <= sqrt(2 a_brake d) of the distance d to the end
        of the range ahead (a path beyond an end is sent back toward it)."""
        sd = alpha * self.s_bar
        # Farther than _free from an end the envelope is above s_bar >= |sd|, so it cannot bind.
        if s > self._max_binds:
            d = self._hi_end - s
            e = math.copysign(envelope(self._two_a_up, abs(d), self.h), d)
            if e < sd:
                sd = e
        if s < self._min_binds:
            d = s - self._lo_end
            e = -math.copysign(envelope(self._two_a_down, abs(d), self.h), d)
            if e > sd:
                sd = e
        return sd

    def _saturated_step(self, st: PathState, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool]) -> None:
        """Steps 1-6 with a joint saturated: eq. (7) for the saturated joints, the direction-aware choice of
        eq. (6) in :func:`select`, and eqs. (8), (10) for the joint that wins."""
        sd_last = st.sd
        sd_req = self.requested_speed(alpha, st.s)
        # Bumpless: the joystick's speed starts from the path's last speed (a joint's, after a joint set the
        # path) and reaches the request at a_rate at most.
        sd_cmd = rate_limited(sd_req, sd_last, self._dv_down, self._dv_up)
        last_qd = self._last_qd
        self._last_qd = (qd[0], qd[1], qd[2])
        candidates = []
        cap = self.max_joint_speed * self.s_bar
        jump = self.max_jump
        s = st.s
        for v, i, s_i, slope in self.joint_speeds(q, qd, saturated):
            if abs(v) > cap or abs(s_i - s) > jump:
                continue
            # The joint's acceleration in path units (only its sign is used); a joint at rest has none.
            g = slope if qd[i - 1] != 0.0 else 0.0
            candidates.append((v, g * (qd[i - 1] - last_qd[i - 1]) / self.h, i, s_i))
        # Lagging and overrunning are judged against the operator's request, not against the ramp: the ramp
        # starts from the followed joint's own speed and would make every joint look on time.
        pick = select(candidates, sd_req, sd_last)
        if pick is None:
            st.i_star = 0
            st.sd = sd_cmd
        else:
            sd, _, st.i_star, st.s = pick  # eq. (8) at t*: s = gamma_i*(q_i*)
            if self.braking_only_slows and sd_last != 0.0:
                d = 1.0 if sd_last > 0.0 else -1.0
                if d * sd_req < d * sd_last and d * sd > d * sd_last:
                    sd = sd_last
            if self.speeding_up_rate_limited:
                hi = (sd_last if sd_last > 0.0 else 0.0) + self._dv_up
                lo = (sd_last if sd_last < 0.0 else 0.0) - self._dv_down
                sd = hi if sd > hi else lo if sd < lo else sd
            st.sd = sd
        # No clip to [s_min, s_max] (step 6): the envelope lands the joystick's path on the end (d / h cap) and
        # sends a path that a joint carried past it back; clipping would stop the reference under a moving joint.

    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        st = self.state
        if saturated[0] or saturated[1] or saturated[2]:
            self._saturated_step(st, alpha, q, qd, saturated)
            out = (st.s, st.sd, st.i_star)
            st.s += self.h * st.sd
            return out
        # The common step, no joint saturated: _saturated_step's arithmetic without its candidate search (inlined:
        # this runs every communication step).
        s = st.s
        sd = alpha * self.s_bar
        if s > self._max_binds or s < self._min_binds:
            sd = self.requested_speed(alpha, s)
        sd = rate_limited(sd, st.sd, self._dv_down, self._dv_up)
        st.sd = sd
        st.i_star = 0
        self._last_qd = (qd[0], qd[1], qd[2])
        st.s = s + self.h * sd
        return (s, sd, 0)
