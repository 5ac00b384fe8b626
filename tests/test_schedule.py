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


# -- payload classes from the held effort -------------------------------------------------------------------------
LIGHT = PIDGains(kp=(2e3, 2e3, 2e3), ki=(1e5, 1e5, 1e5), kd=(0.0, 0.0, 0.0))
HEAVY = PIDGains(kp=(4e3, 5e3, 6e3), ki=(1e5, 1e5, 1e5), kd=(0.0, 0.0, 0.0))


def _held_row(q: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """An affine-in-q held-effort row (so the interpolation between nodes is exact): j1, j2 at 0 kg, per kg."""
    return (100.0 + 50.0 * q[0], 40.0 - 10.0 * q[1], 8.0 + q[2], 5.0 - 2.0 * q[0])


def _held(q: tuple[float, float, float], m: float) -> tuple[float, float, float]:
    a1, a2, b1, b2 = _held_row(q)
    return (a1 + b1 * m, a2 + b2 * m, 0.0)


def _classed(settle: float = 0.05) -> GainSchedule:
    """Two payload classes split at 50 kg on AXES: LIGHT below, HEAVY above, the same at every node."""
    n = math.prod(len(a) for a in AXES)
    nodes = list(itertools.product(*AXES))
    return GainSchedule(AXES, (LIGHT.kp,) * n + (HEAVY.kp,) * n, (LIGHT.ki,) * n + (HEAVY.ki,) * n,
                        (LIGHT.kd,) * 2 * n, payload=(50.0,), held=tuple(_held_row(q) for q in nodes),  # type: ignore[arg-type]
                        settle=settle)


def test_payload_estimate_and_class_from_the_held_effort() -> None:
    """The estimate inverts the held-effort table at any q (exact here: the table is affine in q and in m); the
    class is the one the estimate falls in; a schedule without classes has class 0 everywhere."""
    s = _classed()
    rng = np.random.default_rng(2)
    for q in rng.uniform((0, 0.7, 0), (1, 1.2, 1.6), (10, 3)):
        q = tuple(float(v) for v in q)
        for m in (0.0, 20.0, 49.0, 51.0, 130.0):
            assert s.estimate(q, _held(q, m)) == pytest.approx(m, abs=1e-9)
            assert s.payload_class(q, _held(q, m)) == (m > 50.0)
            g, want = s.gains_held(q, _held(q, m)), (HEAVY if m > 50.0 else LIGHT)
            assert g.kp == pytest.approx(want.kp, rel=1e-14) and g.ki == pytest.approx(want.ki, rel=1e-14)
    plain = _random_schedule()
    assert plain.payload_class((0.5, 0.9, 0.8), (1e3, 1e3, 0.0)) == 0 and math.isnan(plain.estimate((0, 0, 0), (1, 1)))


def test_the_controller_takes_the_class_at_rest_only() -> None:
    """ScheduledPIDs starts in the class of the effort it holds (u0).  A payload picked up while moving (the
    integrators wind up to the heavier holding effort) changes nothing until every joint has been at rest for
    ``settle`` s; then the class is taken again and the gains switch, without a jump in the command."""
    s = _classed(settle=0.05)
    q = (0.4, 0.9, 0.6)
    assert ScheduledPIDs(s, H, q, _held(q, 80.0), *BOUNDS).payload_class == 1
    pid = ScheduledPIDs(s, H, q, _held(q, 20.0), *BOUNDS)
    assert pid.payload_class == 0 and pid.gains == LIGHT
    target = _held(q, 80.0)
    steps = 50
    e = tuple((t - u) / (k * H * steps) for t, u, k in zip(target, _held(q, 20.0), LIGHT.ki, strict=True))
    for _ in range(steps):  # moving (qd = 0.1): the class stays
        pid.step(*q, *e, -0.1, -0.1, -0.1)
    assert pid.payload_class == 0 and pid.integral == pytest.approx(target, abs=1e-9)
    u = None
    for k in range(60):  # at rest, no error
        u_next = pid.step(*q, 0.0, 0.0, 0.0)
        if u is not None:
            assert u_next == pytest.approx(u, abs=1e-9)
        u = u_next
        assert pid.payload_class == (1 if k >= 49 else 0), k
    assert pid._consts[4:7] == HEAVY.kp


def test_classed_schedule_file_round_trip(tmp_path: Path) -> None:
    s = _classed(settle=0.3)
    path = write_schedule(tmp_path / "c.toml", s)
    assert read_gains(path) == s


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("payload = [50.0]", "payload = [50.0, 20.0]"), "strictly increasing class boundaries"),
    (lambda t: t.replace("payload = [50.0]", "payload = [60.0, 70.0]"), "for 18 nodes x 3 payload classes"),
    (lambda t: t.replace("payload = [50.0]\n", ""), "without payload classes"),
    (lambda t: t.replace("settle = 0.05", "settle = -1.0"), "settle"),
    (lambda t: t.replace("held = [\n", "held = [\n  [1.0, 2.0],\n"), "held"),
    (lambda t: t.replace("held = [\n", "held = [\n  [1.0, 2.0, 0.0, 0.0],\n"), "18 nodes"),
])
def test_classed_schedule_file_errors(tmp_path: Path, edit: object, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(edit(schedule_toml(_classed())))  # type: ignore[operator]
    with pytest.raises(ScenarioError, match=message):
        read_gains(path)


def test_class_payloads_end_at_the_heaviest_holdable() -> None:
    """A class's node is tuned over its range widened by CLASS_ROOM and cut where the arm stops holding: the
    heaviest holdable payload is held, a little more is not."""
    from harness.tuning.schedule import CLASS_BOUNDS, CLASS_ROOM, class_payloads, heaviest_holdable, node_points

    start = (0.6, 0.9, 0.9708)  # holds 80 kg (the scenarios), not 130 kg (lift_payload's comment)
    m = heaviest_holdable(start)
    assert 80.0 < m < 130.0
    assert node_points(start, (m,)) and not node_points(start, (m + 0.01,))
    assert class_payloads(CLASS_BOUNDS, 5, start) == (75.0 - CLASS_ROOM, 82.5, 90.0 + CLASS_ROOM)
    top = class_payloads(CLASS_BOUNDS, 8, start)
    assert top == () if m < 120.0 - CLASS_ROOM else top[-1] == m


# -- the shipped schedule ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("step", ["1ms", "2ms", "4ms"])
def test_shipped_schedule_covers_the_grid(step: str) -> None:
    """scheduled_1ms.toml (and the 2 and 4 ms ones): the 5 x 5 x 5 nodes of the analysis grid in the nine payload
    classes of CLASS_BOUNDS, the held-effort table at every node, PI (kd = 0), every gain positive."""
    from harness.tuning.schedule import CLASS_BOUNDS

    s = read_gains(SCHEDULED.with_name(f"scheduled_{step}.toml"))
    assert isinstance(s, GainSchedule) and s.shape == (5, 5, 5)
    assert s.payload == CLASS_BOUNDS and s.classes == 9 and len(s.held) == 125 and len(s.kp) == 9 * 125
    assert all(v > 0.0 for t in itertools.chain(s.kp, s.ki) for v in t)
    assert all(t == (0.0, 0.0, 0.0) for t in s.kd)


SCHEDULED_DEVIATION_MM = {"lift_1ms": 0.24, "move_1ms": 0.5, "slide_1ms": 1.15}
"""The shipped scenarios at 1 ms with scheduled_1ms.toml: max path deviation (mm; measured 0.213, 0.451 and 1.056,
docs/tuning.md) with a little room; all within 1.5 mm (the schedule on q alone gives 0.41, 2.17 and 7.76: Move and
Slide need the payload class, which the held effort gives)."""


@pytest.mark.parametrize("name", list(SCHEDULED_DEVIATION_MM))
def test_scheduled_scenarios_at_1ms(name: str) -> None:
    """lift_1ms, move_1ms and slide_1ms run the schedule at 1 ms: the controller in the class of the 80 kg panel
    (75-90 kg, from the effort it holds), the path parameter at its target, joint 1 at rest, the deviation the
    documented figure, the verdict a pass."""
    from harness.master import run_scenario

    sc = Scenario.load(shipped(name))
    assert sc.step == 1e-3 and isinstance(sc.pid, GainSchedule) and sc.gains_file == SCHEDULED
    assert isinstance(sc.pid, GainSchedule)
    q0 = sc.start_joints()
    assert sc.pid.payload_class(q0, _trim(q0, 80.0)) == 5  # [75, 90) kg
    rec = run_scenario(sc)
    assert rec["s"][-1] == pytest.approx(sc.s_target[0], abs=1e-4)  # type: ignore[index]
    assert np.abs(rec["qd1"][-50:]).max() < 0.01
    assert 1e3 * rec.deviation.max() < SCHEDULED_DEVIATION_MM[name]
    from harness.verdict import judge

    assert judge(rec, sc).passed


def test_where_the_accuracy_ends() -> None:
    """The shipped scenarios at the steps of the other schedules (docs/tuning.md, README): at 2 ms with
    scheduled_2ms.toml Lift passes (0.59 mm) and Slide does not (4.1 mm off the path); at 4 ms
    scheduled_4ms.toml does not stabilise the frozen loop everywhere, and a run with it is refused.  Both run
    1.2 s: at 2 ms the envelope binds a step late, the Lift runs 0.5 mm past its target and back and is at rest
    there after 1.022 s, past the shipped scenario's second (with the default rule of the fourth round; 0.994 s
    before it).  The accuracy and every other check of the verdict are unchanged."""
    from harness.cli import main as wallmo
    from harness.master import run_scenario
    from harness.verdict import judge

    gains_2ms = SCHEDULED.with_name("scheduled_2ms.toml")
    for name, passes, bound_mm in (("lift_1ms", True, 0.65), ("slide_1ms", False, 3.5)):
        sc = Scenario.load(shipped(name)).with_overrides(step=2e-3, pid=read_gains(gains_2ms), duration=1.2)
        rec = run_scenario(sc)
        assert judge(rec, sc).passed is passes
        assert bool(1e3 * rec.deviation.max() < bound_mm) is passes
    argv = ["run", "lift_1ms", "--step", "4e-3", "--gains", str(SCHEDULED.with_name("scheduled_4ms.toml"))]
    assert wallmo(argv) == 1


def test_shipped_schedule_margins_near_the_scenarios() -> None:
    """The shipped schedule frozen at the nodes of the scenarios' start cell and at random configurations in it,
    payloads on both sides of the scenarios' class boundaries, each with the class its held effort picks:
    PM >= 60 deg, GM >= 10 dB on every joint, the coupled sampled loop stable (the full grid: `wallmo margins
    scheduled_1ms.toml --step 1e-3`, docs/tuning.md)."""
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
        for op in node_points(q, (0.0, 40.0, 74.0, 76.0, 80.0, 89.0, 91.0, 110.0, 130.0)):
            stable, ms = point_margins(op, s.gains_held(q, op.tau0), shared().geometry, 1e-3)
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


def test_tune_a_classed_schedule_with_progress() -> None:
    """tune_schedule with payload classes on a two-node grid: each class's nodes tuned over the class's payloads
    (the heavy class's kp higher on joint 3, whose inertia is the payload), the held-effort table from the
    trims, a progress line per stage; the repair and the analysis run on the result (frozen points stable)."""
    import io

    from harness.tuning.progress import Progress
    from harness.tuning.schedule import analyse_schedule, repair, tune_schedule

    axes = ((0.5, 0.7), (0.9,), (0.97,))
    log = io.StringIO()
    progress = Progress("tune", 4, log, clock=itertools.count(step=10.0).__next__)  # a line at every update
    s, results = tune_schedule(1e-3, axes, bounds=(40.0,), progress=progress)
    assert s.classes == 2 and len(results) == 4 and all(r is not None and r.verified for r in results)
    assert s.kp[2][2] > 1.5 * s.kp[0][2]  # the heavy class's lightest plant is heavier: kp_3 rises
    mid = (0.6, 0.9, 0.97)
    assert s.estimate(mid, _trim(mid, 80.0)) == pytest.approx(80.0, abs=1.0)
    s2, _made = repair(s, 1e-3, [(0.6, 0.9, 0.97)], payloads=(0.0, 40.0, 80.0), progress=progress)
    a = analyse_schedule(s2, 1e-3, 2, payloads=(0.0, 40.0, 80.0), progress=progress)
    assert not a.unstable and a.n_nodes >= 4
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("tune: stage 1/4 (tuning 2 nodes x 2 payload classes)")
    assert any("stage 2/4 (repair at 1 in-between configurations, round 1)" in x for x in lines)
    assert any("margins at the 2 node configurations" in x for x in lines)


def _trim(q: tuple[float, float, float], m: float) -> tuple[float, float, float]:
    from harness.tuning.linearise import shared

    t = shared().operating_point(q, (0.0, 0.0, 0.0), m).tau0
    return (float(t[0]), float(t[1]), float(t[2]))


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
