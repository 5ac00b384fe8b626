"""Loop analysis and tuning of the joint velocity PIDs (harness/tuning): linearisation, margins against textbook
cases, the linear loop against co-simulation, the predicted stability limit, tuning on a small grid."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import control
import numpy as np
import pytest

from harness.controllers import JointPIDs, PIDGains
from harness.scenario import read_gains
from harness.tuning.analysis import SMALL_GRID, analyse
from harness.tuning.linearise import linearise, shared
from harness.tuning.loops import (
    coupled_eigenvalues,
    largest_stable_step,
    pid_tf,
    spectral_radius,
)
from harness.tuning.margins import margins, ss_freqresp, tf_freqresp
from harness.tuning.tune import gains_toml, tune, write_gains
from harness.tuning.validate import (
    cosim_velocity_loops,
    decay_ratio,
    linear_reference_step,
    pulse_response,
    step_metrics,
)

LIFT_Q = (0.6, 0.9, 0.9708)
WORST_Q = (-0.073136, 0.712, 0.031415926535897934)  # the full grid's corner that sets the default's step limit
TUNED_1MS = PIDGains(kp=(5309.830404055026, 5445.812417845303, 982.3751171999617),
                     ki=(54181.11845469036, 99519.70768576534, 8376.658553868807), kd=(0.0, 0.0, 0.0))
"""`wallmo tune --step 1e-3` on the full grid (docs/tuning.md)."""
DEV_1MS = 3.6e-3
"""Lift at 1 ms with harness/scenarios/gains/tuned_1ms.toml deviates 3.57 mm from its path (docs/tuning.md)."""


# -- linearisation ------------------------------------------------------------------------------------------------
def test_linearisation_matches_central_differences() -> None:
    """A, B from the directional derivatives equal central differences of getDerivatives, at rest and moving;
    the trim torque gives qdd = 0."""
    lin = shared()
    for qd in ((0.0, 0.0, 0.0), (0.3, -0.1, 0.2)):
        op = linearise(LIFT_Q, qd, 80.0)
        params = {"m_payload": 80.0}
        x0 = np.array([*LIFT_Q, *qd])
        assert np.abs(lin.f(x0, op.tau0, params)[3:]).max() < 1e-9
        for j in range(6):
            dx = 1e-6
            xp, xm = x0.copy(), x0.copy()
            xp[j] += dx
            xm[j] -= dx
            col = (lin.f(xp, op.tau0, params) - lin.f(xm, op.tau0, params)) / (2 * dx)
            assert col == pytest.approx(op.A[:, j], rel=1e-5, abs=1e-6)
    plant = op.plant()
    assert plant.nstates == 6 and plant.ninputs == 3 and plant.noutputs == 3
    assert np.allclose(op.inertia(), op.inertia().T, atol=1e-9)


# -- margins: textbook cases ----------------------------------------------------------------------------------
def test_margins_textbook_continuous() -> None:
    """L = kp / (s (s + 1) (s + 2)) with kp = 1 (a P controller): the phase is -180 deg at w = sqrt(2), where
    |L| = 1 / 6, so GM = 6 exactly; the gain crossover solves x (x + 1) (x + 4) = 1, x = w^2, and
    PM = 90 - atan(w) - atan(w / 2) deg, DM = PM / w."""
    num, den = [1.0], [1.0, 3.0, 2.0, 0.0]
    m = margins(tf_freqresp(np.array(num), np.array(den)))
    assert m.gm == pytest.approx(6.0, rel=1e-12)
    assert m.wpc == pytest.approx(math.sqrt(2.0), rel=1e-12)
    x = max(r.real for r in np.roots([1.0, 5.0, 4.0, -1.0]) if abs(r.imag) < 1e-12 and r.real > 0)
    w = math.sqrt(x)
    pm = 90.0 - math.degrees(math.atan(w) + math.atan(w / 2.0))
    assert m.wgc == pytest.approx(w, rel=1e-12)
    assert m.pm == pytest.approx(pm, rel=1e-10)
    assert m.dm == pytest.approx(math.radians(pm) / w, rel=1e-10)
    gm, pm_c, *_ = control.stability_margins(control.tf(num, den))
    assert m.gm == pytest.approx(gm, rel=1e-6) and m.pm == pytest.approx(pm_c, rel=1e-6)


def test_margins_textbook_sampled_integrator() -> None:
    """A P controller K on the integrator 1 / s held over h: P(z) = h / (z - 1).  GM = 2 / (K h) (at the Nyquist
    frequency, z = -1), the gain crossover 2 sin(w h / 2) = K h, PM = 90 deg - w h / 2 (the hold's half-step lag).
    Built through the harness's path: the state-space model, a PID with ki = kd = 0."""
    K, h = 300.0, 1e-3
    A, B, C = np.array([[1.0]]), np.array([[h]]), np.array([[K]])
    m = margins(ss_freqresp(A, B, C, 0.0, h), dt=h)
    w = 2.0 / h * math.asin(K * h / 2.0)
    assert m.gm == pytest.approx(2.0 / (K * h), rel=1e-12)
    assert m.wgc == pytest.approx(w, rel=1e-12)
    assert m.pm == pytest.approx(90.0 - math.degrees(w * h / 2.0), rel=1e-12)
    assert m.dm_steps == pytest.approx(math.radians(m.pm) / w / h, rel=1e-12)


def test_discrete_pid_transfer_is_jointpids() -> None:
    """The impulse response of C(z) (pid_tf) equals JointPIDs' output for a unit error pulse (derivative on the
    error), with and without the derivative filter."""
    for N in (150.0, math.inf):
        g = PIDGains(kp=(2.0,) * 3, ki=(30.0,) * 3, kd=(0.1,) * 3, derivative_filter=N, anti_windup=False,
                     derivative_on_measurement=False)
        h = 1e-3
        c = JointPIDs(g, h, (0.0, 0.0, 0.0), (-1e9,) * 3, (1e9,) * 3)
        c.update(0.0, 0.0, 0.0)  # the first sample sets the derivative's memory
        seq = [c.update(e, e, e)[0] for e in [1.0] + [0.0] * 9]
        tf = pid_tf(g, 1, h)
        pulse = np.zeros(10)
        pulse[0] = 1.0
        _, y = control.forced_response(tf, T=np.arange(10) * h, U=pulse)
        assert np.asarray(y).ravel() == pytest.approx(seq, rel=1e-9, abs=1e-9)


# -- the linear loop against co-simulation -----------------------------------------------------------------------
@pytest.mark.parametrize(("gains", "h", "joint"), [(PIDGains(), 5e-5, 1), (TUNED_1MS, 1e-3, 2)],
                         ids=["default-5e-5-joint1", "tuned-1ms-joint2"])
def test_linear_step_matches_cosimulation(gains: PIDGains, h: float, joint: int) -> None:
    """A 1e-3 velocity-reference step at the Lift start (80 kg): rise time and overshoot of the FMU co-simulation
    within 10 % of the sampled linear loop's (they agree to < 0.1 %)."""
    op = linearise(LIFT_Q, payload=80.0)
    n = round((0.02 if h < 1e-4 else 0.1) / h)
    t, lin = linear_reference_step(op, gains, h, joint, 1e-3, n)
    ref = np.zeros((n, 3))
    ref[:, joint - 1] = 1e-3
    t2, nl = cosim_velocity_loops(gains, h, LIFT_Q, 80.0, ref, h_int=min(h, 5e-5))
    a = step_metrics(t, lin[:, joint - 1], 1e-3)
    b = step_metrics(t2, nl[:, joint - 1], 1e-3)
    assert b.rise_time == pytest.approx(a.rise_time, rel=0.1)
    assert b.overshoot == pytest.approx(a.overshoot, rel=0.1, abs=1e-3)


def test_predicted_step_limit_against_cosimulation() -> None:
    """Default gains (Table 5 as printed is unstable at every step from 1e-6 to 0.1 s) at the grid point that sets
    their limit: co-simulated at 0.9 x the predicted largest stable step a reference pulse decays, at 1.2 x it
    does not."""
    op = linearise(WORST_Q, payload=0.0)
    g = PIDGains()
    h_max = largest_stable_step(op, g, shared().geometry)
    assert 4e-5 < h_max < 8e-5
    _, qd_ok = pulse_response(g, 0.9 * h_max, op, duration=0.03)
    _, qd_bad = pulse_response(g, 1.2 * h_max, op, duration=0.03)
    assert decay_ratio(qd_ok) < 0.01
    assert decay_ratio(qd_bad) > 0.5 and np.abs(qd_bad).max() > 5 * np.abs(qd_ok).max()


def test_paper_gains_unstable_at_every_step() -> None:
    from harness.controllers import PAPER_GAINS

    op = linearise(LIFT_Q, payload=80.0)
    assert all(spectral_radius(op, PAPER_GAINS, shared().geometry, h) > 1.0 for h in np.logspace(-6, -1, 11))


# -- coupled loop, tuning, gains files --------------------------------------------------------------------------
def test_coupled_eigenvalues_match_stability_module() -> None:
    """The minimal closed loop here and harness.stability's 15-state matrix have the same spectral radius."""
    from harness.stability import closed_loop_spectral_radius

    op = linearise(LIFT_Q, payload=80.0)
    for h in (5e-5, 2e-4):
        rho = float(np.abs(coupled_eigenvalues(op, PIDGains(), shared().geometry, h)[0]))
        assert rho == pytest.approx(closed_loop_spectral_radius(h, PIDGains(), LIFT_Q, 80.0), rel=1e-9)
    lam = coupled_eigenvalues(op, PIDGains(), shared().geometry, None)
    assert lam.real.max() < 0.0


def test_tune_small_grid_meets_targets(tmp_path: Path) -> None:
    """Tuning at 1 ms on the small grid meets PM >= 60 deg and GM >= 10 dB there; the gains file is accepted by a
    scenario ([control] gains = "file.toml")."""
    from harness.scenario import Scenario, shipped

    points = SMALL_GRID.points()
    result = tune(1e-3, points)
    assert result.verified
    a = analyse(result.gains, 1e-3, points, step_limit=False, continuous=False)
    assert a.meets(60.0, 10.0)
    path = write_gains(tmp_path / "g.toml", result.gains, "test")
    assert read_gains(path) == result.gains
    text = shipped("lift").read_text() + f'\n[control]\ngains = "{path}"\n'
    s = Scenario.loads(text, base_dir=tmp_path, source="lift+gains")
    assert s.pid == result.gains
    assert "inf" not in gains_toml(result.gains) or math.isinf(result.gains.derivative_filter)


def test_cli_parsers_register() -> None:
    from harness.tuning.cli import add_margins_parser, add_tune_parser

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    add_margins_parser(sub)
    add_tune_parser(sub)
    args = parser.parse_args(["margins", "paper", "--step", "1e-4", "--grid", "small"])
    assert args.gains == "paper" and args.step == 1e-4 and callable(args.func)
    args = parser.parse_args(["tune", "--out", "x.toml"])
    assert args.step == 1e-3 and args.pm == 60.0 and args.gm == 10.0


def test_margins_command_small_grid(tmp_path: Path) -> None:
    from harness.tuning.cli import add_margins_parser

    parser = argparse.ArgumentParser()
    add_margins_parser(parser.add_subparsers())
    args = parser.parse_args(["margins", "--grid", "small", "--out", str(tmp_path), "--no-step-limit"])
    args.func(args)
    text = (tmp_path / "margins.md").read_text()
    assert "| 1 | sampled" in text and "Joint 3:" in text
    assert (tmp_path / "loops_bode.png").is_file() and (tmp_path / "loops_nyquist.png").is_file()


# -- 1 ms: integral refinement, the gain-margin cap on kp, the shipped Lift at 1 ms ---------------------------------
def test_maximise_integral_raises_ki_within_margins() -> None:
    """On the small grid, raising each ki to its margin limit gives larger integral gains than the heuristic
    ki = kp^2 / (r J_hi), and the result still meets PM >= 60 deg, GM >= 10 dB at every point."""
    from harness.tuning.tune import maximise_integral

    points = SMALL_GRID.points()
    base = tune(1e-3, points, maximise_ki=False)
    g, ok = maximise_integral(base.gains, 1e-3, points)
    assert ok and g.kp == base.gains.kp and g.kd == (0.0, 0.0, 0.0)
    assert g.ki[0] > 1.5 * base.gains.ki[0]
    assert analyse(g, 1e-3, points, step_limit=False, continuous=False).meets(60.0, 10.0)


def test_shipped_1ms_gains_kp_capped_by_light_end() -> None:
    """The shipped 1 ms gains keep GM >= 10 dB on joint 1 at the lightest point (0 kg, arm folded: J_lo = 10.6
    kg m^2); 25 % more kp1, or a derivative term adding kd N = 25 % of kp1, loses it there."""
    from dataclasses import replace

    from harness.scenario import shipped
    from harness.tuning.analysis import point_margins

    g = read_gains(shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")
    op = linearise(WORST_Q, payload=0.0)
    geometry = shared().geometry
    _, (m,) = point_margins(op, g, geometry, 1e-3, joints=(1,))
    assert m.gm_db >= 10.0
    more_kp = replace(g, kp=(1.25 * g.kp[0], *g.kp[1:]))
    kd = 0.25 * g.kp[0] / g.derivative_filter
    with_d = replace(g, kd=(kd, 0.0, 0.0))
    for bad in (more_kp, with_d):
        _, (m,) = point_margins(op, bad, geometry, 1e-3, joints=(1,))
        assert m.gm_db < 10.0


def test_lift_1ms_with_the_fixed_tuned_gains() -> None:
    """lift_1ms.toml (h = h_int = 1 ms) with the fixed tuned gains (gains/tuned_1ms.toml; the scenario itself now
    runs the gain schedule, tests/test_schedule.py): stable, reaches its target at rest, and the path deviation is
    the documented 3.x mm (1.5 mm is out of reach with fixed gains meeting the margins, docs/tuning.md).  Its speed
    against lift.toml is a benchmark figure (`wallmo bench`), not asserted here."""
    from harness.master import run_scenario
    from harness.scenario import Scenario, shipped

    fast, ref = Scenario.load(shipped("lift_1ms")), Scenario.load(shipped("lift"))
    assert (fast.step, dict(fast.parameters)["h_int"]) == (1e-3, 1e-3)
    assert ref.n_steps == 20 * fast.n_steps
    rec = run_scenario(fast.with_overrides(pid=read_gains(shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")))
    assert rec["s"][-1] == pytest.approx(0.3, abs=1e-4)
    assert np.abs(rec["qd1"][-50:]).max() < 0.01
    assert rec.deviation.max() < DEV_1MS
