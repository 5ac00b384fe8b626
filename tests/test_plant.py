"""harness.plant.Plant: parameters by name, the raw C calls of the step loop, errors carrying the FMU's message,
its own log per instance, and the life cycle (close, context manager).  On WallMo.fmu (FMI 2.0, the default);
tests/test_plant_fmi3.py has the same on WallMo3.fmu."""

from __future__ import annotations

import ctypes
from pathlib import Path

import pytest
from fmpy.model_description import ModelDescription

from harness.plant import (
    BOOLEAN_OUTPUTS,
    INPUTS,
    REAL_OUTPUTS,
    TAU_HOLD,
    FMUCallError,
    Plant,
    fmu_path,
    start_values,
)


@pytest.fixture()
def plant() -> Plant:
    """A plant with the FMU's defaults, closed after the test."""
    with Plant() as p:
        yield p


def test_parameters_by_name(model_description: ModelDescription) -> None:
    defaults = start_values(model_description)
    assert defaults["m_payload"] != 42.0
    with Plant(parameters={"m_payload": 42.0, "kf[2]": 3.5}) as plant:
        assert plant.get(["m_payload", "kf[2]", "kf[1]"]) == [42.0, 3.5, defaults["kf[1]"]]


@pytest.mark.parametrize(
    ("name", "message"),
    [("no_such_parameter", "no variable 'no_such_parameter'"), ("q[1]", "output, not a parameter"),
     ("tau_cmd[1]", "input, not a parameter")],
)  # fmt: skip
def test_unknown_names_and_non_parameters_are_refused(name: str, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        Plant(parameters={name: 1.0})


def test_get_reads_outputs_and_parameters(plant: Plant) -> None:
    assert plant.get(list(REAL_OUTPUTS)) == plant.real[:]
    assert plant.get([f"tau_hold[{i}]" for i in (1, 2, 3)]) == plant.real[TAU_HOLD : TAU_HOLD + 3]
    with pytest.raises(KeyError):
        plant.get(["nonexistent"])


def test_value_references_come_from_the_model_description(plant: Plant, model_description: ModelDescription) -> None:
    refs = {v.name: v.valueReference for v in model_description.modelVariables}
    assert list(plant.input_refs) == [refs[n] for n in INPUTS]
    assert list(plant.real_refs) == [refs[n] for n in REAL_OUTPUTS]
    assert list(plant.flag_refs) == [refs[n] for n in BOOLEAN_OUTPUTS]
    assert (len(plant.input_refs), len(plant.real_refs), len(plant.flag_refs)) == (3, 15, 6)


def test_raw_calls_agree_with_fmpys_methods() -> None:
    """set_tau_cmd/step through the raw C functions give bit for bit what fmpy's list-taking methods give."""
    cmd = [1500.0, 500.0, -3.0]  # joint 1 beyond its 1000 N m
    with Plant() as raw, Plant() as wrapped:
        fmu = wrapped.fmu
        in_vr = [wrapped.variables[n].valueReference for n in INPUTS]
        out_vr = [wrapped.variables[n].valueReference for n in REAL_OUTPUTS]
        flag_vr = [wrapped.variables[n].valueReference for n in BOOLEAN_OUTPUTS]
        t = 0.0
        for _ in range(30):
            raw.set_tau_cmd(*cmd)
            raw.step(1e-3)
            fmu.setReal(in_vr, cmd)
            fmu.doStep(t, 1e-3)
            t += 1e-3
            assert raw.real[:] == list(fmu.getReal(out_vr))
            assert [bool(f) for f in raw.flags] == list(fmu.getBoolean(flag_vr))
        assert raw.time == t
        assert any(raw.flags[0:3]), "the command should saturate a joint"


def test_fmi2_is_the_default_and_steps_through_the_library_itself(plant: Plant, fmu_file: Path) -> None:
    """The FMI 2.0 step loop calls the library's own functions (no Python in between) and the element view is
    the model description itself."""
    assert fmu_path() == fmu_path(2) == fmu_file == plant.path
    assert plant.fmi_version == 2
    assert plant.model_description is plant.fmu_description
    io = plant._io
    for call in (io.put, io.step, io.get_real, io.get_flags):
        assert isinstance(call, ctypes._CFuncPtr)
        assert call.argtypes is None


def test_initialisation_error_carries_the_fmus_message() -> None:
    with pytest.raises(FMUCallError, match="fmi2EnterInitializationMode failed") as error:
        Plant(parameters={"m1": -1.0})
    assert "invalid parameter: m1 = -1 is outside its range (0.0, 1000.0] kg" in str(error.value)


def test_step_error_carries_the_fmus_message(plant: Plant) -> None:
    with pytest.raises(FMUCallError, match="fmi2DoStep failed with status 3") as error:
        plant.step(-1.0)
    assert "communicationStepSize -1 must be a positive number" in str(error.value)
    assert str(error.value).endswith(plant.log[-1])
    assert plant.time == 0.0


def test_check_passes_ok_and_warning_and_raises_worse(plant: Plant) -> None:
    plant.check(0, "fmi2DoStep")
    plant.check(1, "fmi2DoStep")
    for status in (2, 3, 4, 7):
        with pytest.raises(FMUCallError, match=f"fmi2GetReal failed with status {status}"):
            plant.check(status, "fmi2GetReal")


def test_two_plants_keep_their_own_logs() -> None:
    with Plant(instance_name="a") as a, Plant(instance_name="b") as b:
        with pytest.raises(FMUCallError):
            b.step(0.0)
        assert a.log == []
        assert b.log and "communicationStepSize" in b.log[-1]
        with pytest.raises(FMUCallError) as error:
            a.step(-2.0)
        assert "-2" in str(error.value)
        assert len(b.log) == 1


def test_logger_receives_the_messages() -> None:
    seen: list[str] = []
    with Plant(logger=seen.append) as plant, pytest.raises(FMUCallError):
        plant.step(-1.0)
    assert seen == plant.log and seen


def test_close_is_idempotent_and_final() -> None:
    plant = Plant()
    unzipped = Path(plant._unzipdir)
    assert unzipped.is_dir()
    plant.close()
    plant.close()
    assert not unzipped.exists()
    for call in (lambda: plant.step(1e-3), lambda: plant.set_tau_cmd(0.0, 0.0, 0.0), plant.read):
        with pytest.raises(ValueError, match="closed"):
            call()


def test_context_manager_closes_on_error() -> None:
    with pytest.raises(FMUCallError), Plant() as plant:
        unzipped = Path(plant._unzipdir)
        plant.step(-1.0)
    assert not unzipped.exists()
    with pytest.raises(ValueError, match="closed"):
        plant.step(1e-3)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_the_geometry_is_the_instances_own(fmi_version: int) -> None:
    """A plant made with a2 and a joint limit set reports them, not the model description's start values: the
    master's kinematics (the primitives, the operational-space control) take the geometry from here."""
    from harness.kinematics import Geometry

    with Plant(fmi_version=fmi_version) as plant:
        default = Geometry.from_model_description(plant.model_description)
    with Plant(fmi_version=fmi_version, parameters={"a2": 0.25, "q_max[2]": 1.1}) as plant:
        geom = plant.geometry()
    assert geom.a2 == 0.25 != default.a2
    assert geom.q_max == (default.q_max[0], 1.1, default.q_max[2])
    assert (geom.delta_x, geom.delta_y, geom.q_min) == (default.delta_x, default.delta_y, default.q_min)


def test_a_run_with_a_set_geometry_tracks_the_arm_it_was_given() -> None:
    """--set a2=... reaches the master's kinematics as well as the FMU: the run starts on the path (the pose
    the primitive starts from is the FMU's own pose output) and stays within 1.5 mm of it."""
    from harness.files import shipped_file
    from harness.master import run_scenario
    from harness.scenario import Scenario
    from harness.verdict import judge

    lift = Scenario.load(shipped_file("scenarios", "lift"))
    longer = lift.with_overrides(parameters={**lift.parameters, "a2": 0.2})
    v = judge(run_scenario(longer), longer)
    assert v.passed, v.failures
