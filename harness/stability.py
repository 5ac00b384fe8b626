"""Stability of the sampled closed loop: FMU linearised, ZOH-discretised at h, closed by the discrete PIDs and Fig. 7.

The continuous plant xdot = f(x, tau), x = (q, qd), is linearised at rest at a configuration q with the holding
torque applied, through the FMU's Model Exchange interface (finite differences of ``getDerivatives``, central,
on the FMU itself: the dynamics of the co-simulation, not a re-derivation).  The co-simulation holds the command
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

import math
import shutil
import tempfile
from collections.abc import Mapping, Sequence

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, fmi2Real
from scipy.linalg import expm

from .controllers import PIDGains
from .kinematics import Geometry, jacobian
from .plant import fmu_path

PAPER_P = (0.5, 0.5, 1.0)
"""Table 5's operational-space gain (as harness.master.PAPER_P)."""


class LinearisedPlant:
    """The FMU's Model Exchange side, for the Jacobians of xdot = f(x, tau) at rest (one instance, reused)."""

    def __init__(self, path: str | None = None) -> None:
        self.path = str(path) if path is not None else str(fmu_path())
        self.md = read_model_description(self.path)
        self.geometry = Geometry.from_model_description(self.md)
        self._dir = extract(self.path, unzipdir=tempfile.mkdtemp(prefix="wallmo-lin-"))
        vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self._vr = vr
        self._state_vr = [d.variable.derivative.valueReference for d in self.md.derivatives]
        self._input_vr = [vr[f"tau_cmd[{i}]"] for i in (1, 2, 3)]
        self._fmu: FMU2Model | None = None
        self._params: dict[str, float] | None = None

    def _instance(self, parameters: Mapping[str, float]) -> FMU2Model:
        if self._fmu is not None and self._params == dict(parameters):
            return self._fmu
        self.close_instance()
        fmu = FMU2Model(
            guid=self.md.guid,
            unzipDirectory=self._dir,
            modelIdentifier=self.md.modelExchange.modelIdentifier,
            instanceName="wallmo_lin",
        )
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        for name, value in parameters.items():
            fmu.setReal([self._vr[name]], [float(value)])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        self._fmu, self._params = fmu, dict(parameters)
        return fmu

    def get(self, names: Sequence[str], parameters: Mapping[str, float]) -> list[float]:
        """Real variables by name (e.g. parameters) of an instance with ``parameters``."""
        return list(self._instance(parameters).getReal([self._vr[n] for n in names]))

    def f(self, x: Sequence[float], tau: Sequence[float], parameters: Mapping[str, float]) -> np.ndarray:
        """xdot = f(x, tau), x = (q1, q2, q3, qd1, qd2, qd3), from the FMU (Model Exchange)."""
        fmu = self._instance(parameters)
        fmu.setReal(self._input_vr, [float(v) for v in tau])
        # The state order is that of md.derivatives: q[1..3], qd[1..3].
        fmu.fmi2SetContinuousStates(fmu.component, (fmi2Real * 6)(*[float(v) for v in x]), 6)
        der = (fmi2Real * 6)()
        fmu.fmi2GetDerivatives(fmu.component, der, 6)
        return np.array(der[:], dtype=float)

    def holding_torque(self, q: Sequence[float], parameters: Mapping[str, float]) -> np.ndarray:
        """The torque that holds the arm at rest at q: solves f_qd(q, 0, tau) = 0 (f is affine in tau)."""
        x = [*q, 0.0, 0.0, 0.0]
        f0 = self.f(x, (0.0, 0.0, 0.0), parameters)[3:]
        B = np.column_stack([self.f(x, np.eye(3)[j], parameters)[3:] - f0 for j in range(3)])
        return np.linalg.solve(B, -f0)

    def jacobians(
        self, q: Sequence[float], parameters: Mapping[str, float], rel: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, tau_hold): central finite differences of f at rest at q with the holding torque."""
        tau0 = self.holding_torque(q, parameters)
        x0 = np.array([*q, 0.0, 0.0, 0.0])
        A = np.zeros((6, 6))
        B = np.zeros((6, 3))
        for j in range(6):
            dx = rel * max(1.0, abs(x0[j]))
            xp, xm = x0.copy(), x0.copy()
            xp[j] += dx
            xm[j] -= dx
            A[:, j] = (self.f(xp, tau0, parameters) - self.f(xm, tau0, parameters)) / (2 * dx)
        for j in range(3):
            du = rel * max(1.0, abs(tau0[j]))
            up, um = tau0.copy(), tau0.copy()
            up[j] += du
            um[j] -= du
            B[:, j] = (self.f(x0, up, parameters) - self.f(x0, um, parameters)) / (2 * du)
        return A, B, tau0

    def close_instance(self) -> None:
        if self._fmu is not None:
            try:
                self._fmu.terminate()
            except Exception:
                pass
            self._fmu.freeInstance()
            self._fmu = None

    def close(self) -> None:
        """Free the instance and remove the unpacked FMU."""
        self.close_instance()
        shutil.rmtree(self._dir, ignore_errors=True)


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (A_d, B_d) of xdot = A x + B u at step h (block matrix exponential)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


def closed_loop_matrix(
    Ad: np.ndarray, Bd: np.ndarray, K: np.ndarray, gains: PIDGains, h: float
) -> np.ndarray:
    """The 15 x 15 transition matrix of z = (dq, dqd, I, D_{k-1}, sigma_{k-1}) (module docstring)."""
    kp, ki, kd = (np.diag(np.asarray(g, dtype=float)) for g in (gains.kp, gains.ki, gains.kd))
    N = gains.derivative_filter
    a = 0.0 if math.isinf(N) else 1.0 / (1.0 + N * h)
    b = kd * (1.0 - a) / h
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    # e = Ce z, sigma = Cs z, over z = (dq, dqd, I, D, sig).
    Ce = np.hstack([-K, -I3, Z3, Z3, Z3])
    Cs = np.hstack([Z3, -I3, Z3, Z3, Z3]) if gains.derivative_on_measurement else Ce
    CI = np.hstack([Z3, Z3, I3, Z3, Z3])
    CD = np.hstack([Z3, Z3, Z3, I3, Z3])
    Csig = np.hstack([Z3, Z3, Z3, Z3, I3])
    Dk = a * CD + b @ (Cs - Csig)  # D_k as a row block over z
    u = kp @ Ce + CI + Dk
    X = np.hstack([Ad, np.zeros((6, 9))]) + Bd @ u
    Inext = CI + ki * h @ Ce
    return np.vstack([X, Inext, Dk, Cs])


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
