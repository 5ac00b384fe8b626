"""A plain, slow version of the default rule (:class:`harness.generators.adaptive.Adaptive`), written to be read
against its specification, not to be fast: every step runs the whole rule, with no precomputed thresholds, no
shortcut for the common unsaturated step and none of the fast classes' code.  tests/test_generators.py holds the
fast rule to it bit for bit (the arithmetic is written in the same order, so the floats agree exactly).

One step, in the order of the rules' docstrings (harness/generators/repaired.py, edge_aware.py, adaptive.py):

0. the estimator (adaptive.py): the first step's applied effort is the rest (sdd = 0); then every millisecond one
   sample (the reference's path acceleration over it, the effort applied over its last step) updates the slopes
   m_i (with the measured drift's share taken out) and the efforts r_i (while the path has not yet moved, it
   restarts the fit from that rest instead) and the loops' swing after each change of the path acceleration (the
   fit skipping, and the swing watching, SETTLE_SAMPLES after it, or, where the room alone left every joint room
   for A_RATE at the start, until every effort has been calm SETTLE_RUN samples in a row after SETTLE_MIN), then
   the drift d r_i / ds (fitted with r_i's change with sd where s and sd can be told apart), then the plan from the
   holding efforts r_i less their velocity terms: near rest the share of the path accelerations the swing leaves,
   and every acceleration below scaled by it; the acceleration away from rest each way (A_PROBE until the slopes
   are known, or A_RATE where the room alone left every joint room for it at the start, then this sample's share of
   A_RATE where no effort came within its reserve since rest, held to what every joint's room to its reserve
   allows at the largest slope fitted; toward rest A_RATE);
   near rest the holding ends both ways (at rest after a hard stop toward a target, the slopes learned again from
   there); else the end ahead, the deceleration toward it (toward a target, with the share set at rest at least 1
   and this sample's at least HARD_SHARE, as hard as every joint's room and the loops' overshoot allow at the
   largest slope fitted, up to A_HARD, slowing that fast once due, and kept once the path relies on it), and the
   speed-up held to ACC_PER_BRAKE times it (or the plan's own deceleration, where that is more); a speed-up beyond
   A_RATE and STEP_SHARE of that room ramped in, from the path acceleration now up by at most JERK and by its
   distance over T_RAMP per second; with the share set at rest below 1 and no hard stop under way, no speed-up
   from T_COAST before the braking toward the end ahead is due until it brakes (once the path sped up at
   COAST_FROM of the share's rate or more), and, but where that braking (or near rest, the braking to the end) is
   due, each acceleration within share A_RATE of x_ref, the low-pass (T_XREF) of the path accelerations sampled;
1. sd_req = alpha s_bar inside the braking envelopes of both ends, sqrt(2 a d) (and d / h);
2. sd_cmd = sd_req moved at most acc_up h up and acc_down h down from the last sd;
3. d = the sign of sd_req (of the last sd when sd_req = 0);
4. every saturated joint that parameterizes the path, is slower than 2 s_bar and stands within 5e-3 (m or rad) of s
   bids sd_i (eq. 7): the slowest lagging one wins (eq. 6 in the direction of motion), else the fastest overrunning
   one that decelerates;
5. a winner sets s = gamma_i(q_i) and sd = sd_i (eqs. 8, 10), except that while sd_req is slower than the last sd
   in the last sd's direction (braking) sd_i may not be faster than the last sd, and that sd_i may be farther from
   rest than the last sd by no more than the step's rate limit; else sd = sd_cmd;
6. the step's reference uses s; the next step starts from s + h sd.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..primitives import NotParameterizableError, OffPathError, Primitive
from . import adaptive as spec
from .edges import kinematic_edges
from .repaired import A_BRAKE, A_RATE

__all__ = [
    "PlainAdaptive",
    "Triple",
]

Triple = tuple[float, float, float]


class PlainAdaptive:
    """The adaptive rule, plainly (module docstring); the same constructor and step as the fast class."""

    def __init__(
        self,
        primitive: Primitive,
        s_bar: float,
        h: float,
        s_range: tuple[float, float] = (-math.inf, math.inf),
        *,
        tau_min: Triple,
        tau_max: Triple,
    ) -> None:
        self.primitive, self.s_bar, self.h = primitive, s_bar, h
        self.tau_min, self.tau_max = tau_min, tau_max
        lower, upper = kinematic_edges(primitive, s_range)
        self.edges = (lower, upper)
        self.base_lo = lower.s if lower else s_range[0]
        self.base_hi = upper.s if upper else s_range[1]
        self.lo_end, self.hi_end = self.base_lo, self.base_hi
        self.brake_up = self.brake_down = A_BRAKE  # toward the upper / the lower end
        self.acc_up = self.acc_down = spec.A_PROBE  # the largest rise / fall of sd per second
        self.s = 0.0
        self.sd = 0.0
        self.last_qd: Triple = (0.0, 0.0, 0.0)
        # the estimator
        self.period = max(1, round(spec.BLOCK / h))
        self.forget = math.exp(-(self.period * h) / spec.T_SLOPE)
        self.smooth = 1.0 - math.exp(-(self.period * h) / spec.T_EFFORT)
        self.started = False
        self.count = 0
        self.sd_sampled = 0.0
        self.w = self.wx = self.wxx = self.ws = self.wxs = 0.0
        self.wy = [0.0, 0.0, 0.0]
        self.wxy = [0.0, 0.0, 0.0]
        self.m: list[float] | None = None
        self.r: list[float] | None = None
        self.x_last = 0.0
        self.quiet = 0
        self.m_peak = [0.0, 0.0, 0.0]  # the largest |m_i| fitted since the slopes were (last) learned
        self.dw = self.ds = self.dss = self.dv = self.dvv = self.dsv = 0.0
        self.dr = [0.0, 0.0, 0.0]
        self.dsr = [0.0, 0.0, 0.0]
        self.dvr = [0.0, 0.0, 0.0]
        self.s_last = 0.0
        self.drift: list[float] | None = None  # on s alone
        self.drift_held: list[float] | None = None  # on s and sd together
        self.speed_share = [0.0, 0.0, 0.0]
        self.swing: list[float] | None = None  # the loops' swing per unit change of x, the largest seen
        self.window = 0  # samples left of the swing being watched
        self.step_size = 0.0
        self.seen: list[list[float]] = []
        self.overshoot: list[float] | None = None  # beyond the efforts before and after a change, per unit change
        self.seen_y: list[Triple] = []
        self.changes: list[list[float] | None] = []  # each effort's change per sample while the loops settle
        self.y_from: Triple = (0.0, 0.0, 0.0)  # the efforts before the change watched
        self.y_last: Triple = (0.0, 0.0, 0.0)
        self.var_min = spec.VAR_MIN
        self.share = 1.0  # of the path accelerations
        self.fast = True  # speeding up beyond the edge rule's rate allowed
        self.roomy = False  # room for the edge rule's rate at the start, before any swing was measured
        self.hard = 0.0  # the deceleration of step 8's braking toward a target (0: none since the last plan)
        self.due = 0.0  # the direction of a hard stop under way (0: none)
        self.x_ref = 0.0  # the path acceleration the loops have settled to (step 10)
        self.env_near = False  # the braking toward the end ahead due within T_COAST (step 10)
        self.coasting = False  # held from speeding up until the braking starts (step 10)

    # -- 0. the estimator and the plan ----------------------------------------------------------------------------
    def calm_run(self) -> int:
        """Samples in a row, up to this one, in which every effort changed by at most SETTLE_TOL of its largest change
        since the change watched began (None entries, samples that changed x, break the run)."""
        run = 0
        for k in range(len(self.changes) - 1, -1, -1):
            c = self.changes[k]
            if c is None:
                break
            peak = [max(p[i] for p in self.changes[: k + 1] if p is not None) for i in range(3)]
            if any(c[i] > spec.SETTLE_TOL * peak[i] for i in range(3)):
                break
            run += 1
        return run

    def rest(self, y: Triple) -> None:
        """The fit restarted from a rest at efforts y (sdd = 0) here on the path, worth REST_WEIGHT samples."""
        self.w, self.wy, self.r = spec.REST_WEIGHT, [spec.REST_WEIGHT * v for v in y], list(y)
        self.ws = spec.REST_WEIGHT * self.s
        self.wx = self.wxx = self.wxs = 0.0
        self.wxy = [0.0, 0.0, 0.0]
        self.y_last = y

    def fit(self, x: float, y: Triple) -> None:
        """One sample (path acceleration x, efforts y) of the fit of m_i and r_i."""
        m = self.m or (0.0, 0.0, 0.0)
        assert self.r is not None
        now = [y[i] - m[i] * x for i in range(3)]
        self.r = [self.r[i] + self.smooth * (now[i] - self.r[i]) for i in range(3)]
        # the loops' swing: after a change of x, how far y_i - m_i x gets from where it settles, per unit change
        if abs(x - self.x_last) > spec.SWING_STEP:
            if self.window == 0 or abs(x - self.x_last) > self.step_size:
                self.step_size, self.seen, self.seen_y, self.y_from = abs(x - self.x_last), [], [], self.y_last
            self.window = spec.SETTLE_SAMPLES
        if self.window > 0:
            # how the loops settle: each effort's change per sample (None in a sample that changed x) ...
            change = None if abs(x - self.x_last) > spec.SWING_STEP or not self.seen else [
                abs(now[i] - self.seen[-1][i]) for i in range(3)]  # fmt: skip
            self.changes = [] if not self.seen else self.changes
            self.changes.append(change)
            self.seen.append(now)
            self.seen_y.append(y)
            self.window -= 1
            # ... and they have settled once, SETTLE_RUN samples in a row, each was at most SETTLE_TOL of the largest
            # one since the change watched began (up to that sample), and SETTLE_MIN samples have passed
            # (only where every joint started with room: step 11)
            settled = len(self.seen) >= spec.SETTLE_MIN and self.calm_run() >= spec.SETTLE_RUN
            if self.roomy and self.window > 0 and settled:
                self.window = self.quiet = 0
            if self.window == 0:
                seen = [max(abs(v[i] - now[i]) for v in self.seen) / self.step_size for i in range(3)]
                self.swing = seen if self.swing is None else [max(self.swing[i], seen[i]) for i in range(3)]
                # the overshoot: how far the efforts went beyond both where they were before the change and where
                # they settled
                band = [(min(self.y_from[i], y[i]), max(self.y_from[i], y[i])) for i in range(3)]
                over = [max(max(v[i] - band[i][1], band[i][0] - v[i]) for v in self.seen_y) / self.step_size
                        for i in range(3)]  # fmt: skip
                self.overshoot = over if self.overshoot is None else [max(self.overshoot[i], over[i]) for i in range(3)]
        self.y_last = y
        if abs(x - self.x_last) > spec.X_STEP:
            self.quiet = spec.SETTLE_SAMPLES
        self.x_last = x
        if self.quiet > 0:
            self.quiet -= 1
            return
        f = self.forget
        self.w = f * self.w + 1.0
        self.wx = f * self.wx + x
        self.wxx = f * self.wxx + x * x
        self.ws = f * self.ws + self.s
        self.wxs = f * self.wxs + x * self.s
        self.wy = [f * self.wy[i] + y[i] for i in range(3)]
        self.wxy = [f * self.wxy[i] + x * y[i] for i in range(3)]
        mean_x = self.wx / self.w
        var = self.wxx / self.w - mean_x * mean_x
        if var >= self.var_min:
            # the slope of y_i on x with the measured drift's share d r_i/ds cov(x, s) taken out
            cov_xs = self.wxs / self.w - mean_x * self.ws / self.w
            g = self.drift_held or self.drift or [0.0, 0.0, 0.0]
            self.m = [((self.wxy[i] / self.w - mean_x * self.wy[i] / self.w) - g[i] * cov_xs) / var for i in range(3)]
            self.m_peak = [max(self.m_peak[i], abs(self.m[i])) for i in range(3)]

    def sample(self, y: Triple) -> None:
        x = (self.sd - self.sd_sampled) / (self.period * self.h)
        if self.m is None and self.sd == 0.0 and self.sd_sampled == 0.0:
            self.rest(y)  # the path has not moved yet: the fit starts from the latest rest
        else:
            self.fit(x, y)
        self.sd_sampled = self.sd
        # the drift of r_i along s: on s alone, and fitted together with r_i's change with sd where the two can be
        # told apart (else with the last such change kept)
        s, v = self.s, self.sd
        f = math.exp(-abs(s - self.s_last) / spec.DRIFT_DS)
        self.s_last = s
        self.dw = f * self.dw + 1.0
        self.ds = f * self.ds + s
        self.dss = f * self.dss + s * s
        self.dv = f * self.dv + v
        self.dvv = f * self.dvv + v * v
        self.dsv = f * self.dsv + s * v
        self.dr = [f * self.dr[i] + self.r[i] for i in range(3)]
        self.dsr = [f * self.dsr[i] + s * self.r[i] for i in range(3)]
        self.dvr = [f * self.dvr[i] + v * self.r[i] for i in range(3)]
        w = self.dw
        mean_s, mean_v = self.ds / w, self.dv / w
        var = self.dss / w - mean_s * mean_s
        if var >= spec.DRIFT_SPREAD * spec.DRIFT_SPREAD:
            var_v = self.dvv / w - mean_v * mean_v
            cov = self.dsv / w - mean_s * mean_v
            det = var * var_v - cov * cov
            cov_s = [self.dsr[i] / w - mean_s * self.dr[i] / w for i in range(3)]
            self.drift = [cov_s[i] / var for i in range(3)]
            if var_v > 0.0 and det >= spec.SPEED_APART * var * var_v:
                cov_v = [self.dvr[i] / w - mean_v * self.dr[i] / w for i in range(3)]
                self.drift_held = [(var_v * cov_s[i] - cov * cov_v[i]) / det for i in range(3)]
                self.speed_share = [(var * cov_v[i] - cov * cov_s[i]) / det for i in range(3)]
            else:
                self.drift_held = [(cov_s[i] - self.speed_share[i] * cov) / var for i in range(3)]
        self.plan(y)
        # step 10: with the share below 1, each sample's path acceleration within share A_RATE of the one the loops
        # have settled to, but where the braking toward the end ahead is due
        self.x_ref += (1.0 - math.exp(-spec.BLOCK / spec.T_XREF)) * (x - self.x_ref)
        if self.share < 1.0 and self.hard == 0.0 and not self.env_near:
            big = self.share * A_RATE
            self.acc_up = min(self.acc_up, max(self.x_ref + big, 0.0))
            self.acc_down = min(self.acc_down, max(big - self.x_ref, 0.0))

    def hold_end(self, i: int, d: float, r: float, drift: float | None) -> float:
        """How far joint i's effort r may drift in direction d before it is RESERVE short of a bound: along the
        drift, or (not measured yet) toward the nearer bound at DRIFT_PRIOR of the range per unit path, within
        X_PRIOR."""
        lo, hi = self.tau_min[i], self.tau_max[i]
        keep = spec.RESERVE * (hi - lo)
        if drift is None:
            return min(spec.X_PRIOR, min(hi - keep - r, r - lo - keep) / (spec.DRIFT_PRIOR * (hi - lo)))
        g = d * drift
        return (hi - keep - r) / g if g > 0.0 else (r - lo - keep) / -g if g < 0.0 else math.inf

    def reading(self, i: int, d: float) -> tuple[float, float | None, float]:
        """Joint i's (holding effort, drift, holding end in direction d): of the effort now with the drift on s
        alone and the effort less its velocity terms with the drift fitted with them, the one that ends sooner."""
        r = self.r[i]
        g = self.drift[i] if self.drift is not None else None
        plain = (r, g, self.hold_end(i, d, r, g))
        if self.drift_held is None:
            return plain
        r_held = r - self.speed_share[i] * self.sd
        held = (r_held, self.drift_held[i], self.hold_end(i, d, r_held, self.drift_held[i]))
        return held if held[2] < plain[2] else plain

    def rate_share(self, r: Triple) -> float:
        """The share of the path accelerations: the least (room_i - reserve_i) / (swing_i A_RATE) over the joints
        (room_i: from the effort r_i to its nearer bound), or until a swing is measured, from the least room alone."""
        share = 1.0 if self.swing is None else spec.TIGHT_MAX
        for i in range(3):
            lo, hi = self.tau_min[i], self.tau_max[i]
            room = min(hi - r[i], r[i] - lo) - spec.RESERVE * (hi - lo)
            need = spec.TIGHT_ROOM * (hi - lo) if self.swing is None else self.swing[i] * A_RATE
            if need > 0.0:
                share = min(share, room / need)
        return max(spec.TIGHT_MIN, share)

    def room_rate(self) -> float:
        """Step 9: the path acceleration (up to A_HARD) that keeps every joint within its reserve as the path speeds
        up in its direction of motion (either way at rest), at the largest slope fitted."""
        assert self.m is not None and self.r is not None
        lim = spec.A_HARD
        for d in [d for d in (1.0, -1.0) if self.sd == 0.0 or d * self.sd > 0.0]:
            for i in range(3):
                lo, hi = self.tau_min[i], self.tau_max[i]
                if abs(self.m[i]) < spec.M_MIN * (hi - lo):
                    continue
                keep = spec.RESERVE * (hi - lo)
                room = hi - keep - self.r[i] if d * self.m[i] > 0.0 else self.r[i] - lo - keep
                lim = min(lim, room / self.m_peak[i])
        return lim

    def ramp(self, rate: float, along: float, floor: float) -> float:
        """Step 9: a speed-up rate beyond ``floor``, from the path acceleration along the motion (at least the floor)
        up by at most JERK and by its distance to the rate over T_RAMP, per second."""
        start = max(along, floor)
        if rate <= start:
            return rate
        rise = min(spec.JERK * spec.BLOCK, (rate - start) * spec.BLOCK / spec.T_RAMP)
        return rate if rate <= start + rise else start + rise

    def plan(self, y: Triple) -> None:
        # every path acceleration scaled by the share, which is set near rest only; speeding up faster than the edge
        # rule on the share of this sample
        assert self.r is not None
        if abs(self.sd) < spec.V_PLAN * self.s_bar:
            self.share = self.rate_share(self.r)
            self.fast = True
            if self.swing is None:  # the share judged from the room alone: room for the edge rule's rate
                self.roomy = self.share >= 1.0
        # faster only until an applied effort comes within its reserve of a bound, again from the next rest
        if any(y[i] >= hi - spec.RESERVE * (hi - lo) or y[i] <= lo + spec.RESERVE * (hi - lo)
               for i, (lo, hi) in enumerate(zip(self.tau_min, self.tau_max, strict=True))):
            self.fast = False
        slow = min(self.share, 1.0)  # slowing down and braking at no more than the edge rule's
        now = self.rate_share(self.r) if self.fast else slow
        a_brake, rate = slow * A_BRAKE, slow * A_RATE
        self.var_min = spec.VAR_MIN * slow * slow
        self.brake_up = self.brake_down = a_brake
        # speeding up away from rest at A_PROBE until the slopes are known, else at the full share of A_RATE; toward
        # rest at the rate (and beyond floor, ramped in: step 9)
        floor = A_RATE
        if self.m is None:  # and, with the share below 1, no faster than V_PROBE s_bar
            cap = max(spec.V_PROBE * self.s_bar, math.sqrt(2.0 * a_brake * spec.X_PROBE))
            capped = self.share < 1.0 and abs(self.sd) >= cap
            away = 0.0 if capped else A_RATE if self.roomy and self.share >= 1.0 else spec.A_PROBE * slow
        else:
            away = max(slow, now) * A_RATE  # faster: on this sample's share
            if self.fast and now > slow:  # and within every joint's room to its reserve (step 9)
                room = self.room_rate()
                away = min(away, max(rate, room))
                floor = max(A_RATE, spec.STEP_SHARE * room)  # stepped up to STEP_SHARE of the room, ramped beyond
        self.acc_up = away if self.sd >= 0.0 else rate
        self.acc_down = away if self.sd <= 0.0 else rate
        self.lo_end, self.hi_end = self.base_lo, self.base_hi
        if abs(self.sd) < spec.V_PLAN * self.s_bar:
            self.env_near = self.coasting = False
            # at rest after a hard stop toward a target, the slopes are learned again from this rest
            if self.sd == 0.0 and self.hard > 0.0:
                self.m, self.hard, self.m_peak = None, 0.0, [0.0, 0.0, 0.0]
            # near rest: the holding ends both ways, from the efforts now
            for d in (1.0, -1.0):
                base = self.base_hi if d > 0.0 else self.base_lo
                reach = d * (base - self.s) if math.isfinite(base) else math.inf
                end_x = min(self.reading(i, d)[2] for i in range(3))
                if 0.0 < reach and end_x < reach:
                    if d > 0.0:
                        self.hi_end = self.s + d * max(end_x, 0.0)
                    else:
                        self.lo_end = self.s + d * max(end_x, 0.0)
            # and still decelerating as hard as stopping at the end braked to needs, up to A_BRAKE (or as hard as a
            # hard stop toward a target braked)
            if self.sd != 0.0:
                x = self.hi_end - self.s if self.sd > 0.0 else self.s - self.lo_end
                top = max(A_BRAKE, self.hard)
                need = top if x <= 0.0 else min(top, self.sd * self.sd / (2.0 * x))
                if self.sd > 0.0 and need > a_brake:
                    self.brake_up, self.acc_down = need, max(self.acc_down, need)
                elif self.sd < 0.0 and need > a_brake:
                    self.brake_down, self.acc_up = need, max(self.acc_up, need)
                self.env_near = need > a_brake  # the braking due: not held back by step 10's window either
            # a speed-up beyond the edge rule's rate ramped in (step 9)
            if self.sd >= 0.0:
                self.acc_up = self.ramp(self.acc_up, self.x_last, floor)
            if self.sd <= 0.0:
                self.acc_down = self.ramp(self.acc_down, -self.x_last, floor)
            return
        d = 1.0 if self.sd > 0.0 else -1.0
        base = self.base_hi if d > 0.0 else self.base_lo
        reach = d * (base - self.s) if math.isfinite(base) else math.inf
        if reach <= 0.0:  # past the end: back as hard as the path braked
            b = max(a_brake, self.hard)
            self.env_near, self.coasting = True, False
            self.brake_up = self.brake_down = b
            self.acc_up, self.acc_down = max(self.acc_up, b), max(self.acc_down, b)
            return
        held = self.hard if self.due == d else 0.0  # a hard stop under way keeps its deceleration until rest
        self.hard = 0.0
        end_x = reach
        braking = []  # per joint: the deceleration it allows (to the reserve, to the swing), its fall per unit ahead
        rooms = []  # per joint: |m_i|, its room to the reserve from the effort now and from the holding effort, shrink
        for i in range(3):
            lo, hi = self.tau_min[i], self.tau_max[i]
            keep = spec.RESERVE * (hi - lo)
            r, drift, end_hold = self.reading(i, d)
            m = self.m[i] if self.m is not None else 0.0  # no braking line until m_i is known
            end_x = min(end_x, max(end_hold, 0.0))
            if abs(m) < spec.M_MIN * (hi - lo):
                continue
            toward_hi = -d * m > 0.0  # braking at D moves tau_i by -d m_i D
            swing = max(keep, min(spec.SWING * (hi - lo), spec.SWING_ACC * abs(m)))
            room = hi - keep - r if toward_hi else r - lo - keep
            if drift is not None:
                shrink = d * drift if toward_hi else -d * drift
            else:  # the braking room gone within X_PRIOR, shrinking at DRIFT_PRIOR of the range at least
                shrink = max(room / spec.X_PRIOR, spec.DRIFT_PRIOR * (hi - lo))
            room_swing = hi - swing - r if toward_hi else r - lo - swing
            room_now = hi - swing - self.r[i] if toward_hi else self.r[i] - lo - swing  # velocity terms included
            k = 1.0 / abs(m)
            braking.append((room * k, room_now * k, room_swing * k, shrink * k))
            # step 8 brakes by the largest |m_i| fitted since the slopes were learned
            now_keep = hi - keep - self.r[i] if toward_hi else self.r[i] - lo - keep
            rooms.append((i, self.m_peak[i], now_keep, room, shrink))
        # where the path can still stop: to the reserve, from the holding effort; how hard it brakes: to the swing,
        # from the effort now at the start and the holding effort at the end
        for b0, _, _, slope in braking:
            if slope > 0.0:
                end_x = min(end_x, max((b0 - spec.D_MIN) / slope, 0.0))
        d0 = min([now for _, now, _, _ in braking] + [math.inf])
        d1 = min([c0 - slope * end_x for _, _, c0, slope in braking] + [math.inf]) if math.isfinite(end_x) else d0
        planned = max(0.5 * spec.KAPPA * (max(d0, 0.0) + max(d1, 0.0)), spec.D_MIN)
        brake = min(a_brake, planned)
        if end_x < reach:
            if d > 0.0:
                self.hi_end = self.s + d * end_x
            else:
                self.lo_end = self.s + d * end_x
        elif (self.share >= 1.0 and self.swing is not None and self.rate_share(self.r) >= spec.HARD_SHARE
              and rooms and math.isfinite(reach) and self.edges[d > 0.0] is None):  # fmt: skip
            # toward the target, every joint with room for its swing (the share set at rest and this sample's, the
            # swings measured so far): braking at D moves tau_i by |m_i| D toward its bound and the loops' overshoot
            # by overshoot_i times the change of the path acceleration, D + x_last d (a hard stop under way: D, from
            # the pause it makes before braking harder)
            x, w = (d * self.x_last if held == 0.0 else 0.0), self.overshoot
            d_now = min((now - w[i] * x) / (m + w[i]) for i, m, now, _, _ in rooms)
            d_end = min((room - shrink * end_x - w[i] * x) / (m + w[i]) for i, m, _, room, shrink in rooms)
            fresh = spec.KAPPA_HARD * 0.5 * (max(d_now, 0.0) + max(d_end, 0.0))
            if fresh > held:
                held = min(spec.A_HARD, fresh)
        if held > brake:
            # kept from the moment the path relies on it: when the plan's own braking could no longer stop it
            x = end_x - 2.0 * abs(self.sd) * spec.BLOCK
            self.due = d if self.sd * self.sd >= 2.0 * brake * x else 0.0
            brake = self.hard = held
            # and, once due, slowing down that fast
            if self.sd * self.sd >= 2.0 * brake * x:
                if d > 0.0:
                    self.acc_down = max(self.acc_down, spec.HARD_RATE * brake)
                else:
                    self.acc_up = max(self.acc_up, spec.HARD_RATE * brake)
        else:
            self.due = 0.0
        # speeding up held to ACC_PER_BRAKE times the deceleration planned (before its cap at A_BRAKE), ramped in
        cap = spec.ACC_PER_BRAKE * max(brake, planned)
        # step 10: with the share below 1, a path speeding up at COAST_FROM of the share's rate or more stops
        # speeding up T_COAST before the braking toward the end ahead is due, and stays so until it brakes
        self.env_near = self.sd * self.sd >= 2.0 * brake * (end_x - abs(self.sd) * spec.T_COAST)
        self.coasting = (self.share < 1.0 and self.hard == 0.0 and self.env_near
                         and (self.coasting or d * self.x_ref >= spec.COAST_FROM * self.share * A_RATE))  # fmt: skip
        if self.coasting:
            cap = 0.0
        if d > 0.0:
            self.brake_up = brake
            self.acc_up = self.ramp(min(self.acc_up, cap), d * self.x_last, floor)
        else:
            self.brake_down = brake
            self.acc_down = self.ramp(min(self.acc_down, cap), d * self.x_last, floor)

    # -- steps 1-6 ------------------------------------------------------------------------------------------------
    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        if self.r is None:
            if self.started:
                self.rest(tau)
            self.started = True
        else:
            self.count += 1
            if self.count == self.period:
                self.count = 0
                self.sample(tau)
        h, s, sd_last = self.h, self.s, self.sd
        # 1. the request inside the braking envelopes of both ends
        sd_req = alpha * self.s_bar
        if math.isfinite(self.hi_end):
            d = self.hi_end - s
            brake = min(math.sqrt(2.0 * self.brake_up * abs(d)), abs(d) / h)
            sd_req = min(sd_req, math.copysign(brake, d))
        if math.isfinite(self.lo_end):
            d = s - self.lo_end
            brake = min(math.sqrt(2.0 * self.brake_down * abs(d)), abs(d) / h)
            sd_req = max(sd_req, -math.copysign(brake, d))
        # 2. bumpless: at most acc_up h up and acc_down h down from the last speed
        sd_cmd = min(max(sd_req, sd_last - self.acc_down * h), sd_last + self.acc_up * h)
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
            if abs(sd_i) > 2.0 * self.s_bar or abs(s_i - s) > 5e-3:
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
            sd_i, _, i_star, self.s = winner
            # while the request is slower than the path in its direction of motion, the winner may not raise sd
            motion = 0.0 if sd_last == 0.0 else math.copysign(1.0, sd_last)
            if motion != 0.0 and motion * sd_req < motion * sd_last and motion * sd_i > motion * sd_last:
                sd_i = sd_last
            # and it may speed the path up (either way) no faster than the rate limit
            sd_i = min(max(sd_i, min(sd_last, 0.0) - self.acc_down * h), max(sd_last, 0.0) + self.acc_up * h)
            self.sd = sd_i
        # 6. this step's reference, and the integral of eq. (8) for the next
        out = (self.s, self.sd, i_star)
        self.s += h * self.sd
        return out
