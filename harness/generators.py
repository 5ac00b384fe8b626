"""Path-parameter generation: the nominal reference of Fig. 6 and the saturation-aware rule of eqs. (6)-(10).

Each generator turns the joystick alpha (and, when saturation-aware, the measured joints and the FMU's
saturation flags) into the path parameter s and its rate sd once per communication step; the primitive then
gives x_ref = beta(s) and xd_ref = dbeta/ds sd (Section 5.1).

Three rules, selectable by name:

* ``nominal`` (Fig. 6): sd = alpha s_bar, s its integral.  Blind to the actuators.
* ``paper`` (eqs. 6-10 as printed): while a joint is saturated, the slowest of alpha s_bar and the path speeds
  implied by the saturated joints, sd_i = dgamma_i/dq_i qd_i (eq. 7), sets the path: i* = argmin sd_i (eq. 6),
  s = gamma_i*(q_i*) and sd = sd_i* (eqs. 8, 10); once no joint is saturated, s integrates alpha s_bar again from
  the last value the saturated joint gave (eqs. 8-9).
* ``repaired`` (ours, the default; docs/trajectory_generation.md gives the experiments behind each piece).  Eq. (6)
  only handles a saturated joint that is *slower* than asked; the repaired rule also handles one that is
  *faster* (it cannot brake: the operator let go, or the target is near), picks by the direction of motion
  (so alpha < 0 is the mirror image of alpha > 0), and keeps sd continuous:

  1. requested speed sd_req = alpha s_bar, limited by a braking envelope toward the ends of the range,
     |sd_req| <= sqrt(2 a_brake |s_target - s|), so the path can stop at s_max / s_min at a_brake;
  2. bumpless joystick speed sd_cmd: sd_req reached from the last sd at a rate of at most a_rate (no jump of
     the feedforward when a joint releases the path or the operator steps alpha);
  3. direction of motion d = sign(sd_cmd), or sign(last sd) when sd_cmd = 0;
  4. each saturated joint i that parameterizes the path gives sd_i (eq. 7).  A joint with d sd_i < d sd_cmd
     *lags*, one with d sd_i > d sd_cmd *overruns*.  While the path accelerates or cruises the slowest lagging
     joint (argmin d sd_i, eq. 6 in the direction of motion) sets the path; while it brakes (d sd_cmd below
     d times the last sd) the fastest overrunning joint (argmax d sd_i) does; if only the other kind exists, that
     one does.  With d = 0 (at rest, nothing asked) only a saturated joint that moves (|sd_i| > v_rest) can
     set the path - the arm is being pushed and the path goes where the joint is.
  5. the joint i* that sets the path gives s = gamma_i*(q_i*) and sd = sd_i* (eqs. 8, 10); otherwise s
     integrates sd_cmd (eq. 8).  Once every joint is free and alpha = 0 the rate limit brings sd to 0: no runaway.
  6. the range is not a hard clip: a saturated joint that cannot stop before the target carries s past it
     (s = gamma_i*(q_i*), still eq. 8) and the envelope of step 1, which points back toward the end, returns it.
     Clipping s at s_max stopped the reference dead while the joint at its bound kept moving (joint 1 braking
     a forward Move): the tool left the path by 12 mm on harness/scenarios/move.toml, 15 mm on slide.toml.

An optional range [s_min, s_max] of the primitive (a target the path stops at) is a hard clip for the nominal and
paper rules and the end of the braking envelope for the repaired one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .primitives import NotParameterizableError, OffPathError, Primitive

GENERATORS = ("nominal", "paper", "repaired")

A_BRAKE = 2.0
"""Default deceleration of the repaired rule's braking envelope toward a target (m/s^2 for Move and Lift,
rad/s^2 for Slide)."""
A_RATE = 2.0
"""Default largest rate of change of the repaired rule's joystick speed sd_cmd (bumpless transfer; m/s^2 or
rad/s^2).  It is the deceleration asked of the arm when the operator releases the stick at full speed: at 8 the
release of an abrupt Move (0.5 m/s) asked joint 3 to stop the 90 kg panel's turn faster than 412 N m can, two
joints then saturated in opposite senses and the loop diverged (move_abrupt.toml, > 1 m); 4 still left the path
(24 mm), 3 and 2 keep it (docs/trajectory_generation.md)."""


@dataclass
class PathState:
    """What a generator hands on each step: s, sd and i* (0: the joystick sets the speed, 1-3: that joint)."""

    s: float = 0.0
    sd: float = 0.0
    i_star: int = 0


class PathGenerator:
    """One primitive's path parameter over a run, stepped once per communication step h."""

    def __init__(
        self,
        rule: str,
        primitive: Primitive,
        s_bar: float,
        h: float,
        s_range: tuple[float, float] = (-math.inf, math.inf),
        a_brake: float = A_BRAKE,
        a_rate: float = A_RATE,
    ) -> None:
        """``a_brake`` and ``a_rate`` (units of s per s^2) tune the repaired rule (module docstring, steps 1 and
        2); the nominal and paper rules ignore them."""
        if rule not in GENERATORS:
            raise ValueError(f"unknown generator {rule!r}; choose one of {', '.join(GENERATORS)}")
        if not (s_bar > 0.0 and math.isfinite(s_bar)):
            raise ValueError(f"s_bar = {s_bar!r} must be a positive number")
        if not (s_range[0] <= 0.0 <= s_range[1]):
            raise ValueError(f"the path range {s_range!r} must contain the start s = 0")
        for name, v in (("a_brake", a_brake), ("a_rate", a_rate)):
            if not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} = {v!r} must be a positive number")
        self.a_brake = a_brake
        self.a_rate = a_rate
        self.rule = rule
        self.primitive = primitive
        self.s_bar = s_bar
        self.h = h
        self.s_min, self.s_max = s_range
        self.state = PathState()
        self._last_qd: tuple[float, float, float] = (0.0, 0.0, 0.0)
        # Joints that cannot parameterize this primitive (dq_i/ds = 0) never set its speed.
        self._joints = primitive.parameterizing_joints
        self._is_repaired = rule == "repaired"
        self._dv = a_rate * h
        self._two_a_brake = 2.0 * a_brake
        free = max(s_bar * s_bar / (2.0 * a_brake), s_bar * h)  # envelope(d) >= s_bar for every d >= free
        self._max_binds = self.s_max - free if math.isfinite(self.s_max) else math.inf
        self._min_binds = self.s_min + free if math.isfinite(self.s_min) else -math.inf

    def _clip(self, s: float, sd: float) -> tuple[float, float]:
        if s >= self.s_max:
            return self.s_max, min(sd, 0.0)
        if s <= self.s_min:
            return self.s_min, max(sd, 0.0)
        return s, sd

    def _joint_speeds(self, q: Sequence[float], qd: Sequence[float], saturated: Sequence[bool]) -> list:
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

    def requested_speed(self, alpha: float, s: float) -> float:
        """Step 1 of the repaired rule: alpha s_bar inside the braking envelope |sd| <= sqrt(2 a_brake d) of the
        distance d to the end of the range ahead (a path beyond an end is sent back toward it)."""
        sd = alpha * self.s_bar
        # Farther than _free from an end the envelope is above s_bar >= |sd|, so it cannot bind.
        if s > self._max_binds:
            d = self.s_max - s
            e = math.copysign(self._envelope(abs(d)), d)
            if e < sd:
                sd = e
        if s < self._min_binds:
            d = s - self.s_min
            e = -math.copysign(self._envelope(abs(d)), d)
            if e > sd:
                sd = e
        return sd

    def _envelope(self, d: float) -> float:
        """sqrt(2 a_brake d), and at most d / h so the last step lands on the end instead of chattering over it."""
        e = math.sqrt(self._two_a_brake * d)
        last = d / self.h
        return last if last < e else e

    def _rate_limited(self, sd_req: float, sd_last: float) -> float:
        """Step 2 of the repaired rule: sd_req, moved at most a_rate h from sd_last (min(max(...)) written out)."""
        lo = sd_last - self._dv
        if sd_req < lo:
            return lo
        hi = sd_last + self._dv
        return hi if hi < sd_req else sd_req

    @staticmethod
    def select(
        candidates: Sequence[tuple[float, float, int, float]], sd_cmd: float, sd_last: float
    ) -> tuple[float, float, int, float] | None:
        """Steps 3-4 of the repaired rule on the candidates (sd_i, sdd_i, i, s_i) of eq. (7) (sdd_i: the joint's
        acceleration in path units): the saturated joint that sets the path, or None for the joystick.

        With d the direction of motion, a joint *lags* if d sd_i < d sd_cmd (eq. 6 in the direction of motion:
        the slowest lagging joint wins) and *overruns* if d sd_i > d sd_cmd while it decelerates, d sdd_i < 0 (it
        brakes at its bound and still cannot slow down as asked: the fastest overrunning joint wins).  A
        saturated joint that is faster than asked and still speeding up is pushing at its bound in the direction
        of motion; it gets the joystick's speed, which tells it to slow down (as eq. 6 does).
        """
        lead = sd_cmd if sd_cmd != 0.0 else sd_last
        if lead > 0.0:
            d = 1.0
        elif lead < 0.0:
            d = -1.0
        else:
            return None
        # One pass (a step has one or two candidates): the first of the slowest lagging joints, else the first of
        # the fastest overrunning ones, as min and max with key d sd_i would pick them.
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

    def _repaired(
        self, st: PathState, alpha: float, q: Sequence[float], qd: Sequence[float], saturated: Sequence[bool]
    ) -> None:
        """One step of the repaired rule (module docstring, steps 1-6): eq. (7) for the saturated joints, the
        direction-aware choice of eq. (6) in :meth:`select`, and eqs. (8), (10) for the joint that wins."""
        sd_last = st.sd
        sd_req = self.requested_speed(alpha, st.s)
        # Bumpless: the joystick's speed starts from the path's last speed (a joint's, after a joint set the
        # path) and reaches the request at a_rate at most.
        sd_cmd = self._rate_limited(sd_req, sd_last)
        last_qd = self._last_qd
        self._last_qd = (qd[0], qd[1], qd[2])
        candidates = []
        for v, i, s_i, slope in self._joint_speeds(q, qd, saturated):
            # The joint's acceleration in path units (only its sign is used); a joint at rest has none.
            g = slope if qd[i - 1] != 0.0 else 0.0
            candidates.append((v, g * (qd[i - 1] - last_qd[i - 1]) / self.h, i, s_i))
        # Lagging and overrunning are judged against the operator's request, not against the ramp: the ramp
        # starts from the followed joint's own speed and would make every joint look on time.
        pick = self.select(candidates, sd_req, sd_last)
        if pick is None:
            st.i_star = 0
            st.sd = sd_cmd
        else:
            st.sd, _, st.i_star, st.s = pick  # eq. (8) at t*: s = gamma_i*(q_i*)
        # No clip to [s_min, s_max] (step 6): the envelope lands the joystick's path on the end (d / h cap) and
        # sends a path that a joint carried past it back; clipping would stop the reference under a moving joint.

    def step(
        self, alpha: float, q: Sequence[float], qd: Sequence[float], saturated: Sequence[bool]
    ) -> tuple[float, float, int]:
        """(s, sd, i*) for this step's reference; advances the integral of eq. (8) by one step h."""
        st = self.state
        if self._is_repaired:
            if saturated[0] or saturated[1] or saturated[2]:
                self._repaired(st, alpha, q, qd, saturated)
                out = (st.s, st.sd, st.i_star)
                st.s += self.h * st.sd
                return out
            # The common step, no joint saturated: _repaired's arithmetic without its candidate search (inlined:
            # this runs every communication step).
            s = st.s
            sd = alpha * self.s_bar
            if s > self._max_binds or s < self._min_binds:
                sd = self.requested_speed(alpha, s)
            sd = self._rate_limited(sd, st.sd)
            st.sd = sd
            st.i_star = 0
            self._last_qd = (qd[0], qd[1], qd[2])
            st.s = s + self.h * sd
            return (s, sd, 0)
        sd0 = alpha * self.s_bar
        candidates = self._joint_speeds(q, qd, saturated) if self.rule == "paper" and any(saturated) else ()
        if not candidates:
            st.i_star = 0
            st.sd = sd0
        elif self.rule == "paper":
            sd_star, i_star, s_star, _ = min(candidates)  # eq. (7)
            if sd_star < sd0:  # eq. (6): the argmin over I_sat, the joystick being i = 0
                st.i_star = i_star
                st.s = s_star  # eq. (8) at t*: s = gamma_i*(q_i*)
                st.sd = sd_star  # eq. (10)
            else:
                st.i_star = 0
                st.sd = sd0
        st.s, st.sd = self._clip(st.s, st.sd)
        # The reference of this step uses s; the next step starts from s + h sd (eq. 8's integral).
        out = (st.s, st.sd, st.i_star)
        st.s += self.h * st.sd
        return out
