"""WallMo3.fmu (FMI 3.0) as other tools see it, and against WallMo.fmu (FMI 2.0) on the same inputs."""

from __future__ import annotations

import zipfile
from ctypes import c_double

import numpy as np
import pytest
from fmi3_raw import fmu3_path
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

ARRAYS = ("q", "qd", "tau_cmd", "tau", "tau_hold", "qdd", "saturated", "at_limit")


@pytest.fixture(scope="module")
def fmu3() -> str:
    return str(fmu3_path())


def test_validate_both_fmus(fmu3: str, fmu_file) -> None:
    assert validate_fmu(fmu3) == []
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


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmpy_simulates(fmu3: str, fmi_type: str) -> None:
    r = simulate_fmu(fmu3, fmi_type=fmi_type, stop_time=0.1, output_interval=1e-3, output=["q", "tau"])
    assert len(r) > 50 and np.all(np.isfinite(r["q"]))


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


def _fmi3_cs_run(fmu3: str, taus: np.ndarray, h: float) -> np.ndarray:
    md = read_model_description(fmu3)
    s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=_unzip(fmu3), modelIdentifier="WallMo3", instanceName="b")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    out, t = [], 0.0
    for tau in taus:
        s.setFloat64([vr["tau_cmd"]], list(tau))
        s.doStep(t, h)
        t += h
        out.append(s.getFloat64([vr["q"], vr["qd"]], nValues=6))
    s.terminate()
    s.freeInstance()
    return np.array(out)


_UNZIPPED: dict[str, str] = {}


def _unzip(fmu: str) -> str:
    from fmpy import extract

    if fmu not in _UNZIPPED:
        _UNZIPPED[fmu] = extract(fmu)
    return _UNZIPPED[fmu]


def test_fmi2_and_fmi3_cs_agree(fmu3: str, fmu_file, model_description) -> None:
    rng = np.random.default_rng(7)
    taus = rng.uniform(-1.0, 1.0, size=(200, 3)) * np.array([1200.0, 4000.0, 450.0])  # some beyond the bounds
    a = _fmi2_cs_run(str(fmu_file), model_description, taus, 2e-3)
    b = _fmi3_cs_run(fmu3, taus, 2e-3)
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)


def test_fmi2_and_fmi3_me_derivatives_and_jacobians_agree(fmu3: str, fmu_file, model_description) -> None:
    md3 = read_model_description(fmu3)
    m2 = FMU2Model(
        guid=model_description.guid, unzipDirectory=_unzip(str(fmu_file)), modelIdentifier="WallMo", instanceName="a"
    )
    m3 = FMU3Model(
        guid=md3.instantiationToken, unzipDirectory=_unzip(fmu3), modelIdentifier="WallMo3", instanceName="b"
    )
    m2.instantiate()
    m2.setupExperiment(startTime=0.0)
    m2.enterInitializationMode()
    m2.exitInitializationMode()
    m2.newDiscreteStates()
    m2.enterContinuousTimeMode()
    m3.instantiate()
    m3.enterInitializationMode(startTime=0.0)
    m3.exitInitializationMode()
    m3.updateDiscreteStates()
    m3.enterContinuousTimeMode()
    vr2 = {v.name: v.valueReference for v in model_description.modelVariables}
    vr3 = {v.name: v.valueReference for v in md3.modelVariables}
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = list(rng.uniform([-0.3, 0.6, -0.2, -1, -1, -1], [1.5, 1.3, 1.7, 1, 1, 1]))
        tau = list(rng.uniform(-500, 500, 3))
        t = float(rng.uniform(0, 1))
        xc = (c_double * 6)(*x)
        for m in (m2, m3):
            m.setTime(t)
            m.setContinuousStates(xc, 6)
        m2.setReal([vr2[f"tau_cmd[{i}]"] for i in (1, 2, 3)], tau)
        m3.setFloat64([vr3["tau_cmd"]], tau)
        dx2, dx3, z2, z3 = (c_double * 6)(), (c_double * 6)(), (c_double * 12)(), (c_double * 12)()
        m2.getDerivatives(dx2, 6)
        m3.getContinuousStateDerivatives(dx3, 6)
        m2.getEventIndicators(z2, 12)
        m3.getEventIndicators(z3, 12)
        np.testing.assert_allclose(list(dx3), list(dx2), rtol=0, atol=1e-12)
        np.testing.assert_allclose(list(z3), list(z2), rtol=0, atol=1e-12)
        seed = list(rng.normal(size=9))
        d2 = m2.getDirectionalDerivative(
            [vr2[f"qdd[{i}]"] for i in (1, 2, 3)] + [vr2[f"tau_hold[{i}]"] for i in (1, 2, 3)],
            [vr2[f"q[{i}]"] for i in (1, 2, 3)]
            + [vr2[f"qd[{i}]"] for i in (1, 2, 3)]
            + [vr2[f"tau_cmd[{i}]"] for i in (1, 2, 3)],
            seed,
        )
        d3 = m3.getDirectionalDerivative(
            [vr3["qdd"], vr3["tau_hold"]], [vr3["q"], vr3["qd"], vr3["tau_cmd"]], seed, nSensitivity=6
        )
        np.testing.assert_allclose(d3, d2, rtol=0, atol=1e-12)
        # adjoint: w^T (J v) == (w^T J) v
        w = list(rng.normal(size=6))
        wj = m3.getAdjointDerivative(
            [vr3["qdd"], vr3["tau_hold"]], [vr3["q"], vr3["qd"], vr3["tau_cmd"]], w, nSensitivity=9
        )
        assert np.dot(w, d3) == pytest.approx(np.dot(wj, seed), rel=1e-10, abs=1e-9)
    for m in (m2, m3):
        m.terminate()
        m.freeInstance()


def test_fmu_state_round_trip(fmu3: str) -> None:
    md = read_model_description(fmu3)
    s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=_unzip(fmu3), modelIdentifier="WallMo3", instanceName="c")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.doStep(0.0, 0.01)
    state = s.deserializeFMUState(s.serializeFMUState(s.getFMUState()))
    s.doStep(0.01, 0.05)
    ahead = s.getFloat64([vr["q"]], nValues=3)
    s.setFMUState(state)
    s.doStep(0.01, 0.05)
    assert s.getFloat64([vr["q"]], nValues=3) == ahead
    s.freeFMUState(state)
    s.terminate()
    s.freeInstance()
