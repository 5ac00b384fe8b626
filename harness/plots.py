"""Plots of a closed-loop run, laid out as the paper's figures: joint positions and torques against their limits
(Fig. 8), the y reference against the tool's y (Figs. 9 and 11), and the path deviation."""

from __future__ import annotations

from pathlib import Path

from fmpy.model_description import ModelDescription

from .master import Recording
from .plant import start_values


def plot_run(rec: Recording, md: ModelDescription, path: Path, title: str = "") -> None:
    """One PNG with four panels: q_i and tau_i against Table 3's limits, y_ref against y, path deviation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = start_values(md)
    t = rec["t"]
    fig, ax = plt.subplots(2, 2, figsize=(13, 8))
    colours = ("tab:blue", "tab:orange", "tab:green")
    for i, c in zip((1, 2, 3), colours, strict=True):
        ax[0, 0].plot(t, rec[f"q{i}"], color=c, label=f"q{i}")
        ax[0, 1].plot(t, rec[f"tau{i}"] / p[f"tau_max[{i}]"], color=c, label=f"tau{i} / tau_max{i}")
        for lim in (p[f"q_min[{i}]"], p[f"q_max[{i}]"]):
            ax[0, 0].axhline(lim, color=c, linestyle="--", linewidth=0.8)
    ax[0, 1].axhline(1.0, color="red", linestyle="--", linewidth=0.8)
    ax[0, 1].axhline(-1.0, color="red", linestyle="--", linewidth=0.8)
    ax[0, 0].set(title="joint positions and limits (Fig. 8)", xlabel="t [s]", ylabel="rad, m")
    ax[0, 1].set(title="applied effort relative to its bound (Fig. 8)", xlabel="t [s]")
    ax[1, 0].plot(t, rec["y_ref"], "k--", label="y_ref")
    ax[1, 0].plot(t, rec["y"], "tab:red", label="y")
    ax[1, 0].set(title="tool y against its reference (Figs. 9, 11)", xlabel="t [s]", ylabel="m")
    ax[1, 1].plot(t, 1e3 * rec.deviation, "tab:purple", label="distance from the path")
    ax[1, 1].axhline(1.5, color="red", linestyle="--", linewidth=0.8, label="1.5 mm")
    ax[1, 1].set(title="path deviation", xlabel="t [s]", ylabel="mm")
    for a in ax.flat:
        a.grid(True)
        a.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
