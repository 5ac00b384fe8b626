"""The closed loop outside the Python master: the control chain as a block, the controller FMU (pythonfmu), the SSP
package, and both run in libcosim (libcosimpy), each held to the master's own run."""

from __future__ import annotations

import importlib.util
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from harness.cli import main as wallmo
from harness.interop.controller import FLAG_INPUTS, REAL_INPUTS, ControllerChain, tunable_parameters
from harness.master import Recording, run_scenario, scenario_inputs
from harness.plant import INPUTS, Plant
from harness.scenario import Scenario, shipped

# The master's shipped lift, shortened: 2000 steps of 5e-5 s, into joint 1's saturation (it starts at 0.03 s).
SHORT = 0.1

# A scenario that switches mode (Move, then Slide, from the pose the Move left) in 0.1 s.
SWITCHING = """
name = "switching"
duration = 0.1
step = 5e-5
generator = "adaptive"
[start]
q = [0.6, 0.9, 0.9708]
[parameters]
m_payload = 80.0
h_int = 5e-5
[joystick]
s_bar = { move = 0.5, slide = 0.5 }
[joystick.profile]
kind = "schedule"
points = [[0.0, "move", 0.0], [0.02, "move", 1.0], [0.04, "move", 0.0], [0.05, "slide", 0.0], [0.07, "slide", 1.0]]
"""


def lift(duration: float = SHORT) -> Scenario:
    return Scenario.load(shipped("lift")).with_overrides(duration=duration)


def joints(rec: Recording) -> np.ndarray:
    """The joint positions of a run at t_0 ... t_n (the end row last)."""
    assert rec.end is not None
    q = np.column_stack([rec["q1"], rec["q2"], rec["q3"]])
    return np.vstack([q, [rec.end[12], rec.end[13], rec.end[14]]])


def chain_run(scenario: Scenario, late: bool = False) -> np.ndarray:
    """The joint positions at t_0 ... t_n of the scenario run with ControllerChain in a plain loop: the master's order,
    or (``late``) the plant holding each command one step later, the holding effort over the first step."""
    parameters, _, _, _ = scenario_inputs(scenario)
    chain = ControllerChain(scenario)
    with Plant(parameters=parameters) as plant:
        held = tuple(plant.real[9:12])
        out = [list(plant.real[0:3])]
        for _ in range(scenario.n_steps):
            u = chain.step(list(plant.real), [bool(f) for f in plant.flags[:3]]).tau_cmd
            if late:
                u, held = held, u
            plant.set_tau_cmd(*u)
            plant.step(scenario.step)
            out.append(list(plant.real[0:3]))
    return np.array(out)


@pytest.mark.parametrize("case", ["lift", "mode switch", "gain schedule"])
def test_the_chain_as_a_block_is_the_master_bit_for_bit(case: str) -> None:
    """Stepped in the master's order, ControllerChain (the FMU's doStep) is simulate's run exactly: same classes,
    same arithmetic, a new primitive at a mode switch, a gain schedule's PIDs."""
    scenario = {
        "lift": lift,
        "mode switch": lambda: Scenario.loads(SWITCHING),
        "gain schedule": lambda: Scenario.load(shipped("lift_1ms")).with_overrides(duration=0.3),
    }[case]()
    np.testing.assert_array_equal(chain_run(scenario), joints(run_scenario(scenario)))


def test_jacobi_ordering_is_the_command_one_step_late() -> None:
    """``ordering="jacobi"`` is the plain loop that hands the plant the command of the step before; it is another
    run than the master's (over 0.2 s: the default rule starts lift.toml gently, so after 0.1 s the two orderings
    differ by 6.9e-7 rad only, after 0.2 s by 1.1e-5)."""
    scenario = lift(0.2)
    jacobi = joints(run_scenario(scenario, ordering="jacobi"))
    np.testing.assert_array_equal(jacobi, chain_run(scenario, late=True))
    assert np.abs(jacobi - joints(run_scenario(scenario))).max() > 1e-6


def test_unknown_ordering_is_refused() -> None:
    with pytest.raises(ValueError, match="ordering 'seidel': choose one of gauss-seidel, jacobi"):
        run_scenario(lift(0.001), ordering="seidel")


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"s_bar_lift": -1.0}, "s_bar_lift = -1.0: the path speed must be > 0"),
        ({"generator": "fast"}, "generator = 'fast': not one of"),
        ({"kp[4]": 1.0}, "controller setting 'kp[4]': no such setting"),
        ({"P[2]": float("nan")}, "P[2] = nan: expected a finite number"),
    ],
)
def test_unusable_settings_are_refused(settings: dict[str, float | str], message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        ControllerChain(lift(), settings)


def test_steps_out_of_turn_are_refused() -> None:
    chain = ControllerChain(lift(0.001))
    with pytest.raises(ValueError, match=r"communication step 0.001 s: this controller is sampled at its scenario's "
                       r"step 5e-05 s only"):  # fmt: skip
        chain.check_step(0.0, 1e-3)
    with pytest.raises(ValueError, match=r"expects the step from t = 0.0 s \(it cannot go back or skip steps\)"):
        chain.check_step(5e-5, 5e-5)
    chain.k = chain.n_steps
    with pytest.raises(ValueError, match=r"the scenario's joystick profile ends at 0.001 s \(20 steps\)"):
        chain.check_step(1e-3, 5e-5)


# ---- the controller FMU (pythonfmu) ---------------------------------------------------------------------------------

needs_pythonfmu = pytest.mark.skipif(
    importlib.util.find_spec("pythonfmu") is None,
    reason="the controller FMU needs pythonfmu (pip install '.[interop]')",
)
needs_libcosim = pytest.mark.skipif(
    importlib.util.find_spec("libcosimpy") is None,
    reason="running in libcosim needs libcosimpy (pip install '.[interop]')",
)


@pytest.fixture(scope="module")
def controller_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("controller") / "lift_controller.fmu"
    assert wallmo(["fmu", "export", "--controller", "lift", str(path)]) == 0
    return path


class ControllerFMU:
    """The controller FMU through fmpy's FMI 2.0 calls, its log kept."""

    def __init__(self, path: Path, settings: dict[str, float] | None = None) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(path))  # fmpy validates the model description here
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[str] = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="controller")
        self.fmu.instantiate(loggingOn=True, callbacks=None)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in (settings or {}).items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float, real: list[float], flags: list[bool]) -> tuple[float, ...]:
        self.fmu.setReal([self.vr[n] for n in REAL_INPUTS], real)
        self.fmu.setBoolean([self.vr[n] for n in FLAG_INPUTS], flags)
        self.fmu.doStep(t, h)
        return tuple(self.fmu.getReal([self.vr[n] for n in INPUTS]))


def fmu_run(path: Path, scenario: Scenario, settings: dict[str, float] | None = None) -> np.ndarray:
    """The scenario's joint positions with the controller FMU stepped in the master's order on the plant."""
    parameters, _, _, _ = scenario_inputs(scenario)
    controller = ControllerFMU(path, settings)
    with Plant(parameters=parameters) as plant:
        out = [list(plant.real[0:3])]
        for k in range(scenario.n_steps):
            u = controller.step(k * scenario.step, scenario.step, list(plant.real), [bool(f) for f in plant.flags[:3]])
            plant.set_tau_cmd(*u)
            plant.step(scenario.step)
            out.append(list(plant.real[0:3]))
    controller.fmu.terminate()
    controller.fmu.freeInstance()
    return np.array(out)


@needs_pythonfmu
def test_controller_fmu_interface(controller_fmu: Path) -> None:
    """Inputs the plant's outputs, outputs the command and the path, the scenario's settings as parameters, the
    scenario's step as the DefaultExperiment's; the scenario rides inside, self-contained."""
    from fmpy import read_model_description

    md = read_model_description(str(controller_fmu))
    by = {v.name: v for v in md.modelVariables}
    assert {n for n, v in by.items() if v.causality == "input"} == {*REAL_INPUTS, *FLAG_INPUTS}
    assert {"tau_cmd[1]", "s", "sd", "i_star", "x_ref", "theta_ref"} <= {n for n, v in by.items()
                                                                         if v.causality == "output"}  # fmt: skip
    params = {n: v.start for n, v in by.items() if v.causality == "parameter"}
    assert params.keys() == tunable_parameters(lift()).keys()
    assert float(params["s_bar_lift"]) == 1.0 and params["generator"] == "adaptive"
    assert md.defaultExperiment.stepSize == "5e-05" and md.coSimulation.canHandleVariableCommunicationStepSize is False
    with zipfile.ZipFile(controller_fmu) as z:
        embedded = Scenario.loads(z.read("resources/scenario/scenario.toml").decode())
    assert embedded == Scenario.load(shipped("lift"))


@needs_pythonfmu
def test_controller_fmu_is_the_master_bit_for_bit(controller_fmu: Path) -> None:
    scenario = lift()
    np.testing.assert_array_equal(fmu_run(controller_fmu, scenario), joints(run_scenario(scenario)))


@needs_pythonfmu
def test_controller_fmu_parameters_take_effect(controller_fmu: Path) -> None:
    """A parameter set on the FMU is the setting its chain runs with."""
    scenario = lift(0.02)
    settings = {"P[1]": 2.0, "kp[2]": 30e3}
    got = fmu_run(controller_fmu, scenario, settings)
    parameters, _, _, _ = scenario_inputs(scenario)
    assert np.abs(got - joints(run_scenario(scenario))).max() > 1e-9
    chain = ControllerChain(scenario, settings)
    with Plant(parameters=parameters) as plant:
        for k in range(scenario.n_steps):
            plant.set_tau_cmd(*chain.step(list(plant.real), [bool(f) for f in plant.flags[:3]]).tau_cmd)
            plant.step(scenario.step)
            np.testing.assert_array_equal(list(plant.real[0:3]), got[k + 1])


@needs_pythonfmu
def test_controller_fmu_refuses_another_step_and_bad_settings(controller_fmu: Path, capfd: pytest.CaptureFixture[str]
                                                              ) -> None:  # fmt: skip
    from fmpy.fmi1 import FMICallException

    fmu = ControllerFMU(controller_fmu)
    with pytest.raises(FMICallException, match="fmi2DoStep failed"):
        fmu.step(0.0, 1e-3, [0.0] * len(REAL_INPUTS), [False] * 3)
    assert "communication step 0.001 s: this controller is sampled at its scenario's step 5e-05 s only" in \
        capfd.readouterr().out  # fmt: skip
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed"):
        ControllerFMU(controller_fmu, {"s_bar_lift": 0.0})
    assert "s_bar_lift = 0.0: the path speed must be > 0" in capfd.readouterr().out


@needs_pythonfmu
def test_cli_export_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert wallmo(["fmu", "export", "--controller", "lift", str(tmp_path / "c.zip")]) == 1
    assert "give a file name ending in .fmu" in capsys.readouterr().err
    assert wallmo(["fmu", "export", "--controller", "lift", "--fmi-version", "3", str(tmp_path / "c.fmu")]) == 1
    assert "the controller FMU is FMI 2.0" in capsys.readouterr().err
    assert wallmo(["ssp", "export", "nonesuch", str(tmp_path / "x.ssp")]) == 1
    assert "nonesuch: no such file or shipped scenario" in capsys.readouterr().err
    assert wallmo(["ssp", "export", "lift", str(tmp_path / "missing" / "x.ssp")]) == 1
    assert "no such folder" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


# ---- the SSP package and libcosim ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lift_ssp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ssp") / "lift.ssp"
    assert wallmo(["ssp", "export", "lift", str(path)]) == 0
    return path


@needs_pythonfmu
def test_ssp_package_content(lift_ssp: Path) -> None:
    """SSP 1.0: SystemStructure.ssd at the root, both FMUs under resources/, every connection between connectors
    that exist, the scenario's parameters bound, the step in the DefaultExperiment's OSP annotation."""
    from harness.interop.ssp import NAMESPACES

    ns = NAMESPACES
    with zipfile.ZipFile(lift_ssp) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert root.tag == f"{{{ns['ssd']}}}SystemStructureDescription" and root.get("version") == "1.0"
    components = {c.get("name"): c for c in root.iter(f"{{{ns['ssd']}}}Component")}
    assert {c.get("source") for c in components.values()} <= names
    connectors = {(name, k.get("name")): k.get("kind") for name, c in components.items()
                  for k in c.iter(f"{{{ns['ssd']}}}Connector")}  # fmt: skip
    connections = list(root.iter(f"{{{ns['ssd']}}}Connection"))
    assert len(connections) == len(REAL_INPUTS) + len(FLAG_INPUTS) + len(INPUTS)
    for c in connections:
        assert connectors[(c.get("startElement"), c.get("startConnector"))] == "output"
        assert connectors[(c.get("endElement"), c.get("endConnector"))] == "input"
    bound = {(name, p.get("name")): next(iter(p)).get("value") for name, c in components.items()
             for p in c.iter(f"{{{ns['ssv']}}}Parameter")}  # fmt: skip
    assert bound[("plant", "m_payload")] == "80.0" and bound[("plant", "q_start[3]")] == "0.9708"
    assert bound[("controller", "generator")] == "adaptive"
    algorithm = root.find(f".//{{{ns['osp']}}}FixedStepAlgorithm")
    assert algorithm is not None and algorithm.get("baseStepSize") == "5e-05"


@needs_libcosim
def test_plant_fmu_in_libcosim_matches_fmpy() -> None:
    """The FMI 2.0 plant alone in libcosim, a constant command held, against the same FMU through fmpy."""
    from harness.interop.libcosim import run_plant

    values = {"h_int": 1e-4, "m_payload": 40.0, "tau_cmd[1]": 700.0, "tau_cmd[2]": -100.0}
    got = run_plant(1e-3, 500, values)
    with Plant(parameters={"h_int": 1e-4, "m_payload": 40.0}) as plant:
        plant.set_tau_cmd(700.0, -100.0, 0.0)
        want = []
        for _ in range(500):
            plant.step(1e-3)
            want.append(list(plant.real[0:3]))
    assert np.abs(got - want).max() < 1e-13
    assert np.abs(got[-1] - got[0]).max() > 0.01  # the arm moved


@needs_pythonfmu
@needs_libcosim
def test_lift_ssp_in_libcosim(lift_ssp: Path) -> None:
    """libcosim's master steps plant and controller in parallel: its run is ``ordering="jacobi"``'s to 1e-9 in the
    joint positions, and not the master's own order's (the command one step late)."""
    from harness.interop.libcosim import run_ssp

    scenario = lift(0.2)
    got = run_ssp(lift_ssp, scenario.n_steps)
    jacobi = joints(run_scenario(scenario, ordering="jacobi"))[1:]
    master = joints(run_scenario(scenario))[1:]
    assert np.abs(got - jacobi).max() < 1e-9
    assert np.abs(got - master).max() > 1e-6


def test_run_with_jacobi_ordering_writes_its_own_files(tmp_path: Path) -> None:
    """``wallmo run --ordering jacobi`` is ``ordering="jacobi"``, in files of its own beside the master's."""
    from harness.master import read_csv

    argv = ["run", "lift", "--duration", "0.05", "--out", str(tmp_path), "--quiet"]
    # 0.05 s ends mid-lift: both runs fail their verdict (still moving), exit 3, and write their files.
    assert wallmo([*argv, "--ordering", "jacobi"]) == 3
    assert wallmo(argv) == 3
    columns = read_csv(tmp_path / "lift_adaptive_fmi2_jacobi.csv")
    got = np.column_stack([columns["q1"], columns["q2"], columns["q3"]])
    np.testing.assert_array_equal(got, joints(run_scenario(lift(0.05), ordering="jacobi")))
    assert (tmp_path / "lift_adaptive_fmi2.csv").is_file()


@needs_pythonfmu
@needs_libcosim
def test_the_example_script_prints_the_comparison(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """docs/examples/closed_loop_in_libcosim.py, which gives the README its figures, as a user runs it."""
    spec = importlib.util.spec_from_file_location(
        "closed_loop_in_libcosim", Path(__file__).parent.parent / "docs" / "examples" / "closed_loop_in_libcosim.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    found = module.main(["--duration", "0.05", "--out", str(tmp_path)])
    assert found["jacobi"].max() < 1e-9 < found["gauss-seidel"].min()
    assert capsys.readouterr().out.count("libcosim against the master with --ordering") == 2
