"""The gain schedule on q (harness/schedule.py, harness/tuning/schedule.py): interpolation, bumpless transfer,
the gains file's [schedule] table, the scheduled runs and their margins (docs/tuning.md)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from harness.controllers import JointPIDs, PIDGains
from harness.scenario import Scenario, ScenarioError, read_gains, shipped
from harness.schedule import GainSchedule, ScheduledPIDs
from harness.tuning.schedule import schedule_toml, write_schedule

AXES = ((0.0, 0.5, 1.0), (0.7, 1.2), (0.0, 0.8, 1.6))
H = 1e-3
BOUNDS = ((-1e4, -1e4, -1e4), (1e4, 1e4, 1e4))
SCHEDULED = shipped("lift_1ms").parent / "gains" / "scheduled_1ms.toml"


def _random_schedule(seed: int = 0, **kw: object) -> GainSchedule:
    rng = np.random.default_rng(seed)
    n = math.prod(len(a) for a in AXES)

    def table(scale: float) -> tuple[tuple[float, float, float], ...]:
        return tuple(tuple(float(v) for v in row) for row in rng.uniform(0.5, 2.0, (n, 3)) * scale)

    return GainSchedule(AXES, table(5e3), table(1e5), table(10.0), **kw)


def test_interpolation_exact_at_nodes_and_linear_between() -> None:
    """At every node the schedule (and the controller's own lookup) gives the node's gains; along an edge it is
    linear, outside the grid it holds the boundary value."""
    s = _random_schedule()
    pid = ScheduledPIDs(s, H, s.nodes()[0], (0.0, 0.0, 0.0), *BOUNDS)
    a = pid._a
    for k, q in enumerate(s.nodes()):
        g = s.gains_at(q)
        assert g == s.node_gains(k)
        consts = pid._lookup(*q)
        assert consts[3:6] == list(g.kp) and consts[6:9] == [v * H for v in g.ki]
        assert consts[:3] == pytest.approx([d / H * (1.0 - a) for d in g.kd], rel=1e-15)
    q0, q1 = s.nodes()[0], s.nodes()[len(AXES[2])]  # neighbours along q2
    mid = tuple(0.5 * (x + y) for x, y in zip(q0, q1, strict=True))
    assert s.gains_at(mid).kp == pytest.approx([0.5 * (x + y) for x, y in zip(s.kp[0], s.kp[3], strict=True)])
    assert s.gains_at((-5.0, 0.0, -1.0)) == s.node_gains(0)
    assert s.gains_at((9.0, 9.0, 9.0)) == s.node_gains(len(s.kp) - 1)
    rng = np.random.default_rng(3)
    for q in rng.uniform((0, 0.7, 0), (1, 1.2, 1.6), (20, 3)):
        g = s.gains_at(q)
        assert pid._lookup(*q)[3:6] == pytest.approx(list(g.kp), rel=1e-13)


def test_one_node_schedule_is_the_fixed_pids() -> None:
    """A one-node schedule runs exactly JointPIDs' law with its gains (same floats, step by step)."""
    g = PIDGains(kp=(5e3, 6e3, 900.0), ki=(1e5, 1.5e5, 7e3), kd=(1.0, 2.0, 0.5))
    fixed = JointPIDs(g, H, (800.0, 500.0, 0.0), *BOUNDS)
    sched = ScheduledPIDs(GainSchedule.fixed(g), H, (0.3, 0.9, 0.5), (800.0, 500.0, 0.0), *BOUNDS)
    rng = np.random.default_rng(1)
    for e in rng.normal(0.0, 0.05, (200, 3)):
        q = rng.uniform(0, 1, 3)
        assert sched.step(*q, *e, *(-e)) == fixed.update(*e, *(-e))


def test_bumpless_transfer() -> None:
    """The configuration jumps from one node to another whose kp is 3x larger while the error is held: the
    command at the switch is the one the old gains give (no jump), and afterwards it follows the incremental law
    u_k = u_{k-1} + kp_new (e_k - e_{k-1}) + ki_new h e_{k-1} (the switch step integrates with the new
    ki).  Without the integrator shift it would jump by
    (kp_new - kp_old) e."""
    lo = PIDGains(kp=(2e3, 2e3, 2e3), ki=(1e5, 1e5, 1e5), kd=(0.0, 0.0, 0.0))
    hi = PIDGains(kp=(6e3, 6e3, 6e3), ki=(3e5, 3e5, 3e5), kd=(0.0, 0.0, 0.0))
    s = GainSchedule(((0.0, 1.0), (0.0,), (0.0,)), (lo.kp, hi.kp), (lo.ki, hi.ki), (lo.kd, hi.kd))
    u0 = (100.0, 200.0, 300.0)
    pid = ScheduledPIDs(s, H, (0.0, 0.0, 0.0), u0, *BOUNDS)
    ref = JointPIDs(lo, H, u0, *BOUNDS)
    e = (0.01, -0.02, 0.03)
    for _ in range(5):
        assert pid.step(0.0, 0.0, 0.0, *e) == ref.update(*e)
    u_before = ref.update(*e)  # what the old gains would command now
    u_switch = pid.step(1.0, 0.0, 0.0, *e)
    assert u_switch == pytest.approx(u_before, rel=1e-14, abs=1e-12)
    jump = [(a - b) * x for a, b, x in zip(hi.kp, lo.kp, e, strict=True)]
    assert min(abs(v) for v in jump) > 10.0  # the bump the shift removes
    e2 = (0.02, 0.0, -0.01)
    u_next = pid.step(1.0, 0.0, 0.0, *e2)
    expect = [u + kp * (b - a) + ki * H * a
              for u, kp, ki, a, b in zip(u_switch, hi.kp, hi.ki, e, e2, strict=True)]
    assert u_next == pytest.approx(expect, rel=1e-12)


def test_update_every_n_steps() -> None:
    """With every = 4 the gains move only on every fourth step."""
    s = _random_schedule(every=4)
    pid = ScheduledPIDs(s, H, s.nodes()[0], (0.0, 0.0, 0.0), *BOUNDS)
    seen = []
    for k in range(8):
        pid.step(*s.nodes()[k + 1], 0.01, 0.01, 0.01)
        seen.append(pid._consts[4])
    assert seen[0] == seen[1] == seen[2] == seen[3] != seen[4] == seen[7]


def test_schedule_file_round_trip(tmp_path: Path) -> None:
    """write_schedule and read_gains give the same schedule; a scenario takes it as [control] gains."""
    s = _random_schedule(every=2, derivative_filter=80.0, anti_windup=False)
    path = write_schedule(tmp_path / "s.toml", s, "a test schedule")
    assert read_gains(path) == s
    text = shipped("lift").read_text() + f'\n[control]\ngains = "{path}"\n'
    assert Scenario.loads(text, base_dir=tmp_path, source="lift+schedule").pid == s


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: "kp = [1.0, 1.0, 1.0]\n" + t, "not here"),
    (lambda t: t.replace("q1 = [0.0, 0.5, 1.0]", "q1 = [0.0, 1.0, 0.5]"), "strictly increasing"),
    (lambda t: t.replace("q2 = [0.7, 1.2]", "q2 = [0.7]"), "triples for 9 nodes"),
    (lambda t: t.replace("every = 1", "every = 0"), "every"),
    (lambda t: t.replace("every = 1", "every = 1\nwhat = 2"), "unknown key"),
    (lambda t: t.replace("q3 = ", "q4 = "), "q3"),
])
def test_schedule_file_errors(tmp_path: Path, edit: object, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(edit(schedule_toml(_random_schedule())))  # type: ignore[operator]
    with pytest.raises(ScenarioError, match=message):
        read_gains(path)


def test_kd_is_optional_in_a_schedule(tmp_path: Path) -> None:
    text = schedule_toml(_random_schedule())
    start = text.index("kd = [")
    path = tmp_path / "nokd.toml"
    path.write_text(text[:start])
    assert read_gains(path).kd == ((0.0, 0.0, 0.0),) * 18  # type: ignore[union-attr]


# -- the shipped schedule ------------------------------------------------------------------------------------------
def test_shipped_schedule_covers_the_grid() -> None:
    """scheduled_1ms.toml: the 5 x 5 x 5 nodes of the analysis grid, PI (kd = 0), every gain positive."""
    s = read_gains(SCHEDULED)
    assert isinstance(s, GainSchedule) and s.shape == (5, 5, 5)
    assert all(v > 0.0 for t in itertools.chain(s.kp, s.ki) for v in t)
    assert all(t == (0.0, 0.0, 0.0) for t in s.kd)


SCHEDULED_DEVIATION_MM = {"lift_1ms": 0.45, "move_1ms": 2.2, "slide_1ms": 7.8}
"""The shipped scenarios at 1 ms with scheduled_1ms.toml: max path deviation (mm; measured 0.42, 2.14 and 7.56,
docs/tuning.md) with a little room.  Only Lift is within 1.5 mm: Move and Slide need the payload (joint 3's inertia
is almost all payload), which a schedule on q alone cannot know."""


@pytest.mark.parametrize("name", list(SCHEDULED_DEVIATION_MM))
def test_scheduled_scenarios_at_1ms(name: str) -> None:
    """lift_1ms, move_1ms and slide_1ms run the schedule at 1 ms: the path parameter at its target, joint 1 at rest,
    the deviation the documented figure (Lift passes its verdict; Move and Slide do not, docs/tuning.md)."""
    from harness.master import run_scenario

    sc = Scenario.load(shipped(name))
    assert sc.step == 1e-3 and isinstance(sc.pid, GainSchedule) and sc.gains_file == SCHEDULED
    rec = run_scenario(sc)
    assert rec["s"][-1] == pytest.approx(sc.s_target[0], abs=1e-4)  # type: ignore[index]
    assert np.abs(rec["qd1"][-50:]).max() < 0.01
    assert 1e3 * rec.deviation.max() < SCHEDULED_DEVIATION_MM[name]


def test_shipped_schedule_margins_near_the_scenarios() -> None:
    """The shipped schedule frozen at the nodes of the scenarios' start cell and at random configurations in it,
    every holdable payload: PM >= 60 deg, GM >= 10 dB on every joint, the coupled sampled loop stable (the full
    grid: `wallmo margins scheduled_1ms.toml --step 1e-3`, docs/tuning.md)."""
    from harness.tuning.analysis import point_margins
    from harness.tuning.linearise import shared
    from harness.tuning.schedule import node_points

    s = read_gains(SCHEDULED)
    assert isinstance(s, GainSchedule)
    start = (0.6, 0.9, 0.9708)
    corners = [q for q in s.nodes() if all(abs(a - b) < 0.4 for a, b in zip(q, start, strict=True))][:4]
    rng = np.random.default_rng(5)
    inside = [tuple(float(v) for v in start + rng.uniform(-0.1, 0.1, 3)) for _ in range(2)]
    for q in (*corners, *inside):
        gains = s.gains_at(q)
        for op in node_points(q):
            stable, ms = point_margins(op, gains, shared().geometry, 1e-3)
            assert stable and all(m.meets(60.0, 10.0) for m in ms), (q, op.payload, ms)


def test_margins_command_on_a_schedule(tmp_path: Path) -> None:
    """`wallmo margins FILE` on a schedule file reports the nodes and the in-between points."""
    import argparse

    from harness.tuning.cli import add_margins_parser

    g = read_gains(shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")
    assert isinstance(g, PIDGains)
    two = GainSchedule(((0.5, 0.7), (0.9,), (0.97,)), (g.kp, g.kp), (g.ki, g.ki), (g.kd, g.kd))
    path = write_schedule(tmp_path / "two.toml", two)
    parser = argparse.ArgumentParser()
    add_margins_parser(parser.add_subparsers())
    args = parser.parse_args(["margins", str(path), "--step", "1e-3", "--grid", "small", "--between", "2",
                              "--out", str(tmp_path / "rep")])
    args.func(args)
    text = (tmp_path / "rep" / "margins.md").read_text()
    assert "| 1 | nodes |" in text and "| 3 | between |" in text and "Coupled sampled loop" in text


def test_a_sweep_runs_the_schedule(tmp_path: Path) -> None:
    """A sweep on lift_1ms gives every case the schedule (its cases are scenarios with the gains file's pid)."""
    import pickle

    from harness.sweep.spec import check_cases, load_sweep

    path = tmp_path / "sweep.toml"
    path.write_text('name = "s"\nbase = "lift_1ms"\n\n[[axis]]\nkey = "payload"\nvalues = [0.0, 80.0]\n')
    cases = check_cases(load_sweep(path))
    scenarios = [c.scenario() for c in cases]
    assert len(scenarios) == 2 and all(s.pid == read_gains(SCHEDULED) for s in scenarios)
    assert pickle.loads(pickle.dumps(scenarios[0])).pid == scenarios[0].pid  # what the engines ship to workers
