"""The verdict on a run (harness/verdict.py): each check can fail, and it fails the runs the README says fail."""

from __future__ import annotations

import numpy as np
import pytest

from harness.master import run_scenario
from harness.plant import Plant
from harness.scenario import Scenario, shipped
from harness.verdict import ACCURACY, _asked, judge, reachable


@pytest.fixture(scope="module")
def lift() -> Scenario:
    return Scenario.load(shipped("lift"))


def test_the_repaired_lift_passes_and_the_nominal_one_fails(lift: Scenario) -> None:
    good = judge(run_scenario(lift), lift)
    assert good.passed, good.failures
    assert good.target_reached and good.target_asked and good.target_reachable
    assert 0.0 < good.time_to_target < lift.duration
    assert good.peak_effort1 == pytest.approx(1.0, abs=1e-9)  # joint 1 saturates (README)
    assert good.saturated_time1 > 0.0
    bad = judge(run_scenario(lift, rule="nominal"), lift)
    kinds = {f.split(":")[0] for f in bad.failures}
    assert {"off the path", "tracking", "moving", "target"} <= kinds
    assert bad.max_deviation_mm > 1e3 * ACCURACY


def test_the_paper_rule_on_lift_is_a_runaway_into_an_end_stop(lift: Scenario) -> None:
    v = judge(run_scenario(lift, rule="paper"), lift)
    assert v.runaway and v.end_stop
    assert not v.passed


def test_a_target_beyond_the_joint_range_is_not_reachable(lift: Scenario) -> None:
    assert reachable(lift) is True
    far = lift.with_overrides(s_target=(3.0,))
    assert reachable(far) is False
    heavy = lift.with_overrides(parameters={**lift.parameters, "m_payload": 130.0})
    assert reachable(heavy) is False  # within the joint ranges, but joint 1 cannot hold the rated 130 kg there


def test_time_to_target_is_measured_on_the_tool(lift: Scenario) -> None:
    """The time to target counts from the first stick deflection to the row from which the tool stays within
    1.5 mm of beta(s_target) and at rest: the same run started 0.2 s later reports the same time.  Run under the
    edge rule, whose path accelerations are fixed: the default scales its own by the efforts it finds at rest,
    and the arm's efforts 0.2 s after the start differ from those at the start by a fraction of a N m, which moves
    the default's time on lift.toml by 13 ms (0.855 and 0.868 s)."""
    from harness.joystick import Joystick, Ramp

    late = lift.with_overrides(
        duration=1.2,
        joystick=Joystick(Ramp(mode="lift", t_start=0.2, t_end=0.5, alpha_end=1.0), lift.joystick.s_bar),
    )
    a, b = judge(run_scenario(lift, rule="edge"), lift), judge(run_scenario(late, rule="edge"), late)
    assert b.time_to_target == pytest.approx(a.time_to_target, abs=2 * lift.step)


def test_following_the_stick_and_stopping_after_the_release() -> None:
    """Nominal (Fig. 6) is sd = alpha s_bar exactly, so it follows the stick with RMS 0 and stops dead at the
    release; the edge rule ramps sd at a_rate = 2 m/s^2, so it lags the stick and, released at speed v with no
    joint saturated (no glass: at 80 kg joint 1 saturates braking and the path runs on 11 % farther), runs on for
    v^2 / (2 a_rate) less the half step the discrete ramp saves."""
    from harness.generators import A_RATE

    abrupt = Scenario.load(shipped("lift_abrupt"))
    abrupt = abrupt.with_overrides(parameters={**abrupt.parameters, "m_payload": 0.0})
    nominal = judge(run_scenario(abrupt, rule="nominal"), abrupt)
    assert nominal.follow_rms == 0.0 and nominal.stop_distance == 0.0
    rec = run_scenario(abrupt, rule="edge")
    edge = judge(rec, abrupt)
    assert edge.follow_rms > 0.05
    release = int(np.flatnonzero(rec["alpha"] != 0.0)[-1]) + 1
    v = abs(rec["sd"][release - 1])
    assert v > 0.1 and not rec.data[release:, -3:].any()
    assert edge.stop_distance == pytest.approx(v * v / (2 * A_RATE) - v * abrupt.step / 2, rel=1e-6)


def test_asked_follows_the_operators_nominal_path() -> None:
    ds = 1e-3
    held = np.ones(400)
    assert _asked(held, ds, (-np.inf, 0.3), 0.3)
    assert not _asked(np.ones(200), ds, (-np.inf, 0.3), 0.3)  # released after 0.2
    assert not _asked(np.r_[np.ones(400), -np.ones(100)], ds, (-np.inf, 0.3), 0.3)  # reversed after
    assert _asked(-held, ds, (-0.3, np.inf), -0.3)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_a_reset_instance_runs_bit_for_bit_as_a_new_one(fmi_version: int) -> None:
    """Plant.reset (what a sweep's worker does between cases) gives the run a fresh instance gives, after a run
    with other parameters and one that ended in the error state."""
    a = Scenario.load(shipped("lift")).with_overrides(duration=0.1)
    b = Scenario.load(shipped("lift_payload")).with_overrides(duration=0.1)
    ref_a, ref_b = run_scenario(a, fmi_version=fmi_version), run_scenario(b, fmi_version=fmi_version)
    with Plant(fmi_version=fmi_version) as plant:
        assert np.array_equal(run_scenario(b, plant=plant).data, ref_b.data)
        assert np.array_equal(run_scenario(a, plant=plant).data, ref_a.data)
        with pytest.raises(Exception, match="m_payload"):
            plant.reset({"m_payload": -5.0})
        assert np.array_equal(run_scenario(b, plant=plant).data, ref_b.data)
