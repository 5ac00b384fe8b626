"""harness.plant.Stepper, the step loop's FMU I/O, on every FMU (FMI 2.0, FMI 3.0 with and without arrays): the
same outputs as fmpy's own methods, the measured signals by name, the history of every output, the plant brought
up to date, and a refused call named with the FMI version's own function."""

from __future__ import annotations

import numpy as np
import pytest

from harness.plant import BOOLEAN_OUTPUTS, REAL_OUTPUTS, FMUCallError, Plant, Stepper, fmu_path

CMD = (1500.0, 500.0, -3.0)  # joint 1 beyond its 1000 N m
H = 1e-3
FMUS = {"fmi2": (2, False), "fmi3": (3, False), "fmi3 without arrays": (3, True)}


def plant(fmu: str) -> Plant:
    """A plant of one of FMUS."""
    version, scalar = FMUS[fmu]
    return Plant(fmu_path(version, scalar=scalar))


@pytest.mark.parametrize("fmu", FMUS)
def test_stepper_gives_what_the_plain_calls_give(fmu: str) -> None:
    steps = 25
    with plant(fmu) as fast, plant(fmu) as plain:
        stepper = Stepper(fast, steps, H)
        assert stepper.measured() == (
            tuple(plain.output(f"q[{i}]") for i in (1, 2, 3)), tuple(plain.output(f"qd[{i}]") for i in (1, 2, 3)),
            tuple(plain.output(f"tau[{i}]") for i in (1, 2, 3)), (plain.output("x"), plain.output("y"),
            plain.output("theta")), tuple(plain.output(f"saturated[{i}]") for i in (1, 2, 3)),
        )  # fmt: skip
        rows = [plain.outputs()]
        t = 0.0
        for _ in range(steps):
            q, qd, tau, pose, sat = stepper.advance(CMD)
            plain.set_inputs({f"tau_cmd[{i}]": v for i, v in zip((1, 2, 3), CMD, strict=True)})
            plain.do_step(t, H)
            t += H
            out = plain.outputs()
            rows.append(out)
            assert q == tuple(out[f"q[{i}]"] for i in (1, 2, 3))
            assert qd == tuple(out[f"qd[{i}]"] for i in (1, 2, 3))
            assert tau == tuple(out[f"tau[{i}]"] for i in (1, 2, 3))
            assert pose == (out["x"], out["y"], out["theta"])
            assert [float(f) for f in sat] == [out[f"saturated[{i}]"] for i in (1, 2, 3)]
        assert stepper.taken == steps and stepper.time == t
        for name in (*REAL_OUTPUTS, *BOOLEAN_OUTPUTS):
            assert stepper.history(name).tolist() == [row[name] for row in rows], name
        assert fast.time == 0.0, "the plant is left alone until sync"
        stepper.sync()
        assert fast.time == t
        assert [fast.output(n) for n in REAL_OUTPUTS] == [rows[-1][n] for n in REAL_OUTPUTS]
        assert any(rows[-1][f"saturated[{i}]"] for i in (1, 2, 3)), "the command should saturate a joint"


@pytest.mark.parametrize(("fmu", "function"), [("fmi2", "fmi2DoStep"), ("fmi3", "fmi3DoStep"),
                                                 ("fmi3 without arrays", "fmi3DoStep")])  # fmt: skip
def test_a_refused_step_names_the_versions_function(fmu: str, function: str) -> None:
    with plant(fmu) as p:
        stepper = Stepper(p, 3, -1.0)
        with pytest.raises(FMUCallError, match=f"{function} failed with status 3") as error:
            stepper.advance((0.0, 0.0, 0.0))
        assert "communicationStepSize -1 must be a positive number" in str(error.value)
        assert stepper.taken == 0
        stepper.sync()
        assert p.time == 0.0


@pytest.mark.parametrize(("fmu", "function"), [("fmi2", "fmi2SetReal"), ("fmi3", "fmi3SetFloat64"),
                                                 ("fmi3 without arrays", "fmi3SetFloat64")])  # fmt: skip
def test_a_refused_input_names_the_versions_function(fmu: str, function: str) -> None:
    with plant(fmu) as p:
        stepper = Stepper(p, 3, H)
        with pytest.raises(FMUCallError, match=f"{function} failed"):
            stepper.advance((float("nan"), 0.0, 0.0))
        assert np.array_equal(stepper.history("q[1]"), [p.output("q[1]")])


def test_set_inputs_refuses_what_is_not_an_input() -> None:
    with Plant() as p, pytest.raises(ValueError, match="output, not an input"):
        p.set_inputs({"q[1]": 0.0})
