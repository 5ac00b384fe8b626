"""Plots of a closed-loop run, laid out as the paper's figures: the joint positions and the applied efforts against
their limits (Fig. 8), the tool pose against its reference (Figs. 9 and 11), and the path deviation.

:func:`draw_run` builds the figure (for inspection, e.g. by the tests); :func:`plot_run` writes it as a PNG.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from fmpy.model_description import ModelDescription

from .files import replacing
from .kinematics import JOINT_UNITS
from .master import Recording
from .plant import start_values
from .verdict import ACCURACY

__all__ = [
    "DEVIATION_FLOOR_MM",
    "DPI",
    "FIGSIZE",
    "JOINT_COLOURS",
    "LIMIT_IN_VIEW",
    "MOVING",
    "POSITION_MIN_SPAN",
    "THETA_MIN_SPAN",
    "draw_run",
    "plot_run",
]

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FIGSIZE = (13.0, 10.0)
"""Size of the figure (inches): six panels, 3 rows by 2 columns."""
DPI = 90
"""Resolution of the figure and its PNG: 1170 x 900 pixels."""

JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green")
"""The colour of joint 1, 2, 3 in every panel."""

MOVING: dict[str, tuple[str, ...]] = {"move": ("x",), "lift": ("y",), "slide": ("y", "theta")}
"""The pose coordinates each primitive's path moves (Section 4): Move x0 + s, Lift y0 + s, Slide theta0 + s with y
following it so that the bottom of the panel keeps its height."""

POSITION_MIN_SPAN = 1e-3
"""The least span of a tool-position axis (m): a coordinate that barely moves plots as a flat line with readable
tick labels rather than filling the panel with its micrometre noise."""
THETA_MIN_SPAN = 1e-3
"""The least span of the orientation axis (rad), for the same reason."""
DEVIATION_FLOOR_MM = 1e-3
"""The least upper limit of the deviation axis (mm), so that a run exactly on the path still gets a scale."""
LIMIT_IN_VIEW = 0.5
"""The accuracy line is drawn when the largest deviation is at least this fraction of it; below, the line would
squash the deviation flat, so the panel keeps the data's scale and its title states the limit instead."""


def _mode_sequence(rec: Recording) -> list[str]:
    """The primitives of the run in order, a repeated one listed again only after another ran in between."""
    out: list[str] = []
    for seg in rec.segments:
        if not out or out[-1] != seg.mode:
            out.append(seg.mode)
    return out


def _at_least(ax: Axes, series: Iterable[np.ndarray], span: float) -> None:
    """Widen the y axis about the data's middle to ``span`` when the data covers less."""
    values = np.concatenate([np.asarray(s, dtype=float) for s in series])
    if values.size == 0:
        return
    lo, hi = float(values.min()), float(values.max())
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span)


def _saturated_spans(t: np.ndarray, flag: np.ndarray) -> list[tuple[float, float]]:
    """The (start, width) of each run of rows with ``flag`` set; row k's torque acts over [t_k, t_k+1), so a run
    ends one step after its last row (a single saturated step still gets a visible width)."""
    if len(t) == 0:
        return []
    h = t[1] - t[0] if len(t) > 1 else 0.0
    ends = np.append(t[1:], t[-1] + h)
    edges = np.diff(np.concatenate(([0], (flag != 0).astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    return [(float(t[a]), float(ends[b - 1] - t[a])) for a, b in zip(starts, stops, strict=True)]


def _joint_positions(ax: Axes, rec: Recording, p: dict[str, float], joints: list[int], unit: str) -> None:
    """q_i of the joints measured in one unit, each with its limits of Table 3 (one legend entry per joint)."""
    t = rec["t"]
    for i in joints:
        c = JOINT_COLOURS[i - 1]
        ax.plot(t, rec[f"q{i}"], color=c, label=f"q{i}")
        ax.axhline(p[f"q_min[{i}]"], color=c, linestyle="--", linewidth=0.8, label=f"q{i} limits")
        ax.axhline(p[f"q_max[{i}]"], color=c, linestyle="--", linewidth=0.8, label="_nolegend_")
    names = ", ".join(f"q{i}" for i in joints)
    ax.set(title=f"joint positions {names} and limits (Fig. 8)", ylabel=f"{names} [{unit}]")


def _efforts(ax: Axes, rec: Recording, p: dict[str, float]) -> None:
    """tau_i over its bound, tau_max_i where tau_i >= 0 and |tau_min_i| where negative, so that saturation at
    either bound reads +-1 even for asymmetric bounds; the steps the FMU clamped are shaded."""
    t = rec["t"]
    peak = 1.0
    for i, c in zip((1, 2, 3), JOINT_COLOURS, strict=True):
        tau = rec[f"tau{i}"]
        rel = np.where(tau >= 0.0, tau / p[f"tau_max[{i}]"], tau / abs(p[f"tau_min[{i}]"]))
        peak = max(peak, float(np.max(np.abs(rel), initial=0.0)))
        ax.plot(t, rel, color=c, label=f"tau{i} / bound")
        spans = _saturated_spans(t, rec[f"sat{i}"])
        if spans:
            ax.broken_barh(
                spans,
                (0.0, 1.0),
                transform=ax.get_xaxis_transform(),
                facecolor=c,
                alpha=0.15,
                label=f"tau{i} saturated",
            )
    ax.axhline(1.0, color="red", linestyle="--", linewidth=0.8, label="bound (tau_max, tau_min)")
    ax.axhline(-1.0, color="red", linestyle="--", linewidth=0.8, label="_nolegend_")
    ax.set_ylim(-1.15 * peak, 1.15 * peak)
    ax.set(title="applied effort relative to its bound (Fig. 8)", ylabel="tau / tau_max, tau / |tau_min|")


def _deviation(ax: Axes, rec: Recording) -> None:
    """The distance from the path in mm, scaled to the data; the accuracy line only when it is near that scale."""
    dev = 1e3 * rec.deviation
    limit = 1e3 * ACCURACY
    peak = float(np.max(dev, initial=0.0))
    ax.plot(rec["t"], dev, color="tab:purple", label="distance from the path")
    title = f"path deviation: max {peak:.3g} mm, limit {limit:g} mm"
    if peak >= LIMIT_IN_VIEW * limit:
        ax.axhline(limit, color="red", linestyle="--", linewidth=0.8, label=f"limit {limit:g} mm")
        top = max(1.2 * peak, 1.1 * limit)
    else:
        title += " (off scale)"
        top = max(1.2 * peak, DEVIATION_FLOOR_MM)
    ax.set_ylim(0.0, top)
    ax.set(title=title, ylabel="mm")


def _position(ax: Axes, rec: Recording, modes: list[str]) -> None:
    """The tool position coordinates the primitives move (both with no primitive at all) against their references,
    x and y on twin axes when both move: their values differ by more than their motion, so one axis would flatten
    both."""
    coords = [c for c in ("x", "y") if any(c in MOVING[m] for m in modes)] or ["x", "y"]
    axes = [ax] if len(coords) == 1 else [ax, ax.twinx()]
    # (measured, reference): a dark shade of the coordinate's colour tells the two references apart on twin axes.
    colours = {"x": ("tab:blue", "navy"), "y": ("tab:red", "darkred")}
    for a, c in zip(axes, coords, strict=True):
        a.plot(rec["t"], rec[f"{c}_ref"], color=colours[c][1], linestyle="--", linewidth=1.0, label=f"{c}_ref")
        a.plot(rec["t"], rec[c], color=colours[c][0], label=c, alpha=0.8)
        a.set_ylabel(f"{c} [m]")
        _at_least(a, (rec[c], rec[f"{c}_ref"]), POSITION_MIN_SPAN)
    # One legend for both axes, on the twin: it is drawn last, so its lines would otherwise cross the legend.
    entries = [a.get_legend_handles_labels() for a in axes]
    axes[-1].legend([h for e in entries for h in e[0]], [lb for e in entries for lb in e[1]], fontsize=8)
    ran = ", ".join(m.capitalize() for m in modes) or "none"
    ax.set_title(f"tool position against its reference (Figs. 9, 11); primitive: {ran}")


def _orientation(ax: Axes, rec: Recording, modes: list[str]) -> None:
    """theta against theta_ref; the largest orientation error is stated since a held theta is drawn at a fixed
    least span."""
    ax.plot(rec["t"], rec["theta_ref"], color="black", linestyle="--", linewidth=1.0, label="theta_ref")
    ax.plot(rec["t"], rec["theta"], color="tab:brown", label="theta", alpha=0.8)
    _at_least(ax, (rec["theta"], rec["theta_ref"]), THETA_MIN_SPAN)
    err = 1e3 * float(np.max(rec.orientation_error, initial=0.0))
    what = "theta against theta_ref" if "slide" in modes else "theta held (no Slide)"
    ax.set_title(f"{what} (Figs. 9, 11): max error {err:.3g} mrad")
    ax.set_ylabel("theta [rad]")


def draw_run(rec: Recording, md: ModelDescription, fig: Figure | None = None) -> Figure:
    """Draw a run in six panels on ``fig`` (an empty figure; by default a new one of FIGSIZE on an Agg canvas,
    which needs no display and leaves pyplot's backend alone) and return it.

    Rows: q1 and q3 [rad] and q2 [m] against Table 3's limits (from ``md``'s start values, so pass the model
    description with the run's parameters); the applied effort relative to its bound with the saturated steps
    shaded, and the path deviation; the tool position and orientation against their references.
    """
    if fig is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")
        FigureCanvasAgg(fig)
    p = start_values(md)
    modes = _mode_sequence(rec)
    ax = fig.subplots(3, 2, sharex=True)
    by_unit = {u: [i + 1 for i, ju in enumerate(JOINT_UNITS) if ju == u] for u in dict.fromkeys(JOINT_UNITS)}
    for a, (unit, joints) in zip(ax[0], by_unit.items(), strict=True):
        _joint_positions(a, rec, p, joints, unit)
    _efforts(ax[1, 0], rec, p)
    _deviation(ax[1, 1], rec)
    _position(ax[2, 0], rec, modes)
    _orientation(ax[2, 1], rec, modes)
    for a in ax.flat:
        a.grid(True)
    for a in (*ax[0], *ax[1], ax[2, 1]):  # the position panel has its legend from _position
        a.legend(fontsize=8)
    for a in fig.axes:
        # Offset notation ("1e-5+1.3827") hides the very values the panels are read for.
        a.ticklabel_format(useOffset=False, style="plain")
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    return fig


def plot_run(rec: Recording, md: ModelDescription, path: Path, title: str = "") -> None:
    """Write :func:`draw_run`'s figure, titled ``title``, to ``path`` as a PNG.

    Written whole or not at all (:func:`harness.files.replacing`): an interrupted or failed run leaves the previous
    plot (or none), never a truncated one.
    """
    fig = draw_run(rec, md)
    if title:
        fig.suptitle(title)
    with replacing(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
