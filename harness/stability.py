"""Stability of the sampled closed loop: FMU linearised, ZOH-discretised at h, closed by the discrete PIDs and Fig. 7.

The continuous plant xdot = f(x, tau), x = (q, qd), is linearised at rest at a configuration q with the holding
torque applied, through the FMU's Model Exchange interface (its exact directional derivatives, via
:mod:`harness.tuning.linearise`: the dynamics of the co-simulation, not a re-derivation).  The ZOH discretisation
and the closed-loop matrix live in :mod:`harness.tuning.loops`; this module keeps the original interface.

The co-simulation holds the command
over each communication step, so the plant seen by the controller is its zero-order-hold discretisation
(A_d, B_d) = (e^{A h}, int_0^h e^{A t} dt B).

The controller is closed exactly as :class:`harness.controllers.JointPIDs` and :func:`harness.master.simulate`
run it, linearised about a fixed reference x_ref (a regulation point, the path at rest):

* outer loop (Fig. 7): qd_ref = J(q)^-1 P (x_ref - x) ~= -J^-1 P J dq =: -K dq;
* e_k = qd_ref,k - qd_k;  u_k = kp e_k + I_k + D_k;  I_{k+1} = I_k + ki h e_k  (forward Euler);
* D_k = a D_{k-1} + b (sigma_k - sigma_{k-1}),  a = 1 / (1 + N h),  b = kd (1 - a) / h,  sigma = e or -qd;
* x_{k+1} = A_d x_k + B_d u_k.

The closed-loop state is z = (dq, dqd, I, D_{k-1}, sigma_{k-1}) (15 states); the loop is stable iff the spectral
radius of its transition matrix is < 1.  Anti-windup does not act in the linear region, so it does not enter.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .controllers import PAPER_P, PIDGains
from .kinematics import jacobian
from .tuning.linearise import Linearizer
from .tuning.loops import closed_loop_matrix, zoh

__all__ = [
    "PAPER_P",
    "LinearisedPlant",
    "closed_loop_eigenvalues",
    "closed_loop_matrix",
    "closed_loop_spectral_radius",
    "fast_mode_radius",
    "holdable",
    "zoh",
]


class LinearisedPlant(Linearizer):
    """The FMU's Model Exchange side (harness.tuning.linearise.Linearizer) with this module's interface: the
    Jacobians at rest with the holding torque, from the FMU's exact directional derivatives."""

    def holding_torque(self, q: Sequence[float], parameters: Mapping[str, float]) -> np.ndarray:
        """The torque that holds the arm at rest at q (f is affine in tau)."""
        return self.trim_torque(q, (0.0, 0.0, 0.0), parameters)

    def jacobians(
        self, q: Sequence[float], parameters: Mapping[str, float]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, tau_hold) at rest at q with the holding torque."""
        tau0 = self.holding_torque(q, parameters)
        A, B = self.jacobian([*q, 0.0, 0.0, 0.0], tau0, parameters)
        return A, B, tau0


_SHARED: dict[str, LinearisedPlant] = {}


def _plant() -> LinearisedPlant:
    if "p" not in _SHARED:
        _SHARED["p"] = LinearisedPlant()
    return _SHARED["p"]


def holdable(q: Sequence[float], payload: float, parameters: Mapping[str, float] | None = None) -> bool:
    """True if the actuators can hold the arm at rest at q with ``payload`` kg: |tau_hold| inside Table 3's bounds.

    Elsewhere the FMU clamps the holding command, df/dtau loses a column and the linear loop is meaningless
    (the arm cannot stay there at all), so such points are left out of a stability grid.
    """
    params = {"m_payload": float(payload), **(parameters or {})}
    lin = _plant()
    tau = lin.holding_torque(q, params)
    lo = lin.get([f"tau_min[{i}]" for i in (1, 2, 3)], params)
    hi = lin.get([f"tau_max[{i}]" for i in (1, 2, 3)], params)
    return all(lo[i] < tau[i] < hi[i] for i in range(3))


def closed_loop_eigenvalues(
    h: float,
    gains: PIDGains,
    q: Sequence[float],
    payload: float,
    P: Sequence[float] = PAPER_P,
    parameters: Mapping[str, float] | None = None,
) -> np.ndarray:
    """Eigenvalues of the coupled three-joint sampled closed loop at rest at q with ``payload`` kg (the FMU's
    m_payload), sorted by decreasing magnitude."""
    params = {"m_payload": float(payload), **(parameters or {})}
    lin = _plant()
    A, B, _ = lin.jacobians(q, params)
    Ad, Bd = zoh(A, B, h)
    J = np.asarray(jacobian(lin.geometry, q), dtype=float)
    # The outer loop linearised through J: x - x_ref ~= J dq, so qd_ref = -J^-1 P J dq.
    K = np.linalg.solve(J, np.diag(np.asarray(P, dtype=float)) @ J)
    lam = np.linalg.eigvals(closed_loop_matrix(Ad, Bd, K, gains, h))
    return lam[np.argsort(-np.abs(lam))]


def closed_loop_spectral_radius(
    h: float,
    gains: PIDGains,
    q: Sequence[float],
    payload: float,
    P: Sequence[float] = PAPER_P,
    parameters: Mapping[str, float] | None = None,
) -> float:
    """Spectral radius of the coupled three-joint sampled closed loop at rest at q with ``payload`` kg: < 1 iff
    the loop of Table 5's PIDs, this derivative filter and this step h is (locally) stable there.

    The three slowest modes are the outer loop's, lambda ~= 1 - P_jj h (0.999975 at h = 5e-5), so a stable loop
    has a radius just below 1; :func:`fast_mode_radius` gives the margin of the inner (PID) loop.
    """
    return float(np.abs(closed_loop_eigenvalues(h, gains, q, payload, P, parameters)[0]))


def fast_mode_radius(
    h: float,
    gains: PIDGains,
    q: Sequence[float],
    payload: float,
    P: Sequence[float] = PAPER_P,
    parameters: Mapping[str, float] | None = None,
) -> float:
    """The largest |lambda| once the three outer-loop modes (|lambda| >= 1 - 2 max(P) h) are set aside: the
    stability margin of the joint PIDs (an unstable loop shows up in both this and the spectral radius)."""
    lam = np.abs(closed_loop_eigenvalues(h, gains, q, payload, P, parameters))
    slow = 1.0 - 2.0 * max(P) * h
    fast = lam[(lam < slow) | (lam > 1.0)]
    return float(fast.max()) if fast.size else 0.0
