"""Kinematics of WallMo's 3-joint planar arm (Sloth and Pedersen, IFAC 2017, Section 3.1).

Equation numbers are the paper's.  The joints are q = (q1, q2, q3): q1 and q3 revolute [rad], q2 prismatic [m];
the tool frame sits at (delta_x, delta_y) in frame 3 [eq. 1], at the top of the glass panel, and its pose in the
base frame is x_e = (x, y, theta) [eq. 3]; docs/dynamics.md gives the frames.

The geometry is read from the FMU's model description (:meth:`Geometry.from_model_description`): this module holds
no default numbers, so the FMU's ``fmu_src/variables.h`` stays the single source of truth.

Hot path: :func:`forward`, :func:`jacobian_rows` and :func:`joint_rates` work on plain floats with the ``math``
module (several times faster than numpy for 3-vectors) and accept any sequence of three numbers; they return
tuples.  :func:`jacobian` wraps :func:`jacobian_rows` in a numpy array for convenience.

Shorthands used below (the paper's): c_i = cos q_i, s_i = sin q_i, c13 = cos(q1 + q3), s13 = sin(q1 + q3), and the
"wrist point" of eq. (4), i.e. the tool position less the constant tool offset turned by q1 + q3 = theta + pi/2:

    x~ = x - delta_y cos(pi/2 + theta) - delta_x sin(pi/2 + theta) =  a2 s1 + q2 c1
    y~ = y - delta_y sin(pi/2 + theta) + delta_x cos(pi/2 + theta) = -a2 c1 + q2 s1

so (x~, y~) = q2 (c1, s1) + a2 (s1, -c1): the point q2 along the boom plus a2 perpendicular to it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

__all__ = [
    "DEFAULT_LIMIT_TOL",
    "GEOMETRY_NAMES",
    "Geometry",
    "JointLimitError",
    "Joints",
    "KinematicsError",
    "OutOfReach",
    "Pose",
    "check_limits",
    "forward",
    "inverse",
    "inverse_unchecked",
    "jacobian",
    "jacobian_rows",
    "joint_rates",
    "limit_violations",
    "wrist_point",
]

GEOMETRY_NAMES = ("a2", "delta_x", "delta_y", "q_min[1]", "q_min[2]", "q_min[3]", "q_max[1]", "q_max[2]", "q_max[3]")
"""The FMU parameters a :class:`Geometry` is made of."""

Pose = tuple[float, float, float]
"""A tool pose (x [m], y [m], theta [rad]) in the base frame, eq. (3)."""
Joints = tuple[float, float, float]
"""Joint positions (q1 [rad], q2 [m], q3 [rad])."""

HALF_PI = 0.5 * math.pi

DEFAULT_LIMIT_TOL = 1e-9
"""Slack [rad or m] allowed past a joint limit by :func:`inverse` and :func:`check_limits`, so that a pose computed
from a configuration exactly at a limit (e.g. q3 = pi/2) is not refused for a rounding error."""


class KinematicsError(ValueError):
    """Base class of the kinematic errors of this module."""


class OutOfReach(KinematicsError):  # noqa: N818 (the name the harness uses)
    """A tool pose that the arm cannot reach: no real solution of eq. (4), or one outside the joint limits."""


class JointLimitError(OutOfReach):
    """A configuration outside the joint limits of Table 3.

    Attributes: ``joint`` (1-based index), ``value``, ``limit`` (the bound that is violated) and ``excess`` (how far
    past that bound, > 0, in rad or m).
    """

    def __init__(self, message: str, joint: int, value: float, limit: float, excess: float) -> None:
        super().__init__(message)
        self.joint = joint
        self.value = value
        self.limit = limit
        self.excess = excess


JOINT_UNITS = ("rad", "m", "rad")
"""The unit of each joint's position (joint 1, 2, 3)."""


@dataclass(frozen=True, slots=True)
class Geometry:
    """Kinematic parameters: a2, delta_x, delta_y of Table 2 [m] and the joint limits q_min, q_max of Table 3.

    ``q_min`` and ``q_max`` are (joint 1 [rad], joint 2 [m], joint 3 [rad]).  Build it with
    :meth:`from_model_description` so that the numbers come from the FMU.
    """

    a2: float
    delta_x: float
    delta_y: float
    q_min: Joints
    q_max: Joints

    def __post_init__(self) -> None:
        if len(self.q_min) != 3 or len(self.q_max) != 3:
            raise ValueError("q_min and q_max must have three elements")
        for i in range(3):
            if not self.q_min[i] < self.q_max[i]:
                raise ValueError(f"joint {i + 1}: q_min = {self.q_min[i]} is not below q_max = {self.q_max[i]}")

    @classmethod
    def from_values(cls, value: Callable[[str], float]) -> Geometry:
        """The geometry from ``value(name)`` of each of :data:`GEOMETRY_NAMES`."""
        return cls(
            a2=value("a2"),
            delta_x=value("delta_x"),
            delta_y=value("delta_y"),
            q_min=(value("q_min[1]"), value("q_min[2]"), value("q_min[3]")),
            q_max=(value("q_max[1]"), value("q_max[2]"), value("q_max[3]")),
        )

    @classmethod
    def from_model_description(cls, md: ModelDescription) -> Geometry:
        """Read the start values of ``a2``, ``delta_x``, ``delta_y``, ``q_min[1..3]``, ``q_max[1..3]`` by name.

        ``md`` is an ``fmpy.model_description.ModelDescription`` (``fmpy.read_model_description(fmu)``).  Raises
        KeyError naming the variable when one is missing or has no start value.
        """
        start: dict[str, str | None] = {v.name: v.start for v in md.modelVariables}

        def get(name: str) -> float:
            if name not in start:
                raise KeyError(f"model description has no variable {name!r}")
            value = start[name]
            if value is None:
                raise KeyError(f"variable {name!r} of the model description has no start value")
            return float(value)

        return cls.from_values(get)

    @classmethod
    def from_fmu(cls, fmu: str | os.PathLike[str]) -> Geometry:
        """Read the geometry from an FMU file (or unpacked directory) with ``fmpy.read_model_description``."""
        from fmpy import read_model_description

        return cls.from_model_description(read_model_description(os.fspath(fmu)))


def forward(geom: Geometry, q: Sequence[float]) -> Pose:
    """Forward kinematics K(q) = (x, y, theta), eq. (3) (the last column and the angle of 0T_e).

        x     =  a2 s1 + delta_y c13 + delta_x s13 + q2 c1
        y     = -a2 c1 - delta_x c13 + delta_y s13 + q2 s1
        theta =  q1 + q3 - pi/2

    Hot path: plain floats.
    """
    q1, q2, q3 = q
    s1 = math.sin(q1)
    c1 = math.cos(q1)
    phi = q1 + q3
    s13 = math.sin(phi)
    c13 = math.cos(phi)
    a2 = geom.a2
    dx = geom.delta_x
    dy = geom.delta_y
    return (
        a2 * s1 + dy * c13 + dx * s13 + q2 * c1,
        -a2 * c1 - dx * c13 + dy * s13 + q2 * s1,
        phi - HALF_PI,
    )


def wrist_point(geom: Geometry, pose: Sequence[float]) -> tuple[float, float]:
    """The point (x~, y~) of eq. (4): the tool position less the tool offset, = q2 (c1, s1) + a2 (s1, -c1)."""
    x, y, theta = pose
    # cos(pi/2 + theta) = -sin(theta), sin(pi/2 + theta) = cos(theta)
    st = math.sin(theta)
    ct = math.cos(theta)
    return (x + geom.delta_y * st - geom.delta_x * ct, y - geom.delta_y * ct - geom.delta_x * st)


def inverse_unchecked(a2: float, dx: float, dy: float, x: float, y: float, theta: float) -> Joints:
    """Eq. (4) on floats, the q2 > 0 root, without limit checks; raises OutOfReach if r~ < a2."""
    st = math.sin(theta)
    ct = math.cos(theta)
    xt = x + dy * st - dx * ct
    yt = y - dy * ct - dx * st
    r2 = xt * xt + yt * yt
    d = r2 - a2 * a2
    if d < 0.0:
        raise OutOfReach(
            f"pose (x={x!r}, y={y!r}, theta={theta!r}) is out of reach: the wrist point (x~, y~) = "
            f"({xt:.6g}, {yt:.6g}) is {math.sqrt(r2):.6g} m from joint 1's axis, less than a2 = {a2:.6g} m "
            "(eq. 4a has no real root)"
        )
    q2 = math.sqrt(d)
    # Eq. (4b) is q1 = asin((q2 y~ + a2 x~) / (q2^2 + a2^2)).  From x~ = a2 s1 + q2 c1 and y~ = q2 s1 - a2 c1:
    #   q2 y~ + a2 x~ = (q2^2 + a2^2) s1,   q2 x~ - a2 y~ = (q2^2 + a2^2) c1,
    # so the paper's formula is right and atan2 of the two gives the same angle on asin's branch (-pi/2, pi/2),
    # which holds all of Table 3's range of q1 [-0.1016, 1.3216]; atan2 stays accurate near q1 = +-pi/2 (where
    # asin loses digits) and returns the true angle, rather than pi - q1, outside that branch.
    q1 = math.atan2(q2 * yt + a2 * xt, q2 * xt - a2 * yt)
    return (q1, q2, HALF_PI + theta - q1)


def inverse(geom: Geometry, pose: Sequence[float], *, check: bool = True, tol: float = DEFAULT_LIMIT_TOL) -> Joints:
    """Inverse kinematics, eq. (4): the joint positions that put the tool at ``pose`` = (x, y, theta).

        q2 = sqrt(x~^2 + y~^2 - a2^2)                         (4a), the root q2 > 0 (Table 3: q2 >= 0.702 m)
        q1 = asin((q2 y~ + a2 x~) / (q2^2 + a2^2))            (4b), computed as the equivalent atan2
        q3 = pi/2 + theta - q1                                (4c)

    with (x~, y~) from :func:`wrist_point`.  The other root, q2 < 0, is a mirrored configuration that Table 3 rules
    out.  theta is not wrapped: q3 follows theta continuously.  Eq. (4) checks out against eq. (3): both the
    round trips forward(inverse(p)) = p and inverse(forward(q)) = q hold to ~1e-15 over Table 3's ranges.

    Raises OutOfReach when x~^2 + y~^2 < a2^2, and (with ``check``) JointLimitError (a subclass of OutOfReach) when
    the solution lies more than ``tol`` outside the joint limits, naming the joint and the excess.
    """
    x, y, theta = pose
    q = inverse_unchecked(geom.a2, geom.delta_x, geom.delta_y, x, y, theta)
    if check:
        bad = limit_violations(geom, q, tol=tol)
        if bad:
            first = bad[0]
            raise JointLimitError(
                f"pose (x={x!r}, y={y!r}, theta={theta!r}) needs q = {q!r}, outside the joint limits: "
                + "; ".join(str(e) for e in bad),
                first.joint,
                first.value,
                first.limit,
                first.excess,
            )
    return q


def limit_violations(geom: Geometry, q: Sequence[float], *, tol: float = DEFAULT_LIMIT_TOL) -> list[JointLimitError]:
    """The joints of ``q`` that are more than ``tol`` outside [q_min, q_max] (Table 3), as JointLimitError objects."""
    out: list[JointLimitError] = []
    for i in range(3):
        v = float(q[i])
        lo = geom.q_min[i]
        hi = geom.q_max[i]
        unit = JOINT_UNITS[i]
        if v < lo - tol:
            out.append(
                JointLimitError(
                    f"joint {i + 1}: q{i + 1} = {v:.9g} {unit} is {lo - v:.6g} {unit} below q_min = {lo:.9g} {unit}",
                    i + 1,
                    v,
                    lo,
                    lo - v,
                )
            )
        elif v > hi + tol:
            out.append(
                JointLimitError(
                    f"joint {i + 1}: q{i + 1} = {v:.9g} {unit} is {v - hi:.6g} {unit} above q_max = {hi:.9g} {unit}",
                    i + 1,
                    v,
                    hi,
                    v - hi,
                )
            )
    return out


def check_limits(geom: Geometry, q: Sequence[float], *, tol: float = DEFAULT_LIMIT_TOL) -> None:
    """Raise JointLimitError (naming the joint and by how much) if ``q`` is outside the limits of Table 3."""
    bad = limit_violations(geom, q, tol=tol)
    if bad:
        first = bad[0]
        raise JointLimitError("; ".join(str(e) for e in bad), first.joint, first.value, first.limit, first.excess)


def jacobian_rows(geom: Geometry, q: Sequence[float]) -> tuple[Pose, Pose, Pose]:
    """The analytic Jacobian d(x, y, theta)/dq of eq. (3) as three row tuples (hot path, plain floats).

        dx/dq1 = a2 c1 - delta_y s13 + delta_x c13 - q2 s1  (= -y)    dx/dq2 = c1    dx/dq3 = delta_x c13 - delta_y s13
        dy/dq1 = a2 s1 + delta_y c13 + delta_x s13 + q2 c1  (=  x)    dy/dq2 = s1    dy/dq3 = delta_x s13 + delta_y c13
        dtheta/dq = (1, 0, 1)

    (q1 turns the whole arm about the base axis, hence the first column (-y, x, 1).)  det J = -q2.
    """
    q1, q2, q3 = q
    s1 = math.sin(q1)
    c1 = math.cos(q1)
    phi = q1 + q3
    s13 = math.sin(phi)
    c13 = math.cos(phi)
    a2 = geom.a2
    dx = geom.delta_x
    dy = geom.delta_y
    j13 = dx * c13 - dy * s13
    j23 = dx * s13 + dy * c13
    return (
        (a2 * c1 + j13 - q2 * s1, c1, j13),
        (a2 * s1 + j23 + q2 * c1, s1, j23),
        (1.0, 0.0, 1.0),
    )


def jacobian(geom: Geometry, q: Sequence[float]) -> np.ndarray:
    """The analytic 3x3 Jacobian J(q) = d(x, y, theta)/dq of eq. (3) as a numpy array (see :func:`jacobian_rows`)."""
    return np.array(jacobian_rows(geom, q))


def joint_rates(geom: Geometry, q: Sequence[float], xe_dot: Sequence[float]) -> Joints:
    """Solve J(q) qd = xe_dot in closed form (the J(q)^-1 of the operational-space control, Fig. 7); hot path.

    With v = xe_dot, the third row gives qd3 = v3 - qd1; the first two rows then read
    -y~ qd1 + c1 qd2 = v1 - J13 v3 and x~ qd1 + s1 qd2 = v2 - J23 v3, whose determinant is -q2, so
    qd1 = (c1 r2 - s1 r1) / q2 and qd2 = (x~ r1 + y~ r2) / q2.  Raises ZeroDivisionError at q2 = 0 (singular).
    """
    q1, q2, q3 = q
    v1, v2, v3 = xe_dot
    s1 = math.sin(q1)
    c1 = math.cos(q1)
    phi = q1 + q3
    s13 = math.sin(phi)
    c13 = math.cos(phi)
    a2 = geom.a2
    dx = geom.delta_x
    dy = geom.delta_y
    r1 = v1 - (dx * c13 - dy * s13) * v3
    r2 = v2 - (dx * s13 + dy * c13) * v3
    xt = a2 * s1 + q2 * c1
    yt = q2 * s1 - a2 * c1
    qd1 = (c1 * r2 - s1 * r1) / q2
    qd2 = (xt * r1 + yt * r2) / q2
    return (qd1, qd2, v3 - qd1)
