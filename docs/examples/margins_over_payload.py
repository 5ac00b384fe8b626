"""The margins of the three joint loops at one pose as the glass mass goes from 0 to 130 kg, as a plot.

    python docs/examples/margins_over_payload.py [--q 1.293 1.192 0.031] [--step 1e-3] [--gains FILE] [--out DIR]

At each payload the arm is linearised from the FMU (Model Exchange) about its holding torque; payloads it cannot
hold at that pose are left out.  The default pose is the one where the payload alone spans joint 1's inertia 9:1.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from harness.scenario import read_gains, shipped
from harness.tuning.linearise import linearise, shared
from harness.tuning.loops import joint_margins


def main(argv: list[str] | None = None) -> dict[str, np.ndarray]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--q", type=float, nargs=3, default=[1.293, 1.192, 0.031], help="joint positions (rad, m, rad)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step, s")
    p.add_argument("--gains", help="a gains TOML file (default: the shipped tuned 1 ms gains)")
    p.add_argument("--payloads", type=int, default=14, help="number of payloads from 0 to 130 kg")
    p.add_argument("--out", default="out/examples", help="folder for the plot")
    args = p.parse_args(argv)

    gains = read_gains(args.gains or shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml")
    geometry = shared().geometry
    rows = []
    for m in np.linspace(0.0, 130.0, args.payloads):
        op = linearise(args.q, payload=float(m))
        if not op.holdable:
            continue
        ms = joint_margins(op, gains, geometry, args.step)
        rows.append([m, op.inertia()[0, 0], *(x.pm for x in ms), *(x.gm_db for x in ms)])
    table = np.array(rows)
    result = {"payload": table[:, 0], "inertia1": table[:, 1], "pm": table[:, 2:5], "gm_db": table[:, 5:8]}

    fig, (a_pm, a_gm) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for j in range(3):
        a_pm.plot(result["payload"], result["pm"][:, j], "o-", label=f"joint {j + 1}")
        a_gm.plot(result["payload"], result["gm_db"][:, j], "o-", label=f"joint {j + 1}")
    a_pm.axhline(60.0, color="red", ls="--", lw=0.8, label="60 deg")
    a_gm.axhline(10.0, color="red", ls="--", lw=0.8, label="10 dB")
    a_pm.set(ylabel="phase margin [deg]", title=f"q = {tuple(args.q)}, h = {args.step:g} s")
    a_gm.set(ylabel="gain margin [dB]", xlabel="glass mass [kg]")
    for a in (a_pm, a_gm):
        a.grid(True)
        a.legend(fontsize=8)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "margins_over_payload.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    for row in rows:
        print(f"{row[0]:6.1f} kg  I1 = {row[1]:7.1f} kg m^2  PM {row[2]:5.1f} / {row[3]:5.1f} / {row[4]:5.1f} deg  "
              f"GM {row[5]:5.1f} / {row[6]:5.1f} / {row[7]:5.1f} dB")
    print(f"wrote {path}")
    return result


if __name__ == "__main__":
    main()
