"""Path generators: the paper's eqs. (6)-(10) as printed, our repaired rule, and the Lift acceptance run."""

from __future__ import annotations

import functools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from harness.generators import Rule, make_generator
from harness.master import Recording


class Identity:
    """A synthetic primitive: every joint parameterizes the path with gamma_i(q) = q (dgamma/dq = 1), inside joint
    ranges wider than any path a test takes (so the edge-aware rules find no kinematic edge)."""

    parameterizing_joints = (1, 2, 3)
    geom = SimpleNamespace(q_min=(-10.0, -10.0, -10.0), q_max=(10.0, 10.0, 10.0))

    def q_of_s(self, s: float) -> tuple[float, float, float]:
        return (s, s, s)

    def gamma(self, i: int, q: float) -> float:
        return q

    def dgamma_dq(self, i: int, q: float) -> float:
        return 1.0

    def gamma_slope(self, i: int, q: float) -> tuple[float, float]:
        return q, 1.0


H = 1e-3
FREE = (False, False, False)


@functools.cache
def bounds() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The FMU's actuator bounds (Table 3), for the rules that read them."""
    from harness.plant import start_values
    from harness.scenario import installed_model_description

    p = start_values(installed_model_description())
    return tuple(p[f"tau_min[{i}]"] for i in (1, 2, 3)), tuple(p[f"tau_max[{i}]"] for i in (1, 2, 3))


def gen(rule: str, s_range: tuple[float, float] = (-math.inf, math.inf), **kw: float) -> Rule:
    return make_generator(rule, Identity(), 1.0, H, s_range, bounds(), **kw)  # type: ignore[arg-type]


def test_paper_argmin_picks_slow_joint_eq6() -> None:
    g = gen("paper")
    s, sd, i = g.step(1.0, (0.2, 0.0, 0.0), (0.3, 0.0, 0.0), (True, False, False))
    assert (s, sd, i) == (0.2, 0.3, 1)  # eqs. (8), (10): s = gamma_1(q_1), sd = sd_1


def test_paper_ignores_braking_saturation() -> None:
    """A saturated joint faster than asked (it cannot brake) loses eq. (6)'s argmin to i = 0: the failure."""
    g = gen("paper")
    _, sd, i = g.step(0.0, (0.2, 0.0, 0.0), (0.8, 0.0, 0.0), (True, False, False))
    assert (sd, i) == (0.0, 0)


def test_paper_alpha_negative_picks_fastest_backward_joint() -> None:
    g = gen("paper")
    _, sd, i = g.step(-0.5, (0.0, 0.0, 0.0), (-0.1, -0.9, 0.0), (True, True, False))
    assert (sd, i) == (-0.9, 2)  # faster than the -0.5 asked: eq. (6) as printed


def test_repaired_direction_aware_for_negative_alpha() -> None:
    g = gen("repaired")
    g.state.sd = -0.5
    _, sd, i = g.step(-0.5, (0.0, 0.0, 0.0), (-0.1, -0.9, 0.0), (True, True, False))
    assert (sd, i) == (-0.1, 1)  # the slowest in the direction of motion


def test_repaired_follows_overrunning_braking_joint() -> None:
    """Operator lets go while joint 1 is saturated braking (decelerating) and still moving: the path follows it."""
    g = gen("repaired")
    g.state.sd = 0.8
    g._last_qd = (0.81, 0.0, 0.0)  # decelerating
    s, sd, i = g.step(0.0, (0.25, 0.0, 0.0), (0.8, 0.0, 0.0), (True, False, False))
    assert (s, sd, i) == (0.25, 0.8, 1)


def test_repaired_follows_braking_joint_past_target_and_returns() -> None:
    """Step 6: a joint braking at its bound that cannot stop before s_max carries the path past it (eq. 8, no
    clip: a clipped reference would stop dead under the moving joint), and the envelope then sends it back."""
    g = gen("repaired", (-1.0, 0.2))
    g.state.s, g.state.sd = 0.2, 0.3
    g._last_qd = (0.31, 0.0, 0.0)  # decelerating
    s, sd, i = g.step(1.0, (0.21, 0.0, 0.0), (0.3, 0.0, 0.0), (True, False, False))
    assert (s, sd, i) == (0.21, 0.3, 1)
    sds = [g.step(0.0, (0.0,) * 3, (0.0,) * 3, FREE)[1] for _ in range(2000)]
    assert min(sds) < 0.0  # back toward the target
    assert g.state.s == pytest.approx(0.2, abs=5e-4) and abs(sds[-1]) < 1e-3


def test_repaired_does_not_follow_joint_speeding_past_request() -> None:
    g = gen("repaired")
    g.state.sd = 0.9
    g._last_qd = (0.95, 0.0, 0.0)  # accelerating past the request of 0.9
    _, sd, i = g.step(0.9, (0.1, 0.0, 0.0), (1.0, 0.0, 0.0), (True, False, False))
    assert i == 0 and sd <= 0.9 + 1e-12


def test_repaired_no_runaway_after_release() -> None:
    """alpha = 0 with the joints free: sd falls to 0 at a_rate and stays there."""
    g = gen("repaired", a_rate=10.0)
    g.state.sd = 1.0
    sds = [g.step(0.0, (0.0,) * 3, (0.0,) * 3, FREE)[1] for _ in range(300)]
    assert max(abs(np.diff(sds))) <= 10.0 * H + 1e-12
    assert sds[-1] == 0.0


@pytest.mark.parametrize("a_brake", [1.0, 4.0])
def test_repaired_brakes_smoothly_to_target(a_brake: float) -> None:
    """|sd| <= sqrt(2 a_brake (s_max - s)): the path stops at s_max without exceeding a_brake (+ rate limit)."""
    g = gen("repaired", (-1.0, 0.2), a_brake=a_brake, a_rate=50.0)
    out = [g.step(1.0, (0.0,) * 3, (0.0,) * 3, FREE) for _ in range(2000)]
    s = np.array([o[0] for o in out])
    sd = np.array([o[1] for o in out])
    assert s.max() <= 0.2 and s[-1] == pytest.approx(0.2, abs=1e-4) and abs(sd[-1]) < 1e-3
    assert np.all(sd <= np.sqrt(2 * a_brake * (0.2 - s)) + 1e-9)


# -- closed loop ------------------------------------------------------------------------------------------------
def lift_run(rule: str, payload: float = 80.0) -> Recording:
    """The shipped Lift experiment (harness/scenarios/lift.toml) with the glass mass changed in the FMU only."""
    from harness.master import run_scenario
    from harness.scenario import Scenario, shipped

    scenario = Scenario.load(shipped("lift"))
    scenario = scenario.with_overrides(parameters={**scenario.parameters, "m_payload": payload})
    return run_scenario(scenario, rule=rule)


def test_lift_nominal_leaves_path() -> None:
    rec = lift_run("nominal")
    assert rec.data[:, -3:].any()  # an actuator saturates
    assert rec.deviation.max() > 5e-3


def test_lift_paper_fails_at_target() -> None:
    rec = lift_run("paper")
    assert rec.deviation.max() > 5e-3


@pytest.mark.parametrize("payload", [0.0, 40.0, 80.0])
def test_lift_repaired_tracks_and_reaches_target(payload: float) -> None:
    rec = lift_run("repaired", payload)
    assert rec.deviation.max() < 1.5e-3
    assert rec["s"][-1] == pytest.approx(0.3, abs=5e-4)  # the scenario's target
    assert max(abs(rec[f"qd{i}"][-1]) for i in (1, 2, 3)) < 1e-2  # at rest at the target


def test_adaptive_lets_a_lagging_joint_slow_the_path_at_once_but_speed_it_up_at_the_rate_limit_only() -> None:
    """Eq. (6) lets a saturated joint slower than the operator's request set the path, to slow it down; one faster
    than the path (saturated in the loops' swing at the start of a press) would speed it up at once (acceptance case
    484: 0.05 to 0.29 m/s in 60 ms).  The edge rule follows it; the default raises sd by the rate limit only."""
    from harness.generators.adaptive import A_PROBE

    edge, default = gen("edge"), gen("adaptive")
    for g in (edge, default):
        g.state.sd = 0.05
    fast = ((0.0, 0.0, 0.0), (0.29, 0.0, 0.0), (True, False, False))
    assert edge.step(1.0, *fast) == (0.0, 0.29, 1)
    assert default.step(1.0, *fast) == (0.0, 0.05 + A_PROBE * H, 1)
    slow = gen("adaptive")
    slow.state.sd = 0.05
    assert slow.step(1.0, (0.0, 0.0, 0.0), (0.01, 0.0, 0.0), (True, False, False)) == (0.0, 0.01, 1)


def test_the_slope_fit_takes_the_drift_out() -> None:
    """tau_i = m_i sdd + r0_i + g_i s along a path speeding up from rest at a constant sdd: s grows with sdd, so a fit
    of tau_i on sdd alone reads the drift g_i as slope; with the drift's share g_i cov(x, s) taken out it gives m_i
    (the fit is exact for this model: every moment carries the same weights)."""
    from harness.generators.adaptive import Margins

    m, r0, g = (-180.0, 40.0, -80.0), (700.0, 1200.0, 210.0), (2300.0, -600.0, 400.0)
    fit, alone = Margins(H), Margins(H)
    for est in (fit, alone):
        est.start(r0, 0.0)
    s = sd = 0.0
    for _ in range(300):
        x = 2.0
        sd += x * H
        s += sd * H
        y = [m[i] * x + r0[i] + g[i] * s for i in range(3)]
        fit.update(x, y, s, g)
        alone.update(x, y, s, None)
    assert fit.m == pytest.approx(m, rel=1e-6)
    assert alone.m is not None and alone.m[0] > m[0] + 0.2 * abs(m[0])  # joint 1's slope read ~20 % too flat


def test_the_drift_fit_takes_the_velocity_terms_out() -> None:
    """r_i = r0_i + b_i s + c_i sd (the holding effort's drift b_i, the velocity terms c_i sd) along a path that
    speeds up from rest and then swings its speed: a fit of r_i on s alone reads c_i dsd/ds as drift (joint 1's
    drift below half its true value while the path speeds up); fitted on s and sd together it gives b_i and c_i
    (exact for this model) once the two have moved apart."""
    g = gen("adaptive")
    b, c, r0 = (560.0, -600.0, 400.0), (-110.0, 50.0, 20.0), (864.0, 1349.0, 245.0)
    s = sd = 0.0
    plain = []
    for k in range(400):
        x = 1.5 if k < 200 else 6.0 * math.cos(2.0 * math.pi * (k - 200) / 100)
        sd += x * H
        s += sd * H
        g.state.s, g.state.sd = s, sd
        g._measure_drift([r0[i] + b[i] * s + c[i] * sd for i in range(3)])
        if g._drift is not None:
            plain.append(g._drift[0])
    assert g._drift_held == pytest.approx(b, rel=1e-6)
    assert g._speed_share == pytest.approx(c, rel=1e-6)
    assert max(plain) < 0.9 * b[0] and min(plain) < 0.0  # on s alone: too flat throughout, at first of the wrong sign


# -- the default rule: edges, and the fast rule against its plain version ----------------------------------------
def edge_scenario(target: float, mode: str = "move", duration: float = 1.5):
    """A Move (or other primitive) from q = (1.0, 0.75, 0.5708) at s_bar = 1, stick ramped to full in 50 ms and
    held, 80 kg: the issue's case, where q2 reaches its lower limit after -0.07 m of Move."""
    from harness.scenario import Scenario

    d = 1.0 if target > 0 else -1.0
    return Scenario.from_dict(
        {
            "name": f"{mode}_edge", "duration": duration, "step": 5e-5,
            "start": {"q": [1.0, 0.75, 0.5708]}, "parameters": {"m_payload": 80.0, "h_int": 5e-5},
            "joystick": {"s_bar": {mode: 1.0},
                         "profile": {"kind": "ramp", "mode": mode, "t_start": 0.0, "t_end": 0.05, "alpha_end": d}},
            "target": {"s": [target]},
        },
        ".",
        source=f"{mode}_edge",
    )  # fmt: skip


def test_edge_rule_stops_at_the_joint_range_and_says_so() -> None:
    """Move -0.1 m where joint 2 leaves its range after ~ -0.07 m: the repaired rule runs into the end stops; the
    default stops on the path inside the range, at rest, and reports the edge (joint 2)."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = edge_scenario(-0.1)
    repaired = judge(run_scenario(scenario, rule="repaired"), scenario)
    assert repaired.end_stop and repaired.runaway
    rec = run_scenario(scenario, rule="edge")
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.target_reachable is False and v.stopped_at_edge
    assert "joint 2" in v.edge
    assert rec["q2"].min() > scenario.geometry().q_min[1]  # never in the end stop
    assert -0.1 < v.edge_s < -0.05


def hold_scenario():
    """Acceptance case 120: Move 0.23 m at s_bar = 0.12 m/s, 84 kg, the stick stepped to full and held, from
    q = (0.559, 0.884, 0.872), where joint 1 holds 957 of 1000 N m and its holding effort rises ~1770 N m per m of
    Move: the target is beyond what joint 1 can hold."""
    from harness.scenario import Scenario

    return Scenario.from_dict(
        {
            "name": "move_hold", "duration": 2.0, "step": 5e-5,
            "start": {"q": [0.5591411228566617, 0.8835321902173019, 0.872290869101006]},
            "parameters": {"m_payload": 84.46317981461127, "h_int": 5e-5},
            "joystick": {"s_bar": {"move": 0.11918252379332638},
                         "profile": {"kind": "ramp", "mode": "move", "t_start": 0.0, "t_end": 1e-6, "alpha_end": 1.0}},
            "target": {"s": [0.23219777791819574]},
        },
        ".",
        source="move_hold",
    )  # fmt: skip


def test_default_rule_stops_short_of_the_holding_edge_and_says_so() -> None:
    """Acceptance case 120: the edge rule lets the arm fall; the default stops on the path before joint 1 runs out
    of holding torque, at rest, and reports joint 1 (before the ends were planned near rest too, the path crept on
    at V_PLAN s_bar with joint 1 at its bound and the arm fell, 1898 mm off the path)."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = hold_scenario()
    edge = judge(run_scenario(scenario, rule="edge"), scenario)
    assert edge.runaway
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.target_reachable is False and v.stopped_at_edge and "joint 1" in v.edge
    assert v.max_deviation_mm < 1.5
    assert 0.0 < v.edge_s < 0.05


def acceptance_case(name: str, mode: str, duration: float, q: list, payload: float, s_bar: float, points: list,
                    target: float):
    """One case of the acceptance sweep as a scenario (h = 5e-5 s, a piecewise-linear stick in one mode)."""
    from harness.scenario import Scenario

    return Scenario.from_dict(
        {
            "name": name, "duration": duration, "step": 5e-5, "start": {"q": q},
            "parameters": {"m_payload": payload, "h_int": 5e-5},
            "joystick": {"s_bar": {mode: s_bar},
                         "profile": {"kind": "piecewise_linear", "mode": mode, "points": points}},
            "target": {"s": [target]},
        },
        ".",
        source=name,
    )  # fmt: skip


def tilt_scenario():
    """Acceptance case 410: Move -0.34 m at s_bar = 0.68 m/s, 111 kg, the stick ramped to full over 0.44 s, held
    and released, from q = (0.848, 0.831, 1.211), where joint 3 holds 370 of its 412 N m bound: the arm's
    acceleration drags joint 3 ahead of the path at its bound and the panel tilts (joint 2 leaves its range after
    -0.17 m)."""
    return acceptance_case(
        "move_tilt", "move", 4.388, [0.8480630018712182, 0.8305677133448469, 1.2110105670293771], 110.64316444213073,
        0.6837432905906534, [[0.0, 0.0], [0.4418, -1.0], [2.9457, -1.0], [3.3875, 0.0]], -0.34276831355770226,
    )  # fmt: skip


def swing_scenario():
    """Acceptance case 464: Move -0.065 m at s_bar = 0.53 m/s, 111 kg, the stick to full in 22 ms, released after
    0.71 s and pressed again, from q = (1.018, 0.953, 0.852).  Joint 1's effort passes its reserve in the start's
    first swing, while the path speeds up, and the loops' swing grows from 84 to 291 N m per unit of path
    acceleration on the way."""
    return acceptance_case(
        "move_swing", "move", 2.6919, [1.0178771725682234, 0.9529714293809477, 0.8515739509130962],
        111.12066105260092, 0.5253052931699134,
        [[0.0, 0.0], [0.022124837325557964, -1.0], [0.7069955074251891, -1.0], [0.7069965074251892, 0.0],
         [1.0069965074251892, 0.0], [1.0069975074251891, -1.0], [1.6918681775248203, -1.0],
         [1.6918691775248202, 0.0]],
        -0.06474236103680342,
    )  # fmt: skip


def roomy_scenario():
    """Traversal case 363: Lift 0.064 m at s_bar = 1.44 m/s, 19 kg, the stick stepped to full, from
    q = (1.169, 0.778, 1.108), where every joint holds less than 70 % of its bound."""
    return acceptance_case(
        "lift_roomy", "lift", 2.1331, [1.1692948247940866, 0.7778084035614099, 1.107937204734216],
        19.031493307949955, 1.4352078337379777,
        [[0.0, 0.0], [1e-06, 1.0], [1.1330979026096344, 1.0], [1.1330989026096345, 0.0]], 0.06367390575720266,
    )  # fmt: skip


def overshoot_scenario():
    """Traversal case 139: Move 0.137 m at s_bar = 0.56 m/s, 48 kg, the stick stepped to full, from
    q = (0.842, 0.897, 0.790).  Joint 1's effort rises as the path brakes (m_1 = -82 N m s^2/m), from ~510 N m;
    the loops' swing reads 92 N m per unit change of the path acceleration, their overshoot 36."""
    return acceptance_case(
        "move_overshoot", "move", 1.0, [0.8421789164666823, 0.8974587893597362, 0.7900267496563909],
        48.18063421586743, 0.5606084709048879, [[0.0, 0.0], [1e-06, 1.0], [1.0, 1.0]], 0.1371108998181112,
    )  # fmt: skip


def stale_slope_scenario():
    """Acceptance case 48: Move 0.138 m at s_bar = 1.42 m/s, 71 kg, the stick ramped to full over 0.35 s, from
    q = (0.760, 0.861, 0.663).  Along the ramp x, s and sd grow together and the slope fit reads joint 1's slope as
    -38 N m s^2/m where it was -101 (and grows to -90..-144 as the path brakes)."""
    return acceptance_case(
        "move_stale", "move", 1.6, [0.7596254761315419, 0.8611083326796014, 0.6626429505600665], 70.88066735841053,
        1.416569873493291, [[0.0, 0.0], [0.34721876696439397, 1.0], [1.6, 1.0]], 0.1381322300376604,
    )  # fmt: skip


def chatter_scenario():
    """Acceptance case 248: Slide -0.158 rad at s_bar = 0.94 rad/s, 43 kg, from q = (0.410, 1.066, 0.250), the stick
    pressed to full over 0.12 s, held, released at 0.87 s, pressed again at 1.17 s and released at 1.92 s (the
    release_press family)."""
    return acceptance_case(
        "slide_chatter", "slide", 2.92375, [0.41021448570225655, 1.0660516993472824, 0.24979068905891205],
        42.94617904582537, 0.9425480367902203,
        [[0.0, 0.0], [0.1205767965658163, -1.0], [0.8721559892431751, -1.0], [0.8721569892431751, 0.0],
         [1.1721569892431751, 0.0], [1.172157989243175, -1.0], [1.9237371819205338, -1.0],
         [1.9237381819205337, 0.0]],
        -0.15808364943687536,
    )  # fmt: skip


def fixed_1ms_scenario():
    """lift_1ms.toml (h = 1 ms) with its fixed tuned gains (gains/tuned_1ms.toml) for 1.2 s: joint 1 cruises at its
    bound, this sample's share falls below 1 and no hard stop starts (with one, 8.2 mm off the path;
    tests/test_tuning.py::test_lift_1ms_with_the_fixed_tuned_gains holds it to 3.6)."""
    from harness.scenario import Scenario, read_gains, shipped

    gains = read_gains(shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")
    return Scenario.load(shipped("lift_1ms")).with_overrides(pid=gains, duration=1.2)


def heavy(scenario, payload: float):
    """The scenario with the glass mass set to ``payload`` (kg)."""
    return scenario.with_overrides(parameters={**scenario.parameters, "m_payload": payload})


def lift_back_scenario():
    """lift_fast (Lift 0.3 m at s_bar = 1 m/s, 80 kg, the stick to full in 50 ms) with the stick held at full until
    0.7 s, then pushed to full back for 0.5 s and released: a hard stop at the target, and from that rest back
    again."""
    return acceptance_case(
        "lift_back", "lift", 1.8, [1.0, 0.75, 0.5708], 80.0, 1.0,
        [[0.0, 0.0], [0.05, 1.0], [0.7, 1.0], [0.8, -1.0], [1.3, -1.0], [1.35, 0.0]], 0.3,
    )  # fmt: skip


def test_default_rule_keeps_the_loops_swing_off_a_wrist_at_its_bound() -> None:
    """Acceptance case 410: under the edge rule joint 3 sits at its bound 90 % of the run and the arm runs away;
    the default, its path accelerations scaled to the swing it measured, saturates joint 3 less than 5 % of the
    time and stops on the path at the kinematic edge."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = tilt_scenario()
    rec = run_scenario(scenario, rule="edge")
    assert judge(rec, scenario).runaway and rec["sat3"].mean() > 0.5
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.stopped_at_edge and "joint 2" in v.edge
    assert rec["sat3"].mean() < 0.05


def reversal_scenario():
    """Acceptance case 473: Slide at s_bar = 1.49 rad/s, 61 kg, from q = (1.036, 0.744, 0.602), the stick at -1
    for 0.83 s, reversed to +1 for 0.83 s and released; joint 3 leaves its range at s = 0.494 rad, which the path
    reaches while braking, joint 3 holding ~250 of its 412 N m."""
    return acceptance_case(
        "slide_reversal", "slide", 2.76465, [1.0360607074441528, 0.7440519866191214, 0.6017886868410487],
        60.60162557686606, 1.4947627508205663,
        [[0.0, 0.0], [0.044421800222717134, -1.0], [0.871211191390964, -1.0], [0.9156329916136812, 1.0],
         [1.742422382781928, 1.0], [1.7646332828932867, 0.0]],
        -0.32564840618775115,
    )  # fmt: skip


def test_default_rule_stops_at_the_kinematic_edge_when_its_share_falls_near_rest() -> None:
    """Acceptance case 473: the rate share, set again as the path came near rest, fell and slowed the braking
    from 0.74 to 0.33 rad/s^2 4 mrad before the kinematic edge; the path ran 1.7 mrad past it and joint 3 into its
    end stop.  The path now keeps the deceleration stopping at the edge needs and stands on it."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = reversal_scenario()
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.stopped_at_edge and "joint 3" in v.edge
    assert rec["s"].max() - v.edge_s < 1e-4


def creep_scenario():
    """Acceptance case 43, its first press: Move 0.33 m at s_bar = 0.24 m/s, 129 kg, the stick ramped to full over
    0.46 s and held, from q = (0.535, 0.790, 1.222), where joint 1 holds 965 of its 1000 N m; the target is beyond
    where joint 1 can hold the arm."""
    return acceptance_case(
        "move_creep", "move", 1.5, [0.5353962643676416, 0.7896844095497082, 1.2216800222989745], 128.92463061891152,
        0.23833592921511706, [[0.0, 0.0], [0.4592944471001548, 1.0], [1.5, 1.0]], 0.32739050031661676,
    )  # fmt: skip


def test_default_rule_learns_its_slopes_before_it_speeds_up_near_a_bound() -> None:
    """Acceptance case 43: a constant A_PROBE never excited the slope fit, the path reached 0.36 s_bar with no
    braking lines, braked at its holding end with joint 1 at its bound, and the arm fell (1914 mm).  Held to
    V_PROBE s_bar until the slopes are known, it stops at its holding edge, joint 1 reported; the edge rule, which
    does not see the holding edge, runs away."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = creep_scenario()
    assert judge(run_scenario(scenario, rule="edge"), scenario).runaway
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.stopped_at_edge and "joint 1" in v.edge


def test_default_rule_brakes_hard_toward_a_target_it_has_room_for() -> None:
    """lift_fast (Lift 0.3 m at s_bar = 1 m/s, 80 kg): braking at the edge rule's 2 m/s^2 took 0.44 s of the
    0.695 s the path needed to reach its target and rest.  Braking toward the target as hard as every joint's room
    and the loops' overshoot allow (step 8 of harness/generators/adaptive.py), and speeding up at up to
    TIGHT_MAX = 3 times the edge rule's rate, it is there within 1.3 times the time-optimal traversal (0.377 s,
    tests/test_optimal.py; 1.85 times on the fourth pass, 1.34 with TIGHT_MAX 2), decelerating at more than twice
    the edge rule's A_BRAKE, no joint saturated."""
    from harness.generators.repaired import A_BRAKE
    from harness.master import run_scenario
    from harness.scenario import Scenario, shipped
    from harness.verdict import judge

    scenario = Scenario.load(shipped("lift_fast"))
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.time_to_target <= 1.3 * 0.377
    assert np.diff(rec["sd"]).min() / scenario.step < -2.0 * A_BRAKE
    assert not any(rec[f"sat{i}"].any() for i in (1, 2, 3))


def test_default_rule_brakes_hard_after_a_joint_lagged_at_its_bound() -> None:
    """lift_fast at 130 kg: joint 1 comes within its reserve of the bound while the path speeds up (a lagging
    joint, eq. 6), not while it cruises.  A rule that starts no hard stop after any effort at its reserve braked at
    the edge rule's 2 m/s^2 and reached the target after 0.817 s, 1.57 times the time-optimal traversal (0.520 s,
    tests/test_optimal.py).  Judging the room for the swing from the efforts of each sample instead, it brakes at
    step 8's deceleration and is there within 1.35 times the bound (0.653 s), no joint saturated while it brakes."""
    from harness.generators.adaptive import RESERVE
    from harness.generators.repaired import A_BRAKE
    from harness.master import run_scenario
    from harness.plant import start_values
    from harness.scenario import Scenario, shipped
    from harness.verdict import judge

    scenario = heavy(Scenario.load(shipped("lift_fast")), 130.0)
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    start = start_values(scenario.resolved_model_description())
    lo, hi = start["tau_min[1]"], start["tau_max[1]"]
    sdd = np.gradient(rec["sd"], scenario.step)
    near = rec["tau1"] >= hi - RESERVE * (hi - lo)
    assert np.any(near & (sdd > 0.0)), "joint 1 should come within its reserve while the path speeds up"
    assert v.time_to_target <= 1.35 * 0.520
    assert np.diff(rec["sd"]).min() / scenario.step < -2.0 * A_BRAKE
    # and no joint saturates while the path brakes (from its top speed until rest): braking harder while the loops
    # still swung from the last change of the deceleration drove joint 1 to both its bounds and joint 3 to its own
    braking = (np.arange(len(rec)) > np.argmax(rec["sd"])) & (rec["sd"] > 0.0)
    assert not any(rec[f"sat{i}"][braking].any() for i in (1, 2, 3))


def test_default_rule_starts_no_hard_stop_the_swing_has_outgrown() -> None:
    """Acceptance case 464 (:func:`swing_scenario`): the share set at rest (2, from a swing of 84 N m per unit) said
    every joint had room; by the time the path neared its target the swing had grown to 291 and this sample's share
    was 0.64.  A hard stop started on the share at rest alone drove joint 3 into its bound and joint 1 from 925 to
    -1000 N m, the saturated joint stopped the path at once 32 mm short, and the arm, held there at joint 3's bound,
    crept on too slowly to reach the target in the run.  Started only where this sample's share is at least 1 too,
    the path reaches the target within 0.5 s."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = swing_scenario()
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.target_reached and v.time_to_target < 0.5


def test_default_rule_starts_at_the_edge_rate_where_every_joint_has_room() -> None:
    """Traversal case 363 (:func:`roomy_scenario`), where the share judged from the room alone is 1: the path
    speeds up at the edge rule's rate, 2 m/s^2, from the start instead of at A_PROBE = 0.5 until the slopes are
    learned.  20 ms in, it is at 0.0385 m/s (0.010 at A_PROBE, 0.040 at 2 m/s^2), and at its target after 0.225 s
    (0.240 s starting at A_PROBE)."""
    from harness.generators.adaptive import A_PROBE
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = roomy_scenario()
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert rec["sd"][round(0.02 / scenario.step)] > 3.0 * A_PROBE * 0.02
    assert v.time_to_target < 0.235


def test_the_overshoot_counts_what_the_loops_carry_the_effort_beyond_both_levels() -> None:
    """After a change of the path acceleration from 0 to 2 the efforts lag for two samples, then go past the levels
    they settle at (joint 1 by 50 N m, joint 2 by 40).  The swing (the farthest tau_i - m_i x got from where it
    settled; no slope is known yet, so m_i = 0) counts the lag too: the whole change of 300 N m, per unit of the
    step.  The overshoot counts only what went beyond both the effort before the change and the one after."""
    from harness.generators.adaptive import SETTLE_SAMPLES, Margins

    y0, y1 = (500.0, 800.0, 0.0), (800.0, 500.0, 0.0)
    est = Margins(1e-3)
    est.start(y0, 0.0)
    est.update(0.0, y0, 0.0, None)
    response = [y0, y0, (850.0, 460.0, 0.0), (840.0, 480.0, 0.0)] + [y1] * SETTLE_SAMPLES
    for y in response:
        est.update(2.0, y, 0.0, None)
    assert est.swing == pytest.approx([150.0, 150.0, 0.0])
    assert est.overshoot == pytest.approx([25.0, 20.0, 0.0])


def test_the_wait_for_the_loops_ends_once_they_have_settled() -> None:
    """Step 11: after a change of the path acceleration the slope fit and the swing's measure wait SETTLE_SAMPLES
    for the loops to settle; where the rule lets them (roomy), the wait ends once every effort has been calm
    (each change per sample at most SETTLE_TOL of its largest since the change) SETTLE_RUN samples in a row, after
    SETTLE_MIN at least.  Efforts that settle in four samples are measured after SETTLE_MIN, and the slope is fitted
    from that sample on (after SETTLE_SAMPLES, from the next one); efforts still ringing are not, and neither are
    settled ones without roomy."""
    from harness.generators.adaptive import SETTLE_MIN, SETTLE_RUN, SETTLE_SAMPLES, Margins

    y0, y1 = (500.0, 800.0, 0.0), (800.0, 500.0, 0.0)
    settling = [y0, (700.0, 600.0, 0.0), (850.0, 460.0, 0.0), (810.0, 490.0, 0.0)] + [y1] * SETTLE_SAMPLES
    ringing = [(800.0 + 40.0 * (-1.0) ** k, 500.0, 0.0) for k in range(SETTLE_SAMPLES)]

    def run(response, early: bool) -> list[tuple[bool, bool]]:
        est = Margins(1e-3)
        est.roomy = early
        est.start(y0, 0.0)
        est.update(0.0, y0, 0.0, None)
        seen = []
        for y in response:
            est.update(2.0, y, 0.0, None)
            seen.append((est.swing is not None, est.m is not None))
        return seen

    early = run(settling, True)
    assert SETTLE_MIN >= 4 + SETTLE_RUN  # calm from the fifth sample on: the least wait binds
    assert early.index((True, True)) == SETTLE_MIN - 1  # the swing measured after SETTLE_MIN samples, and the
    assert (True, False) not in early  # slope fitted from that calm sample on
    late = run(settling, False)
    assert late.index((True, False)) == SETTLE_SAMPLES - 1
    assert late.index((True, True)) == SETTLE_SAMPLES
    assert run(ringing, True).index((True, False)) == SETTLE_SAMPLES - 1


def test_default_rule_speeds_up_within_every_joints_room_and_ramps_it_in(geom) -> None:
    """Step 9 by hand: speeding up at a in direction d moves tau_i from r_i by d m_i a; each joint allows its room
    to its reserve (RESERVE of its range) over the largest slope fitted, the path the least of them, up to A_HARD,
    both ways at rest.  And the ramp: stepped at once up to its floor (the edge rule's 2 m/s^2, or STEP_SHARE of the
    room), then from the path acceleration now up by at most JERK per second and by the distance to the rate asked
    for over T_RAMP."""
    from harness.generators.adaptive import A_HARD, BLOCK, JERK, RESERVE, T_RAMP, Adaptive
    from harness.kinematics import forward
    from harness.primitives import make_primitive

    prim = make_primitive("lift", geom, forward(geom, (1.0, 0.75, 0.5708)))
    rule = Adaptive(prim, 1.0, 5e-5, (-0.3, 0.3), tau_min=(-1000.0, -3000.0, -400.0), tau_max=(1000.0, 3000.0, 400.0))
    m, m_peak, r = (48.0, -72.0, 0.5), (50.0, 80.0, 0.5), (561.0, 860.0, 390.0)
    up = min((1000.0 - RESERVE * 2000.0 - 561.0) / 50.0, (860.0 + 3000.0 - RESERVE * 6000.0) / 80.0)
    down = min((561.0 + 1000.0 - RESERVE * 2000.0) / 50.0, (3000.0 - RESERVE * 6000.0 - 860.0) / 80.0)
    assert rule._room_rate(m, m_peak, r, 0.5) == pytest.approx(up)  # joint 1: 409 N m over 50
    assert rule._room_rate(m, m_peak, r, -0.5) == pytest.approx(min(down, A_HARD))  # A_HARD binds
    assert rule._room_rate(m, m_peak, r, 0.0) == pytest.approx(up)
    # joint 3, within its reserve, does not limit it while its slope is below M_MIN of its range; above, it would
    assert rule._room_rate((48.0, -72.0, 5.0), (50.0, 80.0, 5.0), r, 0.5) < 0.0

    assert rule._ramp(1.5, 1.0, 2.0) == 1.5  # up to the floor (here the edge rule's rate) at once
    assert rule._ramp(2.15, 0.0, 2.0) == pytest.approx(2.0 + 0.15 * BLOCK / T_RAMP)  # from it, by the distance / T_RAMP
    assert rule._ramp(20.0, 0.0, 2.0) == pytest.approx(2.0 + JERK * BLOCK)  # and by at most JERK
    assert rule._ramp(20.0, 5.0, 2.0) == pytest.approx(5.0 + JERK * BLOCK)  # from the path acceleration now
    assert rule._ramp(5.5, 5.0, 2.0) == pytest.approx(5.0 + 0.5 * BLOCK / T_RAMP)
    assert rule._ramp(4.0, 5.0, 2.0) == 4.0  # never held above the rate asked for
    assert rule._ramp(20.0, 0.0, 8.0) == pytest.approx(8.0 + JERK * BLOCK)  # a floor of STEP_SHARE of the room


def test_default_rule_makes_one_change_of_the_path_acceleration_at_a_time(geom) -> None:
    """Step 10 by hand: with the share set at rest below 1 (here 0.5: changes of 1 m/s^2), the next path
    acceleration stays within share A_RATE of the settled one, x_ref (a low-pass of the last, T_XREF): from a settled
    speed-up at 1 m/s^2 the path may coast but not slow down; once it coasts the slowing down opens up as x_ref
    decays.  Not with the share at 1 or more, not in a hard stop, not where the braking toward the end is due."""
    from harness.generators.adaptive import BLOCK, T_XREF, Adaptive
    from harness.kinematics import forward
    from harness.primitives import make_primitive

    prim = make_primitive("lift", geom, forward(geom, (1.0, 0.75, 0.5708)))
    h = 5e-5

    def rule_after(x_settled: float, x: float, share: float = 0.5, hard: float = 0.0, near: bool = False):
        rule = Adaptive(prim, 1.0, h, (-0.3, 0.3), tau_min=(-1000.0, -3000.0, -400.0), tau_max=(1000.0, 3000.0, 400.0))
        rule._share, rule._hard, rule._env_near, rule._x_ref = share, hard, near, x_settled
        rule.set_rates(2.0, 2.0, 2.0, 2.0)
        rule._settle_window(x)
        return rule

    rule = rule_after(1.0, 1.0)
    assert rule._x_ref == 1.0
    assert rule._dv_down == 0.0 and rule._dv_up == pytest.approx(2.0 * h)  # no slowing down yet; up to 2 m/s^2
    rule = rule_after(1.0, 0.0)  # one sample coasting
    k = 1.0 - math.exp(-BLOCK / T_XREF)
    assert rule._x_ref == pytest.approx(1.0 - k)
    assert rule._dv_down == pytest.approx(k * h)  # slowing down opens up as x_ref decays
    rule = rule_after(-0.5, -0.5)  # braking at 0.5: speeding up again by at most 0.5
    assert rule._dv_up == pytest.approx(0.5 * h) and rule._dv_down == pytest.approx(1.5 * h)
    for free in (rule_after(1.0, 1.0, share=1.0), rule_after(1.0, 1.0, hard=3.0), rule_after(1.0, 1.0, near=True)):
        assert free._dv_down == pytest.approx(2.0 * h) and free._dv_up == pytest.approx(2.0 * h)


def test_default_rule_does_not_chatter_at_a_joints_reserve() -> None:
    """Acceptance case 248 (:func:`chatter_scenario`): joint 1 holds ~950 of its 1000 N m, share 0.55 (changes of
    1.1 rad/s^2).  Before step 10 the path acceleration chattered between speeding up at 1.1 and slowing down at 0.55
    as joint 1 touched its reserve (changes of 1.6), and at 0.5 s joints 1 and 3 reached their bounds: 10.5 mm off
    the path.  With each change settled before the next, within 0.05 mm (0.006), at rest, at its target."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = chatter_scenario()
    v = judge(run_scenario(scenario), scenario)
    assert v.passed, v.failures
    assert v.max_deviation_mm < 0.05


def test_default_rule_is_within_the_time_optimal_bound_on_the_lift_case() -> None:
    """The issue's Lift case, lift_fast at 80 kg (bound 0.377 s, README "optimal" table): within 1.2 times the bound
    (0.443 s; 0.474 s before step 9).  The speed-up beyond STEP_SHARE of the room (and beyond the edge rule's 2
    m/s^2) is ramped in, by at most JERK per second, it reaches 6 m/s^2 (the seventh pass stepped to 4 and 6), and
    no joint comes within its reserve while the path speeds up: stepped at once, the first request carried joint 1
    from 561 to 949 N m for a level of 754."""
    from harness.generators.adaptive import BLOCK, JERK, RESERVE
    from harness.master import run_scenario, tau_bounds
    from harness.plant import Plant
    from harness.scenario import Scenario, shipped
    from harness.verdict import judge

    scenario = Scenario.load(shipped("lift_fast"))
    assert scenario.parameters["m_payload"] == 80.0
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.time_to_target <= 1.2 * 0.377
    n = round(BLOCK / scenario.step)
    x = np.diff(rec["sd"][::n]) / BLOCK  # the path acceleration over each millisecond
    assert x.max() > 6.0
    rise = np.diff(x)[x[:-1] >= 2.0]
    assert rise.max() <= JERK * BLOCK + 1e-9
    with Plant(parameters=dict(scenario.fmu_parameters())) as plant:
        lo, hi = tau_bounds(plant)
    speeding = np.flatnonzero(np.diff(rec["sd"]) > 0.0)
    for i in range(3):
        keep = RESERVE * (hi[i] - lo[i])
        tau = rec[f"tau{i + 1}"][speeding + 1]
        assert tau.max() < hi[i] - keep and tau.min() > lo[i] + keep


def test_default_rule_brakes_within_the_loops_overshoot_not_their_swing() -> None:
    """Traversal case 139 (:func:`overshoot_scenario`): step 8 counted the loops' swing on top of the braking's own
    change of the effort, and with the lag the swing also counts (92 N m per unit for joint 1, where the efforts go
    36 beyond their levels) it braked at 2.2 m/s^2 and reached the target after 0.468 s (the bound is 0.325 s,
    traversal sweep).  Counting the overshoot, it brakes at 2.8-2.9, no joint saturated, and is there within
    0.455 s (0.437)."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = overshoot_scenario()
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.time_to_target < 0.455
    assert np.diff(rec["sd"]).min() / scenario.step < -2.5
    assert not any(rec[f"sat{i}"].any() for i in (1, 2, 3))


def test_default_rule_brakes_hard_by_the_largest_slope_it_has_fitted() -> None:
    """Acceptance case 48 (:func:`stale_slope_scenario`): braking hard (step 8, KAPPA_HARD = 0.8) by the latest
    fitted slope of joint 1, -38 N m s^2/m where the braking needs -90 and more, the path started braking late, at
    4.1 m/s^2; joint 1 saturated and the arm ran away (1680 mm).  By the largest slope fitted since the slopes were
    learned, it reaches the target, on the path."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = stale_slope_scenario()
    v = judge(run_scenario(scenario), scenario)
    assert v.passed, v.failures
    assert v.target_reached and not v.runaway


def test_default_rule_keeps_the_hard_braking_it_relies_on() -> None:
    """Acceptance case 200: Slide -0.059 rad at s_bar = 1.14 rad/s, 91 kg, the stick stepped to full, from
    q = (0.568, 0.757, 1.506), where joint 3 holds 335 of its 412 N m.  The path ran on toward the target planning
    to brake at 7.6 rad/s^2 (step 8 of harness/generators/adaptive.py); then joint 3's effort came within its
    reserve in the braking's first swing, and a rule that started no hard stop after that left the path 0.016 rad from
    the target at 0.42 rad/s with 2 rad/s^2 to stop in: it ran past and into an end stop.  Kept once the path
    relies on it, the braking stops it at the target, within 0.35 s (0.378 s braking at the edge rule's 2
    rad/s^2).  At its target neither the run nor the generator reports an edge."""
    from harness.master import run_scenario
    from harness.verdict import judge

    scenario = acceptance_case(
        "slide_hard_stop", "slide", 2.1556, [0.5675027698965583, 0.7573871586802741, 1.5063348919200799],
        91.24784988861376, 1.1445585722217408,
        [[0.0, 0.0], [1e-06, -1.0], [1.1555682288290758, -1.0], [1.155569228829076, 0.0]], -0.05935193510436665,
    )  # fmt: skip
    rec = run_scenario(scenario)
    v = judge(rec, scenario)
    assert v.passed, v.failures
    assert v.target_reached and v.time_to_target < 0.35
    assert rec.segments[-1].edge is None and not v.stopped_at_edge


@pytest.mark.parametrize(
    "name",
    [
        "lift_abrupt", "move_abrupt", "slide", "slide_abrupt", "move_edge", "move_hold", "move_tilt", "slide_reversal",
        "move_creep", "lift_fast", "lift_back", "lift_fast_130", "move_swing", "lift_roomy", "lift_1ms_fixed",
        "move_overshoot", "slide_chatter",
    ],
)
def test_default_rule_is_bit_identical_to_its_plain_version(name: str) -> None:
    """The fast default rule's (s, sd, i*) equal the plain version's bit for bit, fed the same measurements (the
    run's q, qd, the saturation flags the FMU reported after the step before and the efforts applied over it)."""
    from harness.generators import DEFAULT_GENERATOR
    from harness.generators.reference import PlainAdaptive
    from harness.master import run_scenario, tau_bounds
    from harness.plant import Plant
    from harness.scenario import Scenario, shipped

    assert DEFAULT_GENERATOR == "adaptive"
    scenarios = {
        "move_edge": lambda: edge_scenario(-0.1),
        "move_hold": hold_scenario,
        "move_tilt": tilt_scenario,
        "slide_reversal": reversal_scenario,
        "move_creep": creep_scenario,
        "lift_back": lift_back_scenario,
        "lift_fast_130": lambda: heavy(Scenario.load(shipped("lift_fast")), 130.0),
        "move_swing": swing_scenario,
        "lift_roomy": roomy_scenario,
        "lift_1ms_fixed": fixed_1ms_scenario,
        "move_overshoot": overshoot_scenario,
        "slide_chatter": chatter_scenario,
    }
    scenario = scenarios[name]() if name in scenarios else Scenario.load(shipped(name))
    rec = run_scenario(scenario)
    # The saturated branch is exercised too (the Move to the edge brakes without saturating: the kinematic end;
    # slide.toml no longer saturates since the braking plans with the loops' swing kept free, slide_abrupt does;
    # case 120, move_hold, no longer since the path accelerations are held to the swing, move_tilt does; case 473,
    # slide_reversal, brakes at its edge without saturating and runs the share's near-rest braking; lift_fast brakes
    # hard toward its target without saturating and learns its slopes again at rest there; at 130 kg joint 1 comes
    # within its reserve while speeding up and a hard stop starts all the same; case 464, move_swing, does not
    # start one: the swing outgrew the share set at rest; lift_roomy starts at the edge rule's rate and ends its
    # waits for the loops once they have settled, step 11; lift_1ms_fixed cruises with joint 1 at its bound and
    # starts none; case 248, slide_chatter, makes one change of its path acceleration at a time and coasts before it
    # brakes, step 10, and no longer saturates).
    unsaturated = ("move_edge", "slide", "move_hold", "slide_reversal", "lift_fast", "lift_back", "lift_fast_130",
                   "lift_roomy", "move_overshoot", "slide_chatter")  # fmt: skip
    assert name in unsaturated or any(rec[f"sat{i}"].any() for i in (1, 2, 3))
    with Plant(parameters=dict(scenario.fmu_parameters())) as plant:
        lo, hi = tau_bounds(plant)
    sat = [tuple(bool(rec[f"sat{i}"][k]) for i in (1, 2, 3)) for k in range(len(rec))]
    tau = [(rec["tau1"][k], rec["tau2"][k], rec["tau3"][k]) for k in range(len(rec))]
    planned = False
    for j, seg in enumerate(rec.segments):
        plain = PlainAdaptive(seg.primitive, scenario.joystick.s_bar[seg.mode], scenario.step, scenario.path_range(j),
                              tau_min=lo, tau_max=hi)  # fmt: skip
        for k in range(seg.start, seg.stop):
            q = (rec["q1"][k], rec["q2"][k], rec["q3"][k])
            qd = (rec["qd1"][k], rec["qd2"][k], rec["qd3"][k])
            before = (tau[k - 1], sat[k - 1]) if k else ((0.0, 0.0, 0.0), (False, False, False))
            got = plain.step(float(rec["alpha"][k]), q, qd, before[1], before[0])
            assert got == (rec["s"][k], rec["sd"][k], int(rec["i_star"][k])), f"step {k}"
            planned = planned or plain.brake_up < 2.0 or plain.brake_down < 2.0
    # The learned plan lowered the braking at some step, so that branch is compared too (the Move to the kinematic
    # edge and the light Lift have room to spare and brake at the edge rule's rate or harder throughout).
    assert planned or name in ("move_edge", "lift_roomy")
