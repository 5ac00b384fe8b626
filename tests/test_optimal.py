"""The time-optimal reference (harness/optimal.py): the TOPP-RA wrapper against closed forms, the FMU's Lift case
against the figures of the issue that asked for it (and its profile checked on the FMU itself, friction included),
paths the arm cannot take, and ``wallmo optimal``."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main as wallmo
from harness.generators import GENERATORS
from harness.optimal import (
    NoTargetError,
    OptimalTraversal,
    SampledPath,
    ToppraMissingError,
    optimal_traversal,
    parametrize,
)
from harness.scenario import Scenario
from harness.tuning.linearise import Linearizer

START = (1.0, 0.75, 0.5708)
"""A pose with the panel vertical where the arm holds 0-130 kg (harness/scenarios/lift_payload.toml)."""


def _case(mode: str = "lift", s: float = 0.3, payload: float = 80.0, s_bar: float = 1.0, **extra: object) -> Scenario:
    data: dict[str, object] = {
        "name": f"{mode}_{s:g}",
        "duration": 1.0,
        "step": 5e-5,
        "start": {"q": list(START)},
        "parameters": {"m_payload": payload, "h_int": 5e-5},
        "joystick": {"s_bar": {mode: s_bar}, "profile": {"kind": "constant", "mode": mode, "alpha": 1.0}},
        "target": {"s": s},
    }
    data.update(extra)
    return Scenario.from_dict(data)


@pytest.fixture(scope="module")
def lin() -> Iterator[Linearizer]:
    lin = Linearizer()
    yield lin
    lin.close()


@pytest.fixture(scope="module")
def lift80(lin: Linearizer) -> OptimalTraversal:
    return optimal_traversal(_case(), linearizer=lin)


# ---- the wrapper against closed forms --------------------------------------------------------------------------


def _line(d: float, n: int = 200) -> SampledPath:
    """A straight line of length d in one coordinate, q = u."""
    u = np.linspace(0.0, d, n + 1)
    return SampledPath(u, u, np.ones_like(u), np.zeros_like(u))


@pytest.mark.parametrize(
    ("v", "regime"), [(0.5, "the speed limit is reached"), (5.0, "the speed limit is not reached")]
)
def test_a_point_mass_on_a_line_takes_the_bang_bang_time(v: float, regime: str) -> None:
    """A unit mass, |tau| <= F, |sd| <= v over d: accelerate at a = F, cruise at v if it gets there, brake at a.
    Rest to rest that takes d/v + v/a when v^2/a < d, else 2 sqrt(d/a)."""
    d, F = 1.0, 2.0
    a = F / 1.0
    r = parametrize(_line(d), lambda q, qd, qdd: 1.0 * qdd, [-F], [F], v)
    assert r.ok, r.message
    exact = d / v + v / a if v * v / a < d else 2.0 * math.sqrt(d / a)
    assert r.time == pytest.approx(exact, rel=0.01), regime
    assert np.max(np.abs(r.sd)) <= v * (1 + 1e-12)
    assert r.sd[0] == r.sd[-1] == 0.0


def test_a_point_mass_lifted_against_gravity_accelerates_and_brakes_unequally() -> None:
    """tau = m (qdd + g) with |tau| <= F (the C(q) term of inv_dyn): up at F/m - g, braking at F/m + g, so the peak
    speed is sqrt(2 d a1 a2 / (a1 + a2)) and the time v_peak / a1 + v_peak / a2."""
    m, g, F, d = 1.0, 9.81, 20.0, 1.0
    r = parametrize(_line(d), lambda q, qd, qdd: m * (qdd + g), [-F], [F], 100.0)
    a1, a2 = F / m - g, F / m + g
    v_peak = math.sqrt(2 * d * a1 * a2 / (a1 + a2))
    assert r.time == pytest.approx(v_peak / a1 + v_peak / a2, rel=0.01)
    assert np.max(r.sd) == pytest.approx(v_peak, rel=0.01)


def test_bounds_that_cannot_hold_the_mass_give_no_parametrisation() -> None:
    """|tau| <= F < m g: the mass cannot even be held, TOPP-RA finds nothing, and the wrapper says so."""
    r = parametrize(_line(1.0), lambda q, qd, qdd: 1.0 * (qdd + 9.81), [-5.0], [5.0], 1.0)
    assert not r.ok and math.isnan(r.time) and r.message


# ---- the FMU's Lift -------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("payload", "issue"), [(0.0, 0.31), (80.0, 0.377), (130.0, 0.52)])
def test_lift_agrees_with_the_issues_toppra_figures(lin: Linearizer, payload: float, issue: float) -> None:
    """Lift 0.3 m from START at s_bar = 1 m/s: the issue measured 0.31 / 0.377 / 0.52 s with TOPP-RA."""
    r = optimal_traversal(_case(payload=payload), linearizer=lin)
    assert r.ok, r.reason
    assert r.time == pytest.approx(issue, rel=0.02)
    assert r.time <= r.time_conservative <= 1.01 * r.time


def test_the_time_has_converged_in_the_grid(lin: Linearizer, lift80: OptimalTraversal) -> None:
    half = optimal_traversal(_case(), linearizer=lin, gridpoints=lift80.gridpoints // 2)
    assert half.time == pytest.approx(lift80.time, rel=1e-4)


def test_the_conservative_profile_is_feasible_on_the_fmu_with_friction(lift80: OptimalTraversal) -> None:
    """At each gridpoint, with qd = q' sd and qdd = q' sdd + q'' sd^2 (the sdd of the interval before and of the one
    after it: TOPP-RA's interpolation scheme bounds both), the torque that the FMU needs for that acceleration
    WITH its friction lies within Table 3's bounds, and |sd| <= s_bar.  The torque comes from a separate instance
    with the FMU's own kf, tau = B^-1 (qdd - f(x, 0)) with B from fmi2GetDirectionalDerivative, and q'' from a
    second difference of q(s): independent of the module's inv_dyn.

    Tolerance 1e-5 of each bound (0.01 N m of 1000 N m): toppra's forward pass lowers each sd^2 by up to 1e-8 below
    the planned value (TINY), which moves an interval's sdd by 1e-8 / (2 ds) = 2.5e-6 m/s^2 at ds = 1 mm and the
    torque by M q' times that, < 1e-3 N m; q'' by the second difference is good to ~1e-7."""
    r = lift80
    scenario = _case()
    lo = np.array([-1000.0, -3600.0, -412.0])
    hi = -lo
    params = dict(scenario.fmu_parameters())
    own = Linearizer()
    try:
        kf = own.get([f"kf[{i}]" for i in (1, 2, 3)], params)
        assert min(kf) > 0.0  # friction really is on
        prim = r.primitive
        h = 1e-4
        sd = r.sd_conservative
        sdd = r.sdd(conservative=True)
        worst = np.zeros(3)
        for k, s in enumerate(r.s):
            q = np.array(prim.q_of_s(s))
            dq = np.array(prim.dq_ds(s))
            ddq = (np.array(prim.q_of_s(s + h)) - 2 * q + np.array(prim.q_of_s(s - h))) / h**2
            x = [*q, *(dq * sd[k])]
            f0 = own.f(x, (0.0, 0.0, 0.0), params)[3:]
            B = own.jacobian(x, (0.0, 0.0, 0.0), params)[1][3:]
            for j in (k - 1, k):
                if 0 <= j < len(sdd):
                    tau = np.linalg.solve(B, dq * sdd[j] + ddq * sd[k] ** 2 - f0)
                    worst = np.maximum(worst, np.maximum(tau / hi, tau / lo))
    finally:
        own.close()
    assert np.all(worst <= 1.0 + 1e-5), worst
    assert worst.max() > 0.999  # and time-optimal: some actuator works at its bound
    assert np.all(np.abs(r.sd) <= r.s_bar * (1 + 1e-12))
    assert np.all(np.abs(r.sd_conservative) <= r.s_bar * (1 + 1e-12))
    assert np.max(r.sd) == pytest.approx(r.s_bar, rel=1e-6)  # the 0.3 m Lift reaches the knob's speed
    assert r.peak_effort_conservative[0] <= 1.0 + 1e-5 < r.peak_effort[0]  # the bound's profile uses the margin


# ---- paths the arm cannot take ---------------------------------------------------------------------------------


def test_a_move_past_joint_2s_range_has_no_time(lin: Linearizer) -> None:
    """Move -0.1 m from START: q2 reaches q_min = 0.702 m after about -0.07 m."""
    r = optimal_traversal(_case(mode="move", s=-0.1), linearizer=lin)
    assert not r.ok and math.isnan(r.time) and math.isnan(r.time_conservative)
    assert "joint 2" in r.reason and "q_min" in r.reason
    at = float(r.reason.split("s = ")[1].split(":")[0])
    assert at == pytest.approx(-0.07, abs=1e-3)


def test_a_payload_the_arm_cannot_hold_has_no_time(lin: Linearizer) -> None:
    # START holds up to the rated 130 kg (the most the FMU accepts) with Table 3's 1000 N m; not with half of it.
    weak = {"m_payload": 130.0, "h_int": 5e-5, "tau_min[1]": -500.0, "tau_max[1]": 500.0}
    r = optimal_traversal(_case(parameters=weak), linearizer=lin)
    assert math.isnan(r.time) and "cannot hold" in r.reason and "joint 1" in r.reason


def test_a_segment_after_one_without_a_target_has_no_time(lin: Linearizer) -> None:
    schedule = {"kind": "schedule", "points": [[0.0, "move", 1.0], [0.4, "move", 0.0], [0.5, "lift", 0.0],
                                               [0.6, "lift", 1.0]]}  # fmt: skip
    scenario = _case(
        joystick={"s_bar": {"move": 0.1, "lift": 1.0}, "profile": schedule}, target={"s": [math.nan, 0.1]}
    )
    r = optimal_traversal(scenario, linearizer=lin)
    assert math.isnan(r.time) and "depends on the operator" in r.reason


def test_a_scenario_without_a_target_is_refused(lin: Linearizer) -> None:
    no_target = _case().with_overrides(s_target=None)
    with pytest.raises(NoTargetError, match="no target"):
        optimal_traversal(no_target, linearizer=lin)


def test_without_toppra_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "toppra", None)  # import toppra now raises ImportError
    with pytest.raises(ToppraMissingError, match=r"pip install '\.\[optimal\]'"):
        parametrize(_line(1.0), lambda q, qd, qdd: qdd, [-1.0], [1.0], 1.0)


# ---- wallmo optimal -------------------------------------------------------------------------------------------

_SCENARIO = """
name = "lift_short"
duration = 0.8
step = 5e-5

[start]
q = [1.0, 0.75, 0.5708]

[parameters]
m_payload = 80.0
h_int = 5e-5

[joystick]
s_bar = { lift = 1.0 }
profile = { kind = "step", mode = "lift", t_step = 0.0, alpha_after = 1.0 }

[target]
s = 0.2
"""


def test_wallmo_optimal_prints_the_bound_and_a_ratio_per_generator(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "lift_short.toml"
    path.write_text(_SCENARIO)
    assert wallmo(["optimal", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "bound" in out[0] and "conservative" in out[0]
    bound = float(out[0].split("bound ")[1].split(" s")[0])
    assert 0.1 < bound < 0.8
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]] for line in out[3:]}
    assert set(rows) == set(GENERATORS)
    reached = 0
    for rule, (time, ratio, verdict) in rows.items():
        if time != "not reached":
            reached += 1
            # the bound is a lower bound; "there" is 1.5 mm early, and that is worth a few ms at most
            assert float(ratio) == pytest.approx(float(time) / bound, abs=2e-3), rule
            assert float(ratio) > 0.97, rule
        assert verdict.startswith(("pass", "fail: "))
    assert reached >= 1


def test_wallmo_optimal_refuses_a_scenario_without_a_target(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "no_target.toml"
    path.write_text(_SCENARIO.replace("[target]\ns = 0.2\n", ""))
    assert wallmo(["optimal", str(path)]) == 2
    assert "no target" in capsys.readouterr().err


def test_wallmo_optimal_says_why_there_is_no_bound(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "too_far.toml"
    path.write_text(_SCENARIO.replace("s = 0.2", "s = 1.0"))
    assert wallmo(["optimal", str(path)]) == 1
    err = capsys.readouterr().err
    assert "no time-optimal bound" in err and "joint 2" in err
