"""Operational-space control (Fig. 7) and the discrete joint velocity PIDs (Table 5) of the paper.

Both run once per communication step on plain floats: they are in the co-simulation's hot path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from .kinematics import Geometry, joint_rates

Triple = tuple[float, float, float]


def operational_space(
    geom: Geometry, q: Sequence[float], pose: Sequence[float], x_ref: Sequence[float], xd_ref: Sequence[float],
    gain: Sequence[float],
) -> Triple:
    """Joint velocity references qd_ref = J(q)^-1 (xd_ref + P (x_ref - x)) of Fig. 7, P = diag(gain): the
    feedforward xd_ref = dbeta/ds sd of Section 5.1 plus proportional feedback on the tool-pose error."""
    return joint_rates(
        geom,
        q,
        (
            xd_ref[0] + gain[0] * (x_ref[0] - pose[0]),
            xd_ref[1] + gain[1] * (x_ref[1] - pose[1]),
            xd_ref[2] + gain[2] * (x_ref[2] - pose[2]),
        ),
    )


@dataclass(frozen=True)
class PIDGains:
    """Gains of the three joint velocity PIDs, u = kp e + ki int(e) + kd de/dt with e = qd_ref - qd (Table 5: P, I, D).

    ``derivative_filter`` is the bandwidth N (rad/s) of the first-order filter on the derivative term,
    kd N s / (s + N); ``math.inf`` gives the unfiltered backward difference.  ``anti_windup`` stops integrating
    while the command is beyond an actuator bound and the error would push it further (conditional integration).
    ``derivative_on_measurement`` differentiates -qd instead of e, so a jump of the reference (a switch of the
    path generator, eq. 8) gives no derivative kick.

    The defaults are Table 5's gains with N = 150 rad/s, anti-windup and derivative on measurement: the sampled
    loop at h = 5e-5 s is stable with them over the joint range and payloads 0-130 kg (harness/stability.py,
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
        if not (self.derivative_filter > 0.0):
            raise ValueError(f"derivative_filter = {self.derivative_filter!r} must be positive (inf: no filter)")


PAPER_GAINS = PIDGains(derivative_filter=math.inf, anti_windup=False, derivative_on_measurement=False)
"""Table 5 of the paper as printed: unfiltered derivative of the error, no anti-windup (unstable at any h tried)."""

DEFAULT_STEP = 5e-5
"""The communication step h (s) the default gains are shown stable at (harness/stability.py)."""


@dataclass
class JointPIDs:
    """The three discrete velocity PIDs at step h (forward-Euler integrator, backward-difference derivative
    through the filter), starting at rest with the integrators at the holding torque ``u0``, so the first
    command holds the arm where it is."""

    gains: PIDGains
    h: float
    u0: Triple
    tau_min: Triple
    tau_max: Triple
    integral: list[float] = field(init=False)
    derivative: list[float] = field(init=False)
    last_error: list[float] | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        if not (self.h > 0.0 and math.isfinite(self.h)):
            raise ValueError(f"controller step h = {self.h!r} must be a positive number")
        self.integral = list(self.u0)
        self.derivative = [0.0, 0.0, 0.0]
        n = self.gains.derivative_filter
        # Discrete filter d_k = a d_{k-1} + b (e_k - e_{k-1}): backward Euler of kd N s / (s + N).
        self._a = 0.0 if math.isinf(n) else 1.0 / (1.0 + n * self.h)
        self._b = [d / self.h * (1.0 - self._a) for d in self.gains.kd]

    def update(self, e1: float, e2: float, e3: float, m1: float = 0.0, m2: float = 0.0, m3: float = 0.0) -> Triple:
        """Commanded efforts for the velocity errors e_i = qd_ref_i - qd_i of this step (m_i = -qd_i when the
        derivative acts on the measurement)."""
        g = self.gains
        if g.derivative_on_measurement:
            d1, d2, d3 = m1, m2, m3
        else:
            d1, d2, d3 = e1, e2, e3
        last = self.last_error if self.last_error is not None else [d1, d2, d3]
        errors = (e1, e2, e3)
        dsig = (d1, d2, d3)
        out = [0.0, 0.0, 0.0]
        a = self._a
        for i in range(3):
            e = errors[i]
            self.derivative[i] = a * self.derivative[i] + self._b[i] * (dsig[i] - last[i])
            u = g.kp[i] * e + self.integral[i] + self.derivative[i]
            out[i] = u
            step = g.ki[i] * self.h * e
            if g.anti_windup and ((u >= self.tau_max[i] and step > 0.0) or (u <= self.tau_min[i] and step < 0.0)):
                step = 0.0
            self.integral[i] += step
        self.last_error = [d1, d2, d3]
        return out[0], out[1], out[2]
