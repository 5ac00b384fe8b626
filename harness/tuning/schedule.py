"""Tuning and analysis of a gain schedule on q (harness/schedule.py).

Tuning: each node q_n of the schedule's grid is tuned like a fixed set of gains (:func:`harness.tuning.tune.tune`:
the PI heuristic, then the integral refinement), but only over the operating points *at that configuration*: every
payload of the grid the arm can hold there.  Over one configuration the payload spans joint 1's inertia at most
9:1, against 49:1 over the whole box, which is what lets the gains rise (docs/tuning.md).  The nodes are tuned
independently, on ``workers`` processes (each with its own FMU instance).  Between nodes the interpolated gains
meet plants no node was tuned for, so :func:`repair` then lowers the gains around random in-between
configurations where the targets are missed.

Analysis (:func:`analyse_schedule`): the frozen-configuration margins at every node and payload (the grid of the
node tuning) and at random configurations between the nodes, where the interpolated gains meet plants no node was
tuned for, with the coupled sampled loop's stability at each.  A frozen point is the linearisation at rest with the
gains held: what it does not cover (the gains moving while the arm moves) is discussed in docs/tuning.md.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..controllers import PIDGains
from ..files import Interrupted, replacing, write_text
from ..schedule import Axes, GainSchedule
from .analysis import PAYLOADS, Grid, WorstCase, point_margins
from .linearise import OperatingPoint, shared
from .loops import spectral_radius
from .tune import Tuning, loop_options_toml, toml_number, tune

__all__ = [
    "REPAIR_ROOM",
    "REPAIR_SEEDS",
    "SCHEDULE_EVERY",
    "SCHEDULE_GRID",
    "ScheduleAnalysis",
    "analyse_schedule",
    "margins_command",
    "node_points",
    "random_configurations",
    "repair",
    "schedule_axes",
    "schedule_markdown",
    "schedule_toml",
    "tune_command",
    "tune_node",
    "tune_schedule",
    "write_schedule",
]

SCHEDULE_GRID = Grid()
"""The schedule's nodes: the full analysis grid's 5 x 5 x 5 configurations (2 % inside the limits)."""
REPAIR_SEEDS = (11, 12, 13, 14, 15, 16, 17)
"""Seeds of the random in-between configurations :func:`repair` runs on after tuning (the analysis uses seed 1,
configurations the repair has not seen)."""
REPAIR_ROOM = (0.5, 0.1)
"""What :func:`repair` aims above the targets (deg of PM, dB of GM): the configurations it has not seen lie between
those it has, and with no room they missed by up to 0.06 deg / 0.04 dB (docs/tuning.md)."""
SCHEDULE_EVERY = 10
"""Steps between gain lookups of a tuned schedule: a lookup costs about eight PID updates (docs/tuning.md)."""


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
                  payloads: Sequence[float] = PAYLOADS, workers: int = 1, base: PIDGains | None = None,
                  every: int = SCHEDULE_EVERY) -> tuple[GainSchedule, list[Tuning]]:
    """A schedule over ``axes`` (default :func:`schedule_axes`) with every node tuned for step h and the targets
    over the holdable ``payloads`` there; returns it with the node tunings (``verified`` False where a node's
    tuning could not meet the targets).  ``base`` gives the shared fields (filter, anti-windup), ``every`` the
    steps between lookups."""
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
        every,
    )
    return schedule, results


def _scaled(schedule: GainSchedule, nodes: Sequence[int], joint: int, kp: float, ki: float) -> GainSchedule:
    """The schedule with joint's kp and ki multiplied by ``kp`` and ``ki`` at ``nodes``."""
    j = joint - 1

    def scale(table: tuple[tuple[float, float, float], ...], f: float) -> tuple[tuple[float, float, float], ...]:
        return tuple((*t[:j], t[j] * f, *t[j + 1:]) if k in nodes else t for k, t in enumerate(table))  # type: ignore[misc]

    return replace(schedule, kp=scale(schedule.kp, kp), ki=scale(schedule.ki, ki))


def repair(schedule: GainSchedule, h: float, configurations: Sequence[Sequence[float]], pm: float = 60.0,
           gm_db: float = 10.0, payloads: Sequence[float] = PAYLOADS, ki_step: float = 0.9, kp_step: float = 0.97,
           max_rounds: int = 12) -> tuple[GainSchedule, int]:
    """Lower the gains around every configuration where the interpolated schedule misses the targets.

    Each node meets them for the plants at the node, but between nodes the interpolated gains meet plants no node
    was tuned for (the inertia and the holdable payloads change with q), and the phase margin there can fall a few
    degrees short.  At each configuration in turn, for each joint whose loop fails at some holdable payload, the
    joint's ki (for a phase margin short; ki sets the PI zero's lag at the crossover) or kp (for a gain margin
    short) is lowered by ``ki_step`` / ``kp_step`` at the nodes of its cell, until the configuration passes (at most
    ``max_rounds`` times).  A node's own margins only gain from a lower ki; the analysis after the repair checks
    nodes and fresh configurations.  Returns the schedule and the number of reductions made."""
    geometry = shared().geometry
    made = 0
    for q in configurations:
        ops = node_points(q, payloads)
        for _ in range(max_rounds):
            gains = schedule.gains_at(q)
            cell = [k for k, _w in schedule.weights(q)]
            failing = {}
            for op in ops:
                stable, ms = point_margins(op, gains, geometry, h)
                for m, joint in zip(ms, (1, 2, 3), strict=True):
                    if not m.meets(pm, gm_db) or not stable:
                        failing.setdefault(joint, m.pm < pm)
            if not failing:
                break
            for joint, phase in failing.items():
                schedule = _scaled(schedule, cell, joint, 1.0 if phase else kp_step, ki_step if phase else 1.0)
                made += 1
    return schedule, made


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
                     seed: int = 1, nodes: bool = True) -> ScheduleAnalysis:
    """Margins and coupled stability of the schedule frozen at every node x holdable payload (unless not
    ``nodes``) and at ``n_between`` random configurations x holdable payload (module docstring)."""
    geometry = shared().geometry
    out = ScheduleAnalysis(h)
    for where, configurations in (("nodes", schedule.nodes() if nodes else []),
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
        *loop_options_toml(schedule),
        "",
        "[schedule]",
        f"every = {schedule.every}",
    ]
    for j, ax in enumerate(schedule.axes, start=1):
        lines.append(f"q{j} = [{', '.join(toml_number(v) for v in ax)}]")
    for name in ("kp", "ki", "kd"):
        lines.append(f"{name} = [")
        lines += [f"  [{', '.join(toml_number(v) for v in t)}]," for t in getattr(schedule, name)]
        lines.append("]")
    return "\n".join(lines) + "\n"


def write_schedule(path: str | Path, schedule: GainSchedule, comment: str = "") -> Path:
    """Write a schedule gains file; returns its path."""
    return write_text(path, schedule_toml(schedule, comment))


def schedule_markdown(a: ScheduleAnalysis, title: str, pm: float = 60.0, gm_db: float = 10.0) -> str:
    """The worst margins per joint at the nodes and between them, and the coupled loop's stability."""
    from .report import margin_rows

    lines = [f"## {title}", "",
             f"Step h = {a.h:g} s; frozen configurations at rest: {a.n_nodes} node x payload points, "
             f"{a.n_between} random in-between configuration x payload points (holdable only); each loop broken at "
             "its joint's torque, the other joints held by their PIDs, the outer loop closed.", "",
             "| joint | where | PM [deg] | w_gc [rad/s] | GM [dB] | lower GM [dB] | delay margin [ms] | Ms "
             "| worst PM at |",
             "|---|---|---|---|---|---|---|---|---|"]
    analysed = [(where, worst) for where, worst in (("nodes", a.nodes), ("between", a.between))
                if all(w.pm is not None for w in worst)]
    for where, worst in analysed:
        lines += margin_rows(where, worst)
    lines.append("")
    for where, worst in analysed:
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
    """``wallmo tune --schedule``: every node of :data:`SCHEDULE_GRID` tuned over its holdable payloads, the gains
    lowered where the interpolation misses the targets (:func:`repair` at ``args.between`` random configurations
    per seed of :data:`REPAIR_SEEDS`), the schedule written to ``args.out`` and analysed (:func:`margins_command`'s
    report in ``args.report``)."""
    from .cli import grid

    payloads = grid(args.grid).payloads
    workers = args.workers or os.cpu_count() or 1
    schedule, results = tune_schedule(args.step, pm=args.pm, gm_db=args.gm, payloads=payloads, workers=workers)
    failed = [r for r in results if not r.verified]
    between = [q for seed in REPAIR_SEEDS for q in random_configurations(schedule, args.between, seed)]
    schedule, made = repair(schedule, args.step, between, args.pm + REPAIR_ROOM[0], args.gm + REPAIR_ROOM[1],
                            payloads)
    comment = (
        f"Gain schedule on q tuned by `wallmo tune --step {args.step:g} --schedule`: each of the {len(results)} "
        f"nodes for PM >= {args.pm:g} deg,\nGM >= {args.gm:g} dB over the payloads it can hold of {list(payloads)} "
        f"kg; {len(results) - len(failed)} of {len(results)} nodes verified;\nthen {made} reductions around "
        f"{len(between)} random in-between configurations (seeds {REPAIR_SEEDS}, targets raised by {REPAIR_ROOM});"
        f"\ngains looked up every {schedule.every} steps (docs/tuning.md)"
    )
    path = write_schedule(args.out, schedule, comment)
    print(f"wrote {path} ({len(results) - len(failed)} of {len(results)} nodes verified)")
    try:
        args.out = args.report
        code = margins_command(args, schedule, path.name)
    except KeyboardInterrupt:
        raise Interrupted([path]) from None
    return 0 if code == 0 and not failed else 3
