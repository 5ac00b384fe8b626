"""Linearisation of the arm FMU at an operating point from its exact directional derivatives (Model Exchange).

The FMU's continuous model is xdot = f(x, tau), x = (q1, q2, q3, qd1, qd2, qd3) in the order of its
ModelStructure/Derivatives, y = x.  At an operating point (configuration q, velocity qd, payload) the input is
the *trim* torque tau0 that gives qdd = 0 there (f is affine in tau, so it is solved exactly from two directional
derivatives); at rest that is the holding torque.  A = df/dx and B = df/dtau come from
``fmi2GetDirectionalDerivative`` (one call per column, seeded with a unit vector), not from finite differences:
the FMU provides them exactly (tests/test_derivatives.py checks them).

The models returned (python-control ``StateSpace``, continuous time):

* :meth:`OperatingPoint.plant` - the full 3 x 3 plant tau -> qd (6 states);
* :meth:`OperatingPoint.joint_plant` - joint j alone, tau_j -> qd_j, with the other joints either *free* (their
  commands held at tau0: the column/row of the 3 x 3 plant) or *held by their loops* (their PIDs closed around
  them; see :func:`harness.tuning.loops.joint_loop`).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import control
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, fmi2Real

from ..kinematics import Geometry
from ..plant import fmu_path, make_callbacks

__all__ = [
    "JOINTS",
    "Linearizer",
    "OperatingPoint",
    "holdable",
    "linearise",
    "shared",
]

JOINTS = (1, 2, 3)


@dataclass(frozen=True)
class OperatingPoint:
    """The linear model of the arm at one operating point: xdot = A dx + B dtau, y = C dx + D dtau.

    ``q``, ``qd``: the point; ``payload``: m_payload (kg); ``tau0``: the trim torque (qdd = 0); ``A`` (6 x 6),
    ``B`` (6 x 3) in the state order (q1, q2, q3, qd1, qd2, qd3); ``tau_min``/``tau_max``: the actuator bounds.
    """

    q: tuple[float, float, float]
    qd: tuple[float, float, float]
    payload: float
    tau0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray

    @property
    def C(self) -> np.ndarray:  # noqa: N802 - the state-space name
        """Output matrix of the joint velocities qd (3 x 6)."""
        return np.hstack([np.zeros((3, 3)), np.eye(3)])

    @property
    def D(self) -> np.ndarray:  # noqa: N802 - the state-space name
        """No feedthrough from torque to velocity (3 x 3 zeros)."""
        return np.zeros((3, 3))

    @property
    def holdable(self) -> bool:
        """True if the trim torque is strictly inside the actuator bounds (else the FMU clamps it, a column of B
        is lost and the linear loop is meaningless there)."""
        return bool(np.all(self.tau_min < self.tau0) and np.all(self.tau0 < self.tau_max))

    def plant(self) -> control.StateSpace:
        """The full 3 x 3 plant tau -> qd (continuous time)."""
        return control.ss(self.A, self.B, self.C, self.D, inputs=["tau1", "tau2", "tau3"],
                          outputs=["qd1", "qd2", "qd3"])

    def joint_plant(self, joint: int) -> control.StateSpace:
        """tau_j -> qd_j with the other joints *free* (their commands held at the trim torque); joint is 1..3."""
        j = joint - 1
        return control.ss(self.A, self.B[:, [j]], self.C[[j], :], 0.0)

    def inertia(self) -> np.ndarray:
        """The mass matrix M(q) = (d qdd / d tau)^-1 (the lower block of B is M^-1)."""
        return np.linalg.inv(self.B[3:, :])


class Linearizer:
    """One Model Exchange instance of the FMU for exact Jacobians (reused while the parameters do not change)."""

    def __init__(self, path: str | None = None) -> None:
        """Unpack the FMU at ``path`` (default: :func:`harness.plant.fmu_path`)."""
        self.path = str(path) if path is not None else str(fmu_path())
        self.md = read_model_description(self.path)
        self.geometry = Geometry.from_model_description(self.md)
        self._dir = extract(self.path, unzipdir=tempfile.mkdtemp(prefix="wallmo-lin-"))
        self._vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.state_names = [d.variable.derivative.name for d in self.md.derivatives]
        if sorted(self.state_names) != sorted([*(f"q[{i}]" for i in JOINTS), *(f"qd[{i}]" for i in JOINTS)]):
            raise ValueError(f"unexpected continuous states {self.state_names}")
        # Permutation to the order (q1, q2, q3, qd1, qd2, qd3) used here.
        order = [*(f"q[{i}]" for i in JOINTS), *(f"qd[{i}]" for i in JOINTS)]
        self._perm = [self.state_names.index(n) for n in order]
        self._state_vr = [self._vr[self.state_names[k]] for k in self._perm]
        self._der_vr = [self.md.derivatives[k].variable.valueReference for k in self._perm]
        self._input_vr = [self._vr[f"tau_cmd[{i}]"] for i in JOINTS]
        self._callbacks = make_callbacks(lambda message: None)
        self._fmu: FMU2Model | None = None
        self._params: dict[str, float] | None = None

    def _instance(self, parameters: Mapping[str, float]) -> FMU2Model:
        if self._fmu is not None and self._params == dict(parameters):
            return self._fmu
        if self._fmu is not None:
            # New parameters: fmi2Reset puts the instance back to its state after instantiation (every variable
            # at its default), a tenth of the cost of a new instance, which loads the library again (the schedule's
            # analysis linearises every configuration at 28 payloads).
            fmu = self._fmu
            self._fmu = None
            fmu.reset()
        else:
            fmu = FMU2Model(
                guid=self.md.guid,
                unzipDirectory=self._dir,
                modelIdentifier=self.md.modelExchange.modelIdentifier,
                instanceName="wallmo_lin",
            )
            fmu.instantiate(callbacks=self._callbacks)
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

    def _set_point(self, fmu: FMU2Model, x: Sequence[float], tau: Sequence[float]) -> None:
        xs = [0.0] * 6
        for k, p in enumerate(self._perm):
            xs[p] = float(x[k])
        fmu.fmi2SetContinuousStates(fmu.component, (fmi2Real * 6)(*xs), 6)
        fmu.setReal(self._input_vr, [float(v) for v in tau])

    def f(self, x: Sequence[float], tau: Sequence[float], parameters: Mapping[str, float]) -> np.ndarray:
        """xdot = f(x, tau) in the order (q, qd), from fmi2GetDerivatives."""
        fmu = self._instance(parameters)
        self._set_point(fmu, x, tau)
        der = (fmi2Real * 6)()
        fmu.fmi2GetDerivatives(fmu.component, der, 6)
        return np.array([der[p] for p in self._perm], dtype=float)

    def jacobian(
        self, x: Sequence[float], tau: Sequence[float], parameters: Mapping[str, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) = (df/dx, df/dtau) at (x, tau) from fmi2GetDirectionalDerivative (exact, one column a call)."""
        fmu = self._instance(parameters)
        self._set_point(fmu, x, tau)
        A = np.zeros((6, 6))
        B = np.zeros((6, 3))
        for j in range(6):
            seed = [0.0] * 6
            seed[j] = 1.0
            A[:, j] = fmu.getDirectionalDerivative(self._der_vr, self._state_vr, seed)
        for j in range(3):
            seed = [0.0] * 3
            seed[j] = 1.0
            B[:, j] = fmu.getDirectionalDerivative(self._der_vr, self._input_vr, seed)
        return A, B

    def trim_torque(self, q: Sequence[float], qd: Sequence[float], parameters: Mapping[str, float]) -> np.ndarray:
        """The torque that gives qdd = 0 at (q, qd) (the holding torque at rest): f is affine in tau, so
        tau0 = -B_qd^-1 f_qd(x, 0) with B from the directional derivatives."""
        x = [*q, *qd]
        zero = (0.0, 0.0, 0.0)
        f0 = self.f(x, zero, parameters)[3:]
        _, B = self.jacobian(x, zero, parameters)
        return np.linalg.solve(B[3:, :], -f0)

    def holding_torque(self, q: Sequence[float], parameters: Mapping[str, float]) -> np.ndarray:
        """The torque that holds the arm at rest at q: :meth:`trim_torque` at qd = 0."""
        return self.trim_torque(q, (0.0, 0.0, 0.0), parameters)

    def operating_point(
        self,
        q: Sequence[float],
        qd: Sequence[float] = (0.0, 0.0, 0.0),
        payload: float | None = None,
        parameters: Mapping[str, float] | None = None,
    ) -> OperatingPoint:
        """The linear model at (q, qd) with ``payload`` kg (None: the FMU's default m_payload) and any other FMU
        ``parameters``, linearised about the trim torque."""
        params = dict(parameters or {})
        if payload is not None:
            params["m_payload"] = float(payload)
        tau0 = self.trim_torque(q, qd, params)
        A, B = self.jacobian([*q, *qd], tau0, params)
        lo = np.array(self.get([f"tau_min[{i}]" for i in JOINTS], params))
        hi = np.array(self.get([f"tau_max[{i}]" for i in JOINTS], params))
        m = float(self.get(["m_payload"], params)[0])
        return OperatingPoint(
            (float(q[0]), float(q[1]), float(q[2])), (float(qd[0]), float(qd[1]), float(qd[2])), m, tau0, A, B,
            lo, hi,
        )

    def close_instance(self) -> None:
        """Free the Model Exchange instance (the unpacked FMU stays)."""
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


_SHARED: dict[str, Linearizer] = {}


def shared() -> Linearizer:
    """A process-wide :class:`Linearizer` of the harness's FMU."""
    if "lin" not in _SHARED:
        _SHARED["lin"] = Linearizer()
    return _SHARED["lin"]


def holdable(q: Sequence[float], payload: float, parameters: Mapping[str, float] | None = None) -> bool:
    """True if the actuators can hold the arm at rest at q with ``payload`` kg: the holding torque strictly inside
    Table 3's bounds (:attr:`OperatingPoint.holdable`).  Elsewhere the FMU clamps the holding command, df/dtau
    loses a column and the linear loop is meaningless (the arm cannot stay there at all)."""
    params = {"m_payload": float(payload), **(parameters or {})}
    lin = shared()
    tau = lin.holding_torque(q, params)
    lo = lin.get([f"tau_min[{i}]" for i in JOINTS], params)
    hi = lin.get([f"tau_max[{i}]" for i in JOINTS], params)
    return all(lo[i] < tau[i] < hi[i] for i in range(3))


def linearise(
    q: Sequence[float],
    qd: Sequence[float] = (0.0, 0.0, 0.0),
    payload: float | None = None,
    parameters: Mapping[str, float] | None = None,
) -> OperatingPoint:
    """The linear model of the FMU at an operating point (see :meth:`Linearizer.operating_point`)."""
    return shared().operating_point(q, qd, payload, parameters)
