"""Motion primitives Move, Slide and Lift (Sloth and Pedersen, IFAC 2017, Section 4) and their joint
parameterisations gamma_i (Section 5.2, worked out for Lift in Section 6).

Each primitive is built from a :class:`~harness.kinematics.Geometry` and its start pose x_e0 = (x0, y0, theta0)
and gives

* ``beta(s)`` and ``dbeta_ds(s)``: the path x_e = beta(s, x_e0) of Section 4 and its derivative (the reference of
  Section 5.1, x_e,ref = beta(s), xd_e,ref = dbeta/ds * sd);
* ``gamma(i, q_i)`` and ``dgamma_dq(i, q_i)`` for joint i in 1..3: the path parameter s at which joint i is at q_i,
  gamma_i(q_i, x_e0) of Section 5.2, and its derivative, used by the trajectory generation of eqs. (6)-(10);
* ``q_of_s(s)`` = inverse(beta(s)) and ``dq_ds(s)`` = J(q)^-1 dbeta/ds, the path in joint space;
* ``can_parameterize(i)`` and ``parameterizing_joints``: which joints can set the path speed.  A joint with
  dq_i/ds = 0 at the start (one that does not move along the primitive, or is at a turning point) has no
  invertible gamma_i there; ``gamma``/``dgamma_dq`` raise :class:`NotParameterizableError` for it instead of dividing
  by zero, and eqs. (6)-(7) must leave it out of I_sat's candidates.

gamma_i is the inverse of s -> q_i(s) on the *branch of the path through x_e0*: the largest interval of s around
s = 0 on which the pose is reachable and q_i(s) is strictly monotone (``domain(i)``).  A q_i that joint i does not
reach on that branch raises :class:`OffPathError`.  Closed forms are used where they exist (all of Move and Lift, joint
1 of Slide); joints 2 and 3 of Slide are solved numerically (inverse kinematics and ``scipy.optimize.brentq`` on
the branch, the derivative from the implicit function theorem).  ``gamma_numeric``/``dgamma_dq_numeric`` give the
numerical solution for every joint of every primitive, to cross-check the closed forms.

Notation (see harness/kinematics.py): the wrist point (x~, y~) = q2 (c1, s1) + a2 (s1, -c1) of eq. (4), x~0, y~0 its
value at the start.  Two identities give every closed form: for a configuration on the q2 > 0 root of eq. (4)

    s1 x~ - c1 y~ = a2          (1')    and    c1 x~ + s1 y~ = q2          (2')

so fixing q1 puts the wrist point on the line (1'), and fixing q2 on the circle x~^2 + y~^2 = q2^2 + a2^2.

Corrections to the paper, derived in the docstrings of the classes below:

* Section 6, d gamma_Lift,3 / dq3 is printed with the wrong sign on its first term; the correct derivative is
  minus d gamma_Lift,1 / dq1 at q1 = pi/2 + theta0 - q3 (see :class:`Lift`).
* Section 6, gamma_Lift,2 carries a +- that its printed derivative drops; the derivative has the same sign,
  sigma q2 / sqrt(q2^2 + a2^2 - x~0^2), sigma = sign(y~0).  The paper restricts the robot to y~ > 0, but Table 3's
  joint range contains configurations with y~ < 0 (e.g. q1 = q_min1), so the branch is taken from x_e0.
* Section 4, beta_Slide: the factor 2 delta_y keeps the bottom of the panel at constant height only for a panel
  2 delta_y tall; with the tool frame at the top of the panel and delta_y the panel height along y3 the factor is
  delta_y (see :class:`Slide`, whose ``panel_height`` selects the factor).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar, Protocol, runtime_checkable

from scipy.optimize import brentq

from harness.kinematics import (
    HALF_PI,
    Geometry,
    Joints,
    OutOfReach,
    Pose,
    inverse_unchecked,
    joint_rates,
    wrist_point,
)

__all__ = [
    "DQDS_EPS",
    "PRIMITIVES",
    "Lift",
    "MotionPrimitive",
    "Move",
    "NotParameterizableError",
    "OffPathError",
    "Primitive",
    "PrimitiveError",
    "Slide",
    "make_primitive",
]

TWO_PI = 2.0 * math.pi

DQDS_EPS = 1e-9
"""|dq_i/ds| at the start below which joint i counts as not moving along the primitive (rad or m per unit of s)."""

_SCAN_POINTS = 400
"""Grid points on each side of s = 0 for locating the ends of a branch (``domain``)."""


class PrimitiveError(ValueError):
    """Base class of the errors of this module."""


class NotParameterizableError(PrimitiveError):
    """Joint i cannot parameterize the path: dq_i/ds = 0 (it does not move there), so gamma_i is not invertible."""


class OffPathError(PrimitiveError):
    """Joint i does not reach the given q_i on the branch of the path through the start pose."""


@runtime_checkable
class MotionPrimitive(Protocol):
    """The interface of a motion primitive (Section 4) with its joint parameterisations (Section 5.2)."""

    name: str
    geom: Geometry
    xe0: Pose

    def beta(self, s: float) -> Pose:
        """The tool pose at path parameter s, beta(s, x_e0) (Section 4)."""
        ...

    def dbeta_ds(self, s: float) -> Pose:
        """d beta / ds at s (Section 5.1)."""
        ...

    def q_of_s(self, s: float) -> Joints:
        """The joint positions on the path, inverse(beta(s)) (eq. 4)."""
        ...

    def dq_ds(self, s: float) -> Joints:
        """d q / ds = J(q(s))^-1 d beta / ds."""
        ...

    def can_parameterize(self, i: int) -> bool:
        """Whether joint i (1..3) moves at the start, so that gamma_i exists around s = 0."""
        ...

    @property
    def parameterizing_joints(self) -> tuple[int, ...]:
        """The joints (1-based) that can set the path speed in eqs. (6)-(10)."""
        ...

    def gamma(self, i: int, q_i: float) -> float:
        """gamma_i(q_i, x_e0) = s (Section 5.2)."""
        ...

    def dgamma_dq(self, i: int, q_i: float) -> float:
        """d gamma_i / d q_i at q_i (eq. 7)."""
        ...

    def gamma_slope(self, i: int, q_i: float) -> tuple[float, float]:
        """(gamma_i(q_i), d gamma_i / d q_i) together (what the path generators use)."""
        ...


def _wrap(a: float) -> float:
    """a wrapped to [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


class Primitive(ABC):
    """Common machinery of the primitives: the path in joint space, the branch of each joint, numeric gamma_i.

    ``xe0`` is the start pose (x0, y0, theta0); it must be reachable (OutOfReach otherwise) but is not checked
    against the joint limits (the arm may start a little inside an end stop).
    """

    name: ClassVar[str] = "Primitive"

    def __init__(self, geom: Geometry, xe0: Sequence[float]) -> None:
        x0, y0, th0 = (float(v) for v in xe0)
        self.geom = geom
        self.xe0: Pose = (x0, y0, th0)
        self.q0: Joints = inverse_unchecked(geom.a2, geom.delta_x, geom.delta_y, x0, y0, th0)
        self.xt0, self.yt0 = wrist_point(geom, self.xe0)
        self._setup()
        dq0 = self.dq_ds(0.0)
        self.dq0: Joints = dq0
        self._moves = tuple(abs(d) > DQDS_EPS for d in dq0)
        # The box of joint positions that a branch may not leave: Table 3's range widened by its width on each side
        # (and stretched to hold the start).  Far beyond what the end stops let the arm reach, it keeps the search
        # finite and q1 continuous (q_of_s takes q1 within pi of the start; the box is narrower than that).
        widths = [hi - lo for lo, hi in zip(geom.q_min, geom.q_max, strict=True)]
        self._box_lo = tuple(min(lo - w, q) for lo, w, q in zip(geom.q_min, widths, self.q0, strict=True))
        self._box_hi = tuple(max(hi + w, q) for hi, w, q in zip(geom.q_max, widths, self.q0, strict=True))
        self._domains: dict[int, tuple[float, float, float, float]] = {}

    @abstractmethod
    def _setup(self) -> None:
        """Precompute constants of the subclass (called before dq_ds(0) is evaluated)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(xe0={self.xe0!r})"

    # -- the path (Section 4) ---------------------------------------------------------------------------------
    @abstractmethod
    def beta(self, s: float) -> Pose:
        """The tool pose beta(s, x_e0) (Section 4)."""

    @abstractmethod
    def dbeta_ds(self, s: float) -> Pose:
        """d beta(s, x_e0) / ds (Section 5.1)."""

    @abstractmethod
    def _s_window(self) -> tuple[float, float]:
        """The interval of s searched for the ends of a branch (``domain``)."""

    def q_of_s(self, s: float) -> Joints:
        """The joints on the path, q(s) = inverse(beta(s)) by eq. (4), without limit checks.

        q1 is taken within pi of the start's q1 (continuous along the path); raises OutOfReach off the workspace.
        """
        g = self.geom
        x, y, th = self.beta(s)
        q1, q2, _ = inverse_unchecked(g.a2, g.delta_x, g.delta_y, x, y, th)
        q1 += TWO_PI * round((self.q0[0] - q1) / TWO_PI)
        return (q1, q2, HALF_PI + th - q1)

    def dq_ds(self, s: float) -> Joints:
        """dq/ds at s: differentiating forward(q(s)) = beta(s) gives J(q) dq/ds = dbeta/ds (det J = -q2 != 0)."""
        return joint_rates(self.geom, self.q_of_s(s), self.dbeta_ds(s))

    # -- which joints parameterize the path (Section 5.2) -----------------------------------------------------
    def can_parameterize(self, i: int) -> bool:
        """True if joint i moves at the start (|dq_i/ds| > DQDS_EPS at s = 0), so gamma_i exists around s = 0."""
        self._index(i)
        return self._moves[i - 1]

    @property
    def parameterizing_joints(self) -> tuple[int, ...]:
        """The joints (1-based) that can set the path speed in eqs. (6)-(10)."""
        return tuple(i + 1 for i in range(3) if self._moves[i])

    @staticmethod
    def _index(i: int) -> None:
        if i not in (1, 2, 3):
            raise ValueError(f"joint index must be 1, 2 or 3 (the paper's numbering), not {i!r}")

    def _require(self, i: int) -> None:
        self._index(i)
        if not self._moves[i - 1]:
            others = self.parameterizing_joints
            raise NotParameterizableError(
                f"joint {i} does not move along {self.name} from x_e0 = {self.xe0!r} (dq{i}/ds = "
                f"{self.dq0[i - 1]:.3g} at the start): it cannot parameterize the path; joints that can: {others}"
            )

    # -- gamma_i and its derivative ---------------------------------------------------------------------------
    def gamma(self, i: int, q_i: float) -> float:
        """gamma_i(q_i, x_e0): the path parameter s at which joint i is at q_i (Section 5.2).

        Raises NotParameterizableError if joint i does not move along the path, OffPathError if joint i does not
        reach q_i on the branch through x_e0.
        """
        self._require(i)
        return self._gamma(i, float(q_i))

    def dgamma_dq(self, i: int, q_i: float) -> float:
        """d gamma_i / d q_i at q_i = 1 / (dq_i/ds at s = gamma_i(q_i)), the factor of eq. (7).

        Raises NotParameterizableError where dq_i/ds = 0 (an end of the branch), OffPathError as :meth:`gamma`.
        """
        self._require(i)
        return self._gamma_slope(i, float(q_i))[1]

    def gamma_slope(self, i: int, q_i: float) -> tuple[float, float]:
        """(gamma_i(q_i), d gamma_i / d q_i) in one evaluation: what eqs. (7) and (8) need of a saturated joint
        (the closed forms share their work, the numerical one its root solve).  Raises as :meth:`dgamma_dq`."""
        self._require(i)
        return self._gamma_slope(i, float(q_i))

    def _gamma(self, i: int, q_i: float) -> float:
        return self._gamma_numeric(i, q_i)

    def _gamma_slope(self, i: int, q_i: float) -> tuple[float, float]:
        return self._gamma_slope_numeric(i, q_i)

    def gamma_numeric(self, i: int, q_i: float) -> float:
        """gamma_i by a root solve (scipy.optimize.brentq) of q_i(s) = q_i on the branch ``domain(i)``."""
        self._require(i)
        return self._gamma_numeric(i, float(q_i))

    def dgamma_dq_numeric(self, i: int, q_i: float) -> float:
        """d gamma_i/dq_i from the implicit function theorem, 1 / (J^-1 dbeta/ds)_i at s = gamma_numeric(i, q_i)."""
        self._require(i)
        return self._gamma_slope_numeric(i, float(q_i))[1]

    def _gamma_numeric(self, i: int, q_i: float) -> float:
        s_lo, s_hi, q_lo, q_hi = self._domain(i)
        lo, hi = (q_lo, q_hi) if q_lo <= q_hi else (q_hi, q_lo)
        if not lo <= q_i <= hi:
            raise OffPathError(
                f"joint {i} reaches [{lo:.9g}, {hi:.9g}] along {self.name} from x_e0 = {self.xe0!r} "
                f"(s in [{s_lo:.6g}, {s_hi:.6g}]), not q{i} = {q_i!r}"
            )
        k = i - 1

        def f(s: float) -> float:
            return self.q_of_s(s)[k] - q_i

        return float(brentq(f, s_lo, s_hi, xtol=1e-15, rtol=4.0 * 2.220446049250313e-16, maxiter=200))

    def _gamma_slope_numeric(self, i: int, q_i: float) -> tuple[float, float]:
        s = self._gamma_numeric(i, q_i)
        d = self.dq_ds(s)[i - 1]
        if d == 0.0:
            raise NotParameterizableError(f"dq{i}/ds = 0 at s = {s!r} along {self.name}: joint {i} turns there")
        return s, 1.0 / d

    def domain(self, i: int) -> tuple[float, float]:
        """The branch of joint i: the largest interval [s_lo, s_hi] around 0 on which the pose is reachable and
        q_i(s) is strictly monotone; gamma_i maps q_i onto it.

        The search stops at the primitive's window of s (|s| < pi for Slide, beyond the arm's reach for Move and
        Lift) and where a joint leaves Table 3's range widened by its own width on each side (for the default
        geometry q1 in [-1.52, 2.75] rad, q2 in [0.20, 1.70] m, q3 in [-1.57, 3.14] rad).  The closed forms hold on
        the whole branch; the numerical gamma_i (Slide's joints 2 and 3) only on this domain.
        """
        self._require(i)
        s_lo, s_hi, _, _ = self._domain(i)
        return (s_lo, s_hi)

    def _domain(self, i: int) -> tuple[float, float, float, float]:
        cached = self._domains.get(i)
        if cached is None:
            k = i - 1
            sign0 = 1.0 if self.dq0[k] > 0.0 else -1.0
            w_lo, w_hi = self._s_window()
            s_lo = self._branch_end(k, sign0, w_lo)
            s_hi = self._branch_end(k, sign0, w_hi)
            cached = (s_lo, s_hi, self.q_of_s(s_lo)[k], self.q_of_s(s_hi)[k])
            self._domains[i] = cached
        return cached

    def _inside(self, k: int, sign0: float, s: float) -> bool:
        """Reachable at s, inside the widened joint box, and dq_k/ds of the start's sign."""
        try:
            q = self.q_of_s(s)
            for j in range(3):
                if not self._box_lo[j] <= q[j] <= self._box_hi[j]:
                    return False
            return joint_rates(self.geom, q, self.dbeta_ds(s))[k] * sign0 > 0.0
        except (OutOfReach, ZeroDivisionError):
            return False

    def _branch_end(self, k: int, sign0: float, s_end: float) -> float:
        """Walk from 0 towards s_end on a grid, then bisect the first step that leaves the branch."""
        inside = 0.0
        step = s_end / _SCAN_POINTS
        for n in range(1, _SCAN_POINTS + 1):
            s = s_end if n == _SCAN_POINTS else n * step
            if not self._inside(k, sign0, s):
                outside = s
                for _ in range(80):
                    mid = 0.5 * (inside + outside)
                    if mid in (inside, outside):
                        break
                    if self._inside(k, sign0, mid):
                        inside = mid
                    else:
                        outside = mid
                return inside
            inside = s
        return s_end


def _lift_like_window(geom: Geometry, c0: float) -> tuple[float, float]:
    """A window of s [m] for Move and Lift: generous beyond the arm's reach (q2 up to 2 q_max2)."""
    reach = 2.0 * (abs(geom.q_max[1]) + abs(geom.a2)) + abs(c0)
    return (-reach, reach)


class _Line(Primitive):
    """What Move and Lift share: theta stays, so one wrist coordinate (x~ for Move, y~ for Lift) is its start
    value plus s and the other is constant.  Their closed forms (the subclasses' docstrings) differ in joint 1
    only:

    * joint 2: along^2 + across^2 = q2^2 + a2^2 (``_along0``: the moving coordinate at the start, ``_across``: the
      constant one), so gamma_2(q2) = sigma sqrt(q2^2 + a2^2 - across^2) - along0 with sigma = sign(along0) (the
      start's branch) and d gamma_2 / dq2 = sigma q2 / sqrt(q2^2 + a2^2 - across^2); q2 turns where along = 0.
    * joint 3: q1 = pi/2 + theta0 - q3 (eq. 4c), so gamma_3(q3) = gamma_1(pi/2 + theta0 - q3) and
      d gamma_3 / dq3 = -d gamma_1 / dq1 there.
    """

    _along_name: ClassVar[str]
    """The moving wrist coordinate's name, for messages."""

    def _setup(self) -> None:
        self._along0, self._across = self._coordinates()
        self._sigma2 = 1.0 if self._along0 >= 0.0 else -1.0
        self._window = _lift_like_window(self.geom, self._along0)

    @abstractmethod
    def _coordinates(self) -> tuple[float, float]:
        """(along0, across) of the start's wrist point."""

    @abstractmethod
    def _joint1(self, q1: float) -> tuple[float, float, float]:
        """(s, q2, d gamma_1 / dq1) on the path with joint 1 at q1."""

    def _s_window(self) -> tuple[float, float]:
        return self._window

    def _radicand2(self, q2: float) -> float:
        """along^2 = q2^2 + a2^2 - across^2 on the path with joint 2 at q2."""
        d = q2 * q2 + self.geom.a2**2 - self._across * self._across
        if d < 0.0:
            raise OffPathError(f"joint 2 does not reach q2 = {q2!r} along {self.name} from x_e0 = {self.xe0!r}")
        return d

    def _gamma(self, i: int, q_i: float) -> float:
        if i == 2:
            return self._sigma2 * math.sqrt(self._radicand2(q_i)) - self._along0
        return self._joint1(q_i if i == 1 else HALF_PI + self.xe0[2] - q_i)[0]

    def _gamma_slope(self, i: int, q_i: float) -> tuple[float, float]:
        if i == 2:
            d = self._radicand2(q_i)
            if d == 0.0:
                raise NotParameterizableError(
                    f"dq2/ds = 0 at q2 = {q_i!r} along {self.name} ({self._along_name} = 0): joint 2 turns there"
                )
            r = math.sqrt(d)
            return self._sigma2 * r - self._along0, self._sigma2 * q_i / r
        s, _, slope = self._joint1(q_i if i == 1 else HALF_PI + self.xe0[2] - q_i)
        return s, slope if i == 1 else -slope  # dq3 = -dq1 along the path (eq. 4c)


class Move(_Line):
    """Move: beta_Move(s, x_e0) = (x0 + s, y0, theta0), the tool moves along x (Section 4); s in m.

    theta is constant, so y~ = y~0 and x~ = x~0 + s.  Closed forms, derived here (the paper prints Lift's only):

    * joint 1: (1') with y~ = y~0 gives q2 = (y~0 + a2 c1) / s1, and then x~ = a2 s1 + q2 c1 = (a2 + y~0 c1) / s1:
          gamma_Move,1(q1) = (a2 + y~0 c1) / s1 - x~0,   d gamma_Move,1 / dq1 = -(y~0 + a2 c1) / s1^2 = -q2 / s1.
      Along the line y~ = y~0, sign(s1) = sign(y~0 + a2) throughout, so q1 is monotone on the whole line; for
      y~0 = -a2 the line is q1 = 0: joint 1 does not move (NotParameterizableError).
    * joint 3: q1 = pi/2 + theta0 - q3 (eq. 4c), so gamma_Move,3(q3) = gamma_Move,1(pi/2 + theta0 - q3) and
      d gamma_Move,3 / dq3 = -d gamma_Move,1 / dq1 there.
    * joint 2: x~^2 + y~0^2 = q2^2 + a2^2, so gamma_Move,2(q2) = sigma sqrt(q2^2 + a2^2 - y~0^2) - x~0 with
      sigma = sign(x~0) (the branch of the start; x~ > 0 over all of Table 3), and
      d gamma_Move,2 / dq2 = sigma q2 / sqrt(q2^2 + a2^2 - y~0^2); q2 turns (dq2/ds = 0) at x~ = 0.
    """

    name: ClassVar[str] = "Move"
    _along_name: ClassVar[str] = "x~"

    def _coordinates(self) -> tuple[float, float]:
        return self.xt0, self.yt0

    def beta(self, s: float) -> Pose:
        """beta_Move(s, x_e0) = (x0 + s, y0, theta0) (Section 4)."""
        x0, y0, th0 = self.xe0
        return (x0 + s, y0, th0)

    def dbeta_ds(self, s: float) -> Pose:
        """d beta_Move / ds = (1, 0, 0)."""
        return (1.0, 0.0, 0.0)

    def _joint1(self, q1: float) -> tuple[float, float, float]:
        s1 = math.sin(q1)
        c1 = math.cos(q1)
        a2 = self.geom.a2
        q2 = (self.yt0 + a2 * c1) / s1 if s1 != 0.0 else math.nan
        if not q2 > 0.0:
            raise OffPathError(
                f"joint 1 does not reach q1 = {q1!r} along Move from x_e0 = {self.xe0!r} (q2 = {q2:.6g})"
            )
        return ((a2 + self.yt0 * c1) / s1 - self.xt0, q2, -q2 / s1)


class Lift(_Line):
    """Lift: beta_Lift(s, x_e0) = (x0, y0 + s, theta0), the tool moves along y (Sections 4 and 6); s in m.

    theta is constant, so x~ = x~0 and y~ = y~0 + s.  Section 6's formulas, checked:

    * joint 1: (1') with x~ = x~0 gives q2 = (x~0 - a2 s1) / c1 and y~ = q2 s1 - a2 c1 = (x~0 s1 - a2) / c1, so
          gamma_Lift,1(q1) = (s1 x~0 - a2) / c1 - y~0                                             (as printed)
          d gamma_Lift,1 / dq1 = s1 (x~0 s1 - a2) / c1^2 + x~0 = (x~0 - a2 s1) / c1^2 = q2 / c1     (as printed)
      sign(c1) = sign(x~0 - a2) along the whole line (q1 is monotone); c1 > 0 on Table 3's range.
    * joint 3: q1 = pi/2 + theta0 - q3 (eq. 4c), gamma_Lift,3(q3) = gamma_Lift,1(pi/2 + theta0 - q3) (as printed),
      and by the chain rule (dq1/dq3 = -1), with q1 = pi/2 + theta0 - q3,
          d gamma_Lift,3 / dq3 = -[s1 (x~0 s1 - a2) / c1^2 + x~0] = -(x~0 - a2 s1) / c1^2.
      THE PAPER PRINTS  s1 (x~0 s1 - a2) / c1^2 - x~0  (only the x~0 term negated), which is wrong: at the default
      start (q = (0.6, 0.9, 0.97...)) it gives -0.567 where the true derivative (and the finite difference) is
      -1.090.
    * joint 2: x~0^2 + y~^2 = q2^2 + a2^2, gamma_Lift,2(q2) = sigma sqrt(q2^2 + a2^2 - x~0^2) - y~0 (as printed,
      with the +- made explicit: sigma = sign(y~0), the start's branch), and
          d gamma_Lift,2 / dq2 = sigma q2 / sqrt(q2^2 + a2^2 - x~0^2)
      (the paper prints it without the sigma, right only for y~ > 0).  The paper assumes y~ > 0, but y~ < 0 occurs
      within Table 3 (e.g. at q1 = q_min1 = -0.1016, y~ = q2 s1 - a2 c1 < 0), so sigma comes from x_e0.  Joint 2
      turns (dq2/ds = y~/q2 = 0) at y~ = 0: a start with y~0 = 0 cannot use joint 2, and gamma_Lift,2 covers only
      the side of y~ = 0 that holds the start.
    """

    name: ClassVar[str] = "Lift"
    _along_name: ClassVar[str] = "y~"

    def _coordinates(self) -> tuple[float, float]:
        return self.yt0, self.xt0

    def beta(self, s: float) -> Pose:
        """beta_Lift(s, x_e0) = (x0, y0 + s, theta0) (Section 4)."""
        x0, y0, th0 = self.xe0
        return (x0, y0 + s, th0)

    def dbeta_ds(self, s: float) -> Pose:
        """d beta_Lift / ds = (0, 1, 0) (Section 6)."""
        return (0.0, 1.0, 0.0)

    def _joint1(self, q1: float) -> tuple[float, float, float]:
        s1 = math.sin(q1)
        c1 = math.cos(q1)
        a2 = self.geom.a2
        q2 = (self.xt0 - a2 * s1) / c1 if c1 != 0.0 else math.nan
        if not q2 > 0.0:
            raise OffPathError(
                f"joint 1 does not reach q1 = {q1!r} along Lift from x_e0 = {self.xe0!r} (q2 = {q2:.6g})"
            )
        return ((s1 * self.xt0 - a2) / c1 - self.yt0, q2, q2 / c1)


class Slide(Primitive):
    """Slide: the panel turns about the top's fixed x while its bottom stays at constant height (Section 4).

        beta_Slide(s, x_e0) = (x0, y0 + h (cos(theta0 + s) - cos(theta0)), theta0 + s),   s in rad,

    with h = ``panel_height``.  The paper prints h = 2 delta_y.  The panel's axis y3 is (c13, s13) =
    (-sin theta, cos theta); with the tool frame at the top of the panel and the panel's bottom a height H below it
    along y3, the bottom is at y - H cos(theta), which is constant along the path iff y = y0 + H (cos theta -
    cos theta0), i.e. h = H.  Reading delta_y as the panel's height along y3 (tool frame at the top, the panel
    spanning y3 in [0, delta_y] of frame 3, as Table 2's "elevation of panel" and variables.h suggest), the
    paper's factor 2 delta_y contradicts its own description: the bottom would rise by delta_y (cos theta -
    cos theta0).  The printed factor is right only for a panel 2 delta_y tall, gripped at its middle.
    ``panel_height=None`` (the default) takes h = delta_y, the described motion; :meth:`as_printed` takes the
    paper's h = 2 delta_y.

    x~ and y~ are affine in (cos theta, sin theta), theta = theta0 + s:
        x~ = x0 + delta_y sin theta - delta_x cos theta
        y~ = (y0 - h cos theta0) + (h - delta_y) cos theta - delta_x sin theta

    * joint 1, closed form: (1') reads F(theta, q1) = s1 x~ - c1 y~ - a2 = P + Q cos theta + R sin theta = 0 with
      P = s1 x0 - c1 (y0 - h cos theta0) - a2, Q = -delta_x s1 - (h - delta_y) c1, R = delta_y s1 + delta_x c1, so
          theta = psi + sigma acos(-P / rho),   rho = hypot(Q, R),   psi = atan2(R, Q),
          gamma_Slide,1(q1) = theta - theta0 (wrapped to [-pi, pi)),
      sigma = sign(sin(theta0 - psi)) at the start's q1 (the two roots meet, and q1 turns, where |P / rho| = 1, so
      sigma is constant on the branch).  By the implicit function theorem, with dF/dq1 = c1 x~ + s1 y~ = q2 (2'):
          d gamma_Slide,1 / dq1 = -q2 / dF/dtheta,   dF/dtheta = R cos theta - Q sin theta.
    * joints 2 and 3: the conditions x~^2 + y~^2 = q2^2 + a2^2 and (1') with q1 = theta + pi/2 - q3 are
      trigonometric polynomials of degree 2 in theta (quartics): solved numerically on the branch (brentq), with
      d gamma_i / dq_i = 1 / (J^-1 dbeta/ds)_i.
    """

    name: ClassVar[str] = "Slide"

    def __init__(self, geom: Geometry, xe0: Sequence[float], panel_height: float | None = None) -> None:
        self.panel_height = float(geom.delta_y if panel_height is None else panel_height)
        super().__init__(geom, xe0)

    @classmethod
    def as_printed(cls, geom: Geometry, xe0: Sequence[float]) -> Slide:
        """Slide with the paper's printed factor h = 2 delta_y (Section 4)."""
        return cls(geom, xe0, panel_height=2.0 * geom.delta_y)

    def __repr__(self) -> str:
        return f"Slide(xe0={self.xe0!r}, panel_height={self.panel_height!r})"

    def _setup(self) -> None:
        g = self.geom
        x0, y0, th0 = self.xe0
        h = self.panel_height
        # x~ = X0 + Xc cos(theta) + Xs sin(theta),  y~ = Y0 + Yc cos(theta) + Ys sin(theta)
        self._X = (x0, -g.delta_x, g.delta_y)
        self._Y = (y0 - h * math.cos(th0), h - g.delta_y, -g.delta_x)
        _, psi, _, _ = self._pqr(self.q0[0])
        self._sigma1 = 1.0 if math.sin(th0 - psi) >= 0.0 else -1.0

    def beta(self, s: float) -> Pose:
        """beta_Slide(s, x_e0) = (x0, y0 + h (cos(theta0 + s) - cos theta0), theta0 + s) (Section 4)."""
        x0, y0, th0 = self.xe0
        th = th0 + s
        return (x0, y0 + self.panel_height * (math.cos(th) - math.cos(th0)), th)

    def dbeta_ds(self, s: float) -> Pose:
        """d beta_Slide / ds = (0, -h sin(theta0 + s), 1)."""
        return (0.0, -self.panel_height * math.sin(self.xe0[2] + s), 1.0)

    def _s_window(self) -> tuple[float, float]:
        return (-math.pi, math.pi)

    def _pqr(self, q1: float) -> tuple[float, float, float, float]:
        """(rho, psi, P, c = -P/rho) of the equation P + Q cos(theta) + R sin(theta) = 0 for joint 1 at q1."""
        s1 = math.sin(q1)
        c1 = math.cos(q1)
        X0, Xc, Xs = self._X
        Y0, Yc, Ys = self._Y
        P = s1 * X0 - c1 * Y0 - self.geom.a2
        Q = s1 * Xc - c1 * Yc
        R = s1 * Xs - c1 * Ys
        rho = math.hypot(Q, R)
        return (rho, math.atan2(R, Q), P, -P / rho if rho > 0.0 else math.inf)

    def _joint1(self, q1: float) -> tuple[float, float, float]:
        """(s, q2, dF/dtheta) on the path with joint 1 at q1 (closed form, see the class docstring)."""
        _, psi, _, c = self._pqr(q1)
        if not -1.0 <= c <= 1.0:
            raise OffPathError(f"joint 1 does not reach q1 = {q1!r} along Slide from x_e0 = {self.xe0!r}")
        th = psi + self._sigma1 * math.acos(c)
        ct = math.cos(th)
        st = math.sin(th)
        X0, Xc, Xs = self._X
        Y0, Yc, Ys = self._Y
        xt = X0 + Xc * ct + Xs * st
        yt = Y0 + Yc * ct + Ys * st
        s1 = math.sin(q1)
        c1 = math.cos(q1)
        q2 = c1 * xt + s1 * yt
        if not q2 > 0.0:
            raise OffPathError(
                f"joint 1 does not reach q1 = {q1!r} along Slide from x_e0 = {self.xe0!r} on the start's branch "
                f"(it would need q2 = {q2:.6g})"
            )
        # dF/dtheta = s1 dx~/dtheta - c1 dy~/dtheta = R cos(theta) - Q sin(theta)
        dF = s1 * (Xs * ct - Xc * st) - c1 * (Ys * ct - Yc * st)
        return (_wrap(th - self.xe0[2]), q2, dF)

    def _gamma(self, i: int, q_i: float) -> float:
        if i == 1:
            return self._joint1(q_i)[0]
        return self._gamma_numeric(i, q_i)

    def _gamma_slope(self, i: int, q_i: float) -> tuple[float, float]:
        if i == 1:
            s, q2, dF = self._joint1(q_i)
            if dF == 0.0:
                raise NotParameterizableError(f"dq1/ds = 0 at q1 = {q_i!r} along Slide: joint 1 turns there")
            return s, -q2 / dF
        return self._gamma_slope_numeric(i, q_i)


PRIMITIVES: dict[str, type[Primitive]] = {"move": Move, "slide": Slide, "lift": Lift}
"""The primitives by lower-case name (Section 4, the joystick's three modes of Fig. 3)."""


def make_primitive(name: str, geom: Geometry, xe0: Sequence[float]) -> Primitive:
    """The primitive called ``name`` ("Move", "Slide" or "Lift", any case) from start pose ``xe0``."""
    try:
        cls = PRIMITIVES[name.lower()]
    except KeyError:
        raise ValueError(f"unknown motion primitive {name!r}; expected one of Move, Slide, Lift") from None
    return cls(geom, xe0)
