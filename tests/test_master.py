"""The master's fast step loop (harness.master.simulate) against its specification (harness.reference.simulate),
and the Recording it returns.

The specification writes the control chain plainly, one short function per stage, and drives the FMU through fmpy's
own list-taking methods; the fast loop must give the same Recording bit for bit on every shipped scenario (with
their generator, the default rule run by its plain version in the specification), and on Lift with every other
generator rule.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from harness import reference
from harness.generators import DEFAULT_GENERATOR, GENERATORS
from harness.joystick import MODES
from harness.master import COLUMNS, CSV_COLUMNS, Control, Recording, read_csv, scenario_inputs, simulate
from harness.plant import Plant
from harness.scenario import Scenario, list_shipped, shipped


def specification(plant: Plant, control: Control, modes: np.ndarray, alpha: np.ndarray, h: float) -> reference.SpecRun:
    """harness.reference.simulate with the settings of a :class:`Control`."""
    return reference.simulate(plant, control.rule, control.s_bar, control.ranges, control.P, control.gains,
                              modes.tolist(), alpha.tolist(), h)  # fmt: skip


def assert_same_run(rec: Recording, spec: reference.SpecRun) -> None:
    """The fast loop's Recording is the specification's table bit for bit, its end row and its segments too."""
    assert len(rec) == len(spec.rows)
    for name in COLUMNS:
        assert rec[name].tobytes() == spec.column(name).tobytes(), name
    assert spec.end is not None and rec.end is not None
    assert rec.end.tobytes() == np.array([spec.end[name] for name in COLUMNS]).tobytes()
    assert [(s.mode, s.start, s.stop) for s in rec.segments] == spec.segments


@pytest.fixture(scope="module")
def lift() -> Scenario:
    """The shipped Lift scenario."""
    return Scenario.load(shipped("lift"))


@pytest.mark.parametrize("name", list_shipped())
def test_fast_loop_is_its_specification_on_every_shipped_scenario(name: str) -> None:
    scenario = Scenario.load(shipped(name))
    parameters, control, modes, alpha = scenario_inputs(scenario)
    with Plant(parameters=parameters) as plain:
        spec = specification(plain, control, modes, alpha, scenario.step)
    with Plant(parameters=parameters) as fast:
        rec = simulate(fast, control, modes, alpha, scenario.step)
        assert fast.time == plain.time
    assert_same_run(rec, spec)


@pytest.mark.parametrize("rule", [r for r in GENERATORS if r != DEFAULT_GENERATOR])
def test_fast_loop_is_its_specification_with_every_rule(lift: Scenario, rule: str) -> None:
    parameters, control, modes, alpha = scenario_inputs(lift, rule)
    with Plant(parameters=parameters) as plain:
        spec = specification(plain, control, modes, alpha, lift.step)
    with Plant(parameters=parameters) as fast:
        rec = simulate(fast, control, modes, alpha, lift.step)
    assert_same_run(rec, spec)
    assert np.any(rec["sat1"] == 1.0), "the Lift run should saturate joint 1 (the case the generators differ in)"


def _joystick(n: int, switch: int) -> tuple[np.ndarray, np.ndarray]:
    """Lift for ``switch`` steps, then Move, the stick at 0.3."""
    modes = np.full(n, MODES.index("lift"))
    modes[switch:] = MODES.index("move")
    return modes, np.full(n, 0.3)


def test_mode_switch_starts_a_new_primitive_like_the_specification(lift: Scenario) -> None:
    parameters, control, _, _ = scenario_inputs(lift)
    control = Control(control.rule, {"lift": 1.0, "move": 0.5}, control.P, control.gains)
    modes, alpha = _joystick(600, 250)
    with Plant(parameters=parameters) as plain:
        spec = specification(plain, control, modes, alpha, lift.step)
    with Plant(parameters=parameters) as fast:
        rec = simulate(fast, control, modes, alpha, lift.step)
    assert_same_run(rec, spec)
    assert [(s.mode, s.start, s.stop) for s in rec.segments] == [("lift", 0, 250), ("move", 250, 600)]


@pytest.fixture(scope="module")
def short_run(lift: Scenario) -> Recording:
    """The first 400 steps of Lift."""
    parameters, control, modes, alpha = scenario_inputs(lift)
    with Plant(parameters=parameters) as plant:
        return simulate(plant, control, modes[:400], alpha[:400], lift.step)


def test_recording_columns(short_run: Recording, lift: Scenario) -> None:
    rec = short_run
    assert len(rec) == 400 and rec.data.shape == (400, len(COLUMNS)) == (400, 30)
    np.testing.assert_array_equal(rec["t"], np.arange(400) * lift.step)
    assert set(rec["mode"]) == {MODES.index("lift")}
    np.testing.assert_allclose(rec[["q1", "q2", "q3"][0]][0], lift.start_joints()[0])
    for name in ("i_star", "sat1", "sat2", "sat3"):
        assert set(rec[name]) <= {0.0, 1.0, 2.0, 3.0}
    # The applied effort is the command where the actuator is not saturated.
    free = rec["sat1"] == 0.0
    np.testing.assert_array_equal(rec["tau1"][free], rec["tau_cmd1"][free])
    # x_ref of a Lift is the start pose raised by s.
    np.testing.assert_array_equal(rec["y_ref"], rec["y"][0] + rec["s"])
    assert rec.deviation.shape == rec.orientation_error.shape == (400,)
    with pytest.raises(KeyError):
        rec["nonexistent"]


def test_csv_round_trip(short_run: Recording, tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    short_run.write_csv(path)
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][:4] == ["t [s]", "mode", "alpha", "s [m|rad]"]
    assert rows[0][COLUMNS.index("q2")] == "q2 [m]" and rows[0][COLUMNS.index("tau1")] == "tau1 [N.m]"
    assert rows[0][-3:] == ["deviation [m]", "orientation_error [rad]", "tracking_error [m]"]
    assert len(rows) == len(short_run) + 2  # the header, a row per step and the end row
    mode_col = COLUMNS.index("mode")
    for k in (0, 1, 199, len(short_run) - 1):
        row = rows[k + 1]
        assert row[mode_col] == "lift"
        values = [MODES.index(v) if j == mode_col else float(v) for j, v in enumerate(row)]
        assert values[: len(COLUMNS)] == short_run.data[k].tolist()
        assert values[-3:] == [short_run.deviation[k], short_run.orientation_error[k], short_run.tracking_error[k]]
    columns = read_csv(path)
    assert set(columns) == set(CSV_COLUMNS)
    assert columns["t"][-1] == pytest.approx(len(short_run) * (short_run["t"][1] - short_run["t"][0]), rel=1e-12)
    assert columns["q1"][-1] == short_run.end[COLUMNS.index("q1")]
    np.testing.assert_array_equal(columns["deviation"][:-1], short_run.deviation)
    assert not list(tmp_path.glob("*.part*"))


def test_end_row_is_the_state_after_the_last_step(short_run: Recording, lift: Scenario) -> None:
    """The end row holds the outputs the FMU reached at t_n: a second, shorter run that stops one step earlier has
    as its end row the next-to-last step's measured state of the longer one."""
    parameters, control, modes, alpha = scenario_inputs(lift)
    with Plant(parameters=parameters) as plant:
        shorter = simulate(plant, control, modes[:399], alpha[:399], lift.step)
    measured = [COLUMNS.index(c) for c in ("t", "x", "y", "theta", "q1", "q2", "q3", "qd1", "qd2", "qd3")]
    np.testing.assert_array_equal(shorter.end[measured], short_run.data[399][measured])


def test_csv_every_nth_step(short_run: Recording, tmp_path: Path) -> None:
    short_run.write_csv(tmp_path / "thin.csv", every=50)
    columns = read_csv(tmp_path / "thin.csv")
    np.testing.assert_array_equal(columns["t"][:-1], short_run["t"][::50])
    assert len(columns["t"]) == 400 // 50 + 1
    with pytest.raises(ValueError, match="whole number N >= 1"):
        short_run.write_csv(tmp_path / "bad.csv", every=0)


def test_read_csv_refuses_other_files(tmp_path: Path) -> None:
    (tmp_path / "joy.csv").write_text("time,mode,alpha\n0,lift,0\n")
    with pytest.raises(ValueError, match="not a run's CSV: no column 't'"):
        read_csv(tmp_path / "joy.csv")


def test_progress_is_off_by_default(
    lift: Scenario, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    parameters, control, modes, alpha = scenario_inputs(lift)
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)
    with Plant(parameters=parameters) as plant:
        quiet = simulate(plant, control, modes[:300], alpha[:300], lift.step)
    assert capsys.readouterr().err == ""
    with Plant(parameters=parameters) as plant:
        loud = simulate(plant, control, modes[:300], alpha[:300], lift.step, progress=True)
    assert "100.0 %" in capsys.readouterr().err
    assert loud.data.tobytes() == quiet.data.tobytes()


def test_on_step_sees_the_plant_up_to_date(lift: Scenario) -> None:
    parameters, control, modes, alpha = scenario_inputs(lift)
    seen: list[tuple[int, float, list[float]]] = []
    with Plant(parameters=parameters) as plant:
        rec = simulate(
            plant,
            control,
            modes[:50],
            alpha[:50],
            lift.step,
            on_step=lambda k: seen.append((k, plant.time, plant.real[0:3])),
        )
        end = plant.real[0:3]
    assert [k for k, _, _ in seen] == list(range(50))
    for k, t, q in seen[:-1]:
        assert t == pytest.approx((k + 1) * lift.step, rel=1e-12)
        assert q == [rec["q1"][k + 1], rec["q2"][k + 1], rec["q3"][k + 1]]
    assert seen[-1][2] == end


def test_plant_state_after_a_run(lift: Scenario) -> None:
    """simulate leaves the plant's time and outputs at the end of the run, as stepping it by hand would."""
    parameters, control, modes, alpha = scenario_inputs(lift)
    with Plant(parameters=parameters) as plant:
        rec = simulate(plant, control, modes[:20], alpha[:20], lift.step)
        t, q, tau = plant.time, plant.real[0:3], plant.real[6:9]
        plant.set_tau_cmd(rec["tau_cmd1"][-1], rec["tau_cmd2"][-1], rec["tau_cmd3"][-1])
        plant.step(lift.step)  # the plant carries on from where the loop left it
    expected_t = 0.0
    for _ in range(20):
        expected_t += lift.step
    assert t == expected_t
    assert tau == [rec["tau1"][-1], rec["tau2"][-1], rec["tau3"][-1]]
    assert all(math.isfinite(v) for v in q)


def test_empty_run_and_bad_arguments(lift: Scenario) -> None:
    parameters, control, modes, alpha = scenario_inputs(lift)
    with Plant(parameters=parameters) as plant:
        rec = simulate(plant, control, modes[:0], alpha[:0], lift.step)
        assert len(rec) == 0 and rec.segments == []
        with pytest.raises(ValueError, match="modes"):
            simulate(plant, control, modes[:3], alpha[:4], lift.step)
        with pytest.raises(ValueError, match="positive"):
            simulate(plant, control, modes[:3], alpha[:3], -lift.step)
