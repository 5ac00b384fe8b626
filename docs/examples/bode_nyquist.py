"""Linearise the arm at a pose and draw each joint loop's Bode and Nyquist plots with python-control.

    python docs/examples/bode_nyquist.py [--q 0.6 0.9 0.97] [--payload 80] [--step 1e-3] [--gains FILE] [--out DIR]

The plant is the FMU itself (Model Exchange, exact directional derivatives); the loop L_j is broken at joint j's
torque with the other joints held by their PIDs and the outer loop of Fig. 7 closed, sampled at the step with the
PID exactly as the harness runs it.  Prints python-control's margins beside the harness's own.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import control
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from harness.scenario import read_gains, shipped
from harness.tuning.linearise import linearise, shared
from harness.tuning.loops import joint_loop, joint_margins


def main(argv: list[str] | None = None) -> list[Path]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--q", type=float, nargs=3, default=[0.6, 0.9, 0.9708], help="joint positions (rad, m, rad)")
    p.add_argument("--payload", type=float, default=80.0, help="glass mass, kg")
    p.add_argument("--step", type=float, default=1e-3, help="communication step, s")
    p.add_argument("--gains", help="a gains TOML file (default: the tuned 1 ms gains shipped with the harness)")
    p.add_argument("--out", default="out/examples", help="folder for the plots")
    args = p.parse_args(argv)

    gains = read_gains(args.gains or shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")
    op = linearise(args.q, payload=args.payload)  # an OperatingPoint: A, B, trim torque, bounds
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    loops = [joint_loop(op, gains, j, args.step).system() for j in (1, 2, 3)]  # python-control StateSpace, dt = h
    ours = joint_margins(op, gains, shared().geometry, args.step)
    # python-control's margins of a discrete loop: on its frequency response (method="frd"; the default polynomial
    # method is inaccurate for sampled loops).  The frequency grid stops short of the Nyquist frequency pi/h, where
    # a sampled loop's upper phase crossover lies, so python-control reports only the lower gain margin of these
    # conditionally stable loops; the harness's own root search finds both (docs/tuning.md).
    w = np.logspace(-2, np.log10(0.9999 * np.pi / args.step), 20000)
    for j, (L, m) in enumerate(zip(loops, ours, strict=True), start=1):
        gm, pm, _, _, _, _ = control.stability_margins(control.frd(L, w), method="frd")
        print(f"joint {j}: python-control (frd) GM {gm:.3g}, PM {pm:.2f} deg | harness GM {m.gm:.3g} "
              f"({m.gm_db:.1f} dB), lower GM {m.gm_low:.3g}, PM {m.pm:.2f} deg, delay margin {1e3 * m.dm:.2f} ms")

    plt.figure(figsize=(9, 7))
    control.bode_plot(loops, omega_limits=(1e-1, 3.0 / args.step), label=[f"L{j}" for j in (1, 2, 3)])
    plt.suptitle(f"Bode at q = {tuple(round(v, 3) for v in args.q)}, {args.payload:g} kg, h = {args.step:g} s")
    bode = out / "bode.png"
    plt.savefig(bode, dpi=90)
    plt.close("all")

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.5))
    for j, (L, ax) in enumerate(zip(loops, axes, strict=True), start=1):
        plt.sca(ax)
        # A sampled loop's contour is not closed at the origin here; the counts python-control warns about are not
        # what this plot is for (the coupled loop's eigenvalues decide stability: harness.tuning.loops).
        control.nyquist_plot(L, omega_limits=(1e-1, 3.0 / args.step), warn_nyquist=False, warn_encirclements=False)
        ax.set_xlim(-3, 1)
        ax.set_ylim(-2, 2)
        ax.set_title(f"joint {j}")
    nyquist = out / "nyquist.png"
    fig.savefig(nyquist, dpi=90)
    plt.close(fig)
    print(f"wrote {bode} and {nyquist}")
    return [bode, nyquist]


if __name__ == "__main__":
    main()
