"""The master's lean step loop (harness.master.simulate) against a plain one, and the Recording it returns.

The reference loop below is the straightforward version of the control chain: one mode test per step, the
operational-space law and the PIDs written plainly (a loop over the joints, as harness.controllers had them before
they were written out for speed), fmpy's list-taking FMU2Slave methods (setReal, doStep, getReal, getBoolean) for
the FMU, one numpy row per step.  The lean loop must give the same Recording bit for bit on the shipped Lift
scenario with every generator.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from harness import master
from harness.controllers import PIDGains
from harness.generators import GENERATORS, make_generator
from harness.joystick import MODES
from harness.kinematics import Geometry, joint_rates
from harness.master import COLUMNS, CSV_COLUMNS, Control, Recording, read_csv, scenario_inputs, simulate, tau_bounds
from harness.plant import BOOLEAN_OUTPUTS, INPUTS, REAL_OUTPUTS, Plant
from harness.primitives import make_primitive
from harness.scenario import Scenario, shipped

Seq = Sequence[float]


class PlainPIDs:
    """The three velocity PIDs of harness.controllers.JointPIDs, one loop over the joints."""

    def __init__(self, gains: PIDGains, h: float, u0: tuple[float, ...], lo: tuple[float, ...], hi: tuple[float, ...]):
        self.g, self.h, self.lo, self.hi = gains, h, lo, hi
        self.integral = list(u0)
        self.derivative = [0.0, 0.0, 0.0]
        self.last: list[float] | None = None
        n = gains.derivative_filter
        self.a = 0.0 if math.isinf(n) else 1.0 / (1.0 + n * h)
        self.b = [d / h * (1.0 - self.a) for d in gains.kd]

    def update(self, e: list[float], m: list[float]) -> tuple[float, ...]:
        g = self.g
        d = m if g.derivative_on_measurement else e
        last = self.last if self.last is not None else d
        out = []
        for i in range(3):
            self.derivative[i] = self.a * self.derivative[i] + self.b[i] * (d[i] - last[i])
            u = g.kp[i] * e[i] + self.integral[i] + self.derivative[i]
            out.append(u)
            step = g.ki[i] * self.h * e[i]
            if g.anti_windup and ((u >= self.hi[i] and step > 0.0) or (u <= self.lo[i] and step < 0.0)):
                step = 0.0
            self.integral[i] += step
        self.last = list(d)
        return tuple(out)


def plain_operational_space(
    geom: Geometry, q: Seq, pose: Seq, x_ref: Seq, xd_ref: Seq, gain: Seq
) -> tuple[float, float, float]:
    """qd_ref = J(q)^-1 (xd_ref + P (x_ref - x)), Fig. 7."""
    return joint_rates(geom, q, tuple(xd_ref[i] + gain[i] * (x_ref[i] - pose[i]) for i in range(3)))


def reference_simulate(plant: Plant, control: Control, modes: np.ndarray, alpha: np.ndarray, h: float) -> Recording:
    """The control chain written plainly, the FMU driven through fmpy's own list-taking methods."""
    fmu = plant._fmu
    vr = {name: plant.variables[name].valueReference for name in (*INPUTS, *REAL_OUTPUTS, *BOOLEAN_OUTPUTS)}
    in_vr = [vr[name] for name in INPUTS]
    real_vr = [vr[name] for name in REAL_OUTPUTS]
    flag_vr = [vr[name] for name in BOOLEAN_OUTPUTS]

    def outputs() -> tuple[list[float], list[bool]]:
        return list(fmu.getReal(real_vr)), list(fmu.getBoolean(flag_vr))

    geom = Geometry.from_model_description(plant.model_description)
    real, flags = outputs()
    lo, hi = tau_bounds(plant)
    out = dict(zip(REAL_OUTPUTS, real, strict=True))
    pid = PlainPIDs(control.gains, h, (out["tau_hold[1]"], out["tau_hold[2]"], out["tau_hold[3]"]), lo, hi)
    data = np.empty((len(alpha), len(COLUMNS)))
    segments: list[master.PrimitiveRun] = []
    t = t0 = plant.time
    mode = -1
    gen = prim = None
    for k in range(len(alpha)):
        out = dict(zip(REAL_OUTPUTS, real, strict=True))
        q = (out["q[1]"], out["q[2]"], out["q[3]"])
        qd = (out["qd[1]"], out["qd[2]"], out["qd[3]"])
        pose = (out["x"], out["y"], out["theta"])
        if modes[k] != mode:
            mode = int(modes[k])
            if segments:
                segments[-1].stop = k
            name = MODES[mode]
            prim = make_primitive(name, geom, pose)
            gen = make_generator(
                control.rule, prim, control.s_bar[name], h, control.path_range(len(segments)), (lo, hi)
            )
            segments.append(master.PrimitiveRun(name, k, len(alpha), prim, gen))
        a = float(alpha[k])
        tau = (out["tau[1]"], out["tau[2]"], out["tau[3]"])  # applied over the step before
        s, sd, i_star = gen.step(a, q, qd, (int(flags[0]), int(flags[1]), int(flags[2])), tau)
        x_ref = prim.beta(s)
        db = prim.dbeta_ds(s)
        qd_ref = plain_operational_space(geom, q, pose, x_ref, tuple(d * sd for d in db), tuple(control.P))
        u = pid.update([qd_ref[i] - qd[i] for i in range(3)], [-v for v in qd])
        fmu.setReal(in_vr, list(u))
        fmu.doStep(t, h)
        t += h
        real, flags = outputs()
        applied = dict(zip(REAL_OUTPUTS, real, strict=True))
        data[k] = (
            t0 + k * h, mode, a, s, sd, i_star, *x_ref, *pose, *q, *qd, *qd_ref, *u,
            applied["tau[1]"], applied["tau[2]"], applied["tau[3]"], *(int(f) for f in flags[:3]),
        )  # fmt: skip
    plant.time = t
    # The end row: the state the last step reached, the controller's columns held from that step.
    final = dict(zip(REAL_OUTPUTS, real, strict=True))
    end = data[-1].copy()
    end[:len(COLUMNS)] = (
        t0 + len(alpha) * h, *data[-1][1:9], final["x"], final["y"], final["theta"],
        final["q[1]"], final["q[2]"], final["q[3]"], final["qd[1]"], final["qd[2]"], final["qd[3]"], *data[-1][18:],
    )  # fmt: skip
    return Recording(data, segments, end)


@pytest.fixture(scope="module")
def lift() -> Scenario:
    """The shipped Lift scenario."""
    return Scenario.load(shipped("lift"))


@pytest.mark.parametrize("rule", GENERATORS)
def test_lean_loop_is_bit_identical_to_the_plain_one(lift: Scenario, rule: str) -> None:
    parameters, control, modes, alpha = scenario_inputs(lift, rule)
    with Plant(parameters=parameters) as plain:
        ref = reference_simulate(plain, control, modes, alpha, lift.step)
    with Plant(parameters=parameters) as lean:
        rec = simulate(lean, control, modes, alpha, lift.step)
        assert lean.time == plain.time
    assert rec.data.shape == ref.data.shape == (lift.n_steps, len(COLUMNS))
    assert rec.data.tobytes() == ref.data.tobytes()
    assert rec.end is not None and rec.end.tobytes() == ref.end.tobytes()
    assert rec.deviation.tobytes() == ref.deviation.tobytes()
    assert rec.orientation_error.tobytes() == ref.orientation_error.tobytes()
    assert [(s.mode, s.start, s.stop, s.primitive.xe0) for s in rec.segments] == [
        (s.mode, s.start, s.stop, s.primitive.xe0) for s in ref.segments
    ]
    assert np.any(rec["sat1"] == 1.0), "the Lift run should saturate joint 1 (the case the generators differ in)"


def _joystick(n: int, switch: int) -> tuple[np.ndarray, np.ndarray]:
    """Lift for ``switch`` steps, then Move, the stick at 0.3."""
    modes = np.full(n, MODES.index("lift"))
    modes[switch:] = MODES.index("move")
    return modes, np.full(n, 0.3)


def test_mode_switch_starts_a_new_primitive_like_the_plain_loop(lift: Scenario) -> None:
    parameters, control, _, _ = scenario_inputs(lift)
    control = Control(control.rule, {"lift": 1.0, "move": 0.5}, control.P, control.gains)
    modes, alpha = _joystick(600, 250)
    with Plant(parameters=parameters) as plain:
        ref = reference_simulate(plain, control, modes, alpha, lift.step)
    with Plant(parameters=parameters) as lean:
        rec = simulate(lean, control, modes, alpha, lift.step)
    assert rec.data.tobytes() == ref.data.tobytes()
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
