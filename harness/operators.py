"""Operator families: how people push the joystick, as parameterised alpha(t) profiles for sweeps.

A sweep proves the controller against operators, not against one recorded input.  Each family here turns a few
parameters into a :class:`harness.joystick.PiecewiseLinear` profile of one mode, with the stick pushed in the
direction ``direction`` (+1 or -1: toward a target ahead or behind) at deflection ``amplitude``.  Every family
ends with the stick released (alpha = 0) for ``rest`` >= :data:`MIN_REST` s, so every case has time to come to
rest and a verdict on "at rest" is fair.  Times are in s; a jump of the stick is a ramp of :data:`JUMP` s, far
below any communication step the harness runs.

* ``ramp``: 0 -> amplitude over ``t_ramp``, held for ``hold``, released.
* ``step``: on at once, held for ``hold``, released at once.
* ``release_press``: ramped on, held ``hold`` / 2, released at once for ``gap``, pressed again at once and held
  ``hold`` / 2, released (the operator lets go midway and presses again).
* ``reversal``: ramped on, held ``hold`` / 2, ramped to the opposite deflection over ``t_ramp``, held ``hold`` / 2,
  released.
* ``oscillation``: amplitude sin(2 pi frequency t) for ``periods`` periods (``POINTS_PER_PERIOD`` points a period;
  ``direction`` sets the sign of the first half-period), then released.
* ``random_walk``: a seeded random walk of the stick: every ``dt`` s a normal increment of standard deviation
  ``sigma`` sqrt(dt), the stick kept in [-amplitude, amplitude], for ``hold`` s, then released over ``t_ramp``.
  The same ``seed`` gives the same walk (numpy's PCG64).

A sweep that leaves ``hold`` out computes it from the target distance and s_bar (harness.sweep.spec); here it is
a number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .joystick import PiecewiseLinear

__all__ = ["FAMILIES", "JUMP", "MIN_REST", "Operator"]

MIN_REST = 1.0
"""Every family ends with the stick released for at least this long (s)."""
JUMP = 1e-6
"""How long a jump of the stick takes (s): strictly increasing breakpoints, a step for any step >= 1e-5 s."""
POINTS_PER_PERIOD = 32
MAX_TIME = 1e4
"""The longest any time of an operator may be, and its oscillation (s): a run has at most 1e6 steps (1000 s at
1 ms), so a longer stick can never be run, and times near 1e300 no longer increase when a jump is added."""
MAX_POINTS = 1_000_000
"""The most breakpoints an oscillation or a random walk may have (periods x POINTS_PER_PERIOD, hold / dt)."""

FAMILIES = ("ramp", "step", "release_press", "reversal", "oscillation", "random_walk")
"""The operator families, by name."""


@dataclass(frozen=True)
class Operator:
    """One operator: a family and its parameters (module docstring); :meth:`profile` gives the stick."""

    family: str
    direction: float = 1.0
    amplitude: float = 1.0
    t_start: float = 0.0
    t_ramp: float = 0.3
    hold: float = 1.0
    gap: float = 0.3
    frequency: float = 1.0
    periods: float = 2.0
    dt: float = 0.05
    sigma: float = 2.0
    seed: int = 0
    rest: float = MIN_REST

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"operator family {self.family!r} is not one of {', '.join(FAMILIES)}")
        self._check_stick()
        self._check_times()
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed = {self.seed!r} must be a non-negative integer")

    def _check_stick(self) -> None:
        """direction 1 or -1, amplitude in (0, 1], neither a boolean."""
        for name in ("direction", "amplitude"):  # True == 1 in Python: a boolean would pass the range checks
            if isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} = {getattr(self, name)!r} must be a number")
        if self.direction not in (1.0, -1.0):
            raise ValueError(f"direction = {self.direction!r} must be 1 or -1")
        if not 0.0 < self.amplitude <= 1.0:
            raise ValueError(f"amplitude = {self.amplitude!r} must be in (0, 1]")

    def _check_times(self) -> None:
        """Every time, rate and spread a finite number >= 0; frequency, periods and dt > 0; rest >= MIN_REST."""
        for name in ("t_start", "t_ramp", "hold", "gap", "frequency", "periods", "dt", "sigma", "rest"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name} = {v!r} must be a finite number")
            if v < 0.0:
                raise ValueError(f"{name} = {v!r} must not be negative")
        for name in ("frequency", "periods", "dt"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be positive")
        if self.rest < MIN_REST:
            raise ValueError(f"rest = {self.rest!r}: every operator ends with the stick released >= {MIN_REST} s")
        for name in ("t_start", "t_ramp", "hold", "gap", "dt", "rest"):
            if getattr(self, name) > MAX_TIME:
                raise ValueError(f"{name} = {getattr(self, name)!r} s is longer than any run ({MAX_TIME:g} s at most)")
        if self.periods / self.frequency > MAX_TIME:
            raise ValueError(f"periods / frequency = {self.periods / self.frequency:g} s is longer than any run "
                             f"({MAX_TIME:g} s at most)")  # fmt: skip
        for name, n in (("periods", POINTS_PER_PERIOD * self.periods), ("hold / dt", self.hold / self.dt)):
            if n > MAX_POINTS:
                raise ValueError(f"{name} gives {n:g} breakpoints, more than {MAX_POINTS}")

    def _points(self) -> list[tuple[float, float]]:
        """The breakpoints (t, alpha) up to the release (the last one at alpha = 0)."""
        a = self.direction * self.amplitude
        t0, tr, hold = self.t_start, max(self.t_ramp, JUMP), self.hold
        fam = self.family
        if fam == "ramp":
            return [(t0, 0.0), (t0 + tr, a), (t0 + tr + hold, a), (t0 + 2 * tr + hold, 0.0)]
        if fam == "step":
            return [(t0, 0.0), (t0 + JUMP, a), (t0 + JUMP + hold, a), (t0 + 2 * JUMP + hold, 0.0)]
        if fam == "release_press":
            t1 = t0 + tr + hold / 2
            t2 = t1 + JUMP + self.gap
            t3 = t2 + JUMP + hold / 2
            return [(t0, 0.0), (t0 + tr, a), (t1, a), (t1 + JUMP, 0.0), (t2, 0.0), (t2 + JUMP, a), (t3, a),
                    (t3 + JUMP, 0.0)]  # fmt: skip
        if fam == "reversal":
            t1 = t0 + tr + hold / 2
            t2 = t1 + tr
            t3 = t2 + hold / 2
            return [(t0, 0.0), (t0 + tr, a), (t1, a), (t2, -a), (t3, -a), (t3 + tr / 2, 0.0)]
        if fam == "oscillation":
            n = max(2, math.ceil(POINTS_PER_PERIOD * self.periods))
            t = np.linspace(0.0, self.periods / self.frequency, n + 1)
            alpha = a * np.sin(2 * math.pi * self.frequency * t)
            alpha[-1] = 0.0
            return [(t0, 0.0), *((t0 + JUMP + float(ti), float(ai)) for ti, ai in zip(t[1:], alpha[1:], strict=True))]
        # random_walk
        rng = np.random.Generator(np.random.PCG64(self.seed))
        n = max(1, math.ceil(hold / self.dt))
        steps = rng.normal(0.0, self.sigma * math.sqrt(self.dt), n)
        alpha = np.empty(n + 1)
        alpha[0] = 0.0
        lim = self.amplitude
        for k in range(n):  # clipped at each step (a stick stops at its end), so not a cumsum
            alpha[k + 1] = min(lim, max(-lim, alpha[k] + self.direction * steps[k]))
        pts = [(t0 + k * self.dt, float(alpha[k])) for k in range(n + 1)]
        return [*pts, (pts[-1][0] + tr, 0.0)]

    def profile(self, mode: str) -> PiecewiseLinear:
        """The stick in ``mode`` over the whole case, the rest included (alpha = 0 after the last point)."""
        pts: list[tuple[float, float]] = []
        for t, a in self._points():
            # hold = 0 or gap = 0 puts two breakpoints of the same value at one time: one of them says it all.
            if pts and t <= pts[-1][0] and a == pts[-1][1]:
                continue
            pts.append((t, a))
        return PiecewiseLinear(mode=mode, points=tuple(pts))

    @property
    def duration(self) -> float:
        """When the case can end: the release plus ``rest``."""
        return self._points()[-1][0] + self.rest

