"""A scenario's closed loop in libcosim against the Python master: export the SSP package, run it in libcosim
(libcosimpy), run the master in its own order and in libcosim's (``--ordering jacobi``), print how far apart the
joint positions are.  Needs the ``[interop]`` extra.

    python docs/examples/closed_loop_in_libcosim.py [--scenario lift] [--duration T] [--out DIR]

The README's figures ("The closed loop in other tools") are this script's output for the full lift.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from harness.interop.libcosim import run_ssp
from harness.interop.ssp import export_ssp
from harness.master import run_scenario
from harness.scenario import Scenario, shipped


def main(argv: list[str] | None = None) -> dict[str, np.ndarray]:
    """Print, per ordering of the master, the largest difference of each joint position from libcosim's run and
    when it happens; returns those differences by ordering."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="lift", help="a shipped scenario (default: lift)")
    parser.add_argument("--duration", type=float, help="run length in s (default: the scenario's)")
    parser.add_argument("--out", default="out", help="folder for the .ssp file (default: out)")
    args = parser.parse_args(argv)
    scenario = Scenario.load(shipped(args.scenario))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ssp = export_ssp(scenario, out / f"{scenario.name}.ssp")
    if args.duration is not None:
        scenario = scenario.with_overrides(duration=args.duration)
    cosim = run_ssp(ssp, scenario.n_steps)
    times = scenario.times()[1:]
    found = {}
    for ordering in ("gauss-seidel", "jacobi"):
        rec = run_scenario(scenario, ordering=ordering)
        assert rec.end is not None
        q = np.vstack([np.column_stack([rec["q1"], rec["q2"], rec["q3"]])[1:], rec.end[12:15]])
        diff = np.abs(cosim - q)
        found[ordering] = diff.max(axis=0)
        at = ", ".join(f"{t:.4f}" for t in times[diff.argmax(axis=0)])
        print(f"{scenario.name}, {scenario.n_steps} steps, libcosim against the master with --ordering {ordering}: "
              f"max |dq| = {', '.join(f'{d:.3g}' for d in diff.max(axis=0))} (joints 1-3, at t = {at} s)")  # fmt: skip
    return found


if __name__ == "__main__":
    main()
