"""Reports of the loop analysis: a Markdown margins table with a summary line per joint, Bode and Nyquist plots
of the joint loops and step responses of the velocity loops."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..controllers import PIDGains
from ..files import replacing
from .analysis import GridAnalysis, WorstCase
from .linearise import OperatingPoint
from .loops import joint_loop
from .margins import Margins, default_grid
from .validate import linear_reference_step, step_metrics

__all__ = [
    "UNITS",
    "margin_rows",
    "margins_markdown",
    "plot_loops",
]

UNITS = ("rad/s", "m/s", "rad/s")


def _db(m: Margins) -> str:
    return "inf" if math.isinf(m.gm) else f"{m.gm_db:.1f}"


def _low(m: Margins) -> str:
    return "-" if m.gm_low <= 0 else f"{20 * math.log10(m.gm_low):.1f}"


def _where(op: OperatingPoint | None) -> str:
    if op is None:
        return "-"
    return f"q = ({op.q[0]:.3f}, {op.q[1]:.3f}, {op.q[2]:.3f}), {op.payload:g} kg"


def margin_rows(kind: str, worst: list[WorstCase]) -> list[str]:
    """The Markdown table rows of worst-case margins (one per joint) of one ``kind`` of loop."""
    rows = []
    for w in worst:
        assert w.pm and w.gm and w.ms and w.dm
        dm_steps = "" if w.dm.dt is None else f" ({w.dm.dm_steps:.1f} steps)"
        rows.append(
            f"| {w.joint} | {kind} | {w.pm.pm:.1f} | {w.pm.wgc:.1f} | {_db(w.gm)} | {_low(w.gm)} | "
            f"{1e3 * w.dm.dm:.3f}{dm_steps} | {w.ms.ms:.2f} | {_where(w.at.get('pm'))} |"
        )
    return rows


def margins_markdown(a: GridAnalysis, title: str = "", pm: float = 60.0, gm_db: float = 10.0) -> str:
    """The margins table (worst case per joint over the grid, continuous and at the step) and a summary line per
    joint and for the coupled loop."""
    g = a.gains
    lines = [f"## {title}" if title else "## Joint velocity loop margins", ""]
    lines.append(
        f"Gains: kp = {list(g.kp)}, ki = {list(g.ki)}, kd = {list(g.kd)}, N = {g.derivative_filter:g} rad/s; "
        f"step h = {a.h:g} s; {a.n_points} holdable grid points (at rest); each loop broken at its joint's torque "
        "with the other joints held by their PIDs and the outer loop (P = diag(0.5, 0.5, 1)) closed."
    )
    lines += [
        "",
        "| joint | loop | PM [deg] | w_gc [rad/s] | GM [dB] | lower GM [dB] | delay margin [ms] | Ms | worst PM at |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    if a.continuous and a.continuous[0].pm is not None:
        lines += margin_rows("continuous", a.continuous)
    lines += margin_rows(f"sampled h = {a.h:g} s", a.sampled)
    lines.append("")
    for w in a.sampled:
        assert w.pm and w.gm and w.ms and w.dm
        ok = "meets" if w.meets(pm, gm_db) else "does NOT meet"
        gm_low = "" if w.gm.gm_low <= 0 else f", lower GM {_low(w.gm)} dB"
        lines.append(
            f"- Joint {w.joint}: worst PM {w.pm.pm:.1f} deg, GM {_db(w.gm)} dB{gm_low}, delay margin "
            f"{1e3 * w.dm.dm:.3f} ms, Ms {w.ms.ms:.2f} at h = {a.h:g} s: {ok} PM >= {pm:g} deg, GM >= {gm_db:g} dB."
        )
    stab = "stable at every point" if a.n_unstable == 0 else f"UNSTABLE at {a.n_unstable} of {a.n_points} points"
    lines.append(
        f"- Coupled sampled loop: {stab}; largest spectral radius {a.worst_radius:.6f} ({_where(a.worst_radius_at)})."
    )
    if a.h_max is not None:
        lines.append(
            f"- Largest stable communication step over the grid: {a.h_max:.4g} s ({_where(a.h_max_at)})."
        )
    return "\n".join(lines) + "\n"


def plot_loops(
    op: OperatingPoint, gains: PIDGains, h: float, out: Path, stem: str = "loops", about: str = ""
) -> list[Path]:
    """Bode and Nyquist plots of the three joint loops (continuous and sampled at h) and the step responses of
    the sampled velocity loops at the operating point, ``about`` saying in each title why that point; returns the
    files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    w_c = default_grid(None, 1e-1, 1e6, 800)
    w_d = default_grid(h, 1e-1, n=800)
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    figN, axN = plt.subplots(1, 3, figsize=(13, 4.5))
    for j in (1, 2, 3):
        Lc = joint_loop(op, gains, j, None).freqresp(w_c)
        Ld = joint_loop(op, gains, j, h).freqresp(w_d)
        ax_m, ax_p = axes[0, j - 1], axes[1, j - 1]
        for w, L, label in ((w_c, Lc, "continuous"), (w_d, Ld, f"sampled h = {h:g} s")):
            ax_m.semilogx(w, 20 * np.log10(np.abs(L)), label=label)
            ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(L))), label=label)
            axN[j - 1].plot(L.real, L.imag, label=label)
            axN[j - 1].plot(L.real, -L.imag, ":", color=axN[j - 1].lines[-1].get_color())
        ax_m.axhline(0.0, color="k", lw=0.5)
        ax_p.axhline(-180.0, color="k", lw=0.5)
        ax_m.set_title(f"joint {j}: L_j")
        ax_m.set_ylabel("|L| [dB]")
        ax_p.set_ylabel("arg L [deg]")
        ax_p.set_xlabel("w [rad/s]")
        ax_m.legend(fontsize=7)
        axN[j - 1].plot([-1], [0], "r+", ms=12)
        axN[j - 1].set_xlim(-3, 1)
        axN[j - 1].set_ylim(-2, 2)
        axN[j - 1].set_title(f"joint {j}: Nyquist")
        axN[j - 1].legend(fontsize=7)
    where = "(" + ", ".join(f"{v:.3f}" for v in op.q) + f"), {op.payload:g} kg"
    suffix = f" ({about})" if about else ""
    fig.suptitle(f"Bode at q = {where}{suffix}")
    figN.suptitle(f"Nyquist at q = {where}{suffix}")
    fig.tight_layout()
    figN.tight_layout()
    for f, name in ((fig, f"{stem}_bode.png"), (figN, f"{stem}_nyquist.png")):
        with replacing(out / name) as tmp:
            f.savefig(tmp, dpi=110, format="png")
        plt.close(f)
        files.append(out / name)
    figS, axS = plt.subplots(1, 3, figsize=(13, 4))
    for j in (1, 2, 3):
        n = max(50, round(0.3 / h))
        t, qd = linear_reference_step(op, gains, h, j, 1.0, n)
        m = step_metrics(t, qd[:, j - 1], 1.0)
        axS[j - 1].plot(t, qd[:, j - 1], drawstyle="steps-post")
        axS[j - 1].set_title(f"joint {j}: rise {1e3 * m.rise_time:.2f} ms, overshoot {100 * m.overshoot:.1f} %")
        axS[j - 1].set_xlabel("t [s]")
        axS[j - 1].set_ylabel(f"qd{j} / unit step [{UNITS[j - 1]}]")
    figS.suptitle(f"Velocity step responses at q = {where}{suffix}")
    figS.tight_layout()
    with replacing(out / f"{stem}_step.png") as tmp:
        figS.savefig(tmp, dpi=110, format="png")
    plt.close(figS)
    files.append(out / f"{stem}_step.png")
    return files
