"""The FMU's Model Exchange side: state derivatives against the independent Newton-Euler model (tests/newton_euler.py)
and the exact directional derivatives against central finite differences of the FMU itself.

Every value reference is looked up by name in the model description; the order of the continuous states is the
one its ModelStructure/Derivatives lists.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import newton_euler as ne
import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
)
from fmpy.model_description import ModelDescription

from harness.plant import variables_by_name

INPUT_NAMES = ("tau_cmd[1]", "tau_cmd[2]", "tau_cmd[3]")
TAU_NAMES = ("tau[1]", "tau[2]", "tau[3]")
TAU_HOLD_NAMES = ("tau_hold[1]", "tau_hold[2]", "tau_hold[3]")
POSE_NAMES = ("x", "y", "theta")
SATURATED_NAMES = ("saturated[1]", "saturated[2]", "saturated[3]")
AT_LIMIT_NAMES = ("at_limit[1]", "at_limit[2]", "at_limit[3]")
ME_TOL = 1e-9
DD_TOL = 1e-6


def rel_err(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """|a - b| / max(|b|, 1), Euclidean norms."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(float(np.linalg.norm(b)), 1.0))


ME_LOG: list[str] = []
"""What the Model Exchange instances of this module logged."""


def _me_logger(env: object, name: bytes, status: int, category: bytes, message: bytes) -> None:
    # The FMU hands the logger a format string with every '%' doubled and no arguments (fmu_src/fmi2.c vlog).
    ME_LOG.append(f"{category.decode(errors='replace')}: {message.decode(errors='replace').replace('%%', '%')}")


# Callbacks of this module's own, alive as long as the process: fmpy's default callbacks go through its logger
# proxy, whose one process-wide target harness.plant re-points at each Plant's logger and leaves dangling when
# that Plant is gone (see the report), so an FMU message through them can crash the interpreter.
_ME_CALLBACKS = fmi2CallbackFunctions()
_ME_CALLBACKS.logger = fmi2CallbackLoggerTYPE(_me_logger)
_ME_CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
_ME_CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


class ModelExchange:
    """One Model Exchange instance of the FMU held in continuous-time mode, with its states and inputs set by
    name-derived value references."""

    def __init__(self, fmu_file: Path, md: ModelDescription, parameters: Mapping[str, float] | None = None) -> None:
        """Instantiate, set ``parameters``, initialise and enter continuous-time mode."""
        self.md = md
        self.vars = variables_by_name(md)
        # ModelStructure/Derivatives: each entry is a derivative variable whose `derivative` is its state.
        self.derivative_names = [d.variable.name for d in md.derivatives]
        self.state_names = [d.variable.derivative.name for d in md.derivatives]
        self.nx = len(self.state_names)
        self._unzipdir = extract(str(fmu_file), unzipdir=tempfile.mkdtemp(prefix="wallmo-me-"))
        self.fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=self._unzipdir,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="wallmo-me",
        )
        self.fmu.instantiate(callbacks=_ME_CALLBACKS)
        self.fmu.setupExperiment(startTime=0.0)
        if parameters:
            self.fmu.setReal(self.vrs(list(parameters)), [float(v) for v in parameters.values()])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.enterContinuousTimeMode()
        self._x = (fmi2Real * self.nx)()
        self._dx = (fmi2Real * self.nx)()

    def vrs(self, names: Sequence[str]) -> list[int]:
        """Value references of ``names``."""
        return [self.vars[n].valueReference for n in names]

    def set_point(self, x: Sequence[float], tau_cmd: Sequence[float]) -> None:
        """Set the continuous states (in ModelStructure order) and the commanded efforts. The jump to a new point
        is an event, as for any importer that sets one: in Event Mode the flags (discrete outputs) follow."""
        for i, v in enumerate(x):
            self._x[i] = float(v)
        self.fmu.setContinuousStates(self._x, self.nx)
        self.fmu.setReal(self.vrs(INPUT_NAMES), [float(t) for t in tau_cmd])
        self.fmu.enterEventMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def derivatives(self) -> np.ndarray:
        """fmi2GetDerivatives at the current point."""
        self.fmu.getDerivatives(self._dx, self.nx)
        return np.array(self._dx[:], float)

    def real(self, names: Sequence[str]) -> np.ndarray:
        """fmi2GetReal of ``names``."""
        return np.array(self.fmu.getReal(self.vrs(names)), float)

    def booleans(self, names: Sequence[str]) -> list[bool]:
        """fmi2GetBoolean of ``names``."""
        return [bool(b) for b in self.fmu.getBoolean(self.vrs(names))]

    def directional(self, unknowns: Sequence[str], knowns: Sequence[str], seed: Sequence[float]) -> np.ndarray:
        """fmi2GetDirectionalDerivative of ``unknowns`` along ``seed`` of ``knowns``."""
        return np.array(self.fmu.getDirectionalDerivative(self.vrs(unknowns), self.vrs(knowns), list(seed)), float)

    def close(self) -> None:
        """Terminate, free and remove the unpacked FMU."""
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            shutil.rmtree(self._unzipdir, ignore_errors=True)


def _state_vector(me: ModelExchange, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """x in the FMU's state order from joint positions and velocities (matched by name, not position)."""
    by_name = {f"q[{i + 1}]": q[i] for i in range(3)} | {f"qd[{i + 1}]": qd[i] for i in range(3)}
    return np.array([by_name[n] for n in me.state_names])


def _split(me: ModelExchange, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(der(q), der(qd)) from a derivative vector in the FMU's order."""
    by_state = dict(zip(me.state_names, dx, strict=True))
    return (
        np.array([by_state[f"q[{i}]"] for i in range(1, 4)]),
        np.array([by_state[f"qd[{i}]"] for i in range(1, 4)]),
    )


@pytest.fixture(scope="module")
def me(fmu_file: Path, model_description: ModelDescription) -> Iterator[ModelExchange]:
    """A Model Exchange instance with the default parameters."""
    inst = ModelExchange(fmu_file, model_description)
    yield inst
    inst.close()


@pytest.fixture(scope="module")
def arm(model_description: ModelDescription) -> ne.Arm:
    """The independent model with the FMU's default parameters."""
    return ne.Arm.from_model_description(model_description)


def random_point(
    rng: np.random.Generator, arm: ne.Arm, in_stop: bool, margin: float = 0.0, tau_margin: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, tau_cmd): positions inside the joint ranges, or with one to three joints pushed into a stop (up to
    2 % of the range past the limit); velocities up to 1 rad/s and 0.5 m/s; commands from 1.5 tau_min to
    1.5 tau_max, so about a third of them beyond a bound.  ``margin`` (fraction of the range) and
    ``tau_margin`` (fraction of the bound) keep everything that far from the kinks: the limits and the bounds.
    """
    lo, hi = np.array(arm.q_min), np.array(arm.q_max)
    span = hi - lo
    q = rng.uniform(lo + margin * span, hi - margin * span)
    if in_stop:
        joints = rng.choice(3, size=rng.integers(1, 4), replace=False)
        for j in joints:
            depth = rng.uniform(max(margin, 1e-4), 0.02) * span[j]
            q[j] = hi[j] + depth if rng.random() < 0.5 else lo[j] - depth
    qd = rng.uniform(-1.0, 1.0, 3) * np.array([1.0, 0.5, 1.0])
    tmin, tmax = np.array(arm.tau_min), np.array(arm.tau_max)
    tau = rng.uniform(1.5 * tmin, 1.5 * tmax)
    if tau_margin > 0.0:
        for j in range(3):
            for bound in (tmin[j], tmax[j]):
                if abs(tau[j] - bound) < tau_margin * abs(bound):
                    tau[j] = bound + np.sign(tau[j] - bound or 1.0) * tau_margin * abs(bound)
    return q, qd, tau


# --------------------------------------------------------------------------- 2a: derivatives against RNE


@pytest.mark.parametrize("payload", [None, 0.0, 130.0], ids=["default", "no-glass", "130kg"])
def test_derivatives_match_newton_euler(
    fmu_file: Path, model_description: ModelDescription, payload: float | None
) -> None:
    """getDerivatives at 20 random states and commands equals qdd of the recursive Newton-Euler model (1e-9)."""
    overrides = {} if payload is None else {"m_payload": payload}
    arm = ne.Arm.from_model_description(model_description, overrides)
    inst = ModelExchange(fmu_file, model_description, overrides)
    rng = np.random.default_rng(20170710)
    worst = 0.0
    n_stop = n_sat = n_free = 0
    try:
        for k in range(20):
            q, qd, tau = random_point(rng, arm, in_stop=k % 3 == 0)
            inst.set_point(_state_vector(inst, q, qd), tau)
            dq, dqd = _split(inst, inst.derivatives())
            expected = arm.forward_dynamics(q, qd, tau)
            np.testing.assert_array_equal(dq, qd)
            err = rel_err(dqd, expected)
            worst = max(worst, err)
            assert err <= ME_TOL, f"point {k}: q={q}, qd={qd}, tau_cmd={tau}: FMU {dqd} vs RNE {expected}"
            # The outputs at the same point: holding torque, applied effort, tool pose and the flags.
            assert rel_err(inst.real(TAU_HOLD_NAMES), arm.holding_torque(q)) <= ME_TOL
            np.testing.assert_array_equal(inst.real(TAU_NAMES), arm.applied_effort(tau))
            np.testing.assert_allclose(inst.real(POSE_NAMES), arm.tool_pose(q), rtol=0, atol=1e-13)
            assert inst.booleans(SATURATED_NAMES) == arm.saturated(tau)
            assert inst.booleans(AT_LIMIT_NAMES) == arm.at_limit(q)
            n_stop += any(arm.at_limit(q))
            n_sat += any(arm.saturated(tau))
            n_free += not any(arm.saturated(tau))
    finally:
        inst.close()
    assert n_stop >= 5 and n_sat >= 5 and n_free >= 3, "the sample must cover stops, saturation and free commands"
    print(f"largest relative error of ME derivatives vs RNE (payload {payload}): {worst:.3e}")


def test_derivatives_follow_parameters(fmu_file: Path, model_description: ModelDescription) -> None:
    """With friction, gravity, stop constants, geometry and the centres of mass (one through its dimension, one
    through its offset) changed before initialisation, the FMU still agrees with RNE."""
    overrides = {"kf[1]": 7.0, "kf[2]": 0.5, "kf[3]": 3.0, "g": 1.62, "k_stop[2]": 2.0e5, "d_stop[3]": 50.0,
                 "a2": 0.3, "h1": 0.8, "lc3_offset": -0.25, "m2": 20.0}
    arm = ne.Arm.from_model_description(model_description, overrides)
    inst = ModelExchange(fmu_file, model_description, overrides)
    rng = np.random.default_rng(7)
    try:
        for k in range(6):
            q, qd, tau = random_point(rng, arm, in_stop=k % 2 == 0)
            inst.set_point(_state_vector(inst, q, qd), tau)
            _, dqd = _split(inst, inst.derivatives())
            assert rel_err(dqd, arm.forward_dynamics(q, qd, tau)) <= ME_TOL
    finally:
        inst.close()


# --------------------------------------------------------------------------- 2b: directional derivatives


def _unknown_groups(me: ModelExchange) -> dict[str, list[str]]:
    """The unknowns compared, grouped so that each group has one unit: the derivatives, and the Real outputs."""
    real_outputs = [o.variable.name for o in me.md.outputs if o.variable.type == "Real"]
    groups: dict[str, list[str]] = {
        "der(q)": [me.derivative_names[me.state_names.index(f"q[{i}]")] for i in range(1, 4)],
        "der(qd)": [me.derivative_names[me.state_names.index(f"qd[{i}]")] for i in range(1, 4)],
    }
    for prefix in ("q[", "qd[", "tau[", "tau_hold["):
        groups[prefix.rstrip("[")] = [n for n in real_outputs if n.startswith(prefix)]
    groups["pose"] = [n for n in real_outputs if n in ("x", "y", "theta")]
    assert sum(len(v) for k, v in groups.items() if not k.startswith("der")) == len(real_outputs)
    return groups


def _evaluate(me: ModelExchange, unknowns: Sequence[str]) -> np.ndarray:
    """The unknowns at the current point: derivatives from getDerivatives, outputs from getReal."""
    dx = dict(zip(me.derivative_names, me.derivatives(), strict=True))
    # A derivative variable that is itself a state (der(q) = qd) also reads as its state: take getDerivatives'.
    outputs = [n for n in unknowns if n not in dx]
    got = dict(zip(outputs, me.real(outputs), strict=True)) if outputs else {}
    return np.array([dx[n] if n in dx else got[n] for n in unknowns])


def _fd_column(
    me: ModelExchange, x: np.ndarray, tau: np.ndarray, known: str, unknowns: Sequence[str], h: float
) -> np.ndarray:
    """Central difference of the unknowns along one known (a state or an input)."""
    values = []
    for sign in (1.0, -1.0):
        xs, ts = x.copy(), tau.copy()
        if known in me.state_names:
            xs[me.state_names.index(known)] += sign * h
        else:
            ts[list(INPUT_NAMES).index(known)] += sign * h
        me.set_point(xs, ts)
        values.append(_evaluate(me, unknowns))
    me.set_point(x, tau)
    return (values[0] - values[1]) / (2.0 * h)


def test_directional_derivatives_match_finite_differences(me: ModelExchange, arm: ne.Arm) -> None:
    """Every column of the Jacobian of (der(x), Real outputs) with respect to (x, tau_cmd) from
    fmi2GetDirectionalDerivative equals a central finite difference of getDerivatives/getReal (1e-6), at random
    points kept away from the stop edges and the actuator bounds (some in a stop, some saturated)."""
    groups = _unknown_groups(me)
    der_qd = groups["der(qd)"]
    unknowns = [n for names in groups.values() for n in names]
    knowns = [*me.state_names, *INPUT_NAMES]
    # Steps: positions in rad or m and velocities 1e-6; efforts (up to kN) 1e-3.
    steps = {n: 1e-6 for n in me.state_names} | {n: 1e-3 for n in INPUT_NAMES}
    rng = np.random.default_rng(4242)
    worst = 0.0
    n_stop = n_sat = 0
    for k in range(8):
        q, qd, tau = random_point(rng, arm, in_stop=k % 2 == 1, margin=0.01, tau_margin=0.02)
        n_stop += any(arm.at_limit(q))
        n_sat += any(arm.saturated(tau))
        x = _state_vector(me, q, qd)
        me.set_point(x, tau)
        jac = np.empty((len(unknowns), len(knowns)))
        for j, known in enumerate(knowns):
            jac[:, j] = me.directional(unknowns, [known], [1.0])
            fd = _fd_column(me, x, tau, known, unknowns, steps[known])
            for group, names in groups.items():
                idx = [unknowns.index(n) for n in names]
                err = rel_err(jac[idx, j], fd[idx])
                worst = max(worst, err)
                assert err <= DD_TOL, (
                    f"point {k} (q={q}, qd={qd}, tau_cmd={tau}): d {group} / d {known}: "
                    f"exact {jac[idx, j]} vs finite difference {fd[idx]}"
                )
        # A seed on several knowns at once is the same linear combination of the columns.
        seed = rng.normal(size=len(knowns))
        combined = me.directional(der_qd, knowns, seed)
        idx = [unknowns.index(n) for n in der_qd]
        assert rel_err(combined, jac[idx] @ seed) <= 1e-12
    assert n_stop >= 3 and n_sat >= 3
    print(f"largest relative error of directional derivatives vs FD: {worst:.3e}")


def test_jacobian_sparsity_is_declared(me: ModelExchange, arm: ne.Arm) -> None:
    """Every state or input that moves an output or a derivative (nonzero directional derivative at random
    points, some in a stop) is among that unknown's dependencies in ModelStructure."""
    knowns = [*me.state_names, *INPUT_NAMES]
    unknowns = {u.variable.name: {d.name for d in u.dependencies} for u in me.md.outputs if u.variable.type == "Real"}
    for u in me.md.derivatives:
        unknowns.setdefault(u.variable.name, {d.name for d in u.dependencies})
    names = list(unknowns)
    rng = np.random.default_rng(99)
    for k in range(4):
        q, qd, tau = random_point(rng, arm, in_stop=k % 2 == 1, margin=0.01, tau_margin=0.02)
        me.set_point(_state_vector(me, q, qd), tau)
        for known in knowns:
            column = me.directional(names, [known], [1.0])
            for name, value in zip(names, column, strict=True):
                assert value == 0.0 or known in unknowns[name], f"d {name} / d {known} = {value} is not declared"


def test_input_derivative_is_inverse_mass_matrix(me: ModelExchange, arm: ne.Arm) -> None:
    """Inside the actuator bounds d qdd / d tau_cmd is M^-1 (of the RNE model) and d tau / d tau_cmd is 1."""
    groups = _unknown_groups(me)
    rng = np.random.default_rng(11)
    for _ in range(4):
        q, qd, _ = random_point(rng, arm, in_stop=False)
        tau = rng.uniform(0.9 * np.array(arm.tau_min), 0.9 * np.array(arm.tau_max))
        me.set_point(_state_vector(me, q, qd), tau)
        m_inv = np.linalg.inv(arm.mass_matrix(q))
        for j, known in enumerate(INPUT_NAMES):
            assert rel_err(me.directional(groups["der(qd)"], [known], [1.0]), m_inv[:, j]) <= ME_TOL
            np.testing.assert_array_equal(me.directional(groups["tau"], [known], [1.0]), np.eye(3)[j])


def test_clamp_has_zero_derivative_outside_the_bounds(me: ModelExchange, arm: ne.Arm) -> None:
    """With a command beyond a bound the applied effort and the acceleration do not move with that command:
    their directional derivatives along it are exactly zero, while the joints inside the bounds still pass."""
    groups = _unknown_groups(me)
    tmin, tmax = np.array(arm.tau_min), np.array(arm.tau_max)
    q = 0.5 * (np.array(arm.q_min) + np.array(arm.q_max))
    qd = np.array([0.2, -0.1, 0.3])
    cases = [
        np.array([1.2 * tmax[0], 0.5 * tmax[1], 2.0 * tmin[2]]),
        np.array([3.0 * tmin[0], 1.01 * tmax[1], 0.3 * tmin[2]]),
        np.array([0.0, 5.0 * tmin[1], 1.5 * tmax[2]]),
        1.1 * tmax,
        1.1 * tmin,
    ]
    for tau in cases:
        me.set_point(_state_vector(me, q, qd), tau)
        outside = [bool(t < lo or t > hi) for t, lo, hi in zip(tau, tmin, tmax, strict=True)]
        for j, known in enumerate(INPUT_NAMES):
            d_tau = me.directional(groups["tau"], [known], [1.0])
            d_qdd = me.directional(groups["der(qd)"], [known], [1.0])
            d_outputs = me.directional([*groups["tau_hold"], *groups["pose"]], [known], [1.0])
            np.testing.assert_array_equal(d_outputs, np.zeros(6))
            if outside[j]:
                np.testing.assert_array_equal(d_tau, np.zeros(3), err_msg=f"tau_cmd={tau}, d/d {known}")
                np.testing.assert_array_equal(d_qdd, np.zeros(3), err_msg=f"tau_cmd={tau}, d/d {known}")
            else:
                np.testing.assert_array_equal(d_tau, np.eye(3)[j])
                assert np.linalg.norm(d_qdd) > 1e-3
        # The finite difference agrees: a small change of a saturated command changes nothing.
        for j, known in enumerate(INPUT_NAMES):
            if outside[j]:
                x = _state_vector(me, q, qd)
                fd = _fd_column(me, x, tau, known, [*groups["tau"], *groups["der(qd)"]], 1.0)
                np.testing.assert_array_equal(fd, np.zeros(6))


def test_directional_derivative_refuses_a_parameter_seed(fmu_file: Path, model_description: ModelDescription) -> None:
    """Seeding a parameter (not a state or an input) is an error with a message, not a silent zero (own instance:
    an error leaves it in the error state)."""
    inst = ModelExchange(fmu_file, model_description)
    ME_LOG.clear()
    try:
        with pytest.raises(Exception, match="fmi2GetDirectionalDerivative"):
            inst.directional(["qdd[1]"], ["m1"], [1.0])
        assert any("is not an input or a state" in m for m in ME_LOG), ME_LOG
    finally:
        inst.fmu.freeInstance()
        shutil.rmtree(inst._unzipdir, ignore_errors=True)


def test_state_vector_sizes(me: ModelExchange) -> None:
    """The FMU reports six states, q then qd by name, with der(q[i]) = qd[i] and der(qd[i]) = qdd[i]."""
    assert sorted(me.state_names) == sorted([*(f"q[{i}]" for i in range(1, 4)), *(f"qd[{i}]" for i in range(1, 4))])
    for state, der in zip(me.state_names, me.derivative_names, strict=True):
        assert der == ("qdd" + state[2:] if state.startswith("qd[") else "qd" + state[1:])
