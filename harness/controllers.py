"""Operational-space control (Fig. 7) and the discrete joint velocity PIDs (Table 5) of the paper.

Both run once per communication step on plain floats: they are in the co-simulation's hot path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .kinematics import Geometry, joint_rates

__all__ = [
    "DEFAULT_STEP",
    "MIN_DERIVATIVE_FILTER",
    "PAPER_GAINS",
    "PAPER_P",
    "JointPIDs",
    "PIDGains",
    "Triple",
    "filter_coefficients",
    "operational_space",
]

Triple = tuple[float, float, float]


def operational_space(
    geom: Geometry, q: Sequence[float], pose: Sequence[float], x_ref: Sequence[float], xd_ref: Sequence[float],
    gain: Sequence[float],
) -> Triple:
    """Joint velocity references qd_ref = J(q)^-1 (xd_ref + P (x_ref - x)) of Fig. 7, P = diag(gain): the
    feedforward xd_ref = dbeta/ds sd of Section 5.1 plus proportional feedback on the tool-pose error."""
    r1, r2, r3 = x_ref
    x1, x2, x3 = pose
    v1, v2, v3 = xd_ref
    p1, p2, p3 = gain
    return joint_rates(geom, q, (v1 + p1 * (r1 - x1), v2 + p2 * (r2 - x2), v3 + p3 * (r3 - x3)))


MIN_DERIVATIVE_FILTER = 1e-3
"""The slowest derivative filter a gains file may ask for, rad/s."""


@dataclass(frozen=True)
class PIDGains:
    """Gains of the three joint velocity PIDs, u = kp e + ki int(e) + kd de/dt with e = qd_ref - qd (Table 5: P, I, D).

    ``derivative_filter`` is the bandwidth N (rad/s) of the first-order filter on the derivative term,
    kd N s / (s + N); ``math.inf`` gives the unfiltered backward difference.  ``anti_windup`` stops integrating
    while the command is beyond an actuator bound and the error would push it further (conditional integration).
    ``derivative_on_measurement`` differentiates -qd instead of e, so a jump of the reference (a switch of the
    path generator, eq. 8) gives no derivative kick.

    The defaults are Table 5's gains with N = 150 rad/s, anti-windup and derivative on measurement: the sampled
    loop at h = 5e-5 s is stable with them over the joint range and payloads 0-130 kg (harness/tuning/loops.py,
    docs/trajectory_generation.md); Table 5's unfiltered derivative is not (spectral radius ~68), nor is N = 500
    for payloads below ~35 kg (radius 1.96 at 0 kg).
    """

    kp: Triple = (50e3, 50e3, 50e3)
    ki: Triple = (50e6, 50e6, 50e6)
    kd: Triple = (500.0, 500.0, 50.0)
    derivative_filter: float = 150.0
    anti_windup: bool = True
    derivative_on_measurement: bool = True

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            values = getattr(self, name)
            if len(values) != 3 or not all(math.isfinite(v) and v >= 0.0 for v in values):
                raise ValueError(f"PID gains {name} = {values!r} must be three finite numbers >= 0")
        if not (self.derivative_filter >= MIN_DERIVATIVE_FILTER):
            raise ValueError(
                f"derivative_filter = {self.derivative_filter!r} must be at least {MIN_DERIVATIVE_FILTER:g} rad/s "
                "(inf: no filter); a slower filter, a time constant over 1000 s, leaves no derivative action in a run"
            )


PAPER_GAINS = PIDGains(derivative_filter=math.inf, anti_windup=False, derivative_on_measurement=False)
"""Table 5 of the paper as printed: unfiltered derivative of the error, no anti-windup (unstable at any h tried)."""

PAPER_P = (0.5, 0.5, 1.0)
"""Table 5's operational-space gain P = diag(0.5, 0.5, 1) of Fig. 7's outer loop (1/s)."""

DEFAULT_STEP = 5e-5
"""The communication step h (s) the default gains are shown stable at (harness/tuning/loops.py)."""


def filter_coefficients(derivative_filter: float, kd: Sequence[float], h: float) -> tuple[float, Triple]:
    """(a, b) of the discrete derivative d_k = a d_{k-1} + b (x_k - x_{k-1}) at step h, per joint: backward Euler
    of kd N s / (s + N), a = 1 / (1 + N h), b = kd (1 - a) / h (N = inf: a = 0, the plain backward difference)."""
    a = 0.0 if math.isinf(derivative_filter) else 1.0 / (1.0 + derivative_filter * h)
    b1, b2, b3 = (d / h * (1.0 - a) for d in kd)
    return a, (b1, b2, b3)


class JointPIDs:
    """The three discrete velocity PIDs at step h (forward-Euler integrator, backward-difference derivative
    through the filter), starting at rest with the integrators at the holding torque ``u0``, so the first
    command holds the arm where it is.

    The state is nine floats in slots (``integral`` and ``derivative`` read them as tuples): :meth:`update` runs
    once per communication step, and plain attributes cost it less than lists rebuilt every step.
    """

    __slots__ = (
        "_D1", "_D2", "_D3", "_I1", "_I2", "_I3", "_a", "_b", "_consts", "_l1", "_l2", "_l3", "_started",
        "gains", "h", "tau_max", "tau_min", "u0",
    )  # fmt: skip

    def __init__(self, gains: PIDGains, h: float, u0: Triple, tau_min: Triple, tau_max: Triple) -> None:
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"controller step h = {h!r} must be a positive number")
        self.gains, self.h, self.u0, self.tau_min, self.tau_max = gains, h, u0, tau_min, tau_max
        self._I1, self._I2, self._I3 = u0
        self._D1 = self._D2 = self._D3 = 0.0
        self._l1 = self._l2 = self._l3 = 0.0
        self._started = False  # no last differentiated signal yet
        self._a, self._b = filter_coefficients(gains.derivative_filter, gains.kd, h)
        # Constants of update, read once (gains, h and bounds are fixed for the controller's life) and packed in
        # one tuple.  ki h is the product that update's ki * h * e starts with, so the integrator step is the same
        # number.
        self._consts = (
            self._a, *self._b, *gains.kp, *(k * h for k in gains.ki), gains.derivative_on_measurement,
            gains.anti_windup, *tau_max, *tau_min,
        )  # fmt: skip

    @property
    def integral(self) -> Triple:
        """The integrator states I_i (the holding torque at the start)."""
        return (self._I1, self._I2, self._I3)

    @property
    def derivative(self) -> Triple:
        """The filtered derivative terms D_i."""
        return (self._D1, self._D2, self._D3)

    def update(self, e1: float, e2: float, e3: float, m1: float = 0.0, m2: float = 0.0, m3: float = 0.0) -> Triple:
        """Commanded efforts for the velocity errors e_i = qd_ref_i - qd_i of this step (m_i = -qd_i when the
        derivative acts on the measurement).

        Per joint i, with d_i the differentiated signal (m_i or e_i) and I, D the integrator and filter states:
        D = a D + b_i (d_i - d_i,last); u_i = kp_i e_i + I + D; I += ki_i h e_i unless the anti-windup holds it
        (u_i at or beyond a bound and the step pushing further).  Written out joint by joint: it runs once per
        communication step.
        """
        (a, b1, b2, b3, kp1, kp2, kp3, k1, k2, k3, on_measurement, anti_windup,
         hi1, hi2, hi3, lo1, lo2, lo3) = self._consts  # fmt: skip
        if on_measurement:
            d1, d2, d3 = m1, m2, m3
        else:
            d1, d2, d3 = e1, e2, e3
        if not self._started:  # the first step's difference is zero
            self._started = True
            self._l1, self._l2, self._l3 = d1, d2, d3
        D1 = a * self._D1 + b1 * (d1 - self._l1)
        D2 = a * self._D2 + b2 * (d2 - self._l2)
        D3 = a * self._D3 + b3 * (d3 - self._l3)
        self._D1 = D1
        self._D2 = D2
        self._D3 = D3
        self._l1 = d1
        self._l2 = d2
        self._l3 = d3
        i1 = self._I1
        i2 = self._I2
        i3 = self._I3
        u1 = kp1 * e1 + i1 + D1
        u2 = kp2 * e2 + i2 + D2
        u3 = kp3 * e3 + i3 + D3
        s1 = k1 * e1
        s2 = k2 * e2
        s3 = k3 * e3
        if anti_windup:
            if (u1 >= hi1 and s1 > 0.0) or (u1 <= lo1 and s1 < 0.0):
                s1 = 0.0
            if (u2 >= hi2 and s2 > 0.0) or (u2 <= lo2 and s2 < 0.0):
                s2 = 0.0
            if (u3 >= hi3 and s3 > 0.0) or (u3 <= lo3 and s3 < 0.0):
                s3 = 0.0
        self._I1 = i1 + s1
        self._I2 = i2 + s2
        self._I3 = i3 + s3
        return u1, u2, u3
