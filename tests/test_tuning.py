"""Loop analysis and tuning of the joint velocity PIDs (harness/tuning): linearisation, margins against textbook
cases, the linear loop against co-simulation, the predicted stability limit, tuning on a small grid."""

from __future__ import annotations

import argparse
import io
import math
from dataclasses import replace
from pathlib import Path

import control
import numpy as np
import pytest

from harness.controllers import PAPER_P, JointPIDs, PIDGains
from harness.scenario import read_gains
from harness.tuning.analysis import SMALL_GRID, analyse
from harness.tuning.linearise import linearise, shared
from harness.tuning.loops import (
    JointLoops,
    PlantResponse,
    frequency_grid,
    joint_loop,
    largest_stable_step,
    outer_gain,
    pid_tf,
    spectral_radius,
    zoh,
)
from harness.tuning.margins import Margins, margins, ss_freqresp, tf_freqresp
from harness.tuning.progress import Progress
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
    against lift.toml is a benchmark figure (`wallmo bench`), not asserted here.  Run for 1.2 s: with the fixed
    gains the default rule's path reaches the target at 0.978 s and the arm is at rest after 1.007 s, just past the
    scenario's 1 s."""
    from harness.master import run_scenario
    from harness.scenario import Scenario, shipped

    fast, ref = Scenario.load(shipped("lift_1ms")), Scenario.load(shipped("lift"))
    assert (fast.step, dict(fast.parameters)["h_int"]) == (1e-3, 1e-3)
    assert ref.n_steps == 20 * fast.n_steps
    gains = read_gains(shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")
    rec = run_scenario(fast.with_overrides(pid=gains, duration=1.2))
    assert rec["s"][-1] == pytest.approx(0.3, abs=1e-4)
    assert np.abs(rec["qd1"][-50:]).max() < 0.01
    assert rec.deviation.max() < DEV_1MS


# -- speed: the loops from the plant's response, the worker pool, progress ----------------------------------------
def _shipped_1ms() -> PIDGains:
    from harness.scenario import shipped

    return read_gains(shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")


def test_zoh_is_the_block_exponential() -> None:
    """loops.zoh is python-control's c2d, and that is bit for bit the exponential of [[A, B], [0, 0]] h this module
    took before (scipy's expm of the same matrix), at grid points and steps from 5e-5 to 0.05 s."""
    from scipy.linalg import expm

    for op in SMALL_GRID.points()[::3]:
        for h in (5e-5, 1e-3, 0.05):
            M = np.zeros((9, 9))
            M[:6, :6], M[:6, 6:] = op.A, op.B
            E = expm(M * h)
            Ad, Bd = zoh(op.A, op.B, h)
            assert np.array_equal(Ad, E[:6, :6]) and np.array_equal(Bd, E[:6, 6:])


@pytest.mark.parametrize("h", [None, 1e-3, 5e-5], ids=["continuous", "1ms", "5e-5"])
def test_joint_loops_match_state_space(h: float | None) -> None:
    """JointLoops (the plant's modal response and the PIDs', combined in closed form) is the state-space L_j of
    joint_loop: to 1e-8 above 1 rad/s (below, both lose digits to cancellation near z = 1 / s = 0), and the margins
    to 1e-9 with the other joints held (1e-7 free: their crossovers lie at 0.01-0.03 rad/s, where an
    extended-precision evaluation puts JointLoops the closer of the two, docs/tuning.md)."""
    geometry = shared().geometry
    gains = _shipped_1ms() if h != 5e-5 else PIDGains()
    w = frequency_grid(h)
    high = w >= 1.0
    for op in SMALL_GRID.points()[::2]:
        for others in ("loops", "free"):
            loops = JointLoops(PlantResponse.of(op, h, geometry, PAPER_P), gains, h, others)
            for j in (1, 2, 3):
                ref = joint_loop(op, gains, j, h, others)
                a, b = ref.freqresp(w[high]), loops.response(j, w[high])
                assert np.max(np.abs(a - b) / np.abs(a)) < 1e-8
                ma, mb = margins(ref.freqresp, dt=h), loops.margins(j)
                rtol = 1e-9 if others == "loops" else 1e-7
                for name in ("pm", "gm", "gm_low", "dm", "ms", "wgc", "wpc"):
                    x, y = getattr(ma, name), getattr(mb, name)
                    assert x == pytest.approx(y, rel=rtol, abs=1e-300) or (math.isnan(x) and math.isnan(y)), name


@pytest.mark.parametrize("h", [1e-3, None])
def test_searched_joint_loop_is_the_whole_matrix_loop(h: float | None) -> None:
    """JointLoops(search=j), which keeps the other joints' part of L_j on the plant response between candidates
    that differ in joint j's gains alone, gives L_j bit for bit as from the whole M, for a run of candidates (the
    part made once, then reused; a new part when another joint's gains change), PI and PID, the derivative on the
    measurement or on the error."""
    geometry = shared().geometry
    rng = np.random.default_rng(7)
    base = _shipped_1ms()
    for op in SMALL_GRID.points()[::3]:
        plant = PlantResponse.of(op, h, geometry, PAPER_P)
        for on_measurement in (True, False):
            others = replace(base, kd=(3.0, 5.0, 0.5), derivative_on_measurement=on_measurement)
            for j in (1, 2, 3):
                for k in range(4):
                    g = others if k < 3 else replace(others, kp=tuple(v * 1.1 for v in others.kp))
                    kp = list(g.kp)
                    kp[j - 1] *= rng.uniform(0.5, 2.0)
                    cand = replace(g, kp=tuple(kp))
                    searched = JointLoops(plant, cand, h, search=j).response(j, frequency_grid(h))
                    whole = JointLoops(plant, cand, h).response(j, frequency_grid(h))
                    assert np.array_equal(searched, whole)
                assert plant._parts[j - 1][0][0] == j - 1  # the part was made and kept


def test_verdict_is_the_margins_verdict() -> None:
    """JointLoops.meets (the verdict from the grid, solved only where the grid cannot decide) says what the margins
    say (Margins.meets), on real joint loops (random configurations at 0, 60 and 120 kg) at 5e-5, 1e-3 and 2e-3 s
    with gains scattered over 0.5-2 x kp and 0.3-3 x ki of a tuned set, and the same with joint 2's PI scaled to
    1e-4 dB inside its gain margin (L_2 is linear in it): L_2 passes just by -1 and the other loops, which close
    it, have a sharp peak there, where the phase turns fast and two ends of a bracket can have equal phase margins
    with almost none between them; targets at, just above and just below each loop's own margins, where only the
    exact root decides."""
    geometry = shared().geometry
    base = _shipped_1ms()
    rng = np.random.default_rng(3)
    lo, hi = np.array(geometry.q_min) + 0.05, np.array(geometry.q_max) - 0.05
    points = [op for q in rng.uniform(lo, hi, size=(12, 3)) for m in (0.0, 60.0, 120.0)
              if (op := linearise(tuple(q), payload=m)).holdable]
    # A loop found by such a scatter where the phase margin of joint 2 (0.25 deg) and of joint 3 (0.40 deg: joint
    # 2's near-instability is a sharp peak in L_3) lie between two bracket ends of ~5 deg.
    sharp = (linearise((0.4849495033155925, 0.7337320930731737, 0.1049408221325351), payload=60.0),
             PIDGains(kp=(9744.04, 52613.75, 1171.52), ki=(8105445.7, 3634573.9, 76988.3), kd=(0.0, 0.0, 0.0),
                      derivative_filter=150.0))
    checked = 0
    for h in (5e-5, 1e-3, 2e-3):
        for op in (*points, sharp[0]):
            plant = PlantResponse.of(op, h, geometry, PAPER_P)
            g = PIDGains(kp=tuple(k * rng.uniform(0.5, 2.0) for k in base.kp),
                         ki=tuple(k * rng.uniform(0.3, 3.0) for k in base.ki), kd=(0.0, 0.0, 0.0))
            gm_2 = JointLoops(plant, g, h).margins(2, sensitivity=False).gm
            edge = 1.0 if math.isinf(gm_2) else gm_2 * 10.0 ** (-1e-4 / 20.0)
            cases = [g, replace(g, kp=(g.kp[0], g.kp[1] * edge, g.kp[2]), ki=(g.ki[0], g.ki[1] * edge, g.ki[2]))]
            for gains in [*cases, *([sharp[1]] if op is sharp[0] else [])]:
                loops = JointLoops(plant, gains, h)
                for j in (1, 2, 3):
                    m = loops.margins(j, sensitivity=False)
                    low = -20.0 * math.log10(m.gm_low) if m.gm_low > 0.0 else 5.0
                    for pm in (m.pm, m.pm - 1e-9, m.pm + 1e-9, 60.0, m.pm + 0.05, m.pm - 0.05):
                        for gm in (m.gm_db, m.gm_db - 1e-9, m.gm_db + 1e-9, 10.0, low):
                            if not (math.isfinite(pm) and math.isfinite(gm)):
                                continue
                            want = (m.pm >= pm, m.gm_db >= gm and m.gm_low <= 10.0 ** (-gm / 20.0))
                            assert loops.meets(j, pm, gm) == want, (h, op.q, op.payload, j, pm, gm, m)
                            checked += 1
    assert checked > 1000


def test_python_control_builds_the_same_loop() -> None:
    """L_j built by python-control (c2d of the plant with the outputs (dq, dqd), the PIDs as pid_tf, the outer loop
    as a static gain, feedback of the other two joints) equals JointLoops' L_j to 1e-11, continuous and at 1 ms.
    The tuner keeps the closed form: python-control's interconnection is a new state-space model per candidate."""
    geometry = shared().geometry
    g = _shipped_1ms()
    op = linearise(WORST_Q, payload=0.0)
    K = outer_gain(geometry, op.q)
    w = np.logspace(0.0, math.log10(3000.0), 60)
    for h in (None, 1e-3):
        plant = control.ss(op.A, op.B, np.eye(6), np.zeros((6, 3)))
        plant = plant if h is None else control.c2d(plant, h, "zoh")
        pids = control.append(*(control.ss(pid_tf(g, j, h)) for j in (1, 2, 3)))
        loop_matrix = pids * control.ss([], [], [], np.hstack([K, np.eye(3)])) * plant  # tau -> -u
        loops = JointLoops(PlantResponse.of(op, h, geometry, PAPER_P), g, h)
        x = 1j * w if h is None else np.exp(1j * w * h)
        for j in (1, 2, 3):
            others = np.ones(3)
            others[j - 1] = 0.0
            closed = control.feedback(loop_matrix, control.ss([], [], [], np.diag(others)), sign=-1)
            theirs = closed(x)[j - 1, j - 1]
            assert np.max(np.abs(theirs - loops.response(j, w)) / np.abs(theirs)) < 1e-11


def test_python_control_margins_against_ours() -> None:
    """python-control's stability_margins against margins.py on a real loop: joint 1 at the grid's lightest point
    (0 kg, arm folded) with the shipped 1 ms gains, continuous and sampled at 1 ms.  Where both answer they agree;
    margins.py stays for what python-control gets wrong or lacks (docs/tuning.md):

    * continuous: the phase margin to 1e-9 and python-control's one gain margin is our *lower* one (this loop is
      conditionally stable: gravity makes the plant unstable); it has no upper/lower split (ours: GM inf, lower GM
      -60.1 dB);
    * sampled, default method (polynomial, as for any discrete tf): five gain crossovers where |L| is not 1 and a
      'gain margin' at w = 0: the known inaccuracy of the polynomial method for discrete loops;
    * sampled, method='frd' on our exact response: the phase margin to 1e-7 (it interpolates) and the lower gain
      margin, but not the upper one, 3.40 (10.6 dB), at the Nyquist frequency, where the grid ends: the one that
      caps kp_1;
    * no delay margin (ours: 6.69 steps)."""
    from harness.tuning.analysis import point_margins

    geometry = shared().geometry
    g = _shipped_1ms()
    op = linearise(WORST_Q, payload=0.0)
    rows = []
    for h in (None, 1e-3):
        _, (m,) = point_margins(op, g, geometry, h, joints=(1,))
        system = joint_loop(op, g, 1, h).system()
        gm, pm, _, wpc, wgc, _ = control.stability_margins(system, returnall=True)
        w = frequency_grid(h)
        L = JointLoops(PlantResponse.of(op, h, geometry, PAPER_P), g, h).freqresp(1)
        frd = control.frd(L(w), w, dt=0 if h is None else h)
        gm_f, pm_f, _, wpc_f, wgc_f, _ = control.stability_margins(frd, returnall=True, method="frd")
        rows.append(f"h = {h}: ours PM {m.pm:.10f} deg at {m.wgc:.6f} rad/s, GM {m.gm:.6g}, lower GM {m.gm_low:.10g}, "
                    f"DM {m.dm_steps:.3f} steps; python-control default PM {list(pm)} at {list(wgc)}, GM {list(gm)} "
                    f"at {list(wpc)}; frd PM {list(pm_f)} at {list(wgc_f)}, GM {list(gm_f)} at {list(wpc_f)}")
        assert len(pm_f) == 1 and pm_f[0] == pytest.approx(m.pm, rel=1e-7)
        assert len(gm_f) == 1 and gm_f[0] == pytest.approx(m.gm_low, rel=1e-7)  # the lower one only
        if h is None:
            assert len(pm) == 1 and pm[0] == pytest.approx(m.pm, rel=1e-9) and wgc[0] == pytest.approx(m.wgc, rel=1e-9)
            assert len(gm) == 1 and gm[0] == pytest.approx(m.gm_low, rel=1e-9) and math.isinf(m.gm)
        else:
            assert m.gm_db == pytest.approx(10.63, abs=0.01) and m.wpc == pytest.approx(math.pi / h)
            assert not any(x == pytest.approx(m.gm, rel=1e-3) for x in gm_f)  # frd misses the Nyquist crossing
            assert len(wgc) > 1 and max(abs(abs(L(np.array([x]))[0]) - 1.0) for x in wgc) > 0.1  # spurious
            assert m.dm_steps == pytest.approx(6.69, abs=0.01)
    print("\n".join(rows))


def _same_margins(a: Margins | None, b: Margins | None) -> bool:
    if a is None or b is None:
        return a is b
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in
               zip((a.gm, a.pm, a.dm, a.ms, a.wgc, a.wpc, a.gm_low), (b.gm, b.pm, b.dm, b.ms, b.wgc, b.wpc, b.gm_low),
                   strict=True)) and (a.dt, a.stable) == (b.dt, b.stable)


def test_pool_gives_the_serial_results() -> None:
    """analyse and tune on the small grid in two worker processes give the serial results bit for bit."""
    from harness.tuning.parallel import PointPool

    points = SMALL_GRID.points()
    g = _shipped_1ms()
    serial = analyse(g, 1e-3, points)
    serial_tune = tune(1e-3, points)
    with PointPool(points, 2) as pool:
        assert pool.workers == 2
        parallel = analyse(g, 1e-3, points, pool=pool)
        parallel_tune = tune(1e-3, points, pool=pool)
    assert parallel_tune == serial_tune
    for a, b in ((serial, parallel),):
        assert (a.n_points, a.n_unstable, a.worst_radius, a.h_max) == (b.n_points, b.n_unstable, b.worst_radius,
                                                                       b.h_max)
        assert a.worst_radius_at is b.worst_radius_at and a.h_max_at is b.h_max_at
        for wa, wb in zip(a.continuous + a.sampled, b.continuous + b.sampled, strict=True):
            for key in ("pm", "gm", "ms", "dm"):
                assert _same_margins(getattr(wa, key), getattr(wb, key)), key
                assert wa.at[key] is wb.at[key]


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_lines() -> None:
    """A log gets a line at most every 2 s (the first at once), with the points of the pass, the time since the
    start and an upper estimate of the time left in the stage, which a pass stopped early lowers; a terminal gets
    the line rewritten in place; no stream, nothing."""
    clock, log = _Clock(), io.StringIO()
    p = Progress("tune", 4, log, clock=clock)
    p.stage("integral gains", 100)
    p.check("joint 1", 50)
    clock.t = 1.0
    p.advance(10)  # within 2 s of the last line: not written
    clock.t = 2.5
    p.advance(10)
    p.skip(30)
    clock.t = 5.0
    p.advance(10)
    p.close()
    assert log.getvalue().splitlines() == [
        "tune: stage 1/4 (integral gains): 0/100 points, 0 s elapsed",
        "tune: stage 1/4 (integral gains, joint 1): 20/50 points, 2 s elapsed, ~10 s to go",  # 80 left at 1/8 s
        "tune: stage 1/4 (integral gains, joint 1): 30/50 points, 5 s elapsed, ~7 s to go",  # 40 left at 1/6 s
        "tune: done in 5 s",
    ]
    clock, tty = _Clock(), _Terminal()
    p = Progress("margins", 2, tty, clock=clock)
    p.stage("linearising the grid", 16)
    clock.t = 0.5
    p.advance(16)
    p.close()
    first = "margins: stage 1/2 (linearising the grid): 0/16 points, 0 s elapsed"
    second = "margins: stage 1/2 (linearising the grid): 16/16 points, 0 s elapsed, ~0 s to go"
    # Each line padded to the one before, so that nothing of a longer one stays on the screen.
    assert tty.getvalue() == "\r" + first + "\r" + second + "\r" + "margins: done in 0 s".ljust(len(second)) + "\n"
    silent = Progress("tune", 4, None)
    silent.stage("x", 1)
    silent.advance()
    silent.close()


def test_progress_of_a_stage_found_as_it_goes() -> None:
    """The schedule's repair announces its first round and adds each further one as it starts (Progress.extend):
    the time to go is that of the known work, at the stage's rate so far."""
    clock, log = _Clock(), io.StringIO()
    p = Progress("tune", 4, log, clock=clock)
    p.stage("repair", 100)
    p.check("round 1", 100)
    clock.t = 10.0
    p.advance(100)
    p.extend(40)
    p.check("round 2", 40)
    clock.t = 12.0
    p.advance(10)
    last = log.getvalue().splitlines()[-1]
    assert last == "tune: stage 1/4 (repair, round 2): 10/40 points, 12 s elapsed, ~3 s to go"  # 30 left at 1/9 s


@pytest.mark.parametrize("quiet", [False, True], ids=["progress", "quiet"])
def test_margins_command_reports_progress(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          monkeypatch: pytest.MonkeyPatch, quiet: bool) -> None:
    """`wallmo margins` reports its stages on stderr (plain lines: stderr is not a terminal here; every update, with
    the 2 s between lines set to 0); --quiet: none.  The report on stdout is the same either way."""
    from harness.tuning import progress
    from harness.tuning.cli import add_margins_parser

    monkeypatch.setattr(progress, "LOG_INTERVAL", 0.0)

    parser = argparse.ArgumentParser()
    add_margins_parser(parser.add_subparsers())
    argv = ["margins", "--grid", "small", "--out", str(tmp_path), "--workers", "1", *(["--quiet"] if quiet else [])]
    args = parser.parse_args(argv)
    args.func(args)
    out, err = capsys.readouterr()
    assert "| 1 | sampled" in out
    if quiet:
        assert err == ""
    else:
        lines = err.splitlines()
        assert lines[0] == "margins: stage 1/2 (linearising the grid): 0/16 points, 0 s elapsed"
        assert "margins: stage 2/2 (margins over the grid, continuous and sampled): 10/10 points" in err
        assert any(line.startswith("margins: stage 2/2 (margins over the grid, largest stable step)") for line in lines)
        assert lines[-1].startswith("margins: done in ")
