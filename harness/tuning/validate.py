"""The linear loop models against co-simulation with the FMU (harness.plant.Plant + controllers.JointPIDs).

Both run the joint velocity loops alone (no outer loop, qd_ref set directly) from rest at an operating point,
the integrators started at the holding torque (as harness.master.simulate does), the command held over each
communication step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..controllers import JointPIDs, PIDGains
from ..plant import QD, TAU_HOLD, Plant
from .linearise import OperatingPoint
from .loops import controller_matrices, plant_matrices

__all__ = [
    "StepMetrics",
    "cosim_velocity_loops",
    "decay_ratio",
    "linear_reference_step",
    "pulse_response",
    "step_metrics",
]


@dataclass(frozen=True)
class StepMetrics:
    """Rise time (10-90 %, s), overshoot (fraction of the final value) and final value of a step response."""

    rise_time: float
    overshoot: float
    final: float


def step_metrics(t: np.ndarray, y: np.ndarray, final: float | None = None) -> StepMetrics:
    """10-90 % rise time (linear interpolation between samples) and overshoot of y(t) towards ``final`` (default:
    the mean of the last 10 % of y)."""
    y = np.asarray(y, dtype=float)
    yf = float(np.mean(y[-max(1, len(y) // 10):])) if final is None else float(final)

    def crossing(level: float) -> float:
        k = int(np.argmax(y / yf >= level))
        if k == 0:
            return float(t[0])
        f0, f1 = y[k - 1] / yf, y[k] / yf
        return float(t[k - 1] + (level - f0) / (f1 - f0) * (t[k] - t[k - 1]))

    return StepMetrics(crossing(0.9) - crossing(0.1), max(0.0, float(np.max(y / yf)) - 1.0), yf)


def linear_reference_step(
    op: OperatingPoint, gains: PIDGains, h: float, joint: int, amplitude: float, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """(t, qd) of the sampled linear loop (ZOH plant, the discrete PIDs) for a step of ``amplitude`` in joint
    ``joint``'s velocity reference at t = 0; qd is n x 3, sampled at t_k = k h (the master's outputs)."""
    Ap, Bp, Cp = plant_matrices(op, h)
    Ac, Be, Bs, Cc, De, Ds = controller_matrices(gains, h)
    r = np.zeros(3)
    r[joint - 1] = amplitude
    x = np.zeros(6)
    xc = np.zeros(Ac.shape[0])
    qd = np.zeros((n, 3))
    for k in range(n):
        y = Cp @ x
        qd[k] = y
        e = r - y
        sigma = -y if gains.derivative_on_measurement else e
        u = Cc @ xc + De @ e + Ds @ sigma
        xc = Ac @ xc + Be @ e + Bs @ sigma
        x = Ap @ x + Bp @ u
    return np.arange(n) * h, qd


def cosim_velocity_loops(
    gains: PIDGains,
    h: float,
    q: Sequence[float],
    payload: float,
    reference: np.ndarray,
    h_int: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(t, qd) of the FMU co-simulated from rest at q with ``payload`` kg under the joint velocity PIDs, the
    reference ``reference[k]`` (n x 3) at step k; the integrators start at the holding torque."""
    params = {"m_payload": float(payload), "h_int": float(h_int or min(h, 1e-4))}
    params.update({f"q_start[{i + 1}]": float(q[i]) for i in range(3)})
    reference = np.asarray(reference, dtype=float)
    n = len(reference)
    out = np.zeros((n, 3))
    with Plant(parameters=params) as plant:
        r = plant.real
        lo = tuple(plant.get([f"tau_min[{i}]" for i in (1, 2, 3)]))
        hi = tuple(plant.get([f"tau_max[{i}]" for i in (1, 2, 3)]))
        pid = JointPIDs(gains, h, (r[TAU_HOLD], r[TAU_HOLD + 1], r[TAU_HOLD + 2]), lo, hi)  # type: ignore[arg-type]
        for k in range(n):
            qd = (r[QD], r[QD + 1], r[QD + 2])
            out[k] = qd
            ref = reference[k]
            u = pid.update(ref[0] - qd[0], ref[1] - qd[1], ref[2] - qd[2], -qd[0], -qd[1], -qd[2])
            plant.set_tau_cmd(u[0], u[1], u[2])
            plant.step(h)
    return np.arange(n) * h, out


def decay_ratio(qd: np.ndarray) -> float:
    """max |qd| over the last quarter of a run over max |qd| over its first quarter: < 1 a decaying response,
    >= 1 a growing or sustained oscillation."""
    n = len(qd)
    first = float(np.max(np.abs(qd[: n // 4])))
    last = float(np.max(np.abs(qd[-(n // 4):])))
    return last / first if first > 0 else float("inf")


def pulse_response(gains: PIDGains, h: float, op: OperatingPoint, amplitude: float = 1e-3,
                   duration: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Co-simulation of a one-step pulse of ``amplitude`` rad/s (m/s) in every velocity reference at rest at the
    operating point, then zero reference for ``duration`` s."""
    n = max(8, round(duration / h))
    ref = np.zeros((n, 3))
    ref[0] = amplitude
    return cosim_velocity_loops(gains, h, op.q, op.payload, ref, h_int=min(h, 5e-5))
