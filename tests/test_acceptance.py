"""Acceptance runs of the saturation-aware trajectory generation (Section 5.2, eqs. 6-10) on the shipped scenarios.

* Smooth (ramped) joystick, one scenario per primitive (lift, move, slide): an actuator saturates under the
  nominal generator (Fig. 6) inside the joint ranges (torque saturation, not an end stop) and the tool leaves the
  path by more than 5 mm; the repaired rule keeps it within 1.5 mm all the way and stops at the target, at rest.
* Abrupt joystick (*_abrupt): alpha stepped to full deflection, released at once, reversed, released.  The
  repaired rule keeps the tool within 1.5 mm and at rest after the final release.
* The paper's rule as printed (eqs. 6-10) fails on every one of them: the finding, kept visible here.

Each scenario is run once per generator (cached); docs/trajectory_generation.md tabulates the numbers.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from harness.master import Recording, run_scenario
from harness.scenario import Scenario, shipped

SMOOTH = ("lift", "move", "slide")
ABRUPT = ("lift_abrupt", "move_abrupt", "slide_abrupt")
ON_PATH = 1.5e-3  # m: the repaired rule's bound on the path deviation
OFF_PATH = 5e-3  # m: what counts as leaving the path
AT_REST = 1e-3  # rad/s, m/s: largest joint speed at the end of a run
RANGE_MARGIN = 0.05  # rad, m: every joint this far inside Table 3's range (no end stop)


@functools.cache
def scenario(name: str) -> Scenario:
    """The shipped scenario ``name`` (harness/scenarios/<name>.toml)."""
    return Scenario.load(shipped(name))


@functools.cache
def run(name: str, rule: str) -> Recording:
    """The shipped scenario ``name`` co-simulated with generator ``rule`` (once per session)."""
    return run_scenario(scenario(name), rule=rule)


def range_margin(name: str, rec: Recording) -> float:
    """The smallest distance of any joint to its limit (Table 3) over the run."""
    geom = scenario(name).geometry()
    return min(min(rec[f"q{i}"].min() - geom.q_min[i - 1], geom.q_max[i - 1] - rec[f"q{i}"].max()) for i in (1, 2, 3))


def speed_at_end(rec: Recording) -> float:
    """The largest joint speed in the last step."""
    return max(abs(rec[f"qd{i}"][-1]) for i in (1, 2, 3))


@pytest.mark.parametrize("name", SMOOTH)
def test_nominal_saturates_inside_ranges_and_leaves_path(name: str) -> None:
    rec = run(name, "nominal")
    assert rec.data[:, -3:].any()  # an actuator saturates
    assert range_margin(name, rec) > RANGE_MARGIN  # ... by torque, not at an end stop
    assert rec.deviation.max() > OFF_PATH


@pytest.mark.parametrize("rule", ["repaired", "edge", "adaptive"])
@pytest.mark.parametrize("name", SMOOTH)
def test_repaired_on_path_reaches_target_at_rest(name: str, rule: str) -> None:
    """The repaired rule, the edge rule and the default (adaptive) alike (the default holds its path accelerations
    to what the loops' swing leaves each joint, so on move and slide it no longer reaches a bound)."""
    rec = run(name, rule)
    target = scenario(name).target(0)
    assert target is not None
    if rule != "adaptive":
        assert rec.data[:, -3:].any()  # the repaired rule runs with a saturated joint too
    assert range_margin(name, rec) > RANGE_MARGIN
    assert rec.deviation.max() < ON_PATH
    assert rec["s"][-1] == pytest.approx(target, abs=5e-4)
    assert speed_at_end(rec) < AT_REST


@pytest.mark.parametrize("name", SMOOTH + ABRUPT)
def test_paper_rule_as_printed_fails(name: str) -> None:
    """Eq. (6) never lets a saturated joint that is faster than alpha s_bar set the path (it cannot brake at
    the target or after a release) and, for alpha < 0, picks the fastest joint backward: the tool leaves."""
    assert run(name, "paper").deviation.max() > OFF_PATH


@pytest.mark.parametrize("rule", ["repaired", "edge", "adaptive"])
@pytest.mark.parametrize("name", ABRUPT)
def test_repaired_abrupt_on_path_and_at_rest(name: str, rule: str) -> None:
    rec = run(name, rule)
    alpha = rec["alpha"]
    assert alpha.max() == 1.0 and alpha.min() == -1.0  # full deflection both ways
    assert range_margin(name, rec) > RANGE_MARGIN
    assert rec.deviation.max() < ON_PATH
    released = rec["t"] > rec["t"][np.nonzero(alpha)[0][-1]] + 0.6  # 0.6 s after the final release
    assert released.sum() > 0
    assert np.abs(rec["sd"][released]).max() < 1e-3  # the path stands still ...
    assert speed_at_end(rec) < AT_REST  # ... and so does the arm
