"""Tuning and analysis of a gain schedule on q and the held effort (harness/schedule.py).

Tuning: each node q_n of the schedule's grid is tuned like a fixed set of gains (:func:`harness.tuning.tune.tune`:
the PI heuristic, then the integral refinement), but only over the operating points *at that configuration* and,
with payload classes, *of that class*: the payloads of the class's range widened by :data:`CLASS_ROOM` kg on each
side (the estimate's error, :func:`class_payloads`) that the arm can hold there.  Over one configuration the payload
spans joint 1's inertia at most 9:1, against 49:1 over the whole box, and joint 3's inertia is almost all payload
(23:1 at every configuration), which is what the classes take out (docs/tuning.md).  The held-effort table the
controller estimates the payload from comes from the linearisation's trim torques at each node
(:func:`held_table`).  The nodes are tuned independently, on ``workers`` processes (each with its own FMU
instance).  Between nodes the interpolated gains meet plants no node was tuned for, so :func:`repair` then lowers
the gains around random in-between configurations where the targets are missed.

Analysis (:func:`analyse_schedule`): the frozen-configuration margins at every node and at random configurations
between the nodes, at every payload of :data:`ANALYSIS_PAYLOADS` the arm can hold there, with the gains of the
class the controller picks from the effort held there (the interpolated table, as the controller does), and the
coupled sampled loop's stability at each.  A frozen point is the linearisation at rest with the gains held: what
it does not cover (the gains moving while the arm moves) is discussed in docs/tuning.md.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from collections.abc import Collection, Sequence
from concurrent.futures import Executor, as_completed
from contextlib import nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import PIDGains
from ..files import Interrupted, replacing, write_text
from ..schedule import Axes, GainSchedule, Held
from .analysis import PAYLOADS, Grid, WorstCase, point_margins, point_verdicts
from .linearise import OperatingPoint, shared
from .loops import spectral_radius
from .parallel import default_workers, worker_pool
from .progress import Progress
from .tune import Tuning, loop_options_toml, toml_number, tune

__all__ = [
    "ANALYSIS_PAYLOADS",
    "CLASS_BOUNDS",
    "CLASS_ROOM",
    "REPAIR_PER_SEED",
    "REPAIR_SEEDS",
    "SCHEDULE_EVERY",
    "SCHEDULE_GRID",
    "TOP_PAYLOAD",
    "TUNE_ROOM",
    "ConfigurationAnalysis",
    "ScheduleAnalysis",
    "analyse_configuration",
    "analyse_schedule",
    "class_payloads",
    "failures",
    "heaviest_holdable",
    "held_table",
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
CLASS_BOUNDS = (15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0)
"""Payload class boundaries (kg of the estimated payload) of ``wallmo tune --schedule``: nine classes 15 kg wide
(the last 120-130 kg).  The experiment (docs/tuning.md) needs the payload known to about +-12 kg for Slide."""
CLASS_ROOM = 3.0
"""kg each class's nodes are tuned beyond the class's range: the estimate's error between nodes (the held-effort
table interpolated in q: up to ~2 kg on the grid, docs/tuning.md) and its drift."""
TOP_PAYLOAD = 130.0
"""The heaviest payload tuned for and analysed (the grid's, Table 3's largest panel)."""
ANALYSIS_PAYLOADS = tuple(float(m) for m in range(0, 131, 5))
"""The payloads of the schedule's analysis (kg): every 5 kg, so that every class has points inside and at its
boundaries."""
REPAIR_SEEDS = (11, 12, 13, 14, 15, 16, 17)
"""Seeds of the random in-between configurations :func:`repair` runs on after tuning (the analysis uses seed 1,
configurations the repair has not seen)."""
TUNE_ROOM = (1.0, 0.2)
"""What the node tuning of ``wallmo tune --schedule`` aims above the targets (deg of PM, dB of GM), so that the
interpolated gains between the nodes keep some: tuned to the plain targets (and repaired 0.5 deg / 0.1 dB above
them), the schedule with payload classes missed them by up to 0.7 deg at fresh in-between configurations.  The
repair then aims at the plain targets: with the room as well, nearly every configuration fails it (1051 of 1525
after a round) and it takes many rounds (docs/tuning.md)."""
REPAIR_PER_SEED = 200
"""Random in-between configurations per seed of :data:`REPAIR_SEEDS` that :func:`repair` checks, besides the nodes
(where a kp lowered for a gain margin costs phase margin)."""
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


def held_table(axes: Axes) -> tuple[Held, ...]:
    """Per node of ``axes`` the held efforts of joints 1 and 2 at 0 kg and their slopes per kg: the trim torques
    of the linearisation at rest at 0 and :data:`TOP_PAYLOAD` kg (gravity is affine in the payload, so two
    payloads give it exactly)."""
    lin = shared()
    rows = []
    for q in itertools.product(*axes):
        t0 = lin.operating_point(q, (0.0, 0.0, 0.0), 0.0).tau0
        t1 = lin.operating_point(q, (0.0, 0.0, 0.0), TOP_PAYLOAD).tau0
        rows.append((float(t0[0]), float(t0[1]), float((t1[0] - t0[0]) / TOP_PAYLOAD),
                     float((t1[1] - t0[1]) / TOP_PAYLOAD)))
    return tuple(rows)


def heaviest_holdable(q: Sequence[float], top: float = TOP_PAYLOAD) -> float:
    """The heaviest payload (kg, at most ``top``) the arm holds at rest at q, a hair inside the actuator bounds:
    the held torque is affine in the payload, so two trims give it (-1 if not even 0 kg is held)."""
    lin = shared()
    light = lin.operating_point(q, (0.0, 0.0, 0.0), 0.0)
    if not light.holdable:
        return -1.0
    slope = (lin.operating_point(q, (0.0, 0.0, 0.0), top).tau0 - light.tau0) / top
    m = top
    for t0, b, lo, hi in zip(light.tau0, slope, light.tau_min, light.tau_max, strict=True):
        if b > 0.0:
            m = min(m, (hi - t0) / b)
        elif b < 0.0:
            m = min(m, (lo - t0) / b)
    return float(m if m >= top else m * (1.0 - 1e-6))


def class_payloads(bounds: Sequence[float], c: int, q: Sequence[float], room: float = CLASS_ROOM,
                   top: float = TOP_PAYLOAD) -> tuple[float, ...]:
    """The payloads class c's node at q is tuned over: the ends and the middle of its range (boundaries
    ``bounds``, 0 to ``top`` kg at the ends) widened by ``room`` kg (:data:`CLASS_ROOM`) and cut at the heaviest
    payload held at q (the ends set the gains: the lightest caps kp, the heaviest ki); empty if the arm holds none
    of them there; with no bounds, the grid's payloads."""
    if not bounds:
        return PAYLOADS
    edges = (0.0, *bounds, top)
    lo, hi = max(0.0, edges[c] - room), min(heaviest_holdable(q, top), edges[c + 1] + room)
    return (lo, 0.5 * (lo + hi), hi) if hi >= lo else ()


def tune_node(q: Sequence[float], h: float, pm: float = 60.0, gm_db: float = 10.0,
              payloads: Sequence[float] = PAYLOADS) -> Tuning | None:
    """The gains of one node: :func:`tune` over the holdable ``payloads`` at q (None: the arm holds none)."""
    points = node_points(q, payloads)
    return tune(h, points, pm, gm_db) if points else None


def _tune_node_job(args: tuple[tuple[float, float, float], float, float, float, tuple[float, ...]]) -> Tuning | None:
    q, h, pm, gm_db, payloads = args
    return tune_node(q, h, pm, gm_db, payloads)


def _run(pool: Executor | None, fn: Any, jobs: Sequence[Any], progress: Progress | None) -> list[Any]:
    """``fn`` over ``jobs`` in order, on the pool if there is one, one progress point per job."""
    if pool is None:
        out = []
        for j in jobs:
            out.append(fn(j))
            if progress:
                progress.advance()
        return out
    futures = {pool.submit(fn, j): i for i, j in enumerate(jobs)}
    results: list[Any] = [None] * len(jobs)
    for f in as_completed(futures):
        results[futures[f]] = f.result()
        if progress:
            progress.advance()
    return results


def tune_schedule(h: float, axes: Axes | None = None, pm: float = 60.0, gm_db: float = 10.0,
                  payloads: Sequence[float] = PAYLOADS, workers: int = 1, base: PIDGains | None = None,
                  every: int = SCHEDULE_EVERY, bounds: Sequence[float] = (), pool: Executor | None = None,
                  progress: Progress | None = None) -> tuple[GainSchedule, list[Tuning | None]]:
    """A schedule over ``axes`` (default :func:`schedule_axes`) with every node tuned for step h and the targets:
    over the holdable ``payloads`` there (no ``bounds``), or per payload class of ``bounds`` over the class's
    payloads (:func:`class_payloads`).  Returns it with the node tunings, class by class (``verified`` False where
    a node's tuning could not meet the targets; None where the arm holds no payload of the class at the node,
    which then takes the lighter class's gains there).  ``base`` gives the shared fields (filter, anti-windup),
    ``every`` the steps between lookups; the nodes run on ``pool`` (or ``workers`` new processes)."""
    axes = axes or schedule_axes()
    base = base or PIDGains()
    nodes = [(a, b, c) for a in axes[0] for b in axes[1] for c in axes[2]]
    classes = len(bounds) + 1
    jobs = [(q, h, pm, gm_db, tuple(class_payloads(bounds, c, q) if bounds else payloads))
            for c in range(classes) for q in nodes]
    if progress:
        progress.stage(f"tuning {len(nodes)} nodes x {classes} payload classes", len(jobs))
    if pool is None and workers > 1:
        with worker_pool(workers) as own:
            results = _run(own, _tune_node_job, jobs, progress)
    else:
        results = _run(pool, _tune_node_job, jobs, progress)
    gains: list[PIDGains] = []
    for i, r in enumerate(results):
        if r is not None:
            gains.append(r.gains)
        elif i >= len(nodes):
            gains.append(gains[i - len(nodes)])
        else:
            raise ValueError(f"node {nodes[i]}: the arm holds none of the payloads {jobs[i][4]} kg there")
    schedule = GainSchedule(
        axes, tuple(g.kp for g in gains), tuple(g.ki for g in gains), tuple(g.kd for g in gains),
        base.derivative_filter, base.anti_windup, base.derivative_on_measurement, every,
        payload=tuple(bounds), held=held_table(axes) if bounds else (),
    )
    return schedule, results


def _lowered(schedule: GainSchedule, lower: dict[tuple[int, int, int], bool], kp_step: float,
             ki_step: float) -> GainSchedule:
    """The schedule with, for each (class, joint, node) of ``lower``, the joint's ki there times ``ki_step`` (True:
    a phase margin short) or its kp times ``kp_step`` (False: only gain margins short)."""
    kp = [list(t) for t in schedule.kp]
    ki = [list(t) for t in schedule.ki]
    for (c, joint, k), phase in lower.items():
        table, f = (ki, ki_step) if phase else (kp, kp_step)
        table[c * schedule.n_nodes + k][joint - 1] *= f
    return replace(schedule, kp=tuple((a, b, c) for a, b, c in kp), ki=tuple((a, b, c) for a, b, c in ki))


def failures(schedule: GainSchedule, h: float, q: Sequence[float], pm: float, gm_db: float,
             payloads: Sequence[float], classes: Collection[int] | None = None) -> dict[tuple[int, int], bool]:
    """Where the frozen schedule misses the targets at configuration q: {(class, joint): phase margin short} over
    the holdable ``payloads`` and the heaviest one held there (as :func:`analyse_configuration`), each with the
    class the effort held there picks (only the points whose class is in ``classes``, if given)."""
    geometry = shared().geometry
    failing: dict[tuple[int, int], bool] = {}
    for op in node_points(q, (*payloads, heaviest_holdable(q, max(payloads)))):
        c = schedule.payload_class(q, op.tau0)
        if classes is not None and c not in classes:
            continue
        stable, verdicts = point_verdicts(op, schedule.gains_at(q, c), geometry, h, pm, gm_db)
        for (phase_ok, gain_ok), joint in zip(verdicts, (1, 2, 3), strict=True):
            if not (phase_ok and gain_ok and stable):
                failing[(c, joint)] = failing.get((c, joint), False) or not phase_ok
    return failing


def _failures_job(args: tuple[GainSchedule, float, tuple[float, float, float], float, float, tuple[float, ...],
                              frozenset[int] | None]) -> dict[tuple[int, int], bool]:
    return failures(*args)


def repair(schedule: GainSchedule, h: float, configurations: Sequence[Sequence[float]], pm: float = 60.0,
           gm_db: float = 10.0, payloads: Sequence[float] = PAYLOADS, ki_step: float = 0.9, kp_step: float = 0.97,
           max_rounds: int = 20, pool: Executor | None = None,
           progress: Progress | None = None) -> tuple[GainSchedule, int]:
    """Lower the gains around every configuration where the interpolated schedule misses the targets.

    Each node meets them for the plants at the node, but between nodes the interpolated gains meet plants no node
    was tuned for (the inertia and the holdable payloads change with q), and the phase margin there can fall a few
    degrees short.  In rounds: every configuration still failing is checked (on ``pool``; after the first round
    only at the payloads of the classes it failed in: the others passed, and like the configurations that passed
    they are taken to stay passing while gains are lowered elsewhere, which the analysis checks); for each
    (class, joint) whose loop fails at some holdable payload there, the joint's ki (for a phase margin short; ki
    sets the PI zero's lag at the crossover) or kp (for a gain margin short) is lowered by ``ki_step`` /
    ``kp_step`` at the nodes of the configuration's cell in that class, once per node and round however many
    failing configurations share it; until every configuration passes (at most ``max_rounds`` rounds).  A node's
    own margins only gain from a lower ki; the analysis after the repair checks nodes and fresh configurations.
    Returns the schedule and the number of node gains lowered."""
    left: list[tuple[tuple[float, ...], frozenset[int] | None]] = [(tuple(q), None) for q in configurations]
    made = 0
    if progress:  # the first round; each further round is added when it starts (how many is not known)
        progress.stage(f"repair at {len(left)} in-between configurations", len(left))
    for rnd in range(1, max_rounds + 1):
        if progress:
            if rnd > 1:
                progress.extend(len(left))
            progress.check(f"round {rnd}", len(left))
        jobs = [(schedule, h, q, pm, gm_db, tuple(payloads), classes) for q, classes in left]
        found = _run(pool, _failures_job, jobs, progress)
        left = [(q, frozenset(c for c, _ in f)) for (q, _), f in zip(left, found, strict=True) if f]
        if not left:
            break
        # (class, joint, node) -> a phase margin short somewhere (ki lowered) or only gain margins (kp lowered)
        lower: dict[tuple[int, int, int], bool] = {}
        for q, f in zip(jobs, found, strict=True):
            if not f:
                continue
            for k, _w in schedule.weights(q[2]):
                for (c, joint), phase in f.items():
                    lower[(c, joint, k)] = lower.get((c, joint, k), False) or phase
        schedule = _lowered(schedule, lower, kp_step, ki_step)
        made += len(lower)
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


ConfigurationAnalysis = list[tuple[OperatingPoint, bool, list[Any], float]]
"""Per holdable payload at one configuration: (point, coupled loop stable, the joints' margins, spectral radius)."""


def analyse_configuration(schedule: GainSchedule, h: float, q: Sequence[float],
                          payloads: Sequence[float]) -> ConfigurationAnalysis:
    """The frozen schedule at q, every holdable payload of ``payloads`` and the heaviest one held there (up to the
    largest of ``payloads``), each with the class its held effort picks."""
    geometry = shared().geometry
    out = []
    for op in node_points(q, (*payloads, heaviest_holdable(q, max(payloads)))):
        gains = schedule.gains_held(q, op.tau0)
        stable, ms = point_margins(op, gains, geometry, h)
        out.append((op, stable, ms, spectral_radius(op, gains, geometry, h)))
    return out


def _analyse_job(args: tuple[GainSchedule, float, tuple[float, float, float], tuple[float, ...]]
                 ) -> ConfigurationAnalysis:
    return analyse_configuration(*args)


def analyse_schedule(schedule: GainSchedule, h: float, n_between: int = 100,
                     payloads: Sequence[float] = ANALYSIS_PAYLOADS, seed: int = 1, nodes: bool = True,
                     pool: Executor | None = None, progress: Progress | None = None) -> ScheduleAnalysis:
    """Margins and coupled stability of the schedule frozen at every node x holdable payload (unless not
    ``nodes``) and at ``n_between`` random configurations x holdable payload (module docstring); the
    configurations run on ``pool``, one progress point per configuration."""
    out = ScheduleAnalysis(h)
    for where, configurations in (("nodes", schedule.nodes() if nodes else []),
                                  ("between", random_configurations(schedule, n_between, seed))):
        if not configurations:
            continue
        if progress:
            progress.stage(f"margins at the {len(configurations)} {'node' if where == 'nodes' else 'in-between'} "
                           "configurations", len(configurations))
        worst = getattr(out, where)
        jobs = [(schedule, h, tuple(q), tuple(payloads)) for q in configurations]
        for result in _run(pool, _analyse_job, jobs, progress):
            for op, stable, ms, rho in result:
                for w, m in zip(worst, ms, strict=True):
                    w.add(m, op)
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
    if schedule.payload:
        lines.append(f"payload = [{', '.join(toml_number(v) for v in schedule.payload)}]")
        lines.append(f"settle = {toml_number(schedule.settle)}")
        lines.append("held = [")
        lines += [f"  [{', '.join(toml_number(v) for v in row)}]," for row in schedule.held]
        lines.append("]")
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


def _class_note(schedule: GainSchedule) -> str:
    if not schedule.payload:
        return "gains on q alone"
    return (f"{schedule.classes} payload classes (boundaries {list(schedule.payload)} kg of the payload estimated "
            "from the held effort)")


def margins_command(args: argparse.Namespace, schedule: GainSchedule, label: str,
                    progress: Progress | None = None, pool: Executor | None = None) -> int:
    """``wallmo margins FILE`` for a schedule: :func:`analyse_schedule` (every payload of
    :data:`ANALYSIS_PAYLOADS`, or the grid's with ``--grid`` other than full), the report written to
    ``args.out``; progress on ``progress`` (a new one on stderr unless ``--quiet``), the configurations on ``pool``
    (or ``--workers`` new processes)."""
    from .cli import grid

    own = progress is None
    if progress is None:
        progress = Progress("margins", 2, None if args.quiet else sys.stderr)
    payloads = ANALYSIS_PAYLOADS if args.grid == "full" else grid(args.grid).payloads
    workers = args.workers or default_workers()
    if pool is None and workers > 1:
        with worker_pool(workers) as p:
            a = analyse_schedule(schedule, args.step, args.between, payloads, pool=p, progress=progress)
    else:
        a = analyse_schedule(schedule, args.step, args.between, payloads, pool=pool, progress=progress)
    if own:
        progress.close()
    text = schedule_markdown(a, f"Margins of the schedule {label} ({_class_note(schedule)})", args.pm, args.gm)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "margins.md"
    with replacing(path) as tmp:
        tmp.write_text(text)
    print(text)
    print(f"wrote {path}")
    return 0 if a.meets(args.pm, args.gm) else 3


def tune_command(args: argparse.Namespace) -> int:
    """``wallmo tune --schedule``: every node of :data:`SCHEDULE_GRID` tuned per payload class of
    ``args.classes`` (none: over its holdable payloads), the gains lowered where the interpolation misses the
    targets (:func:`repair` at the nodes and :data:`REPAIR_PER_SEED` random configurations per seed of
    :data:`REPAIR_SEEDS`), the schedule written to ``args.out`` and analysed (:func:`margins_command`'s report in
    ``args.report``, with the schedule as tuned before the repair, ``unrepaired.toml``).  Progress on stderr,
    stage by stage; every stage runs on one pool of ``--workers`` processes."""
    from .cli import grid

    bounds = CLASS_BOUNDS if args.classes is None else tuple(args.classes)
    payloads = ANALYSIS_PAYLOADS if bounds and args.grid == "full" else grid(args.grid).payloads
    progress = Progress("tune", 4, None if args.quiet else sys.stderr)
    workers = args.workers or default_workers()
    with worker_pool(workers) if workers > 1 else nullcontext() as pool:
        pm, gm_db = args.pm + TUNE_ROOM[0], args.gm + TUNE_ROOM[1]
        schedule, results = tune_schedule(args.step, pm=pm, gm_db=gm_db, payloads=grid(args.grid).payloads,
                                          bounds=bounds, pool=pool, progress=progress)
        report = Path(args.report)
        report.mkdir(parents=True, exist_ok=True)
        write_schedule(report / "unrepaired.toml", schedule, "the schedule as tuned, before the repair")
        tuned = [r for r in results if r is not None]
        failed = [r for r in tuned if not r.verified]
        between = [*schedule.nodes(),
                   *(q for seed in REPAIR_SEEDS for q in random_configurations(schedule, REPAIR_PER_SEED, seed))]
        schedule, made = repair(schedule, args.step, between, args.pm, args.gm, payloads, pool=pool,
                                progress=progress)
        classes = (f" in {schedule.classes} payload classes (boundaries {list(bounds)} kg, each tuned "
                   f"{CLASS_ROOM:g} kg beyond)") if bounds else ""
        comment = (
            f"Gain schedule tuned by `wallmo tune --step {args.step:g} --schedule`: {schedule.n_nodes} nodes"
            f"{classes} for PM >= {pm:g} deg,\nGM >= {gm_db:g} dB (the targets {args.pm:g} deg, {args.gm:g} dB and "
            f"room) over the payloads they can hold; "
            f"{len(tuned) - len(failed)} of {len(tuned)} node tunings verified"
            f"{f' ({len(results) - len(tuned)} nodes hold no payload of their class)' if bounds else ''};\nthen "
            f"{made} reductions around the nodes and {len(between) - schedule.n_nodes} random in-between "
            f"configurations (seeds {REPAIR_SEEDS}, at the targets);\ngains looked up every {schedule.every} steps "
            "(docs/tuning.md)"
        )
        path = write_schedule(args.out, schedule, comment)
        try:
            args.out = args.report
            code = margins_command(args, schedule, path.name, progress, pool)
        except KeyboardInterrupt:
            raise Interrupted([path]) from None
    progress.close()
    print(f"wrote {path} ({len(tuned) - len(failed)} of {len(tuned)} node tunings verified)")
    return 0 if code == 0 and not failed else 3

