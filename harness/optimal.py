"""The time-optimal reference: the fastest rest-to-rest traversal of a scenario's path that the actuators allow.

The saturation-aware generators of Section 5.2 (eqs. 6-10) slow the path down online when an actuator saturates.
How close they come to the best possible traversal is measured against the time-optimal path parametrisation
(TOPP) of the same path, computed here with TOPP-RA (the ``toppra`` package, reachability analysis; install the
``optimal`` extra: ``pip install '.[optimal]'``).

The problem, for the targeted segment of a scenario (the path of its primitive, Section 4, from where the segment
starts to s_target, built as :func:`harness.verdict.reachable` builds it):

    minimise T  over s(t), 0 <= t <= T,  s(0) = 0, s(T) = s_target,  sd(0) = sd(T) = 0  (rest to rest)
    subject to  tau_min <= M(q) qdd + V(q, qd) + g(q) + F(qd) <= tau_max    (eq. 5; Table 3's torque limits)
                |sd| <= s_bar                                   (Section 5.1: sd = alpha s_bar, |alpha| <= 1)
    with q = q(s), qd = q'(s) sd, qdd = q'(s) sdd + q''(s) sd^2             (q(s) = inverse(beta(s)), eq. 4)

Every point of the path must also lie inside Table 3's joint ranges and be holdable at rest within the torque
limits (what :func:`harness.verdict.reachable` asks); otherwise the result says so (``time`` NaN, ``reason``).

Dynamics from the FMU, not a second copy of the equations.  The FMU's accelerations are affine in the torque,
qdd = f_qd(q, qd, tau) = f_qd(q, qd, 0) + M(q)^-1 tau (with tau inside the clamp), so its inverse dynamics is

    tau = M(q) (qdd - f_qd(q, qd, 0)),      M(q)^-1 = d f_qd / d tau,

with f from ``fmi2GetDerivatives`` on the FMU's Model Exchange interface (:class:`harness.tuning.linearise.
Linearizer`) and the columns of M^-1 from differences of f along each torque inside the clamp (f is affine in
tau there: exact up to rounding; :class:`FMUInverseDynamics`).  TOPP-RA's second-order constraint needs
inv_dyn(q, qd, qdd) = A(q) qdd + qd^T B(q) qd + C(q); the FMU's viscous friction F(qd) = kf qd (Table 4) is
linear in qd and does not fit that form, so inv_dyn is evaluated on an instance with every kf[i] = 0 (a parameter
override on the Model Exchange instance) and friction enters through the bounds.  Along the path
|kf_i qd_i| = kf_i |q_i'(s)| |sd| <= kf_i |q_i'(s)| s_bar =: phi_i(s) at every point, so

* the torque limits widened by phi(s), [tau_min - phi, tau_max + phi], give a *relaxation*: every traversal that
  respects the true limits respects these, so its minimum time ``time`` is a lower bound - "the bound";
* the limits tightened by phi(s), [tau_min + phi, tau_max - phi], give a *conservative* schedule: it respects the
  true limits with friction, so ``time_conservative`` is achievable (up to the discretisation below).

(phi is taken pointwise, kf_i |q_i'(s)| s_bar at each gridpoint, which is tighter than and implied by the
uniform kf_i max_s |q_i'| s_bar.)  How much this moves the figure, on the Lift case below (friction margins
max phi = 1.44 N m, 1.71 N, 0.43 N m against Table 3's 1000 N m, 3600 N, 412 N m):

    m_payload   bound (relaxed)   kf = 0 (no friction)   conservative
    0 kg        0.31229 s         0.31230 s              0.31232 s
    80 kg       0.37660 s         0.37679 s              0.37697 s       (-0.05 % / +0.05 %: 0.19 ms)
    130 kg      0.51889 s         0.52017 s              0.52148 s       (-0.25 % / +0.25 %: 1.3 ms)

Joint 1 is the saturated joint; at 130 kg it has only ~170 N m to spare above the holding torque, so its
1.44 N m of friction margin weighs more.  The frictionless time lies between the two, as it must.

The |sd| <= s_bar constraint is exact: the path given to toppra carries one more coordinate, u itself
(d/du = 1), and toppra's ``JointVelocityConstraint`` limits that coordinate's rate to s_bar (the joints' rates are
left unlimited), i.e. sd^2 <= s_bar^2 at every gridpoint.  Paths with s_target < 0 are walked in u = -s.

Discretisation: TOPP-RA's interpolation scheme on a uniform grid of N intervals (by default at least
:data:`GRIDPOINTS`, and fine enough that every point :func:`harness.verdict.reachable` checks, 2 mm apart, is
a gridpoint: N = 300 for 0.3 m).  On the Lift case (80 kg) the bound converges at first order:

    N       50        100       200       300       400       800       1600
    bound   0.376703  0.376639  0.376607  0.376600  0.376595  0.376590  0.376587   s

(halving the spacing moves it by 64, 32, 11, 6, 2 microseconds), so at the default N the figure is within
~2e-5 s (0.005 %) of its limit.  q''(s) is the central difference of the primitive's exact dq/ds with step
:data:`FD_STEP` (truncation ~1e-10, rounding ~1e-11).

Measured (Lift 0.3 m from q = (1.0, 0.75, 0.5708), s_bar = 1 m/s): the bound at 0 / 80 / 130 kg is 0.3123 /
0.3766 / 0.5189 s (the issue that asked for this: 0.31 / 0.377 / 0.52 s with TOPP-RA).  A call takes ~50 ms
with a reused :class:`~harness.tuning.linearise.Linearizer` (both solves at N = 300, a new Model Exchange
instance when the parameters change; about half of it is the scenario's model-description copies and half
TOPP-RA), ~90 ms with a new one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from fmpy.fmi1 import FMICallException

from .kinematics import Geometry, JointLimitError, KinematicsError, forward, limit_violations
from .plant import FMUCallError, start_values
from .primitives import Primitive, PrimitiveError, make_primitive

if TYPE_CHECKING:
    from .scenario import Scenario
    from .tuning.linearise import Linearizer

__all__ = [
    "FD_STEP",
    "GRIDPOINTS",
    "NoTargetError",
    "OptimalTraversal",
    "Parametrization",
    "SampledPath",
    "ToppraMissingError",
    "optimal_traversal",
    "parametrize",
]

JOINTS = (1, 2, 3)
GRIDPOINTS = 200
"""The fewest grid intervals of a path (on Lift the time moves by 3e-5 relative from 200 to 400; module docstring)."""
CHECK_STEP = 2e-3
"""Largest grid spacing (m or rad of s): the spacing at which :func:`harness.verdict.reachable` checks a path, so
that its points are among the gridpoints and both judge a path on the same points."""
FD_STEP = 1e-5
"""Step of the central difference of dq/ds that gives d2q/ds2 (m or rad of s)."""
_EFFORT = ("N m", "N", "N m")
INSTALL_HINT = "pip install '.[optimal]'"


class ToppraMissingError(ImportError):
    """The ``toppra`` package is not installed (it comes with the ``optimal`` extra)."""


class NoTargetError(ValueError):
    """The scenario (or the segment asked for) has no target s_target: there is no path end to reach."""


def _toppra() -> Any:
    """The toppra package, imported on first use so that the rest of the harness works without it."""
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError as e:
        raise ToppraMissingError(
            f"the time-optimal reference needs the toppra package ({e}); install the optimal extra: {INSTALL_HINT}"
        ) from None
    return toppra


@contextlib.contextmanager
def _quiet_toppra() -> Iterator[None]:
    """Silence toppra's warnings for one solve: an infeasible path is reported in the result, not logged."""
    log = logging.getLogger("toppra")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


# ---- the generic TOPP-RA wrapper ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SampledPath:
    """A geometric path sampled on a grid: positions ``u`` (strictly increasing, from 0), the joint coordinates
    ``q`` (N+1 x n) and their derivatives ``dq`` = dq/du and ``ddq`` = d2q/du2 at those positions."""

    u: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    def __post_init__(self) -> None:
        u = np.asarray(self.u, dtype=float)
        if u.ndim != 1 or len(u) < 2 or not np.all(np.diff(u) > 0.0):
            raise ValueError("SampledPath: u must be a strictly increasing array of at least two positions")
        shaped = {}
        for name in ("q", "dq", "ddq"):
            a = np.asarray(getattr(self, name), dtype=float)
            a = a.reshape(len(u), -1) if a.ndim == 1 else a
            if a.shape[0] != len(u):
                raise ValueError(f"SampledPath: {name} has {a.shape[0]} rows for {len(u)} positions")
            shaped[name] = a
        if len({a.shape[1] for a in shaped.values()}) != 1:
            raise ValueError("SampledPath: q, dq and ddq must have the same number of coordinates")
        object.__setattr__(self, "u", u)
        for name, a in shaped.items():
            object.__setattr__(self, name, a)

    @property
    def dof(self) -> int:
        """Number of joint coordinates n."""
        return int(self.q.shape[1])


class _GridPath:
    """The path as toppra sees it (its AbstractGeometricPath interface, duck-typed so that toppra is imported
    lazily): the joint coordinates plus one more, u itself, whose rate is the path speed.  Only evaluated at the
    gridpoints (all that TOPP-RA's constraints ask for), so the primitive's exact values are handed over as they are
    instead of through a spline."""

    def __init__(self, path: SampledPath) -> None:
        u = path.u
        self._arrays = (
            np.column_stack([path.q, u]),
            np.column_stack([path.dq, np.ones_like(u)]),
            np.column_stack([path.ddq, np.zeros_like(u)]),
        )
        self._u = u
        self._index = {float(x): i for i, x in enumerate(u)}
        self.dof = path.dof + 1
        self.path_interval = np.array([u[0], u[-1]])

    def __call__(self, positions: float | np.ndarray, order: int = 0) -> np.ndarray:
        values = self._arrays[order]
        if np.ndim(positions) == 0:
            return values[self._index[float(positions)]]
        positions = np.asarray(positions, dtype=float)
        if positions.shape == self._u.shape and np.array_equal(positions, self._u):
            return values
        return values[[self._index[float(p)] for p in positions]]


InverseDynamics = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""inv_dyn(q, qd, qdd) -> tau, of the form A(q) qdd + qd^T B(q) qd + C(q) (what TOPP-RA can take)."""


@dataclass(frozen=True, eq=False)
class Parametrization:
    """The time-optimal rest-to-rest parametrisation of a :class:`SampledPath` (from :func:`parametrize`).

    ``ok``: a parametrisation was found (else ``time`` is NaN and ``message`` says why); ``sd`` (N+1): path speed du/dt
    at the gridpoints; ``sdd`` (N): the constant path acceleration over each interval, (sd_{i+1}^2 - sd_i^2) /
    (2 (u_{i+1} - u_i)), consistent with ``sd``; ``time``: sum over the intervals of 2 du / (sd_i + sd_{i+1});
    ``a``, ``b``, ``c`` (N+1 x n): tau = a sdd + b sd^2 + c at each gridpoint (TOPP-RA's coefficients)."""

    ok: bool
    time: float
    u: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    message: str = ""

    def torques(self) -> tuple[np.ndarray, np.ndarray]:
        """The torque of inv_dyn at both ends of each interval with that interval's sdd, (N x n) each: at u_i
        with (sd_i, sdd_i) and at u_{i+1} with (sd_{i+1}, sdd_i) - the two points at which TOPP-RA's interpolation
        scheme imposes the bounds on an interval."""
        x = self.sd**2
        u = self.sdd[:, None]
        left = self.a[:-1] * u + self.b[:-1] * x[:-1, None] + self.c[:-1]
        right = self.a[1:] * u + self.b[1:] * x[1:, None] + self.c[1:]
        return left, right


def _abc(path: SampledPath, inv_dyn: InverseDynamics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TOPP-RA's coefficients of tau = a sdd + b sd^2 + c, formed as toppra's SecondOrderConstraint forms them."""
    zero = np.zeros(path.dof)
    c = np.array([inv_dyn(q, zero, zero) for q in path.q])
    a = np.array([inv_dyn(q, zero, dq) for q, dq in zip(path.q, path.dq, strict=True)]) - c
    b = np.array([inv_dyn(q, dq, ddq) for q, dq, ddq in zip(path.q, path.dq, path.ddq, strict=True)]) - c
    return a, b, c


def parametrize(
    path: SampledPath,
    inv_dyn: InverseDynamics,
    tau_min: np.ndarray | Sequence[float],
    tau_max: np.ndarray | Sequence[float],
    sd_max: float,
) -> Parametrization:
    """The time-optimal rest-to-rest parametrisation of ``path`` by TOPP-RA under tau_min <= inv_dyn(q, qd, qdd)
    <= tau_max and |du/dt| <= sd_max.

    ``tau_min`` / ``tau_max``: the bounds, n values or one row of n per gridpoint (N+1 x n; e.g. widened by a
    friction term that depends on the point).  toppra's ``SecondOrderConstraint`` takes ``inv_dyn`` (interpolation
    discretisation, seidel solver); the extra path coordinate u with a ``JointVelocityConstraint`` of sd_max imposes
    the speed limit exactly.  Raises :class:`ToppraMissingError` without toppra; a path that TOPP-RA cannot
    parametrise (no rest-to-rest traversal within the bounds, or a numerical failure) gives ``ok = False`` with a
    message instead of an exception."""
    toppra = _toppra()
    from toppra.constraint import DiscretizationType, JointVelocityConstraint, SecondOrderConstraint

    n = path.dof
    u = path.u
    npts = len(u)
    lo = np.broadcast_to(np.asarray(tau_min, dtype=float), (npts, n))
    hi = np.broadcast_to(np.asarray(tau_max, dtype=float), (npts, n))
    a, b, c = _abc(path, inv_dyn)
    nan_result = Parametrization(False, math.nan, u, np.full(npts, math.nan), np.full(npts - 1, math.nan), a, b, c)
    if not (math.isfinite(sd_max) and sd_max > 0.0):
        return dataclasses.replace(nan_result, message=f"the path speed limit must be positive, got {sd_max!r}")
    if np.any(lo >= hi):
        i, j = np.argwhere(lo >= hi)[0]
        return dataclasses.replace(
            nan_result,
            message=f"empty torque range of joint {j + 1} at u = {u[i]:.6g}: [{lo[i, j]:.6g}, {hi[i, j]:.6g}]",
        )
    grid = _GridPath(path)
    index = grid._index
    # F w <= g with w the n torques: [I; -I] w <= [hi; -lo] at the gridpoint (toppra hands F and g the path
    # position p, whose last coordinate is u, so the row of that gridpoint is found from it).
    F = np.vstack([np.eye(n), -np.eye(n)])
    g_rows = np.hstack([hi, -lo])

    def constraint_F(p: np.ndarray) -> np.ndarray:  # noqa: N802 - toppra's name
        return F

    def constraint_g(p: np.ndarray) -> np.ndarray:
        return g_rows[index[float(p[-1])]]

    def inv_dyn_u(p: np.ndarray, pd: np.ndarray, pdd: np.ndarray) -> np.ndarray:
        return inv_dyn(p[:n], pd[:n], pdd[:n])  # the u coordinate carries no dynamics

    torque = SecondOrderConstraint(
        inv_dyn_u, constraint_F, constraint_g, dof=n + 1, discretization_scheme=DiscretizationType.Interpolation
    )
    vlim = np.array([[-math.inf, math.inf]] * n + [[-sd_max, sd_max]])
    speed = JointVelocityConstraint(vlim)
    try:
        with _quiet_toppra(), np.errstate(all="ignore"):
            algo = toppra.algorithm.TOPPRA([torque, speed], grid, gridpoints=u, solver_wrapper="seidel")
            _, sd, _ = algo.compute_parameterization(0.0, 0.0)
            code = algo.problem_data.return_code
    except (toppra.exceptions.ToppraError, ValueError, ArithmeticError, AssertionError, LookupError) as e:
        return dataclasses.replace(nan_result, message=f"TOPP-RA failed: {type(e).__name__}: {e}")
    if sd is None or code.name != "Ok" or not np.all(np.isfinite(sd)):
        what = {"FailUncontrollable": "no rest-to-rest traversal within the bounds (not controllable)"}.get(
            code.name, str(code.value)
        )
        return dataclasses.replace(nan_result, message=f"TOPP-RA: {what}")
    sd = np.asarray(sd, dtype=float)
    x = sd**2
    sdd = np.diff(x) / (2.0 * np.diff(u))
    avg = sd[1:] + sd[:-1]
    if np.any(avg <= 0.0):
        return dataclasses.replace(nan_result, message="TOPP-RA: the path stops inside (zero speed at two gridpoints)")
    time = float(np.sum(2.0 * np.diff(u) / avg))
    return Parametrization(True, time, u, sd, sdd, a, b, c)


# ---- the FMU's inverse dynamics -------------------------------------------------------------------------------


class FMUInverseDynamics:
    """tau = M(q) (qdd - f_qd(q, qd, 0)) from the FMU's Model Exchange derivatives, on an instance with the given
    ``parameters`` (pass kf[i] = 0 for TOPP-RA's form).

    f is affine in the torque only inside the clamp [tau_min, tau_max], so it is probed there: at the middle t0 of
    the range and at t0 + d_j e_j, d_j a quarter of joint j's range.  Column j of M(q)^-1 = d f_qd / d tau is
    (f(q, 0, t0 + d_j e_j) - f(q, 0, t0)) / d_j (exact up to rounding), and the unclamped f_qd(q, qd, 0) =
    f(q, qd, t0) - M^-1 t0 (t0 = 0 for Table 3's symmetric bounds).

    Values are cached by (q, qd, qdd): TOPP-RA asks for inv_dyn(q, 0, 0), inv_dyn(q, 0, q') and inv_dyn(q, q', q'')
    at each gridpoint, and the relaxed and the conservative solves ask for the same points."""

    def __init__(
        self,
        linearizer: Linearizer,
        parameters: dict[str, float],
        tau_min: Sequence[float],
        tau_max: Sequence[float],
    ) -> None:
        self.lin = linearizer
        self.parameters = dict(parameters)
        lo = np.asarray(tau_min, dtype=float)
        hi = np.asarray(tau_max, dtype=float)
        self._t0 = 0.5 * (lo + hi)
        self._d = 0.25 * (hi - lo)
        self._centred = not np.any(self._t0)
        self._minv: dict[bytes, np.ndarray] = {}
        self._mass: dict[bytes, np.ndarray] = {}
        self._f: dict[tuple[bytes, bytes], np.ndarray] = {}
        self._tau: dict[tuple[bytes, bytes, bytes], np.ndarray] = {}

    def _call(self, x: Sequence[float], tau: Sequence[float]) -> np.ndarray:
        try:
            return self.lin.f(x, tau, self.parameters)[3:]
        except FMICallException as e:
            raise FMUCallError(
                f"the FMU's Model Exchange interface failed ({e}) with parameters {self.parameters}"
            ) from None

    def _inverse_mass(self, q: np.ndarray) -> np.ndarray:
        key = q.tobytes()
        out = self._minv.get(key)
        if out is None:
            x = [*q, 0.0, 0.0, 0.0]
            f0 = self._call(x, self._t0)
            cols = []
            for j in range(3):
                tau = self._t0.copy()
                tau[j] += self._d[j]
                cols.append((self._call(x, tau) - f0) / self._d[j])
            out = np.column_stack(cols)
            self._minv[key] = out
        return out

    def accel(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """f_qd(q, qd, tau = 0) of the unclamped model: the joint accelerations with no torque applied."""
        key = (q.tobytes(), qd.tobytes())
        out = self._f.get(key)
        if out is None:
            out = self._call([*q, *qd], self._t0)
            if not self._centred:
                out = out - self._inverse_mass(q) @ self._t0
            self._f[key] = out
        return out

    def mass(self, q: np.ndarray) -> np.ndarray:
        """M(q), the inverse of d qdd / d tau."""
        key = q.tobytes()
        out = self._mass.get(key)
        if out is None:
            out = np.linalg.inv(self._inverse_mass(q))
            self._mass[key] = out
        return out

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        qdd = np.ascontiguousarray(qdd, dtype=float)
        key = (q.tobytes(), qd.tobytes(), qdd.tobytes())
        out = self._tau.get(key)
        if out is None:
            out = self.mass(q) @ (qdd - self.accel(q, qd))
            self._tau[key] = out
        return out


# ---- the scenario's path -------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OptimalTraversal:
    """The time-optimal rest-to-rest traversal of one targeted segment's path (module docstring).

    ``time``: the bound (s), the minimum time with the torque limits widened by the friction bound (a lower bound
    on every traversal within the limits); ``time_conservative``: with the limits tightened by it (feasible with
    friction); both NaN, with ``reason`` saying why, if there is none (``reason`` is "" otherwise; the conservative
    time alone may be NaN when only the widened problem is feasible).  ``segment``/``mode``: the segment and its
    primitive; ``s_target``, ``s_bar`` (Section 5.1); ``s``: the gridpoints (path parameter from 0 to s_target);
    ``sd``/``sd_conservative``: the two speed profiles (signed like s); ``peak_effort``/``peak_effort_conservative``:
    per joint the largest torque of each profile with the FMU's friction added, as a fraction of its bound in that
    direction (as in :class:`harness.verdict.Verdict`; the bound's profile may exceed 1 by up to the friction
    margin, the conservative one does not); ``friction_margin``: per joint the largest kf_i |dq_i/ds| s_bar (the
    widening); ``primitive``: the path (``q_of_s``).
    """

    time: float
    time_conservative: float
    s_target: float
    s_bar: float
    reason: str
    segment: int
    mode: str
    s: np.ndarray
    sd: np.ndarray
    sd_conservative: np.ndarray
    peak_effort: tuple[float, float, float]
    peak_effort_conservative: tuple[float, float, float]
    friction_margin: tuple[float, float, float]
    primitive: Primitive | None = None

    @property
    def ok(self) -> bool:
        """True if the bound was computed."""
        return not self.reason

    @property
    def gridpoints(self) -> int:
        """Number of grid intervals N."""
        return max(len(self.s) - 1, 0)

    def sdd(self, conservative: bool = False) -> np.ndarray:
        """The path acceleration over each grid interval (N values) of the bound's (or the conservative) profile."""
        sd = self.sd_conservative if conservative else self.sd
        return np.diff(sd**2) / (2.0 * np.diff(self.s))  # sdd = d(sd^2 / 2) / ds, signed like s

    def summary(self) -> str:
        """One line: the bound and the conservative time, or why there is none."""
        if not self.ok:
            return f"no time-optimal traversal: {self.reason}"
        unit = "rad" if self.mode == "slide" else "m"
        peaks = " / ".join(f"{100 * p:.0f}" for p in self.peak_effort)
        tight = (
            f"{self.time_conservative:.4f} s" if math.isfinite(self.time_conservative) else "none (friction margin too "
            "wide)"
        )
        return (
            f"time-optimal {self.mode.capitalize()} to s = {self.s_target:g} {unit} at |sd| <= {self.s_bar:g} "
            f"{unit}/s: bound {self.time:.4f} s (friction relaxed), conservative {tight}; "
            f"peak efforts {peaks} % of the bounds ({self.gridpoints} grid intervals)"
        )


def _failed(segment: int, mode: str, s_target: float, s_bar: float, reason: str) -> OptimalTraversal:
    nan3 = (math.nan, math.nan, math.nan)
    empty = np.zeros(0)
    return OptimalTraversal(
        math.nan, math.nan, s_target, s_bar, reason, segment, mode, empty, empty, empty, nan3, nan3, nan3
    )


def _grid_size(length: float, gridpoints: int | None) -> int:
    """N intervals: ``gridpoints`` if given, else at least GRIDPOINTS and a multiple of reachable's 2 mm steps
    (so that its points are gridpoints)."""
    if gridpoints is not None:
        if gridpoints < 2:
            raise ValueError(f"gridpoints must be at least 2, got {gridpoints}")
        return int(gridpoints)
    steps = max(1, math.ceil(length / CHECK_STEP))
    return steps * math.ceil(GRIDPOINTS / steps)


def _sample(prim: Primitive, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q(s), dq/ds and d2q/ds2 (central difference of the exact dq/ds) at the points s."""
    q = np.array([prim.q_of_s(float(v)) for v in s])
    dq = np.array([prim.dq_ds(float(v)) for v in s])
    ddq = np.array(
        [(np.array(prim.dq_ds(float(v) + FD_STEP)) - np.array(prim.dq_ds(float(v) - FD_STEP))) / (2 * FD_STEP)
         for v in s]
    )  # fmt: skip
    return q, dq, ddq


def _leaves_range(geom: Geometry, prim: Primitive, s_in: float, s_out: float) -> str:
    """Where between s_in (inside the joint ranges) and s_out (outside) the path leaves them (bisection), and
    which joint does, in words."""

    def violation(s: float) -> JointLimitError | KinematicsError | None:
        try:
            bad = limit_violations(geom, prim.q_of_s(s), tol=0.0)
        except KinematicsError as e:
            return e
        return bad[0] if bad else None

    for _ in range(60):
        mid = 0.5 * (s_in + s_out)
        if mid in (s_in, s_out):
            break
        if violation(mid) is None:
            s_in = mid
        else:
            s_out = mid
    e = violation(s_out)
    if isinstance(e, JointLimitError):
        j = e.joint - 1
        unit = ("rad", "m", "rad")[j]
        side = "q_min" if e.limit == geom.q_min[j] else "q_max"
        return (
            f"the path leaves joint {e.joint}'s range at s = {s_out:.4g}: q{e.joint} reaches {side} = {e.limit:.6g} "
            f"{unit} (Table 3: [{geom.q_min[j]:.6g}, {geom.q_max[j]:.6g}] {unit})"
        )
    return f"the path leaves the arm's reach at s = {s_out:.4g}: {e}"


def _peaks(p: Parametrization, friction: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Per joint the largest torque of a profile with the friction torque kf q'(u) du/dt added, as a fraction of
    its bound in that direction.  ``friction``: kf q'(u) per gridpoint (N+1 x 3), per unit of du/dt."""
    left, right = p.torques()
    left = left + friction[:-1] * p.sd[:-1, None]
    right = right + friction[1:] * p.sd[1:, None]
    tau = np.vstack([left, right])
    return np.max(np.maximum(tau / hi, tau / lo), axis=0)


def _start_of(scenario: Scenario, segment: int, geom: Geometry) -> tuple[tuple[float, float, float], str]:
    """The joints where ``segment`` starts, walked as harness.verdict.reachable walks the segments before it (each
    from the previous target); or a reason why it cannot be known."""
    segments = scenario.segments()
    q = scenario.start_joints()
    for k in range(segment):
        s_t = scenario.target(k)
        if s_t is None:
            return q, (
                f"segment {k} ({segments[k].mode}) before segment {segment} has no target: where segment {segment} "
                "starts depends on the operator"
            )
        try:
            q = make_primitive(segments[k].mode, geom, forward(geom, q)).q_of_s(float(s_t))
        except (KinematicsError, PrimitiveError) as e:
            return q, f"segment {k} ({segments[k].mode}) does not reach its target s = {s_t:g}: {e}"
    return q, ""


def optimal_traversal(
    scenario: Scenario,
    segment: int | None = None,
    linearizer: Linearizer | None = None,
    gridpoints: int | None = None,
) -> OptimalTraversal:
    """The time-optimal rest-to-rest traversal of ``segment``'s path (None: the last segment with a target) of
    ``scenario`` under Table 3's torque limits, with the FMU's friction, and |sd| <= the segment's s_bar (Section
    5.1), from the FMU's own dynamics (module docstring).

    The path is the segment's primitive (Section 4) from where it starts (the scenario's start for the first
    segment, the previous segment's target after that, as :func:`harness.verdict.reachable` walks it) to s_target.
    ``linearizer``: a :class:`~harness.tuning.linearise.Linearizer` to reuse across calls (a
    sweep); by default one is made and closed here.  ``gridpoints``: grid intervals (default: see
    :func:`_grid_size`).

    A path that leaves Table 3's joint ranges or has a point the arm cannot hold at rest, or for which TOPP-RA finds
    no rest-to-rest parametrisation, gives ``time`` = NaN and a ``reason``.  Raises :class:`NoTargetError` when the
    scenario (or ``segment``) has no target, :class:`ToppraMissingError` without toppra, and FMUCallError when the
    FMU refuses the parameters.
    """
    _toppra()  # fail early and clearly without it
    segment, s_target, mode = _target_segment(scenario, segment)
    s_bar = float(scenario.joystick.s_bar[mode])

    md = scenario.resolved_model_description()
    geom = Geometry.from_model_description(md)
    start = start_values(md)
    lo = np.array([start[f"tau_min[{i}]"] for i in JOINTS])
    hi = np.array([start[f"tau_max[{i}]"] for i in JOINTS])
    kf = np.array([start[f"kf[{i}]"] for i in JOINTS])

    q0, why = _start_of(scenario, segment, geom)
    if why:
        return _failed(segment, mode, s_target, s_bar, why)
    prim = make_primitive(mode, geom, forward(geom, q0))
    if s_target == 0.0:
        zero, z3 = np.zeros(1), (0.0, 0.0, 0.0)
        return OptimalTraversal(0.0, 0.0, 0.0, s_bar, "", segment, mode, zero, zero, zero, z3, z3, z3, prim)

    # Walk the path in u = |s| (toppra's positions increase): s = sign u, dq/du = sign dq/ds, d2q/du2 = d2q/ds2.
    sign = 1.0 if s_target > 0.0 else -1.0
    n = _grid_size(abs(s_target), gridpoints)
    u = np.linspace(0.0, abs(s_target), n + 1)
    s = sign * u
    s[0] = 0.0  # not -0.0
    # Joint ranges first (also keeps the FMU's end stops, which act outside them, out of the dynamics).
    why = _range_failure(geom, prim, s)
    if why:
        return _failed(segment, mode, s_target, s_bar, why)
    try:
        q, dq, ddq = _sample(prim, s)
    except (KinematicsError, PrimitiveError) as e:
        return _failed(segment, mode, s_target, s_bar, f"the path cannot be differentiated: {e}")
    path = SampledPath(u, q, sign * dq, ddq)

    from .tuning.linearise import Linearizer

    own = linearizer is None
    lin = Linearizer() if own else linearizer
    try:
        params = {**scenario.parameters, **{f"kf[{i}]": 0.0 for i in JOINTS}}
        inv_dyn = FMUInverseDynamics(lin, params, lo, hi)
        why = _holding_failure(inv_dyn, q, s, lo, hi)
        if why:
            return _failed(segment, mode, s_target, s_bar, why)
        # The friction torque kf q'(s) sd is bounded by phi = kf |q'(s)| s_bar at each gridpoint.
        per_speed = kf * path.dq  # friction per unit of du/dt
        phi = np.abs(per_speed) * s_bar
        relaxed = parametrize(path, inv_dyn, lo - phi, hi + phi, s_bar)
        if not relaxed.ok:
            return _failed(segment, mode, s_target, s_bar, relaxed.message)
        if np.all(lo + phi < hi - phi):
            tight = parametrize(path, inv_dyn, lo + phi, hi - phi, s_bar)
        else:
            tight = dataclasses.replace(relaxed, ok=False, time=math.nan, sd=np.full(n + 1, math.nan))
    finally:
        if own:
            lin.close()
    peak = _peaks(relaxed, per_speed, lo, hi)
    nan3 = np.full(3, math.nan)
    peak_c = _peaks(tight, per_speed, lo, hi) if tight.ok else nan3
    return OptimalTraversal(
        time=relaxed.time,
        time_conservative=tight.time,
        s_target=float(s_target),
        s_bar=s_bar,
        reason="",
        segment=segment,
        mode=mode,
        s=s,
        sd=sign * relaxed.sd,
        sd_conservative=sign * tight.sd,
        peak_effort=_triple(peak),
        peak_effort_conservative=_triple(peak_c),
        friction_margin=_triple(phi.max(axis=0)),
        primitive=prim,
    )


def _target_segment(scenario: Scenario, segment: int | None) -> tuple[int, float, str]:
    """(segment, its s_target, its mode) of the traversal: ``segment`` (None: the last with a target); ValueError
    for no such segment, NoTargetError for one without a target."""
    segments = scenario.segments()
    if segment is None:
        targeted = [k for k in range(len(segments)) if scenario.target(k) is not None]
        if not targeted:
            raise NoTargetError(
                f"scenario {scenario.name!r} has no target (target.s): the time-optimal traversal needs the end of "
                "the path; give a segment a target"
            )
        segment = targeted[-1]
    if not 0 <= segment < len(segments):
        raise ValueError(f"scenario {scenario.name!r} has {len(segments)} segment(s); no segment {segment}")
    s_target = scenario.target(segment)
    mode = segments[segment].mode
    if s_target is None:
        raise NoTargetError(f"segment {segment} ({mode}) of scenario {scenario.name!r} has no target (target.s)")
    return segment, s_target, mode


def _range_failure(geom: Geometry, prim: Primitive, s: np.ndarray) -> str:
    """Why the path's gridpoints ``s`` leave Table 3's joint ranges ("" if they do not)."""
    for k, sk in enumerate(s):
        try:
            bad = limit_violations(geom, prim.q_of_s(float(sk)), tol=0.0)
        except KinematicsError as e:
            bad = [e]
        if bad:
            if k == 0:
                return f"the path starts outside the joint ranges: {bad[0]}"
            return _leaves_range(geom, prim, float(s[k - 1]), float(sk))
    return ""


def _holding_failure(inv_dyn: FMUInverseDynamics, q: np.ndarray, s: np.ndarray, lo: np.ndarray,
                     hi: np.ndarray) -> str:  # fmt: skip
    """Why the arm cannot be held at rest at a gridpoint ("" if it can everywhere); friction does not act at rest,
    so the kf = 0 instance gives the true holding torque."""
    zero = np.zeros(3)
    for k in range(len(s)):
        hold = inv_dyn(q[k], zero, zero)
        out = np.flatnonzero(~((lo < hold) & (hold < hi)))
        if out.size:
            j = int(out[0])
            return (f"the arm cannot hold the point s = {s[k]:.4g}: joint {j + 1} needs {hold[j]:.5g} {_EFFORT[j]} at "
                    f"rest, outside Table 3's [{lo[j]:.5g}, {hi[j]:.5g}] {_EFFORT[j]}")  # fmt: skip
    return ""


def _triple(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))
