"""harness.plant.Plant on WallMo3.fmu (FMI 3.0): the harness gets the same results on either FMU.

The shipped Lift scenario co-simulated through harness.master on FMI 2.0 and on FMI 3.0 gives the same Recording;
on FMI 3.0 the plant sets parameters by their FMI 2.0 names, takes every value reference from the FMI 3.0 model
description (arrays by their base names), calls the library's fmi3 functions in the step loop with the same
results as fmpy's FMU3Slave methods, and raises FMUCallError with the FMU's message.  ``wallmo fmu export
--fmi-version 3`` writes WallMo3.fmu, ``--fmi-version`` on run and compare chooses the FMU.  The plant runs
WallMo3s.fmu (FMI 3.0 without arrays) too, with the Lift recording of WallMo3.fmu bit for bit.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fmi3_raw import fmu3_path
from fmpy import read_model_description
from fmpy.model_description import ModelDescription

from harness.cli import build_parser
from harness.cli import main as wallmo
from harness.generators import GENERATORS
from harness.kinematics import Geometry
from harness.master import Recording, run_scenario
from harness.plant import (
    BOOLEAN_OUTPUTS,
    FMU3_ENV,
    FMU3S_ENV,
    INPUTS,
    REAL_OUTPUTS,
    TAU_HOLD,
    FMUCallError,
    Plant,
    fmu_path,
    start_values,
)
from harness.scenario import Scenario, shipped

LIFT_TOLERANCE = 1e-12


@pytest.fixture(scope="module", autouse=True)
def fmu3() -> Iterator[Path]:
    """WallMo3.fmu as :func:`harness.plant.fmu_path` finds it; when the package has none beside it (the tests
    run on the working tree with $WALLMO_FMU set), $WALLMO_FMU3 points at the one beside WallMo.fmu."""
    with pytest.MonkeyPatch.context() as mp:
        try:
            path = fmu_path(3)
        except FileNotFoundError:
            path = fmu3_path()
            mp.setenv(FMU3_ENV, str(path))
        yield path


@pytest.fixture(scope="module")
def fmu3s() -> Iterator[Path]:
    """WallMo3s.fmu, found as :func:`fmu3` finds WallMo3.fmu."""
    with pytest.MonkeyPatch.context() as mp:
        try:
            path = fmu_path(3, scalar=True)
        except FileNotFoundError:
            path = fmu3_path("scalar")
            mp.setenv(FMU3S_ENV, str(path))
        yield path


@pytest.fixture(scope="module")
def md3(fmu3: Path) -> ModelDescription:
    """WallMo3.fmu's model description, as fmpy reads it."""
    return read_model_description(str(fmu3))


@pytest.fixture()
def plant3() -> Iterator[Plant]:
    """An FMI 3.0 plant with the FMU's defaults, closed after the test."""
    with Plant(fmi_version=3) as p:
        yield p


def _largest_difference(a: Recording, b: Recording) -> float:
    return max(
        float(np.max(np.abs(a.data - b.data))),
        float(np.max(np.abs(a.deviation - b.deviation))),
        float(np.max(np.abs(a.orientation_error - b.orientation_error))),
    )


@pytest.mark.parametrize("rule", GENERATORS)
def test_lift_gives_the_same_recording_on_either_fmu(rule: str) -> None:
    scenario = Scenario.load(shipped("lift"))
    rec2 = run_scenario(scenario, rule=rule, fmi_version=2)
    rec3 = run_scenario(scenario, rule=rule, fmi_version=3)
    assert rec2.data.shape == rec3.data.shape == (20000, rec2.data.shape[1])
    assert [(s.mode, s.start, s.stop) for s in rec2.segments] == [(s.mode, s.start, s.stop) for s in rec3.segments]
    largest = _largest_difference(rec2, rec3)
    print(f"lift ({rule}): largest difference FMI 2.0 vs FMI 3.0 = {largest!r}, bit-identical: {largest == 0.0}")
    assert largest <= LIFT_TOLERANCE
    sat = [rec2.data.shape[1] - 3 + j for j in range(3)]
    assert np.array_equal(rec2.data[:, sat], rec3.data[:, sat])


def test_lift_on_the_fmu_without_arrays_gives_the_array_fmus_recording(fmu3s: Path) -> None:
    """The closed loop of the shipped Lift scenario (20,000 steps, saturating) on WallMo3s.fmu through the
    harness's plant: the Recording is WallMo3.fmu's, bit for bit."""
    scenario = Scenario.load(shipped("lift"))
    arrays = run_scenario(scenario, fmi_version=3)
    with Plant(path=fmu3s) as plant:
        assert plant.fmi_version == 3 and plant.model_description is plant.fmu_description
        scalar = run_scenario(scenario, plant=plant)
    assert scalar.data.shape == arrays.data.shape == (20000, arrays.data.shape[1])
    assert np.array_equal(scalar.data, arrays.data)
    assert np.array_equal(scalar.deviation, arrays.deviation)
    assert np.array_equal(scalar.orientation_error, arrays.orientation_error)
    sat = [arrays.data.shape[1] - 3 + j for j in range(3)]
    assert arrays.data[:, sat].any(), "the Lift run should saturate a joint"


def test_the_plant_on_the_fmu_without_arrays_calls_it_by_element(
    fmu3s: Path, model_description: ModelDescription
) -> None:
    """On WallMo3s.fmu the plant's value references are the FMI 2.0 ones, one per value; parameters, outputs and
    refusals are as on FMI 2.0."""
    refs = {v.name: v.valueReference for v in model_description.modelVariables}
    with Plant(path=fmu3s, parameters={"kf[2]": 3.5}) as p3s, Plant(fmi_version=2, parameters={"kf[2]": 3.5}) as p2:
        assert list(p3s.input_refs) == [refs[n] for n in INPUTS]
        assert list(p3s.real_refs) == [refs[n] for n in REAL_OUTPUTS]
        assert list(p3s.flag_refs) == [refs[n] for n in BOOLEAN_OUTPUTS]
        assert p3s.get(["kf[1]", "kf[2]", "I3_33"]) == p2.get(["kf[1]", "kf[2]", "I3_33"])
        for p in (p3s, p2):
            p.set_tau_cmd(1500.0, 500.0, -3.0)
            p.step(1e-3)
        assert p3s.real[:] == p2.real[:] and p3s.flags[:] == [bool(f) for f in p2.flags]
    with pytest.raises(FMUCallError, match=r"invalid parameter: q_min\[2\] = 6 is outside its range"):
        Plant(path=fmu3s, parameters={"q_min[2]": 6.0})


def test_fmu_path_finds_wallmo3s(fmu3s: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert fmu_path(3, scalar=True) == fmu3s and fmu3s.name == "WallMo3s.fmu"
    monkeypatch.setenv(FMU3S_ENV, str(tmp_path / "nothing.fmu"))
    with pytest.raises(FileNotFoundError, match=f"{FMU3S_ENV}=.*nothing.fmu is not a file"):
        fmu_path(3, scalar=True)
    with pytest.raises(ValueError, match="no FMI 2 FMU without arrays"):
        fmu_path(2, scalar=True)


def test_the_version_is_read_from_the_model_description(fmu3: Path, fmu_file: Path) -> None:
    with Plant(path=fmu3) as p3, Plant(path=fmu_file) as p2:
        assert (p3.fmi_version, p2.fmi_version) == (3, 2)
        assert p3.path == fmu3
    with pytest.raises(ValueError, match=r"is an FMI 3\.0 FMU, not FMI 2"):
        Plant(path=fmu3, fmi_version=2)
    with pytest.raises(ValueError, match="FMI version 4"):
        Plant(fmi_version=4)


def test_parameters_by_their_fmi2_names(model_description: ModelDescription) -> None:
    defaults = start_values(model_description)
    parameters = {"m_payload": 42.0, "kf[2]": 3.5, "q_start[3]": 1.1}
    names = ["m_payload", "kf[1]", "kf[2]", "kf[3]", "q_start[1]", "q_start[3]", "tau_max[2]", "I1_33"]
    with Plant(fmi_version=3, parameters=parameters) as p3, Plant(fmi_version=2, parameters=parameters) as p2:
        got = p3.get(names)
        assert got == p2.get(names)
        assert got[:4] == [42.0, defaults["kf[1]"], 3.5, defaults["kf[3]"]]
        assert got[5] == 1.1 == p3.real[2]
        assert p3.get(list(REAL_OUTPUTS)) == p3.real[:] == p2.real[:]


@pytest.mark.parametrize(
    ("name", "message"),
    [("no_such_parameter", "no variable 'no_such_parameter'"), ("q[1]", "output, not a parameter"),
     ("tau_cmd[1]", "input, not a parameter"), ("kf", "no variable 'kf'")],
)  # fmt: skip
def test_unknown_names_and_non_parameters_are_refused(name: str, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        Plant(fmi_version=3, parameters={name: 1.0})


def test_the_element_view_has_the_fmi2_names_and_starts(plant3: Plant, model_description: ModelDescription) -> None:
    view = plant3.model_description
    assert view is not plant3.fmu_description and plant3.fmu_description.fmiVersion == "3.0"
    assert start_values(view) == start_values(model_description)
    assert Geometry.from_model_description(view) == Geometry.from_model_description(model_description)
    fmi2_names = {v.name for v in model_description.modelVariables}
    assert fmi2_names <= set(plant3.variables)
    assert plant3.elements["q[2]"].variable.name == "q" and plant3.elements["q[2]"].index == 1


def test_value_references_come_from_the_fmi3_description(plant3: Plant, md3: ModelDescription) -> None:
    refs = {v.name: v.valueReference for v in md3.modelVariables}
    assert list(plant3.input_refs) == [refs["tau_cmd"]]
    assert list(plant3.real_refs) == [refs[n] for n in ("q", "qd", "tau", "tau_hold", "x", "y", "theta")]
    assert list(plant3.flag_refs) == [refs["saturated"], refs["at_limit"]]
    assert (len(plant3.tau_cmd), len(plant3.real), len(plant3.flags)) == (len(INPUTS), 15, len(BOOLEAN_OUTPUTS))


def test_raw_calls_agree_with_fmpys_methods_and_with_fmi2(md3: ModelDescription) -> None:
    """set_tau_cmd/step through the library's fmi3 functions give bit for bit what FMU3Slave's list-taking
    methods give, and what the FMI 2.0 plant gives."""
    cmd = [1500.0, 500.0, -3.0]  # joint 1 beyond its 1000 N m
    refs = {v.name: v.valueReference for v in md3.modelVariables}
    with Plant(fmi_version=3) as raw, Plant(fmi_version=3) as wrapped, Plant(fmi_version=2) as fmi2:
        fmu = wrapped.fmu
        t = 0.0
        for _ in range(30):
            for p in (raw, fmi2):
                p.set_tau_cmd(*cmd)
                p.step(1e-3)
            fmu.setFloat64([refs["tau_cmd"]], cmd)
            fmu.doStep(t, 1e-3)
            t += 1e-3
            real = fmu.getFloat64([refs[n] for n in ("q", "qd", "tau", "tau_hold", "x", "y", "theta")], nValues=15)
            assert raw.real[:] == real == fmi2.real[:]
            flags = fmu.getBoolean([refs["saturated"], refs["at_limit"]], nValues=6)
            assert [bool(f) for f in raw.flags] == flags == [bool(f) for f in fmi2.flags]
        assert raw.time == t
        assert any(raw.flags[0:3]), "the command should saturate a joint"
        assert raw.real[TAU_HOLD : TAU_HOLD + 3] == raw.get([f"tau_hold[{i}]" for i in (1, 2, 3)])


def test_step_error_carries_the_fmus_message(plant3: Plant) -> None:
    with pytest.raises(FMUCallError, match="fmi3DoStep failed with status 3") as error:
        plant3.step(-1.0)
    assert "fmi3DoStep: communicationStepSize -1 must be a positive number" in str(error.value)
    assert str(error.value).endswith(plant3.log[-1])
    assert plant3.time == 0.0


def test_bad_input_and_bad_parameter_carry_the_fmus_message() -> None:
    with Plant(fmi_version=3) as plant, pytest.raises(FMUCallError, match="fmi3SetFloat64 failed") as error:
        plant.set_tau_cmd(float("nan"), 0.0, 0.0)
    assert "tau_cmd[1] = nan is not a finite number" in str(error.value)
    with pytest.raises(FMUCallError, match="fmi3EnterInitializationMode failed") as error:
        Plant(fmi_version=3, parameters={"m1": -1.0})
    assert "invalid parameter: m1 = -1 is outside its range (0.0, 1000.0] kg" in str(error.value)


def test_check_names_the_fmi3_function(plant3: Plant) -> None:
    plant3.check(1, "fmi3DoStep")
    with pytest.raises(FMUCallError, match="fmi3GetFloat64 failed with status 4"):
        plant3.check(4, "fmi3GetFloat64")


def test_two_plants_keep_their_own_logs_and_the_logger_sees_them() -> None:
    seen: list[str] = []
    with Plant(fmi_version=3, instance_name="a") as a, Plant(fmi_version=3, instance_name="b", logger=seen.append) as b:
        with pytest.raises(FMUCallError):
            b.step(0.0)
        assert a.log == []
        assert len(b.log) == 1 and "[b] fmi3DoStep: communicationStepSize 0" in b.log[0]
        assert seen == b.log


def test_close_is_idempotent_and_final() -> None:
    plant = Plant(fmi_version=3)
    unzipped = Path(plant._unzipdir)
    assert unzipped.is_dir()
    plant.close()
    plant.close()
    assert not unzipped.exists()
    for call in (lambda: plant.step(1e-3), lambda: plant.set_tau_cmd(0.0, 0.0, 0.0), plant.read):
        with pytest.raises(ValueError, match="closed"):
            call()


def test_fmu_path_finds_wallmo3(fmu3: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert fmu_path(3) == fmu3 and fmu3.name == "WallMo3.fmu"
    assert read_model_description(str(fmu_path(3))).fmiVersion == "3.0"
    monkeypatch.setenv(FMU3_ENV, str(tmp_path / "nothing.fmu"))
    with pytest.raises(FileNotFoundError, match=f"{FMU3_ENV}=.*nothing.fmu is not a file"):
        fmu_path(3)
    monkeypatch.delenv(FMU3_ENV)
    try:
        beside = fmu_path(3)
    except FileNotFoundError as e:
        assert "no WallMo3.fmu beside the harness package" in str(e) and FMU3_ENV in str(e)
    else:
        assert beside.parent.name == "harness"
    with pytest.raises(ValueError, match="FMI version 1"):
        fmu_path(1)


def test_export_writes_either_fmu(fmu3: Path, fmu_file: Path, tmp_path: Path) -> None:
    assert wallmo(["fmu", "export", "--fmi-version", "3", str(tmp_path)]) == 0
    assert (tmp_path / "WallMo3.fmu").read_bytes() == fmu3.read_bytes()
    assert wallmo(["fmu", "export", "--fmi-version", "3", str(tmp_path / "arm3.fmu")]) == 0
    assert read_model_description(str(tmp_path / "arm3.fmu")).fmiVersion == "3.0"
    assert wallmo(["fmu", "export", str(tmp_path)]) == 0
    assert (tmp_path / "WallMo.fmu").read_bytes() == fmu_file.read_bytes()
    assert sorted(os.listdir(tmp_path)) == ["WallMo.fmu", "WallMo3.fmu", "arm3.fmu"]


def test_fmi_version_option_of_run_and_compare(capsys: pytest.CaptureFixture[str]) -> None:
    parser = build_parser()
    assert parser.parse_args(["run", "lift"]).fmi_version == 2
    assert parser.parse_args(["run", "lift", "--fmi-version", "3"]).fmi_version == 3
    with pytest.raises(SystemExit):
        parser.parse_args(["compare", "lift", "--fmi-version", "1"])
    capsys.readouterr()
    tables = []
    for version in ("2", "3"):
        assert wallmo(["compare", "lift", "--fmi-version", version]) == 0
        tables.append(capsys.readouterr().out)
    assert tables[0] == tables[1] and "repaired" in tables[0]
