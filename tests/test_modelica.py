"""The Modelica package (modelica/WallMo) against the FMU: the same interface, and the same motion.

* ``WallMo.Arm`` declares exactly the FMU's parameters, calculated parameters, input, outputs and locals, with
  the FMU's start values and descriptions (the FMU's ``name[i]`` is element ``i`` of the Modelica array
  ``name``).
* Every example of ``WallMo.Examples`` simulates in rumoca and stays inside the actuator bounds and clear of
  the end stops.
* Independent agreement: the FMU, as Co-Simulation and as Model Exchange, driven by each example's effort
  profile, follows rumoca's joint positions to within 1e-6.

The profiles are defined once, in the Modelica examples (``WallMo.Examples.OpenLoop``); this file reads their
coefficients from the compiled example and re-evaluates ``WallMo.Examples.effortProfile`` in numpy, and checks
that re-evaluation against rumoca's ``arm.tau_cmd``.

rumoca gives the values of array parameters (and of bound parameters) only through a simulation, so they are
read with a probe model: the model under test plus one variable bound to each parameter, simulated for one
step. Value references always come from the FMU's model description.
"""

from __future__ import annotations

import ctypes
import itertools
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import fmpy
import numpy as np
import pytest
import rumoca
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.model_description import ModelDescription
from scipy.integrate import solve_ivp

from harness.plant import fmu_path

REPO = Path(__file__).resolve().parents[1]
MODELICA = REPO / "modelica"
PACKAGE = MODELICA / "WallMo"
EXAMPLES = PACKAGE / "Examples"

FMU_ONLY = frozenset({"h_int"})
"""FMU parameters that are integrator settings of the FMU, not physics, and so are not in the Modelica model."""

PROFILE = ("tau0", "ramp", "amp", "freq", "phase")
"""The coefficients of WallMo.Examples.OpenLoop's effort profiles."""

RUMOCA_TOL = 1e-12
"""rumoca's rtol and atol: its error must stay far below POSITION_TOL even where gravity makes the arm unstable."""
ME_TOL = 1e-12
"""rtol and atol of solve_ivp driving the FMU as Model Exchange."""
CS_STEP = 2.5e-5
"""Communication step of the Co-Simulation runs (below the FMU's h_int, so one RK4 step per doStep). The input
held over a step costs a position error of order CS_STEP^2: at 1e-4 it reaches 5e-7 in EmptyArmSway, whose
open-loop motion is unstable; at 2.5e-5 it is 3e-8 (see test_cs_hold_error_is_within_budget)."""
OUTPUT_STEP = 0.01
"""Output interval of the rumoca runs; the FMU runs are compared at these points."""
POSITION_TOL = 1e-6
"""Acceptance: largest joint position difference between the FMU and rumoca, rad or m."""
MIN_DURATION = 2.0
"""Shortest run of an example, s."""


# ---------------------------------------------------------------------------------------------------------------
# The Modelica side, through rumoca
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Declaration:
    """One component of a flattened Modelica model, as rumoca's flat IR declares it."""

    name: str
    dims: tuple[int, ...]
    causality: str
    """``input``, ``output`` or ``local``."""
    variability: str
    """``parameter``, ``constant`` or ``continuous`` (also for discrete-valued variables)."""
    final: bool
    protected: bool
    boolean: bool
    description: str | None
    min: tuple[float, ...] | None = None
    """The min attribute per element (a scalar one, ``each min``, repeated); None without one."""
    max: tuple[float, ...] | None = None

    def elements(self) -> list[str]:
        """The scalar names of the component (see :func:`element_names`)."""
        return element_names(self.name, self.dims)


def element_names(name: str, dims: Sequence[int]) -> list[str]:
    """The scalar names of a component: ``name`` itself, or ``q[1]``, ``q[2]``, ... for an array (FMI's
    structured names; rumoca's result names use the same form, ``M[1,2]`` for a matrix)."""
    if not dims:
        return [name]
    indices = itertools.product(*(range(1, n + 1) for n in dims))
    return [f"{name}[{','.join(map(str, idx))}]" for idx in indices]


@cache
def session() -> rumoca.Session:
    """One rumoca session with the WallMo package on its library path."""
    return rumoca.Session(roots=[str(MODELICA)])


@cache
def compiled(path: Path, model: str) -> rumoca.Model:
    """The model ``model`` of the file ``path``, compiled by rumoca."""
    return session().load(path, model=model)


def _tag(value: Any) -> str:
    """The variant name of a flat-IR enum, serialised either as a bare string or as a one-key dict."""
    return value if isinstance(value, str) else next(iter(value))


def _literal(expr: Any) -> float | list | None:
    """The value of a flat-IR expression made of number literals, unary minus and arrays; None for anything
    else."""
    kind = _tag(expr)
    if kind == "Literal":
        value = expr["Literal"]["value"]
        return float(next(iter(value.values()))) if _tag(value) in ("Integer", "Real") else None
    if kind == "Unary" and expr["Unary"]["op"] == "Minus":
        inner = _literal(expr["Unary"]["rhs"])
        return -inner if isinstance(inner, float) else None
    if kind == "Array":
        elements = [_literal(e) for e in expr["Array"]["elements"]]
        return elements if all(isinstance(e, float) for e in elements) else None
    return None


def _bound(expr: Any, dims: Sequence[int]) -> tuple[float, ...] | None:
    """A min or max attribute per element of a scalar or vector component."""
    value = None if expr is None else _literal(expr)
    if value is None:
        return None
    n = dims[0] if dims else 1
    return tuple(value) if isinstance(value, list) else (value,) * n


def declarations(model: rumoca.Model) -> dict[str, Declaration]:
    """The components of a compiled model, from rumoca's flat IR, keyed by (dotted) name."""
    flat = model.to_dict("flat")
    boolean_type = flat["predefined_types"]["boolean"]
    finals = flat["variable_final_flags"]
    result = {}
    for name, v in flat["variables"].items():
        causality = {"Input": "input", "Output": "output"}.get(_tag(v["causality"]), "local")
        variability = {"Parameter": "parameter", "Constant": "constant"}.get(_tag(v["variability"]), "continuous")
        nominal_type = flat["effective_types"][str(v["type_id"])]["nominal_type"]
        result[name] = Declaration(
            name=name,
            dims=tuple(v["dims"]),
            causality=causality,
            variability=variability,
            final=bool(finals.get(name, False)),
            protected=bool(v["is_protected"]),
            boolean=nominal_type == boolean_type,
            description=v["description"],
            min=_bound(v.get("min"), v["dims"]),
            max=_bound(v.get("max"), v["dims"]),
        )
    return result


def probe(header: str, names: Mapping[str, tuple[int, ...]]) -> dict[str, float]:
    """Values, as rumoca evaluates them, of parameters given by name and dimensions: the probe model is
    ``header`` (a component or an extends clause) plus one variable bound to each parameter, simulated for one
    output step. Keys are scalar names (``arm.q_start[1]``, ``amp[2,1]``)."""
    lines = ["model Probe", f"  {header};"]
    aliases = {}
    for k, (name, dims) in enumerate(names.items()):
        alias = f"probe_{k}"
        shape = f"[{', '.join(map(str, dims))}]" if dims else ""
        lines.append(f"  Real {alias}{shape} = {name};")
        aliases[alias] = (name, dims)
    lines.append("end Probe;")
    result = (
        session()
        .loads("\n".join(lines), model="Probe")
        .simulate(t=(0.0, 1e-3), dt=1e-3, config=rumoca.SimConfig(rtol=RUMOCA_TOL, atol=RUMOCA_TOL))
    )
    values = {}
    for alias, (name, dims) in aliases.items():
        for alias_el, name_el in zip(element_names(alias, dims), element_names(name, dims), strict=True):
            values[name_el] = float(np.asarray(result[alias_el])[0])
    return values


def public_parameters(decls: Mapping[str, Declaration], prefix: str = "") -> dict[str, tuple[int, ...]]:
    """Name and dimensions of the public parameters whose names start with ``prefix``."""
    return {
        d.name: d.dims
        for d in decls.values()
        if d.variability == "parameter" and not d.protected and d.name.startswith(prefix)
    }


# ---------------------------------------------------------------------------------------------------------------
# The examples and their profiles
# ---------------------------------------------------------------------------------------------------------------


def example_names() -> list[str]:
    """The examples of WallMo.Examples in package order: the models that extend OpenLoop."""
    order = (EXAMPLES / "package.order").read_text().split()
    pattern = re.compile(r"^\s*extends\s+OpenLoop\b", re.MULTILINE)
    return [n for n in order if (EXAMPLES / f"{n}.mo").is_file() and pattern.search((EXAMPLES / f"{n}.mo").read_text())]


def stop_time(name: str) -> float:
    """StopTime of the example's experiment annotation."""
    text = (EXAMPLES / f"{name}.mo").read_text()
    found = re.search(r"experiment\s*\([^)]*\bStopTime\s*=\s*([-+0-9.eE]+)", text)
    assert found, f"{name}: no experiment(StopTime = ...) annotation"
    return float(found.group(1))


@dataclass(frozen=True)
class Profile:
    """An OpenLoop effort profile: per joint i, tau0_i + ramp_i t + sum_j amp_ij sin(2 pi freq_ij t + phase_ij)."""

    tau0: np.ndarray
    ramp: np.ndarray
    amp: np.ndarray
    freq: np.ndarray
    phase: np.ndarray

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """The commanded efforts at the time(s) ``t``: shape (3,) for a scalar, (3, n) for n times.

        The same operations in the same order as WallMo.Examples.effortProfile."""
        tt = np.asarray(t, dtype=float)
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        tau = self.tau0[:, None] + self.ramp[:, None] * tt[None, :]
        for j in range(self.amp.shape[1]):
            tau = tau + self.amp[:, j, None] * np.sin(
                2 * np.pi * self.freq[:, j, None] * tt[None, :] + self.phase[:, j, None]
            )
        return tau[:, 0] if scalar else tau


@dataclass(frozen=True)
class Example:
    """One example as rumoca compiles and simulates it."""

    name: str
    duration: float
    profile: Profile
    arm_parameters: dict[str, float]
    """Values of the arm's public parameters, by FMU name (``q_start[1]``); final ones included."""
    t: np.ndarray
    """rumoca's output times."""
    results: dict[str, np.ndarray]
    """rumoca's results by Modelica name."""

    def series(self, name: str) -> np.ndarray:
        """The three elements of the arm's vector ``name`` over time, shape (3, n)."""
        return np.array([self.results[f"arm.{name}[{i}]"] for i in (1, 2, 3)])


@cache
def example(name: str) -> Example:
    """Compile, probe and simulate one example in rumoca (cached: several tests use it)."""
    model = compiled(EXAMPLES / f"{name}.mo", f"WallMo.Examples.{name}")
    decls = declarations(model)
    params = public_parameters(decls)
    values = probe(f"extends WallMo.Examples.{name}", params)
    coeffs = {}
    for c in PROFILE:
        d = decls[c]
        coeffs[c] = np.array([values[e] for e in d.elements()]).reshape(d.dims)
    arm = {k.removeprefix("arm."): v for k, v in values.items() if k.startswith("arm.")}
    duration = stop_time(name)
    res = model.simulate(
        t=(0.0, duration),
        dt=OUTPUT_STEP,
        config=rumoca.SimConfig(solver="rk-like", rtol=RUMOCA_TOL, atol=RUMOCA_TOL),
    )
    results = {n: np.asarray(res[n], dtype=float) for n in res.names}
    return Example(name, duration, Profile(**coeffs), arm, np.asarray(res.time, dtype=float), results)


# ---------------------------------------------------------------------------------------------------------------
# The FMU side, through fmpy's low-level API
# ---------------------------------------------------------------------------------------------------------------


@cache
def model_description() -> ModelDescription:
    """The FMU's model description, read from the built FMU (the one source of its names and start values)."""
    return fmpy.read_model_description(str(fmu_path()))


def vrs(*names: str) -> list[int]:
    """Value references of FMU variables, looked up by name in the model description."""
    by_name = {v.name: v.valueReference for v in model_description().modelVariables}
    return [by_name[n] for n in names]


def joint_names(name: str) -> list[str]:
    """The FMU's names of a 3-vector: ``name[1]``, ``name[2]``, ``name[3]``."""
    return [f"{name}[{i}]" for i in (1, 2, 3)]


FLAGS = (*joint_names("saturated"), *joint_names("at_limit"))


def fmu_names(causality: str) -> set[str]:
    """The FMU's variable names of one causality."""
    return {v.name for v in model_description().modelVariables if v.causality == causality}


@contextmanager
def instance(kind: str) -> Iterator[Any]:
    """An instantiated FMU2Slave (``kind="cs"``) or FMU2Model (``"me"``) of the built FMU, freed on exit."""
    md = model_description()
    unzipdir = fmpy.extract(str(fmu_path()), unzipdir=tempfile.mkdtemp(prefix="wallmo-modelica-"))
    cls, interface = (FMU2Slave, md.coSimulation) if kind == "cs" else (FMU2Model, md.modelExchange)
    f = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=interface.modelIdentifier, instanceName=f"mo-{kind}")
    try:
        f.instantiate()
        try:
            yield f
        finally:
            f.terminate()
            f.freeInstance()
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)


def initialise(f: Any, arm: Mapping[str, float], stop_time: float, tau_cmd0: Sequence[float]) -> None:
    """setupExperiment, the arm parameters ``arm`` by FMU name (every FMU parameter the Modelica arm has; the
    calculated ones are the FMU's to compute), the first input, and through initialisation mode."""
    names = sorted(fmu_names("parameter") - FMU_ONLY)
    f.setupExperiment(startTime=0.0, stopTime=stop_time)
    f.setReal(vrs(*names), [arm[n] for n in names])
    f.setReal(vrs(*joint_names("tau_cmd")), list(tau_cmd0))
    f.enterInitializationMode()
    f.exitInitializationMode()


class StateVector:
    """The FMU's continuous state (Model Exchange) in a numpy array shared with ctypes, and where q and qd sit."""

    def __init__(self) -> None:
        """Order the states as the model description's derivatives do."""
        self.names = [d.variable.derivative.name for d in model_description().derivatives]
        self.n = len(self.names)
        self.x = np.zeros(self.n)
        self.dx = np.zeros(self.n)
        self.x_ptr = self.x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.dx_ptr = self.dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def index(self, names: Sequence[str]) -> list[int]:
        """Positions of the named states in the state vector."""
        return [self.names.index(n) for n in names]

    def derivatives(self, f: Any, t: float, state: Sequence[float], tau_cmd: Sequence[float]) -> np.ndarray:
        """The FMU's state derivative at time ``t``, state ``state`` and input ``tau_cmd``."""
        f.setTime(t)
        f.setReal(vrs(*joint_names("tau_cmd")), list(tau_cmd))
        self.x[:] = state
        f.setContinuousStates(self.x_ptr, self.n)
        f.getDerivatives(self.dx_ptr, self.n)
        return self.dx.copy()


def enter_continuous_time_mode(f: Any) -> None:
    """From initialisation through the event iteration into continuous-time mode (Model Exchange)."""
    while f.newDiscreteStates()[0]:
        pass
    f.enterContinuousTimeMode()


@dataclass(frozen=True)
class FmuRun:
    """An FMU run sampled at rumoca's output times: joint positions, shape (3, n), and whether a flag was up."""

    q: np.ndarray
    any_flag: bool

    def error(self, ex: Example) -> np.ndarray:
        """Largest position difference from rumoca, per joint."""
        return np.abs(self.q - ex.series("q")).max(axis=1)


def output_indices(ex: Example, step: float) -> np.ndarray:
    """rumoca's output times as multiples of ``step`` (they must be multiples)."""
    k = np.rint(ex.t / step)
    assert np.allclose(k * step, ex.t, rtol=0, atol=1e-9), "rumoca's output times are off the communication grid"
    return k.astype(int)


@cache
def run_cs(name: str, step: float = CS_STEP) -> FmuRun:
    """The example as Co-Simulation with communication step ``step``.

    The FMU holds an input over a step, so the input of the step [t, t + step] is the profile at its midpoint:
    that hold matches the continuous profile to second order in ``step``; a hold of the value at the start of
    the step would be first order, about |qd| step / 2, far above POSITION_TOL."""
    ex = example(name)
    u_vr, q_vr, flag_vr = vrs(*joint_names("tau_cmd")), vrs(*joint_names("q")), vrs(*FLAGS)
    wanted = output_indices(ex, step)
    n = int(wanted.max())
    u = ex.profile((np.arange(n) + 0.5) * step).T.tolist()
    record = np.zeros(n + 1, dtype=bool)
    record[wanted] = True
    q = np.full((3, n + 1), np.nan)
    flags = False
    with instance("cs") as f:
        initialise(f, ex.arm_parameters, ex.duration, u[0])
        q[:, 0] = f.getReal(q_vr)
        for k in range(n):
            f.setReal(u_vr, u[k])
            f.doStep(k * step, step)
            if record[k + 1]:
                q[:, k + 1] = f.getReal(q_vr)
                flags |= any(f.getBoolean(flag_vr))
    return FmuRun(q[:, wanted], flags)


@cache
def run_me(name: str) -> FmuRun:
    """The example as Model Exchange, integrated by scipy's DOP853 at rtol = atol = ME_TOL with the profile
    evaluated at every right-hand-side call (no hold)."""
    ex = example(name)
    sv = StateVector()
    flag_vr = vrs(*FLAGS)
    with instance("me") as f:
        initialise(f, ex.arm_parameters, ex.duration, ex.profile(0.0))
        enter_continuous_time_mode(f)
        f.getContinuousStates(sv.x_ptr, sv.n)
        x0 = sv.x.copy()
        times = np.unique(ex.t)
        sol = solve_ivp(
            lambda t, x: sv.derivatives(f, t, x, ex.profile(t)),
            (0.0, ex.duration),
            x0,
            method="DOP853",
            rtol=ME_TOL,
            atol=ME_TOL,
            t_eval=times,
        )
        assert sol.success, sol.message
        flags = False
        for tk, xk in zip(sol.t, sol.y.T, strict=True):
            sv.derivatives(f, tk, xk, ex.profile(tk))
            flags |= any(f.getBoolean(flag_vr))
    q = sol.y[sv.index(joint_names("q"))]
    # rumoca repeats a time at an event (there are none here); index by time so both sides line up.
    return FmuRun(q[:, np.searchsorted(times, ex.t)], flags)


# ---------------------------------------------------------------------------------------------------------------
# a. The interface: WallMo.Arm against the FMU's model description
# ---------------------------------------------------------------------------------------------------------------


@cache
def arm_declarations() -> dict[str, Declaration]:
    """The components of WallMo.Arm."""
    return declarations(compiled(PACKAGE / "Arm.mo", "WallMo.Arm"))


def scalar_names(keep: Callable[[Declaration], bool]) -> set[str]:
    """The scalar (FMI) names of WallMo.Arm's public components that ``keep`` selects."""
    return {e for d in arm_declarations().values() if not d.protected and keep(d) for e in d.elements()}


def test_arm_has_the_fmu_interface() -> None:
    """Parameters, calculated parameters, input, outputs and locals: the same names on both sides, and the
    Boolean ones are the same."""
    assert scalar_names(lambda d: d.variability == "parameter" and not d.final) == fmu_names("parameter") - FMU_ONLY
    assert scalar_names(lambda d: d.variability == "parameter" and d.final) == fmu_names("calculatedParameter")
    assert scalar_names(lambda d: d.causality == "input") == fmu_names("input")
    assert scalar_names(lambda d: d.causality == "output") == fmu_names("output")
    assert scalar_names(lambda d: d.causality == "local" and d.variability == "continuous") == fmu_names("local")
    assert scalar_names(lambda d: d.boolean) == {
        v.name for v in model_description().modelVariables if v.type == "Boolean"
    }


def test_arm_has_the_fmu_defaults() -> None:
    """Every parameter's default is the FMU's start value, bit for bit; the calculated parameters (the
    inertias of Table 4) have the values the FMU calculates from the defaults."""
    params = {f"arm.{n}": dims for n, dims in public_parameters(arm_declarations()).items()}
    values = {k.removeprefix("arm."): v for k, v in probe("WallMo.Arm arm(tau_cmd = zeros(3))", params).items()}
    starts = {v.name: float(v.start) for v in model_description().modelVariables if v.causality == "parameter"}
    for name in sorted(fmu_names("parameter") - FMU_ONLY):
        assert values[name] == starts[name], name
    calculated = sorted(fmu_names("calculatedParameter"))
    with instance("cs") as f:
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmu_values = dict(zip(calculated, f.getReal(vrs(*calculated)), strict=True))
    for name in calculated:
        assert values[name] == pytest.approx(fmu_values[name], rel=1e-15, abs=0), name


def test_arm_has_the_fmu_ranges() -> None:
    """Every parameter has the FMU's min and max (fmu_src/variables.h), element by element."""
    fmu = {v.name: v for v in model_description().modelVariables if v.causality == "parameter"}
    for d in arm_declarations().values():
        if d.variability != "parameter" or d.final or d.protected:
            continue
        assert d.min is not None and d.max is not None, d.name
        for element, lo, hi in zip(d.elements(), d.min, d.max, strict=True):
            assert (lo, hi) == (float(fmu[element].min), float(fmu[element].max)), element


def test_arm_has_the_fmu_descriptions() -> None:
    """Scalars carry the FMU's description verbatim. An array carries the description its FMU elements share
    once ``joint <n>`` is read as ``joint i``; where the elements differ more (torque or force, g1 or g2) the
    array only needs a description."""
    fmu = {v.name: v.description for v in model_description().modelVariables}
    for d in arm_declarations().values():
        if d.protected or d.variability == "constant":
            continue
        assert d.description, f"{d.name} has no description"
        if not d.dims:
            assert d.description == fmu[d.name], d.name
            continue
        shared = {re.sub(r"\bjoint \d\b", "joint i", fmu[e]) for e in d.elements()}
        if len(shared) == 1:
            assert d.description == shared.pop(), d.name


def test_package_uses_no_modelica_standard_library() -> None:
    """The package stands alone: no reference to the Modelica Standard Library outside strings."""
    for path in PACKAGE.rglob("*.mo"):
        code = re.sub(r'"(?:[^"\\]|\\.)*"', '""', path.read_text())
        assert not re.search(r"\bModelica\.", code), path


# ---------------------------------------------------------------------------------------------------------------
# b. The examples in rumoca
# ---------------------------------------------------------------------------------------------------------------


def test_there_are_enough_examples() -> None:
    """At least three examples, with gravity on and off among them."""
    names = example_names()
    assert len(names) >= 3, names
    gravities = {example(n).arm_parameters["g"] for n in names}
    assert 0.0 in gravities and any(g > 0 for g in gravities), gravities


@pytest.mark.parametrize("name", example_names())
def test_example_runs_clear_of_stops_and_bounds(name: str) -> None:
    """The example simulates for at least 2 s, every joint moves, the commands stay strictly inside the
    actuator bounds and the joints at least 0.02 from their limits, and no flag is ever raised."""
    ex = example(name)
    arm = ex.arm_parameters

    def vector(param: str) -> np.ndarray:
        """One of the arm's 3-vector parameters as a column."""
        return np.array([arm[n] for n in joint_names(param)])[:, None]

    assert ex.duration >= MIN_DURATION
    assert ex.t[0] == 0.0 and ex.t[-1] == pytest.approx(ex.duration, abs=1e-9)
    q, tau_cmd = ex.series("q"), ex.series("tau_cmd")
    assert np.all(np.isfinite(q))
    assert np.all(q > vector("q_min") + 0.02) and np.all(q < vector("q_max") - 0.02), "too close to an end stop"
    assert np.all(tau_cmd > vector("tau_min")) and np.all(tau_cmd < vector("tau_max")), "a command reaches a bound"
    assert not ex.series("at_limit").any() and not ex.series("saturated").any()
    assert np.all(np.ptp(q, axis=1) > 0.05), f"a joint hardly moves: {np.ptp(q, axis=1)}"
    # The probed values are those the simulation used.
    np.testing.assert_array_equal(q[:, 0], vector("q_start")[:, 0])
    np.testing.assert_allclose(ex.profile(ex.t), tau_cmd, rtol=1e-13, atol=1e-9)
    np.testing.assert_array_equal(ex.series("tau"), tau_cmd)


# ---------------------------------------------------------------------------------------------------------------
# c. Independent agreement: the FMU as Co-Simulation and as Model Exchange against rumoca
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", example_names())
def test_fmu_cosimulation_follows_rumoca(name: str) -> None:
    """Co-Simulation with the input held at each step's midpoint: positions within 1e-6 of rumoca's."""
    run = run_cs(name)
    assert not run.any_flag
    err = run.error(example(name))
    assert np.all(err < POSITION_TOL), f"CS: largest position differences per joint {err}"


@pytest.mark.parametrize("name", example_names())
def test_cs_hold_error_is_within_budget(name: str) -> None:
    """The hold error is second order in the step, so a run at twice the step estimates it (Richardson):
    (q(2h) - q(h)) / 3. At CS_STEP it must be a small part of POSITION_TOL."""
    estimate = np.abs(run_cs(name, 2 * CS_STEP).q - run_cs(name).q).max() / 3
    assert estimate < POSITION_TOL / 10, f"hold error about {estimate:.2e} at the step {CS_STEP}"


@pytest.mark.parametrize("name", example_names())
def test_fmu_model_exchange_follows_rumoca(name: str) -> None:
    """Model Exchange under DOP853, input continuous: positions within 1e-6 of rumoca's."""
    run = run_me(name)
    assert not run.any_flag
    err = run.error(example(name))
    assert np.all(err < POSITION_TOL), f"ME: largest position differences per joint {err}"


@pytest.mark.parametrize("name", example_names())
def test_fmu_equations_match_at_rumoca_states(name: str) -> None:
    """With rumoca's state and input set on the FMU (Model Exchange) at every output time, the accelerations
    and every Real output agree to rounding: both sides have the same M, V, g, F, clamp and tool pose."""
    ex = example(name)
    sv = StateVector()
    qdd_at = sv.index(joint_names("qd"))
    outputs = [v.name for v in model_description().modelVariables if v.causality == "output" and v.type == "Real"]
    out_vr = vrs(*outputs)
    with instance("me") as f:
        initialise(f, ex.arm_parameters, ex.duration, ex.profile(0.0))
        enter_continuous_time_mode(f)
        for k, tk in enumerate(ex.t):
            state = [ex.results[f"arm.{s}"][k] for s in sv.names]
            dx = sv.derivatives(f, tk, state, ex.series("tau_cmd")[:, k])
            np.testing.assert_allclose(dx[qdd_at], ex.series("qdd")[:, k], rtol=1e-9, atol=1e-9, err_msg=f"t = {tk}")
            got = dict(zip(outputs, f.getReal(out_vr), strict=True))
            for n in outputs:
                assert got[n] == pytest.approx(ex.results[f"arm.{n}"][k], rel=1e-12, abs=1e-9), f"{n} at t = {tk}"


EDGE_CASES = {
    "past upper 1 and lower 2, commands beyond bounds": (
        (1.3316, 0.697, 0.5),
        (0.3, -0.2, 0.1),
        (1500.0, -4000.0, 100.0),
    ),
    "past upper 3, commands exactly at the bounds": (
        (0.3, 1.0, 1.5907963267948966),
        (-0.1, 0.05, 0.4),
        (-1000.0, 0.0, 412.0),
    ),
    "past lower 1 and 3, commands beyond bounds": ((-0.1116, 0.8, -0.01), (-0.2, 0.0, -0.3), (0.0, 3600.5, -500.0)),
}
"""States past the joint limits and commands at or beyond the actuator bounds, which no example visits:
(q, qd, tau_cmd)."""


@pytest.mark.parametrize("case", EDGE_CASES)
def test_stops_clamp_and_flags_match_the_fmu(case: str) -> None:
    """At a state past the limits and with saturated commands, rumoca's WallMo.Arm (at t = 0 of a run
    started there) and the FMU (Model Exchange) give the same accelerations, applied efforts and flags."""
    q0, qd0, tau_cmd = EDGE_CASES[case]

    def literal(v: Sequence[float]) -> str:
        """A Modelica vector literal."""
        return "{" + ", ".join(repr(float(x)) for x in v) + "}"

    res = (
        session()
        .loads(
            f"model Edge\n  WallMo.Arm arm(q_start = {literal(q0)}, qd_start = {literal(qd0)}, "
            f"tau_cmd = {literal(tau_cmd)});\nend Edge;",
            model="Edge",
        )
        .simulate(t=(0.0, 1e-3), dt=1e-3, config=rumoca.SimConfig(rtol=RUMOCA_TOL, atol=RUMOCA_TOL))
    )

    def at_start(name: str) -> np.ndarray:
        """rumoca's value of the arm's vector ``name`` at t = 0."""
        return np.array([np.asarray(res[f"arm.{n}"])[0] for n in joint_names(name)])

    md = model_description()
    # The FMU starts inside its limits (it refuses a q_start past them) and is set to the state past them; the
    # jump is an event, in which the flags (discrete outputs) follow.
    defaults = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    sv = StateVector()
    with instance("me") as f:
        initialise(f, defaults, 1.0, tau_cmd)
        enter_continuous_time_mode(f)
        dx = sv.derivatives(f, 0.0, [*q0, *qd0], tau_cmd)
        f.enterEventMode()
        f.newDiscreteStates()
        f.enterContinuousTimeMode()
        tau = f.getReal(vrs(*joint_names("tau")))
        flags = {n: f.getBoolean(vrs(*joint_names(n))) for n in ("saturated", "at_limit")}
    np.testing.assert_allclose(dx[sv.index(joint_names("qd"))], at_start("qdd"), rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(tau, at_start("tau"))
    for n, got in flags.items():
        np.testing.assert_array_equal(np.array(got, dtype=bool), at_start(n).astype(bool), err_msg=n)
    assert at_start("at_limit").any() and at_start("saturated").any()
