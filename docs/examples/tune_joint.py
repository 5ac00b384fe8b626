"""Tune one joint's PI gains against criteria of your own, over the payloads at one pose, at a step of your own.

    python docs/examples/tune_joint.py [--joint 1] [--q 0.6 0.9 0.97] [--step 1e-3] [--pm 50] [--gm 8] [--out FILE]

A plain search a control engineer can change: for a crossover w_c (scanned upwards) the PI is kp = J w_c with J
the joint's inertia seen at the pose, ki = kp w_c / 5; the largest w_c whose sampled loop meets the phase and gain
margins at every payload 0-130 kg wins.  The other joints keep the gains of --base (the shipped 1 ms gains).  The
margins are the harness's (harness.tuning.loops.joint_margins), on loops linearised from the FMU.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from harness.controllers import PIDGains
from harness.scenario import read_gains, shipped
from harness.tuning.linearise import linearise, shared
from harness.tuning.loops import joint_margins
from harness.tuning.tune import write_gains


def main(argv: list[str] | None = None) -> PIDGains:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--joint", type=int, choices=(1, 2, 3), default=1)
    p.add_argument("--q", type=float, nargs=3, default=[0.6, 0.9, 0.9708], help="joint positions (rad, m, rad)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step, s")
    p.add_argument("--pm", type=float, default=50.0, help="phase margin to keep, deg")
    p.add_argument("--gm", type=float, default=8.0, help="gain margin to keep, dB")
    p.add_argument("--base", help="gains for the other joints (default: the shipped tuned 1 ms gains)")
    p.add_argument("--out", default="out/examples/tuned_joint.toml", help="gains file to write")
    args = p.parse_args(argv)

    base = read_gains(args.base or shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")
    j = args.joint - 1
    points = [linearise(args.q, payload=m) for m in (0.0, 65.0, 130.0)]
    points = [op for op in points if op.holdable]
    inertia = min(op.inertia()[j, j] for op in points)  # the lightest case has the highest loop gain
    geometry = shared().geometry

    def gains_for(wc: float) -> PIDGains:
        kp = inertia * wc
        return dataclasses.replace(base, kp=tuple(kp if i == j else base.kp[i] for i in range(3)),
                                   ki=tuple(kp * wc / 5.0 if i == j else base.ki[i] for i in range(3)))

    best = None
    for wc in np.geomspace(1.0, 0.5 / args.step, 60):
        g = gains_for(float(wc))
        worst = [joint_margins(op, g, geometry, args.step)[j] for op in points]
        if all(m.meets(args.pm, args.gm) for m in worst):
            best = (float(wc), g, min(m.pm for m in worst), min(m.gm_db for m in worst))
        elif best is not None:
            break
    if best is None:
        raise SystemExit(f"no crossover meets PM >= {args.pm} deg and GM >= {args.gm} dB at q = {args.q}")
    wc, gains, pm, gm = best
    print(f"joint {args.joint}: w_c = {wc:.3g} rad/s, kp = {gains.kp[j]:.4g}, ki = {gains.ki[j]:.4g}; "
          f"worst over {len(points)} payloads: PM {pm:.1f} deg, GM {gm:.1f} dB")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_gains(out, gains, f"joint {args.joint} tuned by docs/examples/tune_joint.py at q = {args.q}, h = {args.step}")
    print(f"wrote {out}")
    return gains


if __name__ == "__main__":
    main()
