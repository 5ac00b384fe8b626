"""The adaptive rule: the edge-aware rule, braking within what the actuators can give, learned online from the
effort margins, and stopping before the arm can no longer be held.

Model-free at run time: no dynamic model and no payload.  It uses what a real robot measures: the joint positions
and velocities, the applied efforts and the actuator bounds (the same numbers the PIDs' anti-windup uses), and the
kinematics the operational-space control already uses.

Along a path q(s) the effort of joint i is affine in the path acceleration (Section 5.1 with q = q(s)):

    tau_i = m_i(s) sdd + r_i(s, sd),   m_i = (M(q) dq/ds)_i,   r_i = (M q'' sd^2 + C qd + g + kf qd)_i.

The rule does not know m_i or r_i.  :class:`Margins` estimates them per joint from the reference's path
acceleration and the applied effort, one sample a millisecond: m_i by weighted least squares over ~0.1 s, started
from the rest the arm is in (where r_i is the holding effort the integrators carry and sdd = 0), skipping the
~25 ms the loops take to settle after each change of the acceleration, and with the share of the measured drift
of r_i along s taken out (while the path speeds up, s grows with sdd, and the fit read the drift as slope); r_i as
a low-pass of tau_i - m_i sdd.  The edge-aware rule's own piecewise-constant path acceleration (ramps at 2 m/s^2)
is the excitation; on slide.toml the fit gives joint 1's slope as 50.3 N m s^2/rad where the FMU's M(q) dq/ds is
50.1.  Braking in the
direction of motion d at deceleration D changes joint i's effort by -d m_i D, so the room r_i leaves to the bound
on that side, less a reserve for the loops' own transients, allows D_i = room_i / |m_i|; and as the arm moves the
room changes at the rate r_i drifts along s (the holding torque grows as the arm reaches out).  With both, the
rule knows ahead of time how far it can still go and stop:

1. **Braking it can do, planned ahead.**  The deceleration left at distance x ahead is D(x) = min_i D_i(x), linear in
   x per joint (the drift of r_i is fitted against s over the last DRIFT_DS of path, once on s alone and once with
   r_i's velocity terms fitted alongside on sd, and each joint plans with the reading that ends sooner; until it is
   known each joint's room is assumed gone within X_PRIOR, and shrinking at DRIFT_PRIOR of its range per unit path at
   least).  The end ahead moves in to the first x where D(x) falls to D_MIN or a holding effort reaches its reserve
   (RESERVE of the range short of the bound), and the braking envelope plans with KAPPA of the mean over the way
   there (the trapezoid, exact for a linear D) of the deceleration each joint can give with room kept for the loops'
   swings (SWING, SWING_ACC): sd^2 <= KAPPA (D'(0) + D'(x_end)) x_end.  It is never bolder than the edge-aware rule's
   2 m/s^2 (but step 8).  The holding ends need r_i alone and count before the slopes are learned; near rest (below
   V_PLAN s_bar) they alone are planned, both ways, from the efforts then, so the path cannot creep past them; and
   once the braking is planned the path speeds up at no more than ACC_PER_BRAKE times the deceleration the plan
   expects.  A path that stands at a planned end, or is held near rest by a saturated joint, reports it as its edge.
2. **Braking done as hard as the edge rule.**  The plan only decides when to start; the path then slows at the
   edge rule's 2 m/s^2, and a joint that cannot give that sets the path (eqs. 6-10).  Slowing at the estimate
   instead (a first version) carried a released Move on into configurations joint 1 could no longer hold.
3. **A gentle start.**  Away from rest the path accelerates at A_PROBE until the slopes are learned (at the edge
   rule's rate where every joint starts with room for it, TIGHT_ROOM; step 7), then at the edge rule's 2 m/s^2 or
   up to TIGHT_MAX times that where the loops' swing leaves room (step 7; a lagging joint at its bound sets the
   path, eq. 6).  Speeding up within the learned room instead (KAPPA of the least room_i / |m_i|) held
   the shipped Lift at 0.85 m/s^2, joint 1 below its bound, and it no longer reached its target within the scenario's
   second.
4. **Braking is never sped up by a saturated joint.**  While the request is slower than the path (the operator or
   an end asks it to slow down), a saturated joint that sets the path (eqs. 8, 10) may lower sd but not raise it
   above its last value: the loops limit-cycling at the torque bound otherwise hand the path to an overrunning
   joint at each brief saturation, and sd ratchets up with the joint's momentary speed.
5. **A saturated joint speeds the path up no faster than the rate limit.**  A joint that sets the path (eqs. 8,
   10) may slow it down at once, but raise |sd| only by the rate limit of the step: a joint saturated in the loops'
   swing at the start of a press bids its momentary speed, and as a "lagging" joint (slower than the operator's
   request) it set sd to it, from 0.05 to 0.29 m/s within 60 ms (acceptance case 484, a Move at 95 kg), past the
   point where joint 1 could hold the arm.
6. Everything else is the edge-aware rule (kinematic edges, eqs. 6-10 with the direction-aware choice of the
   saturated joint, bumpless speed, braking at 2 m/s^2).
7. **Path accelerations within the loops' swing.**  Each change of the path acceleration makes the loops swing the
   efforts about their new level while they settle, further the larger the change.  The rule measures that swing
   per joint (the farthest tau_i - m_i sdd got from where it settled after each change, per unit of the change,
   the largest seen), and near rest scales every path acceleration it uses (speeding up, slowing down, braking)
   so that a change of the edge rule's A_RATE, so scaled, swings no effort past its reserve: the share is the
   least (room_i - reserve_i) / (swing_i A_RATE), between TIGHT_MIN and 1.  Until a swing is measured, it is
   judged from the room alone (TIGHT_ROOM).  A joint saturated this way is not always lagging behind the path
   (where eq. 6 lets it set the path safely): a wrist joint 3 holding 95 % of its bound under the panel's weight
   is dragged ahead by the arm's acceleration, the panel tilts and the tool leaves the path (acceptance case 102,
   a Move at 113 kg: 565 mm).  A share that falls as the path comes near rest does not slow the braking below
   what stopping at the end it brakes to needs (up to the edge rule's A_BRAKE): slowed at the fallen share, fast
   Slides ran past their kinematic edges into the end stops (cases 345, 473).  Where the share exceeds 1 the path
   speeds up faster than the edge rule, up to TIGHT_MAX times, on the share of each sample (the swings measured so
   far and the efforts now), and slows down and brakes no harder than the edge rule, but for step 8.
8. **Braking toward a target as hard as the room allows.**  Where the end ahead is the operator's target (no
   holding or braking end before it, no kinematic edge), the share is at least 1 (every joint has room for the
   swing of the edge rule's rate), both the share set at rest and this sample's (the swings measured since and the
   efforts now), and the slopes and swings are measured, the path brakes at KAPPA_HARD of what every joint's room to
   its reserve allows with the loops' overshoot included (:func:`_hard_brake`), up to A_HARD, and slows that fast
   once the braking is due (harder once it is only as far as the room allows from a pause).  The overshoot is how far
   the efforts went beyond both where they were before a change of the path acceleration and where they settled after
   it, per unit of the change, the largest seen: the swing of step 7 also counts the lag toward the new level (on the
   safe side of it), and counted on top of the braking's own m_i D it held traversal case 139 (a Move at 48 kg; joint
   1's swing 92, its overshoot 36 N m per m/s^2) to 2.2 m/s^2 (0.468 s to the target; 0.437 s at 2.8-2.9).  Once the
   path relies on it (the plan's own braking could no longer stop it before the end) it keeps that deceleration until
   rest, also where a nearer end appears or the conditions fail.  At the edge rule's 2 m/s^2 the braking took 0.44 s
   of lift_fast's 0.70 s (80 kg, from 0.88 m/s).  At rest after such a stop the slopes are learned again from that
   rest.  Where the share is below 1 the estimate is not trusted: on a Slide with joint 1 holding 95 % of its bound
   (traversal case 188) the fit read joint 1's slope as 4 N m s^2/rad (25 a few samples before), the path braked at
   6.2 rad/s^2, joint 1 saturated, and the path ran 45 mrad past its target; on the share set at rest alone a Move at
   111 kg (acceptance case 464) braked hard after its swing had grown 3.5-fold, and stopped 32 mm short with joint 3
   at its bound.  A joint at its bound while the path cruises leaves no room, and this sample's share falls below 1:
   lift_1ms with its fixed tuned gains, joint 1 cruising at its bound, left the path by 7.4 mm braking hard (3.6 mm
   at the edge rule's braking).
9. **Speeding up as hard as the room allows, ramped in.**  Where step 7 lets the path speed up faster than the edge
   rule, it does so up to what every joint's room to its reserve allows on the side the speed-up pushes it, at the
   largest slope fitted (up to A_HARD; :meth:`Adaptive._room_rate`), and beyond the edge rule's rate the path
   acceleration is ramped in beyond STEP_SHARE of that room (:meth:`Adaptive._ramp`): it rises by at most JERK per
   second and approaches its target with the time constant T_RAMP, so the loops follow it instead of overshooting
   it.  Stepped at once, the first request of 6 m/s^2 on lift_fast (80 kg) carried joint 1 from 561 to 949 N m for
   a level of 754, and a larger one brought it within its reserve, after which the path speeds up at the edge
   rule's rate (step 7's bar); ramped in, the path reaches 7.8 m/s^2 with joint 1 at 961 N m, 9 short of its
   reserve, and is within 1.5 mm of the target after 0.443 s (0.474 s before; 1.18 times the bound).  Once the
   braking is planned, the speed-up is held to ACC_PER_BRAKE times the plan's deceleration before step 1 caps it at
   the edge rule's 2 m/s^2: the capped one held lift_fast to 4 m/s^2 until its drift was known (~10 mm of path).
10. **One change of the path acceleration at a time.**  Step 7's share keeps the loops' swing after one change of
   share x A_RATE within every joint's room, but a path that goes straight from speeding up to slowing down (or
   back) makes two such changes before the loops have settled.  Where the share set at rest is below 1, each
   sample's path acceleration stays within share x A_RATE of the one the loops have settled to (a low-pass of it,
   T_XREF; :meth:`Adaptive._settle_window`), so that a reversal first ends the speed-up and then ramps; and a path
   speeding up at COAST_FROM of its rate or more stops speeding up T_COAST before its braking toward the end ahead
   is due and coasts until it brakes, where the window does not hold the braking back (nor near rest, where
   stopping at the end needs more than the share's deceleration).  Acceptance case 248 (a
   Slide at 43 kg, joint 1 holding 950 of 1000 N m, share 0.55) chattered between speeding up at 1.1 and slowing
   at 0.55 rad/s^2 as joint 1 touched its reserve, and joints 1 and 3 reached their bounds (10.5 mm off the path;
   0.006 mm now).  Without the coast the window delayed the braking at the ends: 14 end stops.
11. **The wait for the loops ended once they have settled, where every joint started with room.**  After each
   change of the path acceleration the slope fit and the swing's measure wait SETTLE_SAMPLES (25 ms) for the loops
   to settle.  Where the room alone gave every joint room for the edge rule's rate at the start (step 7), the wait
   ends once every effort has been calm, each change per sample at most SETTLE_TOL of its largest since the change,
   SETTLE_RUN samples in a row and SETTLE_MIN after the change at least (:class:`Margins`, ``roomy``): on
   light glass the efforts settle within ~6 ms, and the 25 ms of the start at the edge rule's rate were a large part
   of a short path's time (traversal case 475, a Move at 0 kg: 0.263 to 0.249 s, 1.34 to 1.27 times the bound).  On
   every path the acceptance sweep had a runaway (case 97, a Slide at 128 kg), and heavy traversal cases slowed
   down: the wait ended while the loops still moved, the next small change of the path acceleration measured the
   rest of the settling as its own swing, and the share fell (case 251, a Slide at 67 kg: joint 1's swing from 37 to
   47 N m per unit, the share from 0.78 to 0.51; 2.57 to 3.05 times the bound).

What each piece fixes, with the experiments, is in docs/trajectory_generation.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..primitives import Primitive
from .base import Edge, Triple
from .edge_aware import AT_EDGE, EdgeAware

__all__ = [
    "ACC_PER_BRAKE",
    "A_HARD",
    "A_PROBE",
    "BLOCK",
    "COAST_FROM",
    "DRIFT_DS",
    "DRIFT_PRIOR",
    "DRIFT_SPREAD",
    "D_MIN",
    "HARD_RATE",
    "HARD_SHARE",
    "JERK",
    "KAPPA",
    "KAPPA_HARD",
    "M_MIN",
    "RESERVE",
    "REST_WEIGHT",
    "SETTLE_MIN",
    "SETTLE_RUN",
    "SETTLE_SAMPLES",
    "SETTLE_TOL",
    "SPEED_APART",
    "STEP_SHARE",
    "SWING",
    "SWING_ACC",
    "SWING_STEP",
    "TIGHT_MAX",
    "TIGHT_MIN",
    "TIGHT_ROOM",
    "T_COAST",
    "T_EFFORT",
    "T_RAMP",
    "T_SLOPE",
    "T_XREF",
    "VAR_MIN",
    "V_PLAN",
    "V_PROBE",
    "X_PRIOR",
    "X_PROBE",
    "X_STEP",
    "Adaptive",
    "Margins",
]

BLOCK = 1e-3
"""The estimator's sampling period (s): one sample per millisecond, a rate a real controller runs at."""
T_SLOPE = 0.1
"""Memory of the fit of m_i (s): old samples weigh exp(-age / T_SLOPE)."""
REST_WEIGHT = 20.0
"""How many samples' worth the rest the run starts from (sdd = 0, the holding efforts) weighs in the fit."""
VAR_MIN = 0.05
"""Least variance of the path acceleration ((m/s^2)^2 or (rad/s^2)^2) over the memory for m_i to be estimated."""
X_STEP = 0.3
"""A change of the path acceleration between two samples (units of s per s^2) after which the loops settle."""
SETTLE_SAMPLES = 25
"""Samples the slope fit skips after such a change (25 ms at one a millisecond)."""
T_EFFORT = 0.03
"""Time constant (s) of the low-pass that gives r_i from tau_i - m_i sdd."""
RESERVE = 0.015
"""Fraction of each actuator's range kept free of the plan (holding, where the path can still stop): the room the
loops need at rest.  At 2 % (the first value), with the holding ends planned at rest too, joints holding 95-96 %
of their bound stopped reachable Lifts and Slides short (acceptance cases 12, 22, 28, 38); at 1 % heavy Slides
left the path or fell (cases 16, 84, 64)."""
SWING = 0.05
"""Fraction of each actuator's range kept free of the deceleration the braking plans with: the loops' own effort
swings while the path slows (+-50 N m on joint 1, 2.5 % of its range) come on top of the planned effort.  Where
the path can still stop is judged to RESERVE (a path held 5 % short of its bound stopped short of reachable
targets)."""
SWING_ACC = 0.5
"""The loops' swing counted in path acceleration (units of s per s^2): a joint whose effort changes little with the
path acceleration swings little, so joint i keeps min(SWING of its range, SWING_ACC |m_i|) free of the braking
plan, and at least RESERVE (with SWING alone, joint 1 holding 913 of 1000 N m on slide.toml at a slope of 54 left
the plan D_MIN, and the path crept to its target too late)."""
KAPPA = 0.6
"""Fraction of the braking deceleration the envelope plans with."""
D_MIN = 0.05
"""Least deceleration (units of s per s^2) the rule keeps at the point it plans to stop at."""
V_PLAN = 0.05
"""Below this fraction of s_bar the path is (nearly) at rest: the rule plans the holding ends alone, both ways, and
brakes toward them as the edge-aware rule does."""
DRIFT_DS = 0.03
"""Memory of the fit of the drift d r_i / ds, in path distance (m or rad): samples weigh exp(-distance / DRIFT_DS)."""
DRIFT_SPREAD = 3e-3
"""Least spread (standard deviation of s, m or rad) of the samples in the memory for the drift to be fitted: the
drift is known after ~10 mm of path (acceptance case 458: at s = 0.010), inside the window DRIFT_PRIOR leaves a
joint that holds 96 % of its bound (6 mm, the first value, needed ~20 mm)."""
SPEED_APART = 0.1
"""How far apart s and sd must move over the drift fit's memory for the two to be fitted together: the least
1 - corr(s, sd)^2 (at a steady path acceleration sd^2 grows linearly with s)."""
SETTLE_MIN = 8
"""Step 11: the least wait (samples) for the loops to settle after a change of the path acceleration."""
SETTLE_RUN = 3
"""Step 11: samples in a row every effort must have been calm for the loops to count as settled (SETTLE_TOL)."""
SETTLE_TOL = 0.1
"""Step 11: where the rule lets them (``Margins.roomy``), the loops count as settled after a change once
every effort (less m_i x) has changed by at most this share of its largest change per sample since the change,
SETTLE_RUN samples in a row and SETTLE_MIN samples after it at least; the slope fit and the swing's measure then end
their wait of SETTLE_SAMPLES.  On traversal case 475 (a Move at 0 kg) joint 1's effort changed by 15, 7, 5, 3, 1, 1
N m in the first samples after the start's step: settled after 9 samples (9 ms)."""
SWING_STEP = 0.05
"""A change of the path acceleration between two samples (units of s per s^2) after which the rule measures how far
the efforts swing while the loops settle (SETTLE_SAMPLES)."""
TIGHT_ROOM = 0.3
"""Until a swing has been measured, the share of the path accelerations the rule uses grows from TIGHT_MIN, for a
joint with RESERVE of its range left to its nearer bound, to 1 at RESERVE + TIGHT_ROOM (the start: a joint holding
95 % of its bound has ~2 % of its range left)."""
TIGHT_MAX = 10.0
"""The largest share, once a swing has been measured: where every joint has room for the swing of a change of
TIGHT_MAX A_RATE the path speeds up that much faster than the edge rule (it slows down and brakes no harder), within
the room of step 9.  At 3 (the sixth and seventh passes; 2 before) 12 traversal cases got faster and 3 slower: where
the first request of 6 m/s^2 brings an effort within its reserve the path speeds up at the edge rule's rate from
then on.  Higher was worse until step 9 ramped the speed-up in and held it to the room (at 4 or 5, lift_fast at
80 kg took 0.555 s, its first request bringing joint 1 within its reserve); with step 9, 3 holds lift_fast at 0 kg
to 0.436 s (0.393 s at 10) and traversal case 363 (a Lift at 19 kg) to 0.193 s (0.156 s)."""
TIGHT_MIN = 0.05
"""The least share of the path accelerations the rule uses (0.1 m/s^2 of the edge rule's 2)."""
X_PRIOR = 0.1
"""Until the drift is known, each joint's braking room is assumed to run out this far ahead (m or rad)."""
ACC_PER_BRAKE = 2.0
"""Once the braking is planned, the path speeds up at most this many times the deceleration the plan expects."""
DRIFT_PRIOR = 1.0
"""Until the drift is known, each joint's holding effort is assumed to move toward its nearer bound, and its braking
room to shrink, by at least this fraction of its actuator range per unit path (1/m or 1/rad).  The room/X_PRIOR
prior alone assumed a slow drift where the room was small: acceptance case 120 (Move at 84 kg, joint 1 holding 957
of 1000 N m at the start) drifts at 1770 N m per m, the prior said 230, and the arm was past where it could be held
before the drift was measured."""
_HOLD, _BRAKE, _MOVE = "hold", "brake", "move"
"""Why the path ends where it does: a joint could not hold the arm, brake it, or (at its bound) move it beyond."""
A_PROBE = 0.5
"""The path acceleration away from rest (units of s per s^2) until the slopes m_i are learned: a quarter of the
edge rule's, so that a joint holding within a few per cent of its bound is not driven into it before the rule knows
what acceleration it can give; still enough for the fit (the variance of the acceleration over its memory,
A_PROBE^2 / 4 at most, passes VAR_MIN after ~8 samples)."""
V_PROBE = 0.1
"""Until the slopes m_i are learned, a path whose share is below 1 goes no faster than this fraction of s_bar, or
the speed from which it stops within X_PROBE at the braking it assumes, whichever is faster.  A
constant A_PROBE is little excitation for the slope fit (its variance over the memory passes VAR_MIN only while the
rest the fit started from still weighs about as much as the samples since), and a fit that missed it never learned
the slopes while the path sped up on: acceptance case 43 (a Move at 129 kg, joint 1 holding 965 of its 1000 N m)
reached 0.36 s_bar with no slopes, so with no braking lines, braked at its holding end with joint 1 at its bound,
and fell.  Cruising at the cap, the fit sees the acceleration change and learns them.  On every path (light glass
too) 22 acceptance cases were lost: slow sticks never excited the fit past VAR_MIN within 0.1 s_bar; with the cap
at 0.1 s_bar alone, five heavier ones (cases 14, 73, 86, 432, 497, s_bar 0.11-0.13) crept to their targets too
late."""
X_PROBE = 1e-3
"""The distance (m or rad) within which the path capped by V_PROBE can always stop at the braking it assumes: the
cap is at least sqrt(2 a X_PROBE) (0.039 m/s on case 43, which fell from 0.087)."""
A_HARD = 20.0
"""The hardest braking toward a target (step 8; units of s per s^2): ten times the edge rule's A_BRAKE.  At 12 (before
step 8 counted the overshoot instead of the swing) it set lift_fast's braking at 0 and 80 kg."""
KAPPA_HARD = 0.8
"""Step 8 plans with this share of the deceleration the room and the overshoot allow, each joint's slope the largest
fitted since the slopes were learned.  At 0.8 with the latest slope, acceptance case 48 ran away (below, in
:meth:`Adaptive._plan`); at 1 acceptance case 33 (a Slide at 93 kg) left the path by 66 mm."""
HARD_SHARE = 0.9
"""Step 8 starts where this sample's share is at least this (the share set at rest at least 1): at 1, lift_fast at
130 kg, whose share hovers at 0.97-1.06 while it cruises, lost its hard stop with step 9 (0.818 s to the target;
0.650 s), where the cases the check is there for read 0.64 (acceptance case 464) and 0.65-0.81 (lift_1ms with its
fixed tuned gains)."""
JERK = 300.0
"""Step 9: the fastest rise of the path acceleration beyond the edge rule's rate (units of s per s^3): 0.3 per
sample, within X_STEP, so that the slope fit keeps the samples of the ramp."""
T_RAMP = 0.015
"""Step 9: the time constant (s) with which the ramped path acceleration approaches its target.  At a constant JERK
(no approach) the loops carried joint 1 of lift_fast at 80 kg within its reserve at the top of the ramp, and step
7's bar held the path to the edge rule's rate from there (0.607-0.637 s to the target at 250-500 m/s^3); with the
approach it takes 0.443-0.453 s at 250-400 m/s^3 and 0.01-0.03 s (0.622 s at 0.005 s)."""
T_XREF = 0.01
"""Step 10: the time constant (s) of the low-pass of the path acceleration that stands for the level the loops have
settled to; a reversal of the path acceleration takes about this long."""
T_COAST = SETTLE_SAMPLES * BLOCK
"""Step 10: how long before its braking toward the end ahead is due a path with the share below 1 stops speeding up
(the loops' settling time, so that it brakes from a settled path acceleration of ~0)."""
COAST_FROM = 0.5
"""Step 10: the coast starts only where the path speeds up at this share of its rate or more (at the settled path
acceleration).  Started at any speed-up, a Move at 126 kg creeping toward joint 3's holding end at 0.2 m/s^2 switched
between coasting and speeding up as the end's estimate moved, each switch a change for the loops to swing on, and
touched an end stop (acceptance case 42)."""
STEP_SHARE = 0.4
"""Step 9: the speed-up steps at once up to this share of what every joint's room allows, and is ramped in only
beyond it (and beyond the edge rule's rate).  The loops' overshoot is about as large as the change of the effort it
follows, so a step to half of the room keeps both within it.  Ramped from the edge rule's rate alone, the path
followed an oscillating stick less closely, the ramp starting again at each fast speed-up (RMS of sd - alpha s_bar
0.157 on the first 30 oscillation cases of the acceptance sweep; 0.133 with the step, 0.129 on the seventh pass)."""
HARD_RATE = 1.25
"""Once step 8's braking is due, the path may slow at this many times its deceleration, so that the braking
envelope, not the rate limit, sets the speed."""
M_MIN = 1e-3
"""A joint whose effort changes by less than this fraction of its actuator range per unit path acceleration does
not limit the braking."""


class Margins:
    """Per joint the slope m_i and the effort r_i of tau_i = m_i sdd + r_i along the path (module docstring),
    from one sample per period: the path acceleration x over the period and the applied efforts y."""

    def __init__(self, period: float) -> None:
        self.forget = math.exp(-period / T_SLOPE)
        self.smooth = 1.0 - math.exp(-period / T_EFFORT)
        self.w = self.wx = self.wxx = self.ws = self.wxs = 0.0
        self.wy = [0.0, 0.0, 0.0]
        self.wxy = [0.0, 0.0, 0.0]
        self.m: list[float] | None = None
        self.r: list[float] | None = None
        self.x_last = 0.0
        self.quiet = 0
        self.m_peak = [0.0, 0.0, 0.0]  # the largest |m_i| fitted since the slopes were (last) learned
        # The loops' swing: per joint the farthest y_i - m_i x got from where it settled after a change of x, per
        # unit of that change, the largest seen (None until one has been seen); and their overshoot: how far y_i
        # went beyond both the effort before the change and the one it settled at (step 8).
        self.swing: list[float] | None = None
        self.overshoot: list[float] | None = None
        self.var_min = VAR_MIN  # the least variance of x for the slope fit; the rule scales it with its rates
        self._window = 0
        self._step = 0.0
        self._seen: list[list[float]] = []
        self._y_prev: Sequence[float] = (0.0, 0.0, 0.0)  # the efforts of the last sample
        self._y_from: Sequence[float] = (0.0, 0.0, 0.0)  # and of the one before the change watched
        self._seen_y: list[Sequence[float]] = []
        # every joint started with room for the edge rule's rate (the rule sets it): the waits may end once the
        # loops have settled (step 11)
        self.roomy = False
        self._peak_change = [0.0, 0.0, 0.0]  # the largest change per sample of each effort since the change watched
        self._calm = 0  # samples in a row every effort has been calm

    def start(self, y: Sequence[float], s: float) -> None:
        """The rest the path starts from: sdd = 0 at efforts y (the holding efforts the integrators carry) and path
        parameter s, worth REST_WEIGHT samples (and nothing else: the rule restarts the fit at each sample while the
        path has not yet moved, so that how long it waited does not change what it learns)."""
        self.w, self.wy = REST_WEIGHT, [REST_WEIGHT * v for v in y]
        self.ws = REST_WEIGHT * s
        self.wx = self.wxx = self.wxs = 0.0
        self.wxy = [0.0, 0.0, 0.0]
        self.r = list(y)
        self._y_prev = tuple(y)

    def relearn(self) -> None:
        """Forget the slopes (and the largest fitted): they are learned again from the next rest."""
        self.m, self.m_peak = None, [0.0, 0.0, 0.0]

    def update(self, x: float, y: Sequence[float], s: float, drift: Sequence[float] | None) -> None:
        """One sample: path acceleration x, efforts y at path parameter s; ``drift`` the d r_i / ds measured so
        far (None: not yet)."""
        m = self.m or (0.0, 0.0, 0.0)
        now = [y[i] - m[i] * x for i in range(3)]
        k = self.smooth
        self.r = [self.r[i] + k * (now[i] - self.r[i]) for i in range(3)] if self.r is not None else now
        step = abs(x - self.x_last)
        if step > SWING_STEP:
            if self._window == 0 or step > self._step:
                self._step, self._seen, self._seen_y, self._y_from = step, [], [], self._y_prev
            self._window = SETTLE_SAMPLES
        if self._window > 0:
            seen = self._seen
            if not seen:
                self._peak_change, self._calm = [0.0, 0.0, 0.0], 0
            elif step > SWING_STEP:
                self._calm = 0
            else:  # how the loops settle: each effort's change in this sample against its largest since the change
                prev, peak, calm = seen[-1], self._peak_change, True
                for i in range(3):
                    c = abs(now[i] - prev[i])
                    if c > peak[i]:
                        peak[i] = c
                    if c > SETTLE_TOL * peak[i]:
                        calm = False
                self._calm = self._calm + 1 if calm else 0
            seen.append(now)
            self._seen_y.append(tuple(y))
            self._window -= 1
            if self.roomy and self._window > 0 and len(seen) >= SETTLE_MIN and self._calm >= SETTLE_RUN:
                self._window = self.quiet = 0
            if self._window == 0:
                seen = [max(abs(v[i] - now[i]) for v in self._seen) / self._step for i in range(3)]
                self.swing = seen if self.swing is None else [max(self.swing[i], seen[i]) for i in range(3)]
                over = []
                for i in range(3):
                    lo, hi = min(self._y_from[i], y[i]), max(self._y_from[i], y[i])
                    over.append(max(max(v[i] - hi, lo - v[i]) for v in self._seen_y) / self._step)
                self.overshoot = over if self.overshoot is None else [max(self.overshoot[i], over[i]) for i in range(3)]
        self._y_prev = tuple(y)
        # The loops take ~30 ms to settle after the path acceleration changes (the efforts swing +-50 N m while
        # they do); samples from that time would bend the slope fit, so it skips them.
        if step > X_STEP:
            self.quiet = SETTLE_SAMPLES
        self.x_last = x
        if self.quiet > 0:
            self.quiet -= 1
            return
        f = self.forget
        self.w = f * self.w + 1.0
        self.wx = f * self.wx + x
        self.wxx = f * self.wxx + x * x
        self.ws = f * self.ws + s
        self.wxs = f * self.wxs + x * s
        for i in range(3):
            self.wy[i] = f * self.wy[i] + y[i]
            self.wxy[i] = f * self.wxy[i] + x * y[i]
        mean_x = self.wx / self.w
        var = self.wxx / self.w - mean_x * mean_x
        if var >= self.var_min:
            # The efforts drift along s while the path speeds up (the holding effort grows as the arm reaches out),
            # and s grows with x: a fit of y on x alone reads that drift as slope.  On acceptance case 81 (a Move at
            # 111 kg accelerating from rest at a constant x) it bent joint 1's slope from -180 to -112 N m s^2/m
            # while the true one grew to -250, and took the drift out of r_i, so the drift fit read ~0 instead of
            # 2300 N m/m.  The measured drift's share, d r_i/ds cov(x, s), is taken out of cov(x, y_i) (one step of
            # backfitting the two fits against each other).  The drift used is the one fitted with the velocity
            # terms (the holding effort's own): with the drift on s alone acceptance cases 97 and 193 (Slides at
            # 128 and 88 kg) fell.
            c = self.wxs / self.w - mean_x * self.ws / self.w
            g = drift or (0.0, 0.0, 0.0)
            self.m = [((self.wxy[i] / self.w - mean_x * self.wy[i] / self.w) - g[i] * c) / var for i in range(3)]
            self.m_peak = [max(self.m_peak[i], abs(self.m[i])) for i in range(3)]


class Adaptive(EdgeAware):
    """The adaptive rule (module docstring).  ``tau_min`` / ``tau_max``: the actuator bounds (Table 3, read from the
    FMU by the master)."""

    name = "adaptive"
    reads_bounds = True
    summary = "the edge-aware rule braking within the effort margins it learns online"
    braking_only_slows = True
    speeding_up_rate_limited = True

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
        super().__init__(primitive, s_bar, h, s_range)
        self.tau_min, self.tau_max = tau_min, tau_max
        self.set_rates(A_PROBE, A_PROBE, self.a_brake, self.a_brake)
        self._period = max(1, round(BLOCK / h))
        self.margins = Margins(self._period * h)
        self._count = self._period  # steps to the next sample
        self._started = self._learning = False
        self._sd_sampled = 0.0
        # Moments of the drift fit: weight, s, s^2, sd, sd^2, s sd, r_i, s r_i, sd r_i (decaying with the distance
        # travelled).
        self._dw = self._ds = self._dss = self._dv = self._dvv = self._dsv = 0.0
        self._dr = [0.0, 0.0, 0.0]
        self._dsr = [0.0, 0.0, 0.0]
        self._dvr = [0.0, 0.0, 0.0]
        self._s_last = 0.0
        self._drift: list[float] | None = None  # d r_i / ds fitted on s alone
        self._drift_held: list[float] | None = None  # d r_i / ds fitted with r_i's change with sd
        self._speed_share = [0.0, 0.0, 0.0]  # d r_i / d sd, the last one the samples could tell apart from the drift
        self._planned: tuple[float, tuple[str, int]] | None = None
        self._at_edge: tuple[float, tuple[str, int]] | None = None
        self._share = 1.0  # of the path accelerations, set near rest (:meth:`_rate_share`)
        self._hard = 0.0  # step 8's deceleration (0: none)
        self._due = 0.0  # the direction of a hard stop under way (step 8; 0: none)
        self._x_ref = 0.0  # the path acceleration the loops have settled to (step 10)
        self._x_smooth = 1.0 - math.exp(-BLOCK / T_XREF)
        self._env_near = False  # the braking toward the end ahead due within T_COAST (step 10)
        self._coasting = False  # held from speeding up until the braking starts (step 10)
        self._fast = True  # may the path speed up beyond the edge rule's rate (no effort near a bound since rest)

    def _learn(self, tau: Triple) -> None:
        """Once per BLOCK: a sample for the estimator (the path acceleration over the period and the effort applied
        over its last step: the efforts change slowly but in the loops' settling, which the fit skips), and the
        braking plan it allows."""
        n = self._period
        # The reference's path acceleration: the loops hold the tool within hundredths of a millimetre of it, and
        # unlike the joints' measured rates it does not carry their coordination transients (a fit on the measured
        # one read joint 1's slope on slide.toml as 31 instead of 50 N m s^2/rad; on the reference it is 49.9).
        sd = self.state.sd
        x = (sd - self._sd_sampled) / (n * self.h)
        est = self.margins
        if est.m is None and sd == 0.0 and self._sd_sampled == 0.0:
            est.start(tau, self.state.s)  # still at the rest it starts from: the latest holding efforts are that rest
        else:
            est.update(x, tau, self.state.s, self._drift_held or self._drift)
        self._sd_sampled = sd
        self._count = n
        self._measure_drift(est.r)
        self._plan(est, tau)
        self._settle_window(x)
        # The end the path stands at stays its edge until it moves away: at rest the holding ends are planned again
        # from the resting efforts, a little farther than the end the moving path was stopped at (acceptance case
        # 329 stopped short of its out-of-reach target and reported no edge).  A saturated joint that holds the path
        # near rest is an edge too: the actuator cannot take the arm farther (case 195, a Lift at 87 kg stopped
        # 13 mm short of its kinematic edge by joint 1 at its bound).
        planned, st = self._planned, self.state
        if planned is not None and abs(st.s - planned[0]) <= AT_EDGE:
            self._at_edge = planned
        elif st.i_star and abs(st.sd) < V_PLAN * self.s_bar:
            self._at_edge = (st.s, (_MOVE, st.i_star - 1))
        elif self._at_edge is not None and abs(st.s - self._at_edge[0]) > AT_EDGE:
            self._at_edge = None

    def _measure_drift(self, r: list[float] | None) -> None:
        """d r_i / ds over the last DRIFT_DS of path (None until the samples spread over DRIFT_SPREAD), two ways:
        by least squares of r_i on s alone, and of r_i on s and sd together (r_i carries the velocity terms,
        friction, centrifugal and Coriolis, as well as the holding effort, and while the path speeds up along s a
        fit on s alone reads their growth as drift).  Where s and sd move together too closely to be told apart
        (SPEED_APART) the second keeps the last d r_i / d sd and fits the drift on s alone to r_i less that share.
        :meth:`_reading` says which of the two the plan uses."""
        if r is None:
            return
        s, v = self.state.s, self.state.sd
        f = math.exp(-abs(s - self._s_last) / DRIFT_DS)
        self._s_last = s
        self._dw = f * self._dw + 1.0
        self._ds = f * self._ds + s
        self._dss = f * self._dss + s * s
        self._dv = f * self._dv + v
        self._dvv = f * self._dvv + v * v
        self._dsv = f * self._dsv + s * v
        for i in range(3):
            self._dr[i] = f * self._dr[i] + r[i]
            self._dsr[i] = f * self._dsr[i] + s * r[i]
            self._dvr[i] = f * self._dvr[i] + v * r[i]
        w = self._dw
        mean_s, mean_v = self._ds / w, self._dv / w
        var = self._dss / w - mean_s * mean_s
        if var < DRIFT_SPREAD * DRIFT_SPREAD:
            return
        var_v = self._dvv / w - mean_v * mean_v
        cov = self._dsv / w - mean_s * mean_v
        det = var * var_v - cov * cov
        cov_s = [self._dsr[i] / w - mean_s * self._dr[i] / w for i in range(3)]
        self._drift = [cov_s[i] / var for i in range(3)]
        if var_v > 0.0 and det >= SPEED_APART * var * var_v:
            cov_v = [self._dvr[i] / w - mean_v * self._dr[i] / w for i in range(3)]
            self._drift_held = [(var_v * cov_s[i] - cov * cov_v[i]) / det for i in range(3)]
            self._speed_share = [(var * cov_v[i] - cov * cov_s[i]) / det for i in range(3)]
        else:
            c = self._speed_share
            self._drift_held = [(cov_s[i] - c[i] * cov) / var for i in range(3)]

    def _hold_end(self, i: int, d: float, r: float, drift: float | None) -> float:
        """How far (path units, in direction d) joint i's effort r can drift before it reaches its bound less the
        reserve: along the measured drift, or until it is measured the worst it may be, toward the nearer bound at
        DRIFT_PRIOR of the range per unit path and within X_PRIOR (negative: already past it)."""
        lo, hi = self.tau_min[i], self.tau_max[i]
        keep = RESERVE * (hi - lo)
        if drift is None:
            return min(X_PRIOR, min(hi - keep - r, r - lo - keep) / (DRIFT_PRIOR * (hi - lo)))
        g = d * drift
        if g > 0.0:
            return (hi - keep - r) / g
        if g < 0.0:
            return (r - lo - keep) / -g
        return math.inf

    def _reading(self, i: int, d: float, r: float, sd: float) -> tuple[float, float | None, float]:
        """Joint i's holding effort here, its drift and its holding end in direction d, from the reading of the
        drift fit (:meth:`_measure_drift`) that ends the path sooner: the effort r as it is with the drift on s
        alone, or r less its velocity terms with the drift fitted with them.  The second is right once s and sd
        have been told apart: on acceptance case 251 (a Slide at 130 kg) joint 1's effort fell 35 N m short of
        its holding effort at sd = 0.4 rad/s and the fit on s alone read the drift as 265 N m/rad where the
        holding effort's is 560; the arm fell.  But it is no surer than the samples it is fitted to: on case 85
        the loops' transients at the start read as a speed share of 1000 N m s/m and a drift of the wrong sign,
        and the arm fell there instead.  Which is which the rule cannot tell, so it takes the nearer end."""
        drift = self._drift
        g = drift[i] if drift is not None else None
        end = self._hold_end(i, d, r, g)
        held = self._drift_held
        if held is not None:
            r_held = r - self._speed_share[i] * sd
            end_held = self._hold_end(i, d, r_held, held[i])
            if end_held < end:
                return r_held, held[i], end_held
        return r, g, end

    def _set_end(self, end: float, d: float, why: tuple[str, int]) -> None:
        """The end the path brakes to in direction d, and why (for :attr:`edge`: the nearer of the two stays)."""
        if d > 0.0:
            self._hi_end = end
        else:
            self._lo_end = end
        s = self.state.s
        if self._planned is None or abs(end - s) < abs(self._planned[0] - s):
            self._planned = (end, why)

    def _rate_share(self, r: list[float]) -> float:
        """Step 7 of the module docstring: the share of the path accelerations that keeps the loops' swing within
        the room each effort r_i has to its nearer bound (less the reserve)."""
        swing = self.margins.swing
        f = 1.0 if swing is None else TIGHT_MAX
        for i in range(3):
            span = self.tau_max[i] - self.tau_min[i]
            room = min(self.tau_max[i] - r[i], r[i] - self.tau_min[i]) - RESERVE * span
            # until a swing is measured, the room alone: the full share at TIGHT_ROOM of the range
            need = TIGHT_ROOM * span if swing is None else swing[i] * self.a_rate
            if need > 0.0:
                f = min(f, room / need)
        return max(TIGHT_MIN, f)

    def _room_rate(self, m: Sequence[float], m_peak: Sequence[float], r: Sequence[float], sd: float) -> float:
        """Step 9: the path acceleration (up to A_HARD) that every joint's room to its reserve allows while the path
        speeds up in its direction of motion (either way at rest): speeding up at a in direction d moves tau_i from
        r_i by d m_i a, judged at the largest slope fitted, m_peak_i."""
        lim = A_HARD
        for d in (1.0,) if sd > 0.0 else (-1.0,) if sd < 0.0 else (1.0, -1.0):
            for i in range(3):
                lo, hi = self.tau_min[i], self.tau_max[i]
                span = hi - lo
                if abs(m[i]) < M_MIN * span:
                    continue
                keep = RESERVE * span
                room = hi - keep - r[i] if d * m[i] > 0.0 else r[i] - lo - keep
                x = room / m_peak[i]
                if x < lim:
                    lim = x
        return lim

    def _settle_window(self, x: float) -> None:
        """Step 10: with the share set at rest below 1 (and no hard stop under way), the next path acceleration
        within share A_RATE of the one the loops have settled to (the low-pass x_ref of the last ones, ``x`` the
        latest): a reversal first ends the speed-up (or the braking) and then ramps, instead of making both
        changes at once.  Not where the braking toward the end ahead is due: the coast has brought the path there
        with x_ref near 0, and the envelope must be followed (and near rest, where stopping at the end needs more
        than the share's deceleration, the braking is not held to it either)."""
        self._x_ref += self._x_smooth * (x - self._x_ref)
        if self._share < 1.0 and self._hard == 0.0 and not self._env_near:
            big = self._share * self.a_rate
            up, down = self._x_ref + big, big - self._x_ref
            h = self.h
            if self._dv_up > up * h:
                self._dv_up = up * h if up > 0.0 else 0.0
            if self._dv_down > down * h:
                self._dv_down = down * h if down > 0.0 else 0.0

    def _ramp(self, rate: float, along: float, floor: float) -> float:
        """Step 9: the speed-up rate ``rate`` ramped in beyond ``floor`` (the edge rule's full rate, or STEP_SHARE of
        the room, if that is more): from the path acceleration along the motion, ``along`` (or the floor, if that is
        more), up by at most JERK per second and by the distance to ``rate`` over T_RAMP.  The edge rule's full
        rate, not the share's part of it: from that part, heavy paths whose share of a sample rose a little above
        the one set at rest were ramped where they had stepped, and acceptance case 394 (a Slide at 128 kg) went
        another way from there, its wrist at its bound dragged ahead (504 mm)."""
        start = along if along > floor else floor
        if rate <= start:
            return rate
        rise = min(JERK * BLOCK, (rate - start) * BLOCK / T_RAMP)
        return rate if rate <= start + rise else start + rise

    def _plan(self, est: Margins, tau: Triple) -> None:
        """Step 1 of the module docstring: the end ahead and the deceleration the envelope plans toward it."""
        a, a_rate = self.a_brake, self.a_rate
        sd = self.state.sd
        m_fit, r_fit = est.m, est.r
        assert r_fit is not None  # the fit starts from the rest before the first sample
        # Near rest only: set while the path moves, a share that fell shrank the braking envelopes under it (with
        # the share set every sample, 78 acceptance cases were lost, most into end stops at the edges).
        near = abs(sd) < V_PLAN * self.s_bar
        # this sample's share: the faster speed-up's rate and step 8's check; neither needs it where both are barred
        share = self._rate_share(r_fit) if near or self._fast or self._share >= 1.0 else 0.0
        if near:
            self._share, self._fast = share, True
            if est.swing is None:
                est.roomy = share >= 1.0  # judged before any swing was measured
        f = self._share
        g = f if f < 1.0 else 1.0  # slowing down and braking: no harder than the edge rule
        # Speeding up beyond the edge rule's rate on the share of every sample, the swing measured so far: set near
        # rest, the share of the first, small swings held a Move at 89 kg at twice the rate after its swings had
        # grown fivefold, and it fell (acceptance case 66).  And not again until the path has come near rest, once
        # an applied effort has been within its reserve of a bound: a start transient read joint 3 of a Move at
        # 125 kg 40 N m farther from its bound than it was, at its bound, and the wrist was dragged ahead (case
        # 377, 256 mm).  (The share of the applied efforts instead changed the rate every sample with the loops'
        # swing, and lost five cases.)  Not counting an effort at its reserve while the path speeds up (a lagging
        # joint, eq. 6), case 377 ran away again.
        for i in range(3):
            keep = RESERVE * (self.tau_max[i] - self.tau_min[i])
            if tau[i] >= self.tau_max[i] - keep or tau[i] <= self.tau_min[i] + keep:
                self._fast = False
        a, a_up, a_rate = g * a, (share if self._fast and share > g else g) * a_rate, g * a_rate
        floor = self.a_rate  # step 9: the speed-up steps at once up to here, and is ramped in beyond
        if m_fit is not None and self._fast and share > g:  # step 9: faster within the room
            room_rate = self._room_rate(m_fit, est.m_peak, r_fit, sd)
            a_up = min(a_up, room_rate if room_rate > a_rate else a_rate)
            step = STEP_SHARE * room_rate
            if step > floor:
                floor = step
        # The slope fit needs an excitation in proportion: at the full VAR_MIN slowed paths never learned their
        # slopes (cases 143, 329: Moves at 114-116 kg that fell without braking lines).
        est.var_min = VAR_MIN * g * g
        # Speeding up away from rest gently until the slopes are learned; slowing down toward it as the edge rule.
        # Gently only where a joint has little room at the start: where the room alone (before any swing was
        # measured) left every joint room for the edge rule's rate, the path starts at that rate, and the start,
        # ~30 ms at A_PROBE, is a large part of a short path's time (the edge rule runs there at A_RATE throughout).
        if m_fit is None:
            # and, where a joint has less room than the full share needs, no faster than V_PROBE s_bar
            capped = f < 1.0 and abs(sd) >= max(V_PROBE * self.s_bar, math.sqrt(2.0 * a * X_PROBE))
            away = 0.0 if capped else (self.a_rate if est.roomy and f >= 1.0 else A_PROBE * g)
        else:
            away = a_up
        up = away if sd >= 0.0 else a_rate
        down = away if sd <= 0.0 else a_rate
        self._lo_end, self._hi_end = self._base_lo, self._base_hi
        self._planned = None
        s = self.state.s
        if near:
            self._env_near = self._coasting = False
            if sd == 0.0 and self._hard > 0.0:
                # At rest after a hard stop (step 8) the slopes are learned again from this rest, as at the start:
                # fitted on, the braking's samples against the rest read joint 1's slope on acceptance case 321 (a
                # Slide at 122 kg) as -451 for -107 N m s^2/rad, the loops' swing at the next start as 804 N m per
                # rad/s^2 for 136, and the share that followed (0.57) could not stop the path before joint 3's
                # holding end: it ran away.
                est.relearn()
                self._hard = 0.0
            # Near rest the braking estimates say little, but where the arm can still be held does not depend on the
            # speed: the holding ends are planned both ways from the efforts now.  Kept from the last plan instead,
            # an end that a transient had put at the start held a 39 kg Lift there for good (acceptance case 458);
            # dropped, the path crept on at V_PLAN s_bar past where joint 1 could hold the arm (cases 43, 120).
            for d in (1.0, -1.0):
                base = self._base_hi if d > 0.0 else self._base_lo
                reach = d * (base - s) if math.isfinite(base) else math.inf
                end_x, i = min((self._reading(j, d, r_fit[j], sd)[2], j) for j in range(3))
                if 0.0 < reach and end_x < reach:
                    self._set_end(s + d * max(end_x, 0.0), d, (_HOLD, i))
            # The share set here may fall as the path comes to rest: the path still stops at the end it is braking
            # to, decelerating as hard as that needs (up to the edge rule's A_BRAKE).  Slowed at the fallen share
            # instead, Slides at 1.5 rad/s ran past their kinematic edges into the end stops (acceptance cases 345,
            # 473: from 0.74 to 0.33 rad/s^2 at 0.07 rad/s, 4 mrad before the edge).
            b_hi = b_lo = a
            if sd != 0.0:
                x = self._hi_end - s if sd > 0.0 else s - self._lo_end
                top = self.a_brake if self._hard < self.a_brake else self._hard  # or as hard as step 8 braked
                need = top if x <= 0.0 else min(top, sd * sd / (2.0 * x))
                if sd > 0.0 and need > a:
                    b_hi, down = need, max(down, need)
                elif sd < 0.0 and need > a:
                    b_lo, up = need, max(up, need)
                # the braking is due: step 10's window must not hold it back either
                self._env_near = need > a
            # step 9: a speed-up beyond the edge rule's rate ramped in, either way from rest
            if sd >= 0.0:
                up = self._ramp(up, est.x_last, floor)
            if sd <= 0.0:
                down = self._ramp(down, -est.x_last, floor)
            self.set_rates(down, up, b_hi, b_lo)
            return
        d = 1.0 if sd > 0.0 else -1.0
        base = self._base_hi if d > 0.0 else self._base_lo
        reach = d * (base - s) if math.isfinite(base) else math.inf
        if reach <= 0.0:  # past the end: the edge-aware envelope brings the path back, as hard as it braked
            b = a if self._hard < a else self._hard
            self._env_near, self._coasting = True, False
            self.set_rates(max(down, b), max(up, b), b, b)
            return
        # A hard stop the path relies on (step 8) keeps its deceleration until rest: ended by a nearer end in
        # mid-stop, the path slowed at the edge rule's 2 rad/s^2 from 1 rad/s and ran 0.2 rad past its target
        # (acceptance case 400, a Slide at 46 kg).
        hard = self._hard if self._due == d else 0.0
        self._hard = 0.0
        # Step 8 may start: toward a target (no kinematic edge that way) with room for every joint's swing, by the
        # share set at rest and by this sample's (the swings measured since and the efforts now).  On the share at
        # rest alone, acceptance case 464 (a Move at 111 kg) braked hard after joint 1's swing had grown from 84 to
        # 291 N m per unit (this sample's share 0.64), joint 3 hit its bound, the path stopped 32 mm short and the
        # arm crept on too slowly to reach its target.  A joint at its bound while the path cruises leaves no room,
        # so this sample's share also bars the hard stop there (lift_1ms with its fixed tuned gains: 3.57 mm off the
        # path; 8.2 mm without the check).  The speed-up's bar above (an effort at its reserve since rest) is not
        # used here: joint 1 of lift_fast at 130 kg touches its reserve while the path speeds up (a lagging joint,
        # eq. 6), and with that bar the path braked at the edge rule's 2 m/s^2 (0.817 s to the target; 0.665 s).
        may_start = (
            f >= 1.0
            and share >= HARD_SHARE
            and est.swing is not None
            and math.isfinite(reach)
            and (self._edge_hi is None if d > 0.0 else self._edge_lo is None)
        )
        end_x, why = reach, (0, 0)
        # Per joint (i, D_i to the reserve, D_i now to the swing, D_i to the swing, dD_i/dx): the deceleration a
        # joint gives as the path stops is judged from its holding effort, the one it gives now from its effort now.
        lines = []
        rooms = []
        for i in range(3):
            lo, hi = self.tau_min[i], self.tau_max[i]
            span = hi - lo
            keep = RESERVE * span
            # Until the slopes are learned the holding ends still count (they need r_i alone); the braking lines
            # wait for m_i.  A Slide on a slow stick ramp (acceptance case 64, 117 kg) never learned them, was never
            # planned, and ran on past where joint 1 could hold the arm.
            r, g, end_hold = self._reading(i, d, r_fit[i], sd)
            m = m_fit[i] if m_fit is not None else 0.0
            if end_hold < end_x:
                end_x, why = max(end_hold, 0.0), (_HOLD, i)
            if abs(m) < M_MIN * span:
                continue
            # Braking at D moves tau_i by -d m_i D: toward hi if -d m_i > 0, else toward lo.  Where the path can
            # still stop is judged to the reserve; how hard it plans to brake, to the swing.
            swing = max(keep, min(SWING * span, SWING_ACC * abs(m)))
            if -d * m > 0.0:
                room, room_swing, room_now = hi - keep - r, hi - swing - r, hi - swing - r_fit[i]
            else:
                room, room_swing, room_now = r - lo - keep, r - lo - swing, r_fit[i] - lo - swing
            if g is not None:  # the braking room shrinks as r_i drifts toward that side
                shrink = d * g if -d * m > 0.0 else -d * g
            else:  # not measured yet: the braking room gone within X_PRIOR, shrinking at DRIFT_PRIOR at least
                shrink = max(room / X_PRIOR, DRIFT_PRIOR * span)
            k = 1.0 / abs(m)
            lines.append((i, room * k, room_now * k, room_swing * k, shrink * k))
            # Step 8 brakes by the largest |m_i| fitted since the slopes were learned, not the latest: along a ramped
            # stick x, s and sd grow together and the fit of acceptance case 48 (a Move at 71 kg) read joint 1's slope
            # as -38 N m s^2/m where it had been -101 and grew to -90..-144 as the path braked; at KAPPA_HARD 0.8 the
            # path braked late at 4.1 m/s^2, joint 1 saturated and the arm ran away.
            if may_start:  # |m_i|, the room to the reserve from the effort now and from the holding effort, shrink
                now_keep = hi - keep - r_fit[i] if -d * m > 0.0 else r_fit[i] - lo - keep
                rooms.append((i, est.m_peak[i], now_keep, room, shrink))
        for i, b0, _, _, slope in lines:
            if slope > 0.0:
                x_min = (b0 - D_MIN) / slope  # where this joint's braking falls to D_MIN
                if x_min < end_x:
                    end_x, why = max(x_min, 0.0), (_BRAKE, i)
        d0 = d1 = math.inf
        for _, _, now, c0, slope in lines:
            if now < d0:
                d0 = now
            b1 = c0 - slope * end_x
            if b1 < d1:
                d1 = b1
        if not math.isfinite(end_x):
            d1 = d0
        planned = max(0.5 * KAPPA * (max(d0, 0.0) + max(d1, 0.0)), D_MIN)
        brake = min(a, planned)
        if end_x < reach:
            self._set_end(s + d * end_x, d, why)
        elif rooms:
            # Step 8: toward a target, with room for every joint's swing, as hard as the room and the overshoot allow.
            # A hard stop under way brakes harder only as far as the room allows from a path acceleration of 0: on
            # the envelope of a harder deceleration the path would stop short, so it first stops braking (a change
            # of its acceleration back to 0) and then brakes harder.  Raised as though it went from the deceleration
            # under way to the harder one at once, lift_fast at 130 kg braked at 11, 14.5 and then 15.7 m/s^2 within
            # 25 ms, joint 1 swung from its upper bound to its lower one and back and joint 3 reached its bound; so
            # raised only once the loops had settled, acceptance case 396 (a Slide at 42 kg) drove joints 1 and 3
            # into their bounds in the pause and left the path by 3.8 mm; never raised, the traversal median rose
            # from 1.43 to 1.50.
            fresh = _hard_brake(rooms, est.overshoot, d * est.x_last if hard == 0.0 else 0.0, end_x)
            if fresh > hard:
                hard = A_HARD if fresh > A_HARD else fresh
        if hard > brake:
            # The path relies on the hard braking once the plan's own could no longer stop it before the end: from
            # then on it is kept (hard = the last one), even where the next sample would not start it (an effort
            # came within its reserve in the braking's first swing: acceptance case 200, a Slide at 91 kg, was left
            # 0.016 rad from its target at 0.42 rad/s and ran into an end stop).
            x = end_x - 2.0 * abs(sd) * BLOCK
            self._due = d if sd * sd >= 2.0 * brake * x else 0.0
            brake = self._hard = hard
            # once the braking is due (within two samples of path), the path may slow that fast: at the edge rule's
            # rate instead the envelope outran it and the path ran past the target
            if sd * sd >= 2.0 * brake * x:
                if d > 0.0:
                    down = max(down, HARD_RATE * brake)
                else:
                    up = max(up, HARD_RATE * brake)
        else:
            self._due = 0.0
        # The plan brakes early enough for the deceleration it expects; the braking itself asks for as much as the
        # edge-aware rule does, and a joint that cannot give it sets the path (eqs. 6-10): limiting it to the
        # estimate instead carried a released Move on into the configurations joint 1 could not hold.
        # Speeding up is held to ACC_PER_BRAKE times that deceleration: the slopes drift along the path and the fit
        # only sees it when the acceleration changes, so the faster the path got on the way out the more the plan
        # relied on stale slopes when it had to stop (acceptance case 81: a Move at 111 kg sped up at 2 m/s^2 with
        # 0.4 m/s^2 planned to brake; joint 1's slope had grown from 180 to 250 by then and the arm fell).
        # The cap is taken from the plan's deceleration before it is capped at the edge rule's (step 9): until the
        # drift is known (~10 mm of path) the plan brakes at that rate, and the cap held lift_fast at 4 m/s^2 there.
        cap = ACC_PER_BRAKE * (brake if brake > planned else planned)
        cap = self._ramp(min(cap, up if d > 0.0 else down), d * est.x_last, floor)  # and ramped in (step 9)
        # Step 10: with the share below 1, a path speeding up stops doing so T_COAST before its braking is due, and
        # coasts until it brakes: from speeding up straight to braking, the loops swing on both changes at once.
        self._env_near = sd * sd >= 2.0 * brake * (end_x - abs(sd) * T_COAST)
        self._coasting = (
            f < 1.0
            and self._hard == 0.0
            and self._env_near
            and (self._coasting or d * self._x_ref >= COAST_FROM * f * self.a_rate)
        )
        if self._coasting:
            cap = 0.0
        if d > 0.0:
            self.set_rates(down, min(up, cap), brake, a)
        else:
            self.set_rates(min(down, cap), up, a, brake)

    @property
    def edge(self) -> Edge | None:
        kinematic = super().edge
        if kinematic is not None or self._at_edge is None:
            return kinematic
        end, (kind, i) = self._at_edge
        if abs(self.state.s - end) > AT_EDGE:
            return None
        return Edge(end, f"joint {i + 1} could not {kind} the arm beyond it (its effort near its bound)")

    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        # Every communication step (the co-simulation's hot path): a countdown, and the rule's own step called
        # unbound (super() would build a proxy object per call).
        if self._learning:
            self._count -= 1
            if self._count == 0:
                self._learn(tau)
        elif self._started:
            # The effort applied over the path's first step is the holding effort the PIDs' integrators start
            # from (the FMU reports none before a first step): the rest the fit starts at.
            self.margins.start(tau, self.state.s)
            self._learning = True
        else:
            self._started = True
        return _edge_step(self, alpha, q, qd, saturated, tau)


def _hard_brake(
    rooms: Sequence[tuple[int, float, float, float, float]], over: Sequence[float], x_along: float, end_x: float
) -> float:
    """Step 8: the deceleration D toward an end end_x ahead that keeps every joint within its reserve, the loops'
    overshoot included.  Braking at D from the path acceleration x_along (in the direction of motion) moves tau_i by
    |m_i| D toward the bound on the braking side and the loops carry it up to over_i (D + x_along) beyond, so joint
    i allows D <= (room_i - over_i x_along) / (|m_i| + over_i); judged from the effort now at the start and from
    the holding effort, its room shrunk by the drift, at the end; KAPPA_HARD of the mean of the two (the trapezoid
    of step 1).  ``rooms``: per joint (i, the largest |m_i| fitted, room now, holding room, shrink per unit path)."""
    d_now = d_end = math.inf
    for i, m, now, room, shrink in rooms:
        w = over[i]
        d_now = min(d_now, (now - w * x_along) / (m + w))
        d_end = min(d_end, (room - shrink * end_x - w * x_along) / (m + w))
    return KAPPA_HARD * 0.5 * (max(d_now, 0.0) + max(d_end, 0.0))


_edge_step = EdgeAware.step
