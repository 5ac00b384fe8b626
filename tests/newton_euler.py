"""An independent model of the WallMo arm for the tests: recursive Newton-Euler in 3-D.

Nothing here uses the closed-form M, V, g of docs/dynamics.md or fmu_src/model.c.  The arm is built from

* the modified-DH table (paper Table 1, Craig 2005): ``T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1})
  RotZ(theta_i) TransZ(d_i)`` with the rows (0, 0, q1 - pi/2, 0), (-pi/2, 0, 0, q2), (pi/2, a2, q3, 0), and the
  tool frame at (delta_x, delta_y) in frame 3 [eq. 1];
* the bodies of docs/dynamics.md "Bodies": a mass, a centre of mass and a full inertia tensor per link, each in
  its own link frame (link 3 carries the glass: m3t = m3 + m_payload);

and the inverse dynamics is Craig's outward/inward recursion (velocities and accelerations out, forces and
moments in) with rotation matrices.  Forward dynamics follows from it: M column by column (unit accelerations,
no velocity, no gravity), the bias with qdd = 0, then ``qdd = solve(M, tau + tau_stop - F - bias)``.  The clamp,
the viscous friction and the end stops are written from the spec.

All numbers come from the FMU's model description (parameter start values) via :meth:`Arm.from_parameters`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
from fmpy.model_description import ModelDescription
from numpy.typing import NDArray

from harness.plant import start_values

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

JOINT_TYPES = ("R", "P", "R")
"""Joint 1 and 3 revolute, joint 2 prismatic (Table 1)."""

Z = np.array([0.0, 0.0, 1.0])


def rot_x(angle: float) -> Matrix:
    """Rotation about x by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle: float) -> Matrix:
    """Rotation about z by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def homogeneous(R: Matrix, p: Vector) -> Matrix:
    """The 4x4 transform with rotation R and translation p."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def modified_dh(alpha: float, a: float, theta: float, d: float) -> Matrix:
    """Craig's modified-DH transform RotX(alpha) TransX(a) RotZ(theta) TransZ(d), as a product of the four."""
    trans_x = homogeneous(np.eye(3), np.array([a, 0.0, 0.0]))
    trans_z = homogeneous(np.eye(3), np.array([0.0, 0.0, d]))
    return homogeneous(rot_x(alpha), np.zeros(3)) @ trans_x @ homogeneous(rot_z(theta), np.zeros(3)) @ trans_z


def _triple(values: Mapping[str, float], name: str) -> tuple[float, float, float]:
    return (values[f"{name}[1]"], values[f"{name}[2]"], values[f"{name}[3]"])


@dataclass(frozen=True)
class Body:
    """One rigid link: mass, centre of mass and inertia tensor about the centre of mass, both in the link frame."""

    mass: float
    com: Vector
    inertia: Matrix


@dataclass(frozen=True)
class Arm:
    """The arm's parameters (the FMU's parameter names) and its dynamics computed by recursive Newton-Euler."""

    a2: float
    delta_x: float
    delta_y: float
    m1: float
    m2: float
    m3: float
    m_payload: float
    r1: float
    r2: float
    h1: float
    h2: float
    w3: float
    d3: float
    h3: float
    lc1_offset: float
    lc2_offset: float
    lc3_offset: float
    g: float
    kf: tuple[float, float, float]
    q_min: tuple[float, float, float]
    q_max: tuple[float, float, float]
    tau_min: tuple[float, float, float]
    tau_max: tuple[float, float, float]
    k_stop: tuple[float, float, float]
    d_stop: tuple[float, float, float]

    @classmethod
    def from_parameters(cls, values: Mapping[str, float]) -> Arm:
        """The arm from parameter values keyed by the FMU's names (scalars and ``name[i]`` array elements)."""
        kwargs: dict[str, object] = {}
        missing = []
        for f in fields(cls):
            if f.name in values:
                kwargs[f.name] = float(values[f.name])
            elif f"{f.name}[1]" in values:
                kwargs[f.name] = _triple(values, f.name)
            else:
                missing.append(f.name)
        if missing:
            raise KeyError(f"parameters missing: {missing}")
        return cls(**kwargs)  # type: ignore[arg-type]

    @classmethod
    def from_model_description(cls, md: ModelDescription, overrides: Mapping[str, float] | None = None) -> Arm:
        """The arm with the FMU's parameter start values, some replaced by ``overrides`` (same names)."""
        values = start_values(md)
        if overrides:
            unknown = set(overrides) - set(values)
            if unknown:
                raise KeyError(f"not parameters of the FMU: {sorted(unknown)}")
            values.update(overrides)
        return cls.from_parameters(values)

    # ------------------------------------------------------------------ bodies

    @property
    def m3t(self) -> float:
        """Link 3 with the glass."""
        return self.m3 + self.m_payload

    def centres_of_mass(self) -> tuple[float, float, float]:
        """(lc1, lc2, lc3): Table 4's h1/2 along y1, h2/2 along z2 from frame 2 and 2 h3/3 along y3, each moved by
        its offset."""
        return (
            self.h1 / 2.0 + self.lc1_offset,
            self.h2 / 2.0 + self.lc2_offset,
            2.0 * self.h3 / 3.0 + self.lc3_offset,
        )

    def inertias(self) -> tuple[float, float, float]:
        """(I1_33, I2_22, I3_33): each link's inertia about its centre of mass, axis parallel to z0 (Table 4)."""
        i1_33 = self.m1 * self.r1**2 / 12.0
        i2_22 = self.m2 * (3.0 * self.r2**2 + self.h2**2) / 12.0
        i3_33 = self.m3t * (self.w3**2 + self.h3**2) / 12.0
        return i1_33, i2_22, i3_33

    def bodies(self) -> tuple[Body, Body, Body]:
        """The three links in their own frames.

        Only the component about z0 of each tensor enters the joint efforts (every joint axis or slide lies in
        or perpendicular to the base plane and all rotations are about z0), but the recursion carries full
        tensors, so the other principal moments are set to what the shapes give: link 1 a cylinder along y1
        (radius r1, height h1), link 2 a cylinder along z2 (radius r2, height h2), link 3 a box w3 x h3 x d3
        along x3, y3, z3.  The z0 components are the paper's (I1_33 = m1 r1^2/12 as printed).
        """
        i1_33, i2_22, i3_33 = self.inertias()
        lc1, lc2, lc3 = self.centres_of_mass()
        cyl1_perp = self.m1 * (3.0 * self.r1**2 + self.h1**2) / 12.0
        cyl1_axis = self.m1 * self.r1**2 / 2.0
        link1 = Body(self.m1, np.array([0.0, lc1, 0.0]), np.diag([cyl1_perp, cyl1_axis, i1_33]))
        # Frame 2: y2 = -z0, so I2_22 is the z0 inertia; the cylinder's axis is z2.
        cyl2_axis = self.m2 * self.r2**2 / 2.0
        link2 = Body(self.m2, np.array([0.0, 0.0, lc2]), np.diag([i2_22, i2_22, cyl2_axis]))
        m = self.m3t
        box = np.diag([m * (self.h3**2 + self.d3**2) / 12.0, m * (self.w3**2 + self.d3**2) / 12.0, i3_33])
        link3 = Body(m, np.array([0.0, lc3, 0.0]), box)
        return link1, link2, link3

    # ------------------------------------------------------------------ kinematics

    def dh_rows(self, q: Vector) -> tuple[tuple[float, float, float, float], ...]:
        """Table 1: (alpha_{i-1}, a_{i-1}, theta_i, d_i) for i = 1, 2, 3 at joint positions q."""
        return (
            (0.0, 0.0, q[0] - math.pi / 2.0, 0.0),
            (-math.pi / 2.0, 0.0, 0.0, q[1]),
            (math.pi / 2.0, self.a2, q[2], 0.0),
        )

    def link_transforms(self, q: Vector) -> list[Matrix]:
        """T_{0,1}, T_{1,2}, T_{2,3}."""
        return [modified_dh(*row) for row in self.dh_rows(q)]

    def frames(self, q: Vector) -> list[Matrix]:
        """T_{0,1}, T_{0,2}, T_{0,3}: each link frame in the base frame."""
        out: list[Matrix] = []
        T = np.eye(4)
        for Ti in self.link_transforms(q):
            T = T @ Ti
            out.append(T)
        return out

    def tool_transform(self, q: Vector) -> Matrix:
        """T_{0,tool}: frame 3 followed by the tool offset (delta_x, delta_y) in frame 3 [eq. 1]."""
        return self.frames(q)[-1] @ homogeneous(np.eye(3), np.array([self.delta_x, self.delta_y, 0.0]))

    def tool_pose(self, q: Vector) -> Vector:
        """(x, y, theta) of the tool from the DH product: its origin in the base plane and the angle of its x axis
        from the base x axis."""
        T = self.tool_transform(q)
        return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])

    # ------------------------------------------------------------------ recursive Newton-Euler

    def _recursion(
        self, q: Vector, qd: Vector, qdd: Vector, gravity: float
    ) -> tuple[Vector, list[Vector], list[Vector]]:
        """Craig's recursion.  Returns the joint efforts and each link's angular and linear velocity (own frame).

        The base is given the upward acceleration ``gravity`` (along +y0) in place of a gravity field.
        """
        transforms = self.link_transforms(q)
        bodies = self.bodies()
        w = np.zeros(3)  # angular velocity of the current frame, in that frame
        wd = np.zeros(3)
        v = np.zeros(3)  # linear velocity of the frame origin
        vd = np.array([0.0, gravity, 0.0])
        omegas: list[Vector] = []
        velocities: list[Vector] = []
        forces: list[Vector] = []
        moments: list[Vector] = []
        for i, (T, body) in enumerate(zip(transforms, bodies, strict=True)):
            R, P = T[:3, :3], T[:3, 3]
            Rt = R.T
            if JOINT_TYPES[i] == "R":
                w_new = Rt @ w + qd[i] * Z
                wd_new = Rt @ wd + np.cross(Rt @ w, qd[i] * Z) + qdd[i] * Z
                v_new = Rt @ (v + np.cross(w, P))
                vd_new = Rt @ (np.cross(wd, P) + np.cross(w, np.cross(w, P)) + vd)
            else:
                w_new = Rt @ w
                wd_new = Rt @ wd
                v_new = Rt @ (v + np.cross(w, P)) + qd[i] * Z
                vd_new = (
                    Rt @ (np.cross(wd, P) + np.cross(w, np.cross(w, P)) + vd)
                    + 2.0 * np.cross(w_new, qd[i] * Z)
                    + qdd[i] * Z
                )
            w, wd, v, vd = w_new, wd_new, v_new, vd_new
            vc_dot = np.cross(wd, body.com) + np.cross(w, np.cross(w, body.com)) + vd
            forces.append(body.mass * vc_dot)
            moments.append(body.inertia @ wd + np.cross(w, body.inertia @ w))
            omegas.append(w)
            velocities.append(v)
        tau = np.zeros(3)
        f_next = np.zeros(3)
        n_next = np.zeros(3)
        R_next = np.eye(3)
        P_next = np.zeros(3)
        for i in reversed(range(3)):
            body = bodies[i]
            f = R_next @ f_next + forces[i]
            n = moments[i] + R_next @ n_next + np.cross(body.com, forces[i]) + np.cross(P_next, R_next @ f_next)
            tau[i] = n @ Z if JOINT_TYPES[i] == "R" else f @ Z
            f_next, n_next = f, n
            R_next, P_next = transforms[i][:3, :3], transforms[i][:3, 3]
        return tau, omegas, velocities

    def inverse_dynamics(self, q: Vector, qd: Vector, qdd: Vector, gravity: bool = True) -> Vector:
        """The rigid-body joint efforts M qdd + V + g (no friction, no stops, no actuator)."""
        tau, _, _ = self._recursion(
            np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float), self.g if gravity else 0.0
        )
        return tau

    def mass_matrix(self, q: Vector) -> Matrix:
        """M(q), column j the efforts for qdd = e_j with no velocity and no gravity."""
        M = np.empty((3, 3))
        for j in range(3):
            M[:, j] = self.inverse_dynamics(q, np.zeros(3), np.eye(3)[j], gravity=False)
        return M

    def bias(self, q: Vector, qd: Vector) -> Vector:
        """V(q, qd) + g(q): the efforts at qdd = 0."""
        return self.inverse_dynamics(q, qd, np.zeros(3), gravity=True)

    def holding_torque(self, q: Vector) -> Vector:
        """g(q): the efforts that hold the arm at rest."""
        return self.inverse_dynamics(q, np.zeros(3), np.zeros(3), gravity=True)

    # ------------------------------------------------------------------ actuators, friction, stops

    def applied_effort(self, tau_cmd: Vector) -> Vector:
        """The command clamped to [tau_min, tau_max] (Table 3)."""
        return np.array([min(max(t, lo), hi) for t, lo, hi in zip(tau_cmd, self.tau_min, self.tau_max, strict=True)])

    def saturated(self, tau_cmd: Vector) -> list[bool]:
        """True where the command is at or beyond an actuator bound."""
        return [bool(t <= lo or t >= hi) for t, lo, hi in zip(tau_cmd, self.tau_min, self.tau_max, strict=True)]

    def at_limit(self, q: Vector) -> list[bool]:
        """True where the joint is past a limit, in its end stop."""
        return [bool(x > hi or x < lo) for x, lo, hi in zip(q, self.q_min, self.q_max, strict=True)]

    def stop_effort(self, q: Vector, qd: Vector) -> Vector:
        """The end stops' spring-damper efforts (zero inside the limits)."""
        out = np.zeros(3)
        for i in range(3):
            if q[i] > self.q_max[i]:
                out[i] = -self.k_stop[i] * (q[i] - self.q_max[i]) - self.d_stop[i] * qd[i]
            elif q[i] < self.q_min[i]:
                out[i] = -self.k_stop[i] * (q[i] - self.q_min[i]) - self.d_stop[i] * qd[i]
        return out

    def friction(self, qd: Vector) -> Vector:
        """Viscous friction F = kf qd."""
        return np.asarray(self.kf) * np.asarray(qd, float)

    def forward_dynamics(self, q: Vector, qd: Vector, tau_cmd: Vector) -> Vector:
        """qdd for the state (q, qd) under the command tau_cmd."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        effort = self.applied_effort(tau_cmd) + self.stop_effort(q, qd) - self.friction(qd)
        return np.linalg.solve(self.mass_matrix(q), effort - self.bias(q, qd))

    # ------------------------------------------------------------------ energy

    def kinetic_energy(self, q: Vector, qd: Vector) -> float:
        """Sum over the links of m |v_c|^2 / 2 + w . I w / 2, velocities from the outward recursion."""
        _, omegas, velocities = self._recursion(np.asarray(q, float), np.asarray(qd, float), np.zeros(3), 0.0)
        total = 0.0
        for body, w, v in zip(self.bodies(), omegas, velocities, strict=True):
            vc = v + np.cross(w, body.com)
            total += 0.5 * body.mass * float(vc @ vc) + 0.5 * float(w @ body.inertia @ w)
        return total

    def potential_energy(self, q: Vector) -> float:
        """Sum over the links of m g y_c, y_c the height of the centre of mass in the base frame."""
        total = 0.0
        for body, T in zip(self.bodies(), self.frames(np.asarray(q, float)), strict=True):
            y_c = (T @ np.append(body.com, 1.0))[1]
            total += body.mass * self.g * y_c
        return total

    def energy(self, q: Vector, qd: Vector) -> float:
        """Kinetic plus potential energy."""
        return self.kinetic_energy(q, qd) + self.potential_energy(q)
