"""Tuning and analysis of a gain schedule on q (harness/schedule.py).

Tuning: each node q_n of the schedule's grid is tuned like a fixed set of gains (:func:`harness.tuning.tune.tune`:
the PI heuristic, then the integral refinement), but only over the operating points *at that configuration*: every
payload of the grid the arm can hold there.  Over one configuration the payload spans joint 1's inertia at most
9:1, against 49:1 over the whole box, which is what lets the gains rise (docs/tuning.md).  The nodes are tuned
independently, on ``workers`` processes (each with its own FMU instance).

Analysis (:func:`analyse_schedule`): the frozen-configuration margins at every node and payload (the grid of the
node tuning) and at random configurations between the nodes, where the interpolated gains meet plants no node was
tuned for, with the coupled sampled loop's stability at each.  A frozen point is the linearisation at rest with the
gains held: what it does not cover (the gains moving while the arm moves) is discussed in docs/tuning.md.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..controllers import PIDGains
from ..files import Interrupted, replacing
from ..schedule import Axes, GainSchedule
from .analysis import PAYLOADS, Grid, WorstCase, point_margins
from .linearise import OperatingPoint, shared
from .loops import spectral_radius
from .tune import Tuning, _fmt, tune

SCHEDULE_GRID = Grid()
"""The schedule's nodes: the full analysis grid's 5 x 5 x 5 configurations (2 % inside the limits)."""


def schedule_axes(grid: Grid = SCHEDULE_GRID) -> Axes:
    """The node coordinates per joint of ``grid``'s configurations."""
    qs = grid.configurations(shared().geometry)
    a, b, c = (tuple(sorted({q[j] for q in qs})) for j in range(3))
    return a, b, c


def node_points(q: Sequence[float], payloads: Sequence[float] = PAYLOADS) -> list[OperatingPoint]:
    """The holdable operating points (at rest) at configuration q over ``payloads``."""
    lin = shared()
    return [op for op in (lin.operating_point(q, (0.0, 0.0, 0.0), m) for m in payloads) if op.holdable]


def tune_node(q: Sequence[float], h: float, pm: float = 60.0, gm_db: float = 10.0,
              payloads: Sequence[float] = PAYLOADS) -> Tuning:
    """The gains of one node: :func:`tune` over the holdable payloads at q."""
    return tune(h, node_points(q, payloads), pm, gm_db)


def _tune_node_job(args: tuple[tuple[float, float, float], float, float, float, tuple[float, ...]]) -> Tuning:
    q, h, pm, gm_db, payloads = args
    return tune_node(q, h, pm, gm_db, payloads)


def tune_schedule(h: float, axes: Axes | None = None, pm: float = 60.0, gm_db: float = 10.0,
                  payloads: Sequence[float] = PAYLOADS, workers: int = 1,
                  base: PIDGains | None = None) -> tuple[GainSchedule, list[Tuning]]:
    """A schedule over ``axes`` (default :func:`schedule_axes`) with every node tuned for step h and the targets
    over the holdable ``payloads`` there; returns it with the node tunings (``verified`` False where a node's
    tuning could not meet the targets).  ``base`` gives the shared fields (filter, anti-windup)."""
    axes = axes or schedule_axes()
    base = base or PIDGains()
    nodes = [(a, b, c) for a in axes[0] for b in axes[1] for c in axes[2]]
    jobs = [(q, h, pm, gm_db, tuple(payloads)) for q in nodes]
    if workers > 1:
        # spawn: each worker opens its own FMU instance (a forked copy of the parent's would share its state).
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(_tune_node_job, jobs))
    else:
        results = [_tune_node_job(j) for j in jobs]
    schedule = GainSchedule(
        axes, tuple(r.gains.kp for r in results), tuple(r.gains.ki for r in results),
        tuple(r.gains.kd for r in results), base.derivative_filter, base.anti_windup, base.derivative_on_measurement,
    )
    return schedule, results


@dataclass
class ScheduleAnalysis:
    """Frozen-configuration margins of a schedule: at the nodes (``nodes``) and at random configurations between
    them (``between``), per joint the worst case, and the coupled sampled loop's stability."""

    h: float
    nodes: list[WorstCase] = field(default_factory=lambda: [WorstCase(j) for j in (1, 2, 3)])
    between: list[WorstCase] = field(default_factory=lambda: [WorstCase(j) for j in (1, 2, 3)])
    n_nodes: int = 0
    n_between: int = 0
    unstable: list[OperatingPoint] = field(default_factory=list)
    worst_radius: float = 0.0
    worst_radius_at: OperatingPoint | None = None

    def meets(self, pm: float = 60.0, gm_db: float = 10.0) -> bool:
        """Every frozen point meets the targets and is stable."""
        return not self.unstable and all(w.meets(pm, gm_db) for w in (*self.nodes, *self.between))


def random_configurations(schedule: GainSchedule, n: int, seed: int = 1) -> list[tuple[float, float, float]]:
    """n configurations drawn uniformly in the schedule's grid box (they fall between nodes almost surely)."""
    rng = np.random.default_rng(seed)
    lo = [ax[0] for ax in schedule.axes]
    hi = [ax[-1] for ax in schedule.axes]
    return [(float(a), float(b), float(c)) for a, b, c in rng.uniform(lo, hi, size=(n, 3))]


def analyse_schedule(schedule: GainSchedule, h: float, n_between: int = 100, payloads: Sequence[float] = PAYLOADS,
                     seed: int = 1) -> ScheduleAnalysis:
    """Margins and coupled stability of the schedule frozen at every node x holdable payload and at ``n_between``
    random configurations x holdable payload (module docstring)."""
    geometry = shared().geometry
    out = ScheduleAnalysis(h)
    for where, configurations in (("nodes", schedule.nodes()),
                                  ("between", random_configurations(schedule, n_between, seed))):
        worst = getattr(out, where)
        for q in configurations:
            gains = schedule.gains_at(q)
            for op in node_points(q, payloads):
                stable, ms = point_margins(op, gains, geometry, h)
                for w, m in zip(worst, ms, strict=True):
                    w.add(m, op)
                rho = spectral_radius(op, gains, geometry, h)
                if rho > out.worst_radius:
                    out.worst_radius, out.worst_radius_at = rho, op
                if not stable:
                    out.unstable.append(op)
                if where == "nodes":
                    out.n_nodes += 1
                else:
                    out.n_between += 1
    return out


def schedule_toml(schedule: GainSchedule, comment: str = "") -> str:
    """The schedule as a gains file (docs/scenarios.md section 2: the ``[schedule]`` table)."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines += [
        f"derivative_filter = {_fmt(schedule.derivative_filter)}",
        f"anti_windup = {'true' if schedule.anti_windup else 'false'}",
        f"derivative_on_measurement = {'true' if schedule.derivative_on_measurement else 'false'}",
        "",
        "[schedule]",
        f"every = {schedule.every}",
    ]
    for j, ax in enumerate(schedule.axes, start=1):
        lines.append(f"q{j} = [{', '.join(_fmt(v) for v in ax)}]")
    for name in ("kp", "ki", "kd"):
        lines.append(f"{name} = [")
        lines += [f"  [{', '.join(_fmt(v) for v in t)}]," for t in getattr(schedule, name)]
        lines.append("]")
    return "\n".join(lines) + "\n"


def write_schedule(path: str | Path, schedule: GainSchedule, comment: str = "") -> Path:
    """Write a schedule gains file; returns its path."""
    path = Path(path)
    with replacing(path) as tmp:
        tmp.write_text(schedule_toml(schedule, comment))
    return path


def worst_summary(worst: Sequence[WorstCase]) -> str:
    """One line per joint: worst PM and GM and where."""
    out = []
    for w in worst:
        if w.pm is None or w.gm is None:
            continue
        gm = min(w.gm.gm_db, -20.0 * math.log10(w.gm.gm_low) if w.gm.gm_low > 0 else math.inf)
        op_pm, op_gm = w.at["pm"], w.at["gm"]
        out.append(f"joint {w.joint}: PM {w.pm.pm:.1f} deg at q = {tuple(round(v, 3) for v in op_pm.q)}, "
                   f"{op_pm.payload:g} kg; GM {gm:.1f} dB at q = {tuple(round(v, 3) for v in op_gm.q)}, "
                   f"{op_gm.payload:g} kg")
    return "\n".join(out)


def schedule_markdown(a: ScheduleAnalysis, title: str, pm: float = 60.0, gm_db: float = 10.0) -> str:
    """The worst margins per joint at the nodes and between them, and the coupled loop's stability."""
    from .report import _rows

    lines = [f"## {title}", "",
             f"Step h = {a.h:g} s; frozen configurations at rest: {a.n_nodes} node x payload points, "
             f"{a.n_between} random in-between configuration x payload points (holdable only); each loop broken at "
             "its joint's torque, the other joints held by their PIDs, the outer loop closed.", "",
             "| joint | where | PM [deg] | w_gc [rad/s] | GM [dB] | lower GM [dB] | delay margin [ms] | Ms "
             "| worst PM at |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += _rows("nodes", a.nodes) + _rows("between", a.between)
    lines.append("")
    for where, worst in (("nodes", a.nodes), ("between nodes", a.between)):
        ok = all(w.meets(pm, gm_db) for w in worst)
        lines.append(f"- {where}: {'meets' if ok else 'does NOT meet'} PM >= {pm:g} deg, GM >= {gm_db:g} dB.")
    n = a.n_nodes + a.n_between
    stab = "stable at every point" if not a.unstable else f"UNSTABLE at {len(a.unstable)} of {n} points"
    lines.append(f"- Coupled sampled loop: {stab}; largest spectral radius {a.worst_radius:.6f}.")
    return "\n".join(lines) + "\n"


def margins_command(args: argparse.Namespace, schedule: GainSchedule, label: str) -> int:
    """``wallmo margins FILE`` for a schedule: :func:`analyse_schedule`, the report written to ``args.out``."""
    from .cli import grid

    a = analyse_schedule(schedule, args.step, args.between, grid(args.grid).payloads)
    text = schedule_markdown(a, f"Margins of the schedule {label}", args.pm, args.gm)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "margins.md"
    with replacing(path) as tmp:
        tmp.write_text(text)
    print(text)
    print(f"wrote {path}")
    return 0 if a.meets(args.pm, args.gm) else 3


def tune_command(args: argparse.Namespace) -> int:
    """``wallmo tune --schedule``: every node of :data:`SCHEDULE_GRID` tuned over its holdable payloads, the
    schedule written to ``args.out`` and analysed (:func:`margins_command`'s report in ``args.report``)."""
    from .cli import grid

    payloads = grid(args.grid).payloads
    schedule, results = tune_schedule(args.step, pm=args.pm, gm_db=args.gm, payloads=payloads, workers=args.workers)
    failed = [r for r in results if not r.verified]
    comment = (
        f"Gain schedule on q tuned by `wallmo tune --step {args.step:g} --schedule`: each of the "
        f"{len(results)} nodes for PM >= {args.pm:g} deg, GM >= {args.gm:g} dB over the payloads it can hold of "
        f"{list(payloads)} kg\n{len(results) - len(failed)} of {len(results)} nodes verified (docs/tuning.md)"
    )
    path = write_schedule(args.out, schedule, comment)
    print(f"wrote {path} ({len(results) - len(failed)} of {len(results)} nodes verified)")
    try:
        args.out = args.report
        code = margins_command(args, schedule, path.name)
    except KeyboardInterrupt:
        raise Interrupted([path]) from None
    return 0 if code == 0 and not failed else 3
