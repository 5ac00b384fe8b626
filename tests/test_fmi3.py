"""WallMo3.fmu and WallMo3s.fmu (FMI 3.0 with and without arrays) as other tools see them, against WallMo.fmu
(FMI 2.0) on the same inputs, and WallMo3s.fmu against WallMo3.fmu bit for bit.

A test that holds for both FMI 3.0 FMUs is parametrised with the variant ("arrays", "scalar"); :func:`_refs` gives
the value references of a name such as ``q`` on either (the array's one, or those of ``q[1]`` .. ``q[3]``).
"""

from __future__ import annotations

import zipfile
from ctypes import c_double

import numpy as np
import pytest
from fmi3_raw import VARIANTS, fmu3_path
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

ARRAYS = ("q", "qd", "tau_cmd", "tau", "tau_hold", "qdd", "saturated", "at_limit")


@pytest.fixture(scope="module")
def fmu3() -> str:
    return str(fmu3_path())


@pytest.fixture(scope="module")
def fmu3s() -> str:
    return str(fmu3_path("scalar"))


def _refs(vr: dict[str, int], *names: str) -> list[int]:
    """The value references of ``names`` on either FMI 3.0 FMU: a variable's own, else its elements' ([1] .. [3])."""
    return [r for name in names for r in ([vr[name]] if name in vr else [vr[f"{name}[{i}]"] for i in (1, 2, 3)])]


def test_validate_every_fmu(fmu3: str, fmu3s: str, fmu_file) -> None:
    assert validate_fmu(fmu3) == []
    assert validate_fmu(fmu3s) == []
    assert validate_fmu(str(fmu_file)) == []


def test_layout_and_arrays(fmu3: str, model_description) -> None:
    names = set(zipfile.ZipFile(fmu3).namelist())
    assert {
        "modelDescription.xml",
        "binaries/x86_64-linux/WallMo3.so",
        "sources/buildDescription.xml",
        "sources/fmi3.c",
    } <= names
    md = read_model_description(fmu3)
    assert md.fmiVersion == "3.0" and md.instantiationToken == model_description.guid
    assert md.coSimulation.modelIdentifier == md.modelExchange.modelIdentifier == "WallMo3"
    by_name = {v.name: v for v in md.modelVariables}
    for name in ARRAYS:
        assert [int(d.start) for d in by_name[name].dimensions] == [3], name
    assert md.numberOfContinuousStates == 6 and md.numberOfEventIndicators == 12
    # Every FMI 2.0 variable is an FMI 3.0 variable or an element of one, with the FMI 2.0 value reference.
    for v in model_description.modelVariables:
        base = v.name.split("[")[0] if v.name.split("[")[0] in by_name else v.name
        assert by_name[base].valueReference <= v.valueReference
        assert by_name[base].causality == v.causality


def test_scalar_fmu_has_the_fmi2_variables(fmu3s: str, fmu3: str, model_description) -> None:
    """WallMo3s.fmu: no arrays; every FMI 2.0 variable with its name, value reference, causality, variability,
    start, range, unit and description, the same states, outputs and dependencies; the event indicators as the
    locals z[1] .. z[12] after them; its own model identifier and instantiation token."""
    names = set(zipfile.ZipFile(fmu3s).namelist())
    assert {"modelDescription.xml", "binaries/x86_64-linux/WallMo3s.so", "sources/buildDescription.xml"} <= names
    md = read_model_description(fmu3s)
    assert md.fmiVersion == "3.0"
    assert md.coSimulation.modelIdentifier == md.modelExchange.modelIdentifier == "WallMo3s"
    assert md.instantiationToken not in (model_description.guid, read_model_description(fmu3).instantiationToken)
    assert not any(v.dimensions for v in md.modelVariables)
    fields = ("name", "valueReference", "causality", "variability", "start", "min", "max", "unit", "description")
    fmi2 = [tuple(getattr(v, f) for f in fields) for v in model_description.modelVariables]
    assert [tuple(getattr(v, f) for f in fields) for v in md.modelVariables[: len(fmi2)]] == fmi2
    z = md.modelVariables[len(fmi2) :]
    assert [(v.name, v.valueReference, v.causality) for v in z] == [
        (f"z[{k}]", len(fmi2) + k - 1, "local") for k in range(1, 13)
    ]
    assert [e.variable.name for e in md.eventIndicators] == [v.name for v in z]
    assert md.numberOfContinuousStates == 6 and md.numberOfEventIndicators == 12

    def structure(m) -> list:
        derivatives = [(v.name, v.derivative.name) for v in m.modelVariables if v.derivative]
        outputs = [(u.variable.name, sorted(d.name for d in u.dependencies)) for u in m.outputs]
        return [derivatives, outputs, [u.variable.name for u in m.derivatives]]

    assert structure(md) == structure(model_description)
    build = zipfile.ZipFile(fmu3s).read("sources/buildDescription.xml").decode()
    assert 'modelIdentifier="WallMo3s"' in build and '<PreprocessorDefinition name="WM3_ARRAYS" value="0"/>' in build


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmpy_simulates_either_fmu_and_the_two_agree_bit_for_bit(fmu3: str, fmu3s: str, fmi_type: str) -> None:
    """fmpy's simulate_fmu with its defaults (zero torque: the arm falls into its end stops; ME with CVode) on both
    FMI 3.0 FMUs: WallMo3s.fmu's q[i] and tau[i] are WallMo3.fmu's q and tau, element i, bit for bit."""
    kwargs = {"fmi_type": fmi_type, "stop_time": 0.5, "output_interval": 1e-3}
    a = simulate_fmu(fmu3, output=["q", "tau"], **kwargs)
    s = simulate_fmu(fmu3s, output=[f"{n}[{i}]" for n in ("q", "tau") for i in (1, 2, 3)], **kwargs)
    assert len(a) > 400 and np.all(np.isfinite(a["q"]))
    assert np.array_equal(s["time"], a["time"])
    for name in ("q", "tau"):
        for i in range(3):
            assert np.array_equal(s[f"{name}[{i + 1}]"], a[name][:, i]), (name, i)


def _fmi2_cs_run(fmu2: str, md2, taus: np.ndarray, h: float) -> np.ndarray:
    s = FMU2Slave(guid=md2.guid, unzipDirectory=_unzip(fmu2), modelIdentifier="WallMo", instanceName="a")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md2.modelVariables}
    q = [vr[f"q[{i}]"] for i in (1, 2, 3)] + [vr[f"qd[{i}]"] for i in (1, 2, 3)]
    u = [vr[f"tau_cmd[{i}]"] for i in (1, 2, 3)]
    out, t = [], 0.0
    for tau in taus:
        s.setReal(u, list(tau))
        s.doStep(t, h)
        t += h
        out.append(s.getReal(q))
    s.terminate()
    s.freeInstance()
    return np.array(out)


def _slave(fmu3: str, name: str) -> tuple[FMU3Slave, dict[str, int]]:
    """An FMI 3.0 Co-Simulation instance of either FMU, initialised, and its value references by name."""
    md = read_model_description(fmu3)
    s = FMU3Slave(
        guid=md.instantiationToken, unzipDirectory=_unzip(fmu3), modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )  # fmt: skip
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    return s, {v.name: v.valueReference for v in md.modelVariables}


def _fmi3_cs_run(fmu3: str, taus: np.ndarray, h: float) -> np.ndarray:
    """q, qd, the applied tau and the saturation and end-stop flags after each step of ``taus``."""
    s, vr = _slave(fmu3, "b")
    out, t = [], 0.0
    for tau in taus:
        s.setFloat64(_refs(vr, "tau_cmd"), list(tau))
        s.doStep(t, h)
        t += h
        flags = s.getBoolean(_refs(vr, "saturated", "at_limit"), nValues=6)
        out.append(s.getFloat64(_refs(vr, "q", "qd", "tau"), nValues=9) + [float(f) for f in flags])
    s.terminate()
    s.freeInstance()
    return np.array(out)


_UNZIPPED: dict[str, str] = {}


def _unzip(fmu: str) -> str:
    from fmpy import extract

    if fmu not in _UNZIPPED:
        _UNZIPPED[fmu] = extract(fmu)
    return _UNZIPPED[fmu]


def test_fmi2_and_fmi3_cs_agree(fmu3: str, fmu3s: str, fmu_file, model_description) -> None:
    """200 random torques, some beyond the bounds, through FMI 2.0 and both FMI 3.0 FMUs: the same states; and the
    FMU without arrays gives the array FMU's states, applied torques and flags bit for bit."""
    rng = np.random.default_rng(7)
    taus = rng.uniform(-1.0, 1.0, size=(200, 3)) * np.array([1200.0, 4000.0, 450.0])
    a = _fmi2_cs_run(str(fmu_file), model_description, taus, 2e-3)
    b = _fmi3_cs_run(fmu3, taus, 2e-3)
    c = _fmi3_cs_run(fmu3s, taus, 2e-3)
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(b[:, :6], a, rtol=0, atol=1e-12)
    assert np.array_equal(c, b)
    assert b[:, 9:12].any(), "some torques should saturate"


def test_ecos_runs_the_fmu_without_arrays_as_the_array_fmu_runs(fmu3: str, fmu3s: str) -> None:
    """ecos (ecospy), a co-simulation engine that reads FMI 3.0 arrays as scalars, on WallMo3s.fmu: the 200 random
    torques of test_fmi2_and_fmi3_cs_agree, set by the FMI 2.0 names through ecos each step, give WallMo3.fmu's
    states, applied torques and flags through fmpy bit for bit."""
    from ecospy import EcosSimulation, EcosSimulationStructure

    rng = np.random.default_rng(7)
    taus = rng.uniform(-1.0, 1.0, size=(200, 3)) * np.array([1200.0, 4000.0, 450.0])
    structure = EcosSimulationStructure()
    structure.add_model("arm", fmu3s)
    rows = []
    with EcosSimulation(structure=structure, step_size=2e-3) as sim:
        sim.init()
        for tau in taus:
            for i in range(3):
                sim.set_real(f"arm::tau_cmd[{i + 1}]", float(tau[i]))
            sim.step()
            reals = [sim.get_real(f"arm::{n}[{i}]") for n in ("q", "qd", "tau") for i in (1, 2, 3)]
            flags = [float(sim.get_bool(f"arm::{n}[{i}]")) for n in ("saturated", "at_limit") for i in (1, 2, 3)]
            rows.append(reals + flags)
        assert sim.get_time() == pytest.approx(0.4, abs=1e-12)
        sim.terminate()
    assert np.array_equal(np.array(rows), _fmi3_cs_run(fmu3, taus, 2e-3))


def _me_samples(n: int) -> list[tuple[float, list[float], list[float], list[float], list[float]]]:
    """n random (t, states, tau_cmd, directional seed, adjoint seed)."""
    rng = np.random.default_rng(3)
    return [
        (
            float(rng.uniform(0, 1)),
            list(rng.uniform([-0.3, 0.6, -0.2, -1, -1, -1], [1.5, 1.3, 1.7, 1, 1, 1])),
            list(rng.uniform(-500, 500, 3)),
            list(rng.normal(size=9)),
            list(rng.normal(size=6)),
        )
        for _ in range(n)
    ]


def _fmi3_me_results(fmu3: str, samples: list) -> list[list[list[float]]]:
    """For each sample on either FMI 3.0 FMU: the state derivatives, the event indicators (from
    fmi3GetEventIndicators and read as the variables z), the directional derivative of (qdd, tau_hold) with respect
    to (q, qd, tau_cmd) along the seed and the adjoint derivative along the other seed."""
    md = read_model_description(fmu3)
    m = FMU3Model(
        guid=md.instantiationToken, unzipDirectory=_unzip(fmu3), modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="b",
    )  # fmt: skip
    m.instantiate()
    m.enterInitializationMode(startTime=0.0)
    m.exitInitializationMode()
    m.updateDiscreteStates()
    m.enterContinuousTimeMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    z_refs = [e.variable.valueReference for e in md.eventIndicators]
    unknowns, knowns = _refs(vr, "qdd", "tau_hold"), _refs(vr, "q", "qd", "tau_cmd")
    out = []
    for t, x, tau, seed, w in samples:
        m.setTime(t)
        m.setContinuousStates((c_double * 6)(*x), 6)
        m.setFloat64(_refs(vr, "tau_cmd"), tau)
        dx, z = (c_double * 6)(), (c_double * 12)()
        m.getContinuousStateDerivatives(dx, 6)
        m.getEventIndicators(z, 12)
        out.append([
            list(dx), list(z), m.getFloat64(z_refs, nValues=12),
            m.getDirectionalDerivative(unknowns, knowns, seed, nSensitivity=6),
            m.getAdjointDerivative(unknowns, knowns, w, nSensitivity=9),
        ])  # fmt: skip
    m.terminate()
    m.freeInstance()
    return out


def test_fmi2_and_fmi3_me_derivatives_and_jacobians_agree(fmu3: str, fmu3s: str, fmu_file, model_description) -> None:
    """20 random states and inputs: FMI 3.0 gives FMI 2.0's derivatives, event indicators and directional
    derivatives, the adjoint derivatives are their transpose; WallMo3s.fmu gives WallMo3.fmu's, bit for bit."""
    samples = _me_samples(20)
    m2 = FMU2Model(
        guid=model_description.guid, unzipDirectory=_unzip(str(fmu_file)), modelIdentifier="WallMo", instanceName="a"
    )
    m2.instantiate()
    m2.setupExperiment(startTime=0.0)
    m2.enterInitializationMode()
    m2.exitInitializationMode()
    m2.newDiscreteStates()
    m2.enterContinuousTimeMode()
    vr2 = {v.name: v.valueReference for v in model_description.modelVariables}
    arrays = _fmi3_me_results(fmu3, samples)
    for (t, x, tau, seed, w), (dx3, z3, z3_vars, d3, wj) in zip(samples, arrays, strict=True):
        m2.setTime(t)
        m2.setContinuousStates((c_double * 6)(*x), 6)
        m2.setReal(_refs(vr2, "tau_cmd"), tau)
        dx2, z2 = (c_double * 6)(), (c_double * 12)()
        m2.getDerivatives(dx2, 6)
        m2.getEventIndicators(z2, 12)
        np.testing.assert_allclose(dx3, list(dx2), rtol=0, atol=1e-12)
        np.testing.assert_allclose(z3, list(z2), rtol=0, atol=1e-12)
        assert z3_vars == z3
        d2 = m2.getDirectionalDerivative(_refs(vr2, "qdd", "tau_hold"), _refs(vr2, "q", "qd", "tau_cmd"), seed)
        np.testing.assert_allclose(d3, d2, rtol=0, atol=1e-12)
        # adjoint: w^T (J v) == (w^T J) v
        assert np.dot(w, d3) == pytest.approx(np.dot(wj, seed), rel=1e-10, abs=1e-9)
    m2.terminate()
    m2.freeInstance()
    assert _fmi3_me_results(fmu3s, samples) == arrays


@pytest.mark.parametrize("variant", VARIANTS)
def test_fmu_state_round_trip(variant: str) -> None:
    s, vr = _slave(str(fmu3_path(variant)), "c")
    s.doStep(0.0, 0.01)
    state = s.deserializeFMUState(s.serializeFMUState(s.getFMUState()))
    s.doStep(0.01, 0.05)
    ahead = s.getFloat64(_refs(vr, "q"), nValues=3)
    s.setFMUState(state)
    s.doStep(0.01, 0.05)
    assert s.getFloat64(_refs(vr, "q"), nValues=3) == ahead
    s.freeFMUState(state)
    s.terminate()
    s.freeInstance()
