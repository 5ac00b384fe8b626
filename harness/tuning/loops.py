"""The joint velocity loops, continuous and sampled, closed exactly as the harness runs them.

Controller (:class:`harness.controllers.JointPIDs`), per joint, at regulation (qd_ref = 0, so e = -qd and the
derivative on the measurement or on the error act alike on the loop):

* continuous: C(s) = kp + ki / s + kd N s / (s + N)   (N = inf is taken as ``N_INF_CONTINUOUS``);
* sampled at h: C(z) = kp + ki h / (z - 1) + b (z - 1) / (z - a),  a = 1 / (1 + N h),  b = kd (1 - a) / h
  (forward-Euler integrator, backward-difference derivative through the filter; N = inf: a = 0, b = kd / h).

The master (harness.master.simulate) reads the outputs at t_k, computes u_k and holds it over [t_k, t_k + h]:
the plant the controller sees is the zero-order-hold discretisation of the FMU's linear model, with no further
delay (y_k = C x_k, x_{k+1} = A_d x_k + B_d u_k, u_k = -C(z) y_k).

Loop transfer of joint j: L_j = C_j P_j, broken at joint j's torque input, with the other two joints either
``"loops"`` (held by their own PIDs, the default: the margins of one loop of the multi-loop system) or
``"free"`` (their torques fixed: the diagonal element of the 3 x 3 plant).  The outer operational-space loop
(Fig. 7, P = 0.5 rad/s) is left open in L_j: it acts three decades below the velocity crossovers.  The
closed-loop stability (``Margins.stable``, :func:`coupled_eigenvalues`) is that of the coupled three-joint loop
*with* the outer loop (:func:`coupled_eigenvalues`, :func:`spectral_radius`, :func:`fast_mode_radius`).

Two evaluations of L_j, equal to ~1e-12 (tests/test_tuning.py):

* :func:`joint_loop`: L_j as a state-space model (the plant and all six controller states), for python-control
  and the plots;
* :class:`JointLoops`, the one the grid analysis and the tuner use: L_j from the plant's 3 x 3 responses, which do
  not depend on the gains and come from one eigendecomposition of the plant per operating point
  (:class:`PlantResponse`), and the PIDs' scalar responses.  With M = F X the loop transfer matrix at the torques
  (X: tau -> (dq, dqd), F: (dq, dqd) -> -u), L_j = M_jj - M_jo (I + M_oo)^-1 M_oj, o the other two joints
  (``"loops"``), or L_j = M_jj (``"free"``): a few array operations over all frequencies, where the state-space
  model needs an eigendecomposition per candidate gain, and for joint 2 (a double eigenvalue once its loop is
  open: its position and its integrator) a batched 12 x 12 solve.

What depends on the operating point alone (the ZOH plant, the outer-loop gain K, the plant's modal form) is
computed once per point and kept with it (:func:`memo`): the tuner evaluates the same points for every
candidate gain.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, TypeVar

import control
import numpy as np

from ..controllers import PAPER_P, PIDGains, filter_coefficients
from ..kinematics import Geometry, jacobian
from .linearise import OperatingPoint, shared
from .margins import FreqResp, Margins, default_grid, margins, meets, ss_freqresp

__all__ = [
    "MODAL_COND",
    "N_INF_CONTINUOUS",
    "OTHERS",
    "JointLoops",
    "Loop",
    "PlantResponse",
    "controller_matrices",
    "coupled_eigenvalues",
    "derivative_filter",
    "fast_mode_radius",
    "frequency_grid",
    "frequency_variable",
    "is_stable",
    "joint_loop",
    "joint_margins",
    "largest_stable_step",
    "loop_system",
    "memo",
    "outer_gain",
    "pid_coefficients",
    "pid_response",
    "pid_tf",
    "plant_matrices",
    "spectral_radius",
    "zoh",
]

N_INF_CONTINUOUS = 1e6
"""The derivative-filter bandwidth (rad/s) used for N = inf in continuous time (C(s) must be proper)."""


OTHERS = ("loops", "free")

MODAL_COND = 1e6
"""Largest condition number of the plant's eigenvectors for which :class:`PlantResponse` uses the modal form (over
the full grid they are at most ~20); above it, a batched solve."""

T = TypeVar("T")


def memo(op: OperatingPoint, key: Hashable, make: Callable[[], T]) -> T:
    """``make()``, computed once per operating point and ``key`` and kept in the point's ``__dict__`` (the point
    is frozen; what is kept depends on its fields and ``key`` alone, never on gains, so it stays valid)."""
    store = op.__dict__.setdefault("_memo", {})
    if key not in store:
        store[key] = make()
    return store[key]


@lru_cache(maxsize=16)
def frequency_grid(dt: float | None) -> np.ndarray:
    """The margins' default frequency grid (:func:`harness.tuning.margins.default_grid`), one read-only array per
    step, so that :class:`JointLoops` recognises it and evaluates the loops there once."""
    w = default_grid(dt)
    w.flags.writeable = False
    return w


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (A_d, B_d) of xdot = A x + B u at step h: python-control's ``c2d`` (scipy's
    matrix exponential of [[A, B], [0, 0]] h: bit for bit the block exponential this module took before, over the
    full grid at steps from 5e-5 to 0.05 s, tests/test_tuning.py)."""
    n, m = B.shape
    sysd = control.c2d(control.ss(A, B, np.zeros((1, n)), np.zeros((1, m))), h, "zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)


def derivative_filter(gains: PIDGains, h: float) -> tuple[float, np.ndarray]:
    """(a, b) of the sampled derivative as JointPIDs runs it (:func:`harness.controllers.filter_coefficients`),
    b as an array over the joints."""
    a, b = filter_coefficients(gains.derivative_filter, gains.kd, h)
    return a, np.asarray(b, dtype=float)


def pid_tf(gains: PIDGains, joint: int, h: float | None = None) -> control.TransferFunction:
    """C(s) (h None) or C(z) at step h of joint 1..3, from the error e to the command u (module docstring)."""
    j = joint - 1
    kp, ki, kd = gains.kp[j], gains.ki[j], gains.kd[j]
    if h is None:
        N = N_INF_CONTINUOUS if math.isinf(gains.derivative_filter) else gains.derivative_filter
        s = control.tf("s")
        return kp + ki / s + kd * N * s / (s + N)
    a, b = derivative_filter(gains, h)
    z = control.tf([1.0, 0.0], [1.0], dt=h)
    return control.minreal(kp + ki * h / (z - 1) + b[j] * (z - 1) / (z - a), verbose=False)


def plant_matrices(op: OperatingPoint, h: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of tau -> qd: continuous, or ZOH-discretised at h (once per point and step)."""
    if h is None:
        return op.A, op.B, op.C
    Ad, Bd = memo(op, ("zoh", h), lambda: zoh(op.A, op.B, h))
    return Ad, Bd, op.C


def controller_matrices(gains: PIDGains, h: float | None) -> tuple[np.ndarray, ...]:
    """(Ac, Be, Bs, Cc, De, Ds) of the three PIDs, u = Cc xc + De e + Ds sigma with the PI part on the error e and
    the derivative on sigma (-qd or e).  Continuous: xi' = e, xf' = -N xf + sigma, u = kp e + ki xi +
    kd N (sigma - N xf).  Sampled: x1' = x1 + e, x2' = a x2 + sigma, u = kp e + ki h x1 + b sigma + b (a - 1) x2,
    i.e. kp + ki h / (z - 1) on e and b (z - 1) / (z - a) on sigma: JointPIDs' law with two states a joint."""
    kp, ki, kd = (np.asarray(g, dtype=float) for g in (gains.kp, gains.ki, gains.kd))
    Z, I3 = np.zeros((3, 3)), np.eye(3)
    if h is None:
        N = N_INF_CONTINUOUS if math.isinf(gains.derivative_filter) else gains.derivative_filter
        Ac = np.block([[Z, Z], [Z, -N * I3]])
        Cc = np.hstack([np.diag(ki), np.diag(-kd * N * N)])
        Ds = np.diag(kd * N)
    else:
        a, b = derivative_filter(gains, h)
        Ac = np.block([[I3, Z], [Z, a * I3]])
        Cc = np.hstack([np.diag(ki * h), np.diag(b * (a - 1.0))])
        Ds = np.diag(b)
    Be = np.vstack([I3, Z])
    Bs = np.vstack([Z, I3])
    return Ac, Be, Bs, Cc, np.diag(kp), Ds


def loop_system(
    op: OperatingPoint,
    gains: PIDGains,
    h: float | None = None,
    K: np.ndarray | None = None,
    open_joint: int | None = None,
    others: str = "loops",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three joint loops with the outer loop qd_ref = -K dq (K None: none), continuous or sampled at h.

    ``open_joint`` None: (A_cl, -, -), the closed loop's system / transition matrix over (dx, controller states).
    ``open_joint`` j: the loop broken at joint j's torque, (A, B, C) from the torque injected there to minus the
    command joint j's PID computes, i.e. L_j, the other joints closed by their PIDs (``others="loops"``) or with
    their torques fixed (``"free"``)."""
    if others not in OTHERS:
        raise ValueError(f"others = {others!r}: one of {OTHERS}")
    Ap, Bp, _ = plant_matrices(op, h)
    Ac, Be, Bs, Cc, De, Ds = controller_matrices(gains, h)
    K = np.zeros((3, 3)) if K is None else np.asarray(K, dtype=float)
    E = np.hstack([-K, -np.eye(3)])  # e = qd_ref - qd = -K dq - dqd
    S = np.hstack([np.zeros((3, 3)), -np.eye(3)]) if gains.derivative_on_measurement else E
    Dx = De @ E + Ds @ S  # u = Cc xc + Dx dx
    Bxc = Be @ E + Bs @ S  # xc' = Ac xc + Bxc dx
    if open_joint is None:
        Pi = np.eye(3)
    else:
        keep = np.zeros(3) if others == "free" else np.ones(3)
        keep[open_joint - 1] = 0.0
        Pi = np.diag(keep)
    n, nc = Ap.shape[0], Ac.shape[0]
    A = np.zeros((n + nc, n + nc))
    A[:n, :n] = Ap + Bp @ Pi @ Dx
    A[:n, n:] = Bp @ Pi @ Cc
    A[n:, :n] = Bxc
    A[n:, n:] = Ac
    if open_joint is None:
        return A, np.zeros((n + nc, 0)), np.zeros((0, n + nc))
    j = open_joint - 1
    B = np.vstack([Bp[:, [j]], np.zeros((nc, 1))])
    C = -np.hstack([Dx[[j], :], Cc[[j], :]])
    return A, B, C



@dataclass(frozen=True)
class Loop:
    """The loop transfer L_j = C_j P_j of one joint as a state-space model (A, B, C, D), sampled at ``dt``
    (None: continuous)."""

    joint: int
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    dt: float | None
    others: str

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        """L(jw) (or L(e^{jwh})) on the frequencies w (rad/s)."""
        resp = self.__dict__.get("_resp")
        if resp is None:
            resp = ss_freqresp(self.A, self.B, self.C, self.D, self.dt)
            object.__setattr__(self, "_resp", resp)
        return resp(w)

    def system(self) -> control.StateSpace:
        """L as a python-control StateSpace (dt = 0 continuous, else the step)."""
        return control.ss(self.A, self.B, self.C, self.D, dt=0 if self.dt is None else self.dt)


def outer_gain(geometry: Geometry, q: Sequence[float], P: Sequence[float] = PAPER_P) -> np.ndarray:
    """K = J^-1 diag(P) J: the outer loop linearised through the Jacobian, qd_ref = -K dq."""
    J = np.asarray(jacobian(geometry, q), dtype=float)
    return np.linalg.solve(J, np.diag(np.asarray(P, dtype=float)) @ J)


def _point_outer_gain(op: OperatingPoint, geometry: Geometry, P: Sequence[float] | None) -> np.ndarray | None:
    """:func:`outer_gain` at the point's configuration, once per point (None: no outer loop)."""
    if P is None:
        return None
    key = ("K", geometry, tuple(float(p) for p in P))
    return memo(op, key, lambda: outer_gain(geometry, op.q, P))


def frequency_variable(w: np.ndarray, h: float | None) -> np.ndarray:
    """The variable the loops are written in at the frequencies w (rad/s): s = jw (h None), or z - 1 =
    expm1(jwh) at step h, accurate where z is close to 1 (the low frequencies, where exp(jwh) - 1 would cancel);
    on the margins' grid (:func:`frequency_grid`, by identity) computed once per step."""
    if w is frequency_grid(h):
        return _grid_variable(h)
    return 1j * w if h is None else np.expm1(1j * w * h)


@lru_cache(maxsize=16)
def _grid_variable(h: float | None) -> np.ndarray:
    w = frequency_grid(h)
    x = 1j * w if h is None else np.expm1(1j * w * h)
    x.flags.writeable = False
    return x


class PlantResponse:
    """The part of every joint loop at one operating point that does not depend on the gains: the plant's
    responses from the torques to W = K dq + dqd (what the PI part sees: e = -W) and to V = dqd (what a derivative
    on the measurement sees: sigma = -V), continuous or ZOH-sampled at h, in the variable x of
    :func:`frequency_variable` (s, or z - 1).

    From one eigendecomposition of the continuous plant, A = T diag(mu) T^-1, when T is well conditioned
    (:data:`MODAL_COND`; over the full grid cond(T) <= ~20): continuous X(s) = T diag(1 / (s - mu)) T^-1 B;
    ZOH-sampled, A_d = T diag(e^{mu h}) T^-1 and B_d = T diag((e^{mu h} - 1) / mu) T^-1 B, so with x = z - 1,
    X = T diag(phi / (x - expm1(mu h))) T^-1 B, phi = expm1(mu h) / mu (h for mu = 0): every difference near z = 1
    without cancellation.  Otherwise, a batched solve of (s I - A) X = B or (z I - A_d) X = B_d.
    """

    def __init__(self, op: OperatingPoint, h: float | None, K: np.ndarray | None) -> None:
        """The plant of ``op`` (ZOH at h, or continuous for h None) with the outer-loop gain ``K`` (None: none)."""
        self.dt = h
        K = np.zeros((3, 3)) if K is None else np.asarray(K, dtype=float)
        # Rows of (W, V) over the state (dq, dqd): W = K dq + dqd, V = dqd.
        self._out = np.vstack([np.hstack([K, np.eye(3)]), np.hstack([np.zeros((3, 3)), np.eye(3)])])
        mu, T = np.linalg.eig(op.A)
        self._modal = bool(np.isfinite(T).all()) and np.linalg.cond(T) < MODAL_COND
        if self._modal:
            right = np.linalg.solve(T, op.B)
            if h is None:
                self._poles = mu
            else:
                self._poles = np.expm1(mu * h)
                phi = np.full(mu.shape, h, dtype=complex)
                nonzero = mu != 0.0
                phi[nonzero] = self._poles[nonzero] / mu[nonzero]
                right = phi[:, None] * right
            self._left, self._right = self._out @ T, right
            # X = sum_k left[:, k] right[k, :] / (x - pole_k): the products of each mode, flattened, so that the
            # response over all frequencies is one matrix product.
            self._modes = (self._left.T[:, :, None] * right[:, None, :]).reshape(len(mu), -1)
        else:
            Ap, Bp, _ = plant_matrices(op, h)
            self._A, self._B = np.asarray(Ap, dtype=complex), np.asarray(Bp, dtype=complex)
        self._on_grid: tuple[np.ndarray, np.ndarray] | None = None
        self._parts: dict[int, tuple[Hashable, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}

    @staticmethod
    def of(op: OperatingPoint, h: float | None, geometry: Geometry, P: Sequence[float] | None) -> PlantResponse:
        """The response of ``op``'s plant at step h with the outer loop diag(P), once per point."""
        K = _point_outer_gain(op, geometry, P)
        key = ("plant response", h, geometry, None if P is None else tuple(float(p) for p in P))
        return memo(op, key, lambda: PlantResponse(op, h, K))

    def part(self, key: tuple[Any, ...], make: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The other joints' part of joint ``key[0]``'s loop on the grid for the gains ``key`` names
        (:class:`JointLoops`, ``search``): ``make()``, kept for the next call with the same key (the last one per
        joint: a search varies one joint's gains at a time)."""
        kept = self._parts.get(key[0])
        if kept is None or kept[0] != key:
            kept = (key, make())
            self._parts[key[0]] = kept
        return kept[1]

    def _shift(self) -> float:
        """s or z in terms of the variable x (x or x + 1), for the solve of the ill-conditioned case."""
        return 0.0 if self.dt is None else 1.0

    def at(self, x: complex) -> tuple[np.ndarray, np.ndarray]:
        """(W, V), each 3 x 3, at one value x of the variable (:func:`frequency_variable`)."""
        if self._modal:
            X = self._left @ (self._right / (x - self._poles)[:, None])
        else:
            X = self._out @ np.linalg.solve((x + self._shift()) * np.eye(self._A.shape[0]) - self._A, self._B)
        return X[:3], X[3:]

    def __call__(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W, V) at the frequencies w (rad/s), each of shape (len(w), 3, 3): [k, i, j] is torque j -> output i;
        on the margins' grid (:func:`frequency_grid`, by identity) computed once: the tuner evaluates every
        candidate's loops there."""
        if w is frequency_grid(self.dt):
            if self._on_grid is None:
                # Contiguous copies: the loops multiply them elementwise for every candidate, three times faster
                # than on the strided halves.
                W, V = self._response(w)
                self._on_grid = np.ascontiguousarray(W), np.ascontiguousarray(V)
            return self._on_grid
        return self._response(w)

    def _response(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = frequency_variable(w if w is frequency_grid(self.dt) else np.atleast_1d(np.asarray(w, dtype=float)),
                               self.dt)
        if self._modal:
            X = ((1.0 / (x[:, None] - self._poles[None, :])) @ self._modes).reshape(len(x), self._out.shape[0], -1)
        else:
            eye = np.eye(self._A.shape[0])
            s = x + self._shift()
            X = self._out @ np.linalg.solve(s[:, None, None] * eye - self._A, np.broadcast_to(self._B, (len(s),
                                                                                                     *self._B.shape)))
        return X[:, :3, :], X[:, 3:, :]


def pid_coefficients(gains: PIDGains, h: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(kp, g_i, g_d, p_d) of the three PIDs in the variable x of :func:`frequency_variable`: the PI part, on the
    error, is kp + g_i / x, the derivative part, on sigma, g_d x / (x - p_d).  Continuous (x = s): g_i = ki,
    g_d = kd N, p_d = -N; sampled (x = z - 1): g_i = ki h, g_d = b, p_d = a - 1 = -N h / (1 + N h) (module
    docstring: kp + ki h / (z - 1) and b (z - 1) / (z - a))."""
    kp, ki, kd = (np.asarray(g, dtype=float) for g in (gains.kp, gains.ki, gains.kd))
    N = gains.derivative_filter
    if h is None:
        N = N_INF_CONTINUOUS if math.isinf(N) else N
        return kp, ki, kd * N, -N
    _, b = derivative_filter(gains, h)
    return kp, ki * h, b, -1.0 if math.isinf(N) else -N * h / (1.0 + N * h)


def pid_response(gains: PIDGains, h: float | None, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(C_PI, C_D) of the three PIDs at the frequencies w (rad/s), each of shape (len(w), 3): kp + ki / s or
    kp + ki h / (z - 1) on the error, kd N s / (s + N) or b (z - 1) / (z - a) on sigma (:func:`pid_coefficients`)."""
    kp, g_i, g_d, p_d = pid_coefficients(gains, h)
    x = frequency_variable(w if w is frequency_grid(h) else np.atleast_1d(np.asarray(w, dtype=float)), h)[:, None]
    return kp + g_i / x, g_d * x / (x - p_d)


class JointLoops:
    """The loop transfers L_1, L_2, L_3 at one operating point for one set of gains, from the plant's response
    (:class:`PlantResponse`) and the PIDs' (:func:`pid_response`): M = F X, then L_j = M_jj - M_jo (I + M_oo)^-1
    M_oj with the other joints held by their loops, or M_jj with them free (module docstring).

    On ``grid`` (by identity; :func:`frequency_grid`) M is computed once for the three joints; a single frequency
    (the margins' root search asks for one at a time) takes a scalar path, the same formulas without the arrays'
    overhead.

    ``search`` j: the tuner's candidates at this point differ in joint j's gains alone.  Then L_j on the grid is
    formed from M's row j and the other joints' part, (I + M_oo)^-1 M_oj as the two numerators and the
    determinant of :meth:`response`'s formula, which does not depend on joint j's gains and is kept on the plant
    response (:meth:`PlantResponse.part`) for the next candidate: the same operations in the same order as from
    the whole M, so bit for bit the same L_j, a third of M computed per candidate.
    """

    def __init__(self, plant: PlantResponse, gains: PIDGains, h: float | None, others: str = "loops",
                 grid: np.ndarray | None = None, search: int | None = None) -> None:
        """The loops of ``gains`` at step h (None: continuous) with the other joints as ``others``; ``search``: the
        joint whose gains alone change between the loops made on this ``plant`` (class docstring)."""
        if others not in OTHERS:
            raise ValueError(f"others = {others!r}: one of {OTHERS}")
        self.plant, self.gains, self.dt, self.others = plant, gains, h, others
        self.grid = frequency_grid(h) if grid is None else grid
        self.search = search
        self._pid = pid_coefficients(gains, h)
        self._M_grid: np.ndarray | None = None

    def matrix(self, w: np.ndarray) -> np.ndarray:
        """M(w), shape (len(w), 3, 3): [k, i, j] is the transfer from torque j to -u_i, the loop open everywhere."""
        if w is self.grid:
            if self._M_grid is None:
                self._M_grid = self._matrix(w)
            return self._M_grid
        return self._matrix(np.atleast_1d(np.asarray(w, dtype=float)))

    def _matrix(self, w: np.ndarray) -> np.ndarray:
        W, V = self.plant(w)
        cpi, cd = pid_response(self.gains, self.dt, w)
        return self._combine(cpi[:, :, None], cd[:, :, None], W, V)

    def _rows(self, rows: list[int]) -> np.ndarray:
        """M's ``rows`` on the grid, shape (len(grid), len(rows), 3): :meth:`_matrix`'s products (and
        :func:`pid_response`'s), row by row."""
        W, V = self.plant(self.grid)
        kp, g_i, g_d, p_d = self._pid
        x = frequency_variable(self.grid, self.dt)[:, None]
        cpi, cd = kp[rows] + g_i[rows] / x, g_d[rows] * x / (x - p_d)
        return self._combine(cpi[:, :, None], cd[:, :, None], W[:, rows, :], V[:, rows, :])

    def _searched(self, j: int) -> np.ndarray:
        """L_j on the grid from M's row j and the other joints' part (class docstring, ``search``)."""
        p, q = (k for k in range(3) if k != j)
        kp, g_i, g_d, p_d = self._pid
        key = (j, float(kp[p]), float(kp[q]), float(g_i[p]), float(g_i[q]), float(g_d[p]), float(g_d[q]), float(p_d),
               self.gains.derivative_on_measurement)

        def part() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            M = self._rows([p, q])
            a, b, c, d = 1.0 + M[:, 0, p], M[:, 0, q], M[:, 1, p], 1.0 + M[:, 1, q]
            u, v = M[:, 0, j], M[:, 1, j]
            return d * u - b * v, a * v - c * u, a * d - b * c

        x, y, det = self.plant.part(key, part)
        row = self._rows([j])[:, 0, :]
        return row[:, j] - (row[:, p] * x + row[:, q] * y) / det

    def _combine(self, cpi: np.ndarray, cd: np.ndarray, W: np.ndarray, V: np.ndarray) -> np.ndarray:
        # -u = C_PI (K dq + dqd) + C_D dqd (derivative on the measurement) or (C_PI + C_D) (K dq + dqd) (on e).
        if self.gains.derivative_on_measurement:
            return cpi * W + cd * V
        return (cpi + cd) * W

    def _matrix_at(self, w: float) -> np.ndarray:
        """M at one frequency w (rad/s), 3 x 3."""
        x = complex(frequency_variable(np.float64(w), self.dt))
        W, V = self.plant.at(x)
        kp, g_i, g_d, p_d = self._pid
        return self._combine((kp + g_i / x)[:, None], (g_d * (x / (x - p_d)))[:, None], W, V)

    def response(self, joint: int, w: np.ndarray) -> np.ndarray:
        """L_j at the frequencies w (rad/s) for joint 1..3."""
        j = joint - 1
        if w is not self.grid and np.size(w) == 1:
            return np.array([self._effective(self._matrix_at(float(np.ravel(w)[0])).tolist(), j)])
        if w is self.grid and self.search == joint and self.others == "loops" and self._M_grid is None:
            return self._searched(j)
        M = self.matrix(w)
        if self.others == "free":
            return M[:, j, j]
        p, q = (k for k in range(3) if k != j)
        # (I + M_oo)^-1 = [[1 + M_qq, -M_pq], [-M_qp, 1 + M_pp]] / det.
        a, b, c, d = 1.0 + M[:, p, p], M[:, p, q], M[:, q, p], 1.0 + M[:, q, q]
        u, v = M[:, p, j], M[:, q, j]
        return M[:, j, j] - (M[:, j, p] * (d * u - b * v) + M[:, j, q] * (a * v - c * u)) / (a * d - b * c)

    def _effective(self, M: list[list[complex]], j: int) -> complex:
        """L_j from one 3 x 3 M (as lists: plain complex arithmetic), the formula of :meth:`response`."""
        if self.others == "free":
            return M[j][j]
        p, q = (k for k in range(3) if k != j)
        a, b, c, d = 1.0 + M[p][p], M[p][q], M[q][p], 1.0 + M[q][q]
        u, v = M[p][j], M[q][j]
        return M[j][j] - (M[j][p] * (d * u - b * v) + M[j][q] * (a * v - c * u)) / (a * d - b * c)

    def freqresp(self, joint: int) -> FreqResp:
        """L_j as a vectorised function of w, for :func:`harness.tuning.margins.margins`."""
        return lambda w: self.response(joint, w)

    def margins(self, joint: int, sensitivity: bool = True) -> Margins:
        """The margins of L_j on the grid (``sensitivity``: with the sensitivity peak Ms, else nan)."""
        return margins(self.freqresp(joint), dt=self.dt, w=self.grid, sensitivity=sensitivity)

    def meets(self, joint: int, pm: float, gm_db: float) -> tuple[bool, bool]:
        """(phase margin met, gain margins met) of L_j on the grid: :func:`harness.tuning.margins.meets`, the
        verdict of :meth:`margins` without its figures."""
        return meets(self.freqresp(joint), self.dt, self.grid, pm, gm_db)


def joint_loop(
    op: OperatingPoint,
    gains: PIDGains,
    joint: int,
    h: float | None = None,
    others: str = "loops",
    P: Sequence[float] | None = PAPER_P,
    geometry: Geometry | None = None,
) -> Loop:
    """The loop transfer L_j of joint 1..3 broken at its torque, continuous (h None) or at the communication step
    h, with the outer loop diag(P) closed (None: left open) and the other joints as ``others``."""
    K = _point_outer_gain(op, geometry or shared().geometry, P)
    A, B, C = loop_system(op, gains, h, K, joint, others)
    return Loop(joint, A, B, C, 0.0, h, others)


def coupled_eigenvalues(
    op: OperatingPoint,
    gains: PIDGains,
    geometry: Geometry,
    h: float | None = None,
    P: Sequence[float] | None = PAPER_P,
) -> np.ndarray:
    """Eigenvalues of the coupled three-joint loop with the outer loop diag(P) (continuous: s-plane, sorted by
    decreasing real part; at step h: z-plane, by decreasing magnitude)."""
    K = _point_outer_gain(op, geometry, P)
    lam = np.linalg.eigvals(loop_system(op, gains, h, K)[0])
    return lam[np.argsort(-lam.real)] if h is None else lam[np.argsort(-np.abs(lam))]


def is_stable(lam: np.ndarray, h: float | None) -> bool:
    """Continuous: every Re(lambda) < 0; discrete: every |lambda| < 1."""
    return bool(np.all(lam.real < 0.0)) if h is None else bool(np.all(np.abs(lam) < 1.0))


def spectral_radius(op: OperatingPoint, gains: PIDGains, geometry: Geometry, h: float,
                    P: Sequence[float] | None = PAPER_P) -> float:
    """The spectral radius of the coupled sampled loop at step h (< 1: stable)."""
    return float(np.abs(coupled_eigenvalues(op, gains, geometry, h, P)[0]))


def fast_mode_radius(op: OperatingPoint, gains: PIDGains, geometry: Geometry, h: float,
                     P: Sequence[float] = PAPER_P) -> float:
    """The largest |lambda| of the coupled sampled loop once the three outer-loop modes (|lambda| >= 1 - 2 max(P) h,
    lambda ~= 1 - P_jj h: 0.999975 at h = 5e-5) are set aside: the stability margin of the joint PIDs, which the
    spectral radius, just below 1 for any stable loop, does not show (an unstable loop shows in both)."""
    lam = np.abs(coupled_eigenvalues(op, gains, geometry, h, P))
    fast = lam[(lam < 1.0 - 2.0 * max(P) * h) | (lam > 1.0)]
    return float(fast.max()) if fast.size else 0.0


def largest_stable_step(
    op: OperatingPoint,
    gains: PIDGains,
    geometry: Geometry,
    P: Sequence[float] = PAPER_P,
    h_min: float = 1e-6,
    h_max: float = 0.1,
    n_scan: int = 60,
    rtol: float = 1e-4,
) -> float:
    """The largest h such that the coupled sampled loop is stable at every step in [h_min, h]: a logarithmic scan
    for the first unstable step, then bisection to ``rtol``.  0 if unstable already at h_min, h_max if stable
    over the whole scan."""
    hs = np.logspace(math.log10(h_min), math.log10(h_max), n_scan)
    if spectral_radius(op, gains, geometry, hs[0], P) >= 1.0:
        return 0.0
    for k in range(1, n_scan):
        if spectral_radius(op, gains, geometry, hs[k], P) >= 1.0:
            lo, hi = hs[k - 1], hs[k]
            while hi / lo - 1.0 > rtol:
                mid = math.sqrt(lo * hi)
                if spectral_radius(op, gains, geometry, mid, P) < 1.0:
                    lo = mid
                else:
                    hi = mid
            return float(lo)
    return float(h_max)


def joint_margins(
    op: OperatingPoint,
    gains: PIDGains,
    geometry: Geometry,
    h: float | None = None,
    others: str = "loops",
    P: Sequence[float] = PAPER_P,
) -> list[Margins]:
    """The margins of the three joint loops at one operating point, each with the coupled loop's stability."""
    stable = is_stable(coupled_eigenvalues(op, gains, geometry, h, P), h)
    loops = JointLoops(PlantResponse.of(op, h, geometry, P), gains, h, others)
    return [loops.margins(j).with_stability(stable) for j in (1, 2, 3)]
