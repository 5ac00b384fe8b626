"""The experiment behind the gain schedule (docs/tuning.md, "Which scheduling variable"): Lift, Move and Slide at a
1 ms step with each set of gains given on the command line, the maximum path deviation of each.

    python docs/experiments/schedule_variants.py harness/scenarios/gains/tuned_1ms.toml q.toml oracle.toml

The scenarios are lift.toml, move.toml and slide.toml with step = 1 ms (h_int 1 ms for Lift, as lift_1ms.toml,
5e-5 s for Move and Slide, as move_1ms.toml and slide_1ms.toml), all with their 80 kg panel.  ``--oracle OUT``
first writes an *oracle* schedule: every node tuned for the one payload the scenarios carry (80 kg), i.e. a
controller that knows the payload (nodes where 80 kg cannot be held keep the q-schedule's gains, ``--q FILE``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from harness.master import run_scenario
from harness.scenario import Scenario, read_gains, shipped

CASES = (("lift", 1e-3), ("move", 5e-5), ("slide", 5e-5))
"""Scenario and its h_int at the 1 ms step."""


def deviations(gains_file: str) -> dict[str, tuple[float, float]]:
    """Per scenario: (max path deviation in mm, final path parameter s) with the gains of the file."""
    pid = read_gains(gains_file)
    out = {}
    for name, h_int in CASES:
        sc = Scenario.load(shipped(name))
        sc = sc.with_overrides(step=1e-3, parameters={**sc.parameters, "h_int": h_int}, pid=pid)
        rec = run_scenario(sc)
        out[name] = (1e3 * float(rec.deviation.max()), float(rec["s"][-1]))
    return out


def oracle(q_file: str, out: str, payload: float = 80.0, workers: int = 2) -> None:
    """The oracle schedule (module docstring), written to ``out``."""
    from concurrent.futures import ProcessPoolExecutor

    from harness.schedule import GainSchedule
    from harness.tuning.schedule import _tune_node_job, node_points, write_schedule

    q_sched = read_gains(q_file)
    assert isinstance(q_sched, GainSchedule)
    nodes = q_sched.nodes()
    held = [bool(node_points(q, (payload,))) for q in nodes]
    jobs = [(q, 1e-3, 60.0, 10.0, (payload,)) for q, ok in zip(nodes, held, strict=True) if ok]
    with ProcessPoolExecutor(workers) as pool:
        tuned = iter(list(pool.map(_tune_node_job, jobs)))
    kp, ki, kd = [], [], []
    for k, ok in enumerate(held):
        g = next(tuned).gains if ok else q_sched.node_gains(k)
        kp.append(g.kp)
        ki.append(g.ki)
        kd.append(g.kd)
    sched = GainSchedule(q_sched.axes, tuple(kp), tuple(ki), tuple(kd), q_sched.derivative_filter,
                         q_sched.anti_windup, q_sched.derivative_on_measurement)
    write_schedule(out, sched, f"oracle: every node tuned for {payload:g} kg only (docs/experiments)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("gains", nargs="*", help="gains files (fixed or scheduled)")
    p.add_argument("--oracle", metavar="OUT", help="write the oracle schedule first (needs --q)")
    p.add_argument("--q", metavar="FILE", help="the q-schedule the oracle falls back on")
    args = p.parse_args()
    if args.oracle:
        oracle(args.q, args.oracle)
    for f in args.gains:
        d = deviations(f)
        cells = ", ".join(f"{n} {mm:.2f} mm (s end {s:.4f})" for n, (mm, s) in d.items())
        print(f"{Path(f).name}: {cells}")


if __name__ == "__main__":
    main()
