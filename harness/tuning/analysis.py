"""Loop analysis over a grid of operating points: worst-case margins per joint, coupled stability, the largest
stable communication step.

The grid covers the joint ranges (Table 3, ``inset`` inside each limit) and payloads from 0 to 130 kg, at rest.
Points where the arm cannot be held (the holding torque beyond an actuator bound) are left out: the FMU clamps the
command there and the loop is open (harness/tuning/loops.py, docs/trajectory_generation.md).

The work per point runs in a :class:`~harness.tuning.parallel.PointPool` (``pool=``; worker processes, or this
process) and reports to a :class:`~harness.tuning.progress.Progress` (``progress=``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..controllers import PAPER_P, PIDGains
from ..kinematics import Geometry
from .linearise import Linearizer, OperatingPoint, shared
from .loops import JointLoops, PlantResponse, coupled_eigenvalues, is_stable, largest_stable_step, spectral_radius
from .margins import Margins
from .parallel import PointPool
from .progress import Progress

__all__ = [
    "FULL_GRID",
    "PAYLOADS",
    "SMALL_GRID",
    "Grid",
    "GridAnalysis",
    "PointAnalysis",
    "WorstCase",
    "analyse",
    "grid_step_limit",
    "meets_targets",
    "point_margins",
    "point_verdicts",
]

PAYLOADS = (0.0, 20.0, 40.0, 65.0, 90.0, 110.0, 130.0)
"""Payloads (kg) of the full grid."""


@dataclass(frozen=True)
class Grid:
    """Configurations (``n`` per joint, evenly spaced ``inset`` of the range inside the limits) x payloads."""

    n: int = 5
    payloads: tuple[float, ...] = PAYLOADS
    inset: float = 0.02

    def configurations(self, geometry: Geometry) -> list[tuple[float, float, float]]:
        """The joint configurations of the grid."""
        axes = []
        for lo, hi in zip(geometry.q_min, geometry.q_max, strict=True):
            d = self.inset * (hi - lo)
            axes.append(np.linspace(lo + d, hi - d, self.n))
        return [(float(a), float(b), float(c)) for a, b, c in itertools.product(*axes)]

    def size(self) -> int:
        """The number of operating points before the unholdable ones are left out."""
        return self.n**3 * len(self.payloads)

    def points(self, lin: Linearizer | None = None, progress: Progress | None = None) -> list[OperatingPoint]:
        """The holdable operating points (at rest) of the grid, linearised (each point one ``progress`` step)."""
        lin = lin or shared()
        out = []
        for m in self.payloads:
            for q in self.configurations(lin.geometry):
                op = lin.operating_point(q, (0.0, 0.0, 0.0), m)
                if op.holdable:
                    out.append(op)
                if progress:
                    progress.advance()
        return out


FULL_GRID = Grid()
"""The grid of ``wallmo margins`` and ``wallmo tune``: 5 x 5 x 5 configurations x 7 payloads."""
SMALL_GRID = Grid(n=2, payloads=(0.0, 130.0), inset=0.05)
"""A quick grid (for tests): the corners of the joint box at 0 and 130 kg."""


@dataclass
class WorstCase:
    """The worst margins of one joint over the grid, each with the operating point where it occurs."""

    joint: int
    pm: Margins | None = None
    gm: Margins | None = None
    ms: Margins | None = None
    dm: Margins | None = None
    at: dict[str, OperatingPoint] = field(default_factory=dict)

    def add(self, m: Margins, op: OperatingPoint) -> None:
        """Fold the margins of one point in."""
        gm_m = min(m.gm, 1.0 / m.gm_low if m.gm_low > 0 else math.inf)
        for key, better in (
            ("pm", self.pm is None or m.pm < self.pm.pm),
            ("gm", self.gm is None or gm_m < min(self.gm.gm, 1.0 / self.gm.gm_low if self.gm.gm_low > 0
                                                 else math.inf)),
            ("ms", self.ms is None or m.ms > self.ms.ms),
            ("dm", self.dm is None or m.dm < self.dm.dm),
        ):
            if better:
                setattr(self, key, m)
                self.at[key] = op

    def meets(self, pm: float, gm_db: float) -> bool:
        """True if the worst phase and gain margins meet the targets (and every point was stable)."""
        return (self.pm is not None and self.gm is not None and self.pm.meets(pm, -math.inf)
                and self.gm.meets(-math.inf, gm_db))


@dataclass
class GridAnalysis:
    """Margins of the three joints over a grid, continuous and at the step h, with the coupled loop's
    stability and the largest stable step."""

    gains: PIDGains
    h: float
    continuous: list[WorstCase]
    sampled: list[WorstCase]
    n_points: int
    n_unstable: int
    worst_radius: float
    worst_radius_at: OperatingPoint | None
    h_max: float | None = None
    h_max_at: OperatingPoint | None = None

    def meets(self, pm: float = 60.0, gm_db: float = 10.0) -> bool:
        """True if every sampled loop meets the targets at every point and the coupled loop is stable."""
        return self.n_unstable == 0 and all(w.meets(pm, gm_db) for w in self.sampled)


def point_margins(
    op: OperatingPoint, gains: PIDGains, geometry: Geometry, h: float | None, others: str = "loops",
    joints: Iterable[int] = (1, 2, 3), P: Sequence[float] = PAPER_P, sensitivity: bool = True,
) -> tuple[bool, list[Margins]]:
    """(coupled loop stable, margins of each joint in ``joints``) at one operating point (``sensitivity`` False:
    without the sensitivity peak, see :func:`harness.tuning.margins.margins`)."""
    stable = is_stable(coupled_eigenvalues(op, gains, geometry, h, P), h)
    loops = JointLoops(PlantResponse.of(op, h, geometry, P), gains, h, others)
    return stable, [loops.margins(j, sensitivity).with_stability(stable) for j in joints]


def meets_targets(op: OperatingPoint, gains: PIDGains, geometry: Geometry, h: float | None, joint: int,
                  pm: float, gm_db: float, others: str = "loops", P: Sequence[float] = PAPER_P) -> bool:
    """True if joint ``joint``'s loop meets PM >= ``pm`` deg and GM >= ``gm_db`` dB (:meth:`Margins.meets`) with
    the coupled loop stable: :func:`point_margins`' verdict (from :meth:`JointLoops.meets`), the eigenvalues only
    computed if the margins pass."""
    loops = JointLoops(PlantResponse.of(op, h, geometry, P), gains, h, others, search=joint)
    if not all(loops.meets(joint, pm, gm_db)):
        return False
    return is_stable(coupled_eigenvalues(op, gains, geometry, h, P), h)


def point_verdicts(op: OperatingPoint, gains: PIDGains, geometry: Geometry, h: float | None, pm: float,
                   gm_db: float, others: str = "loops", P: Sequence[float] = PAPER_P
                   ) -> tuple[bool, list[tuple[bool, bool]]]:
    """(coupled loop stable, per joint (phase margin met, gain margins met)) at one operating point: the verdicts
    of :func:`point_margins` without the figures (:meth:`JointLoops.meets`)."""
    stable = is_stable(coupled_eigenvalues(op, gains, geometry, h, P), h)
    loops = JointLoops(PlantResponse.of(op, h, geometry, P), gains, h, others)
    return stable, [loops.meets(j, pm, gm_db) for j in (1, 2, 3)]


PointAnalysis = tuple[list[Margins] | None, bool, list[Margins], float]
"""What :func:`analyse` needs of one point: (continuous margins or None, coupled sampled loop stable, sampled
margins, spectral radius of the coupled sampled loop)."""


def _analyse_point(op: OperatingPoint, gains: PIDGains, geometry: Geometry, h: float, others: str,
                   P: Sequence[float], continuous: bool) -> PointAnalysis:
    mc = point_margins(op, gains, geometry, None, others, P=P)[1] if continuous else None
    stable, ms = point_margins(op, gains, geometry, h, others, P=P)
    return mc, stable, ms, spectral_radius(op, gains, geometry, h, P)


def analyse(
    gains: PIDGains,
    h: float,
    points: Sequence[OperatingPoint],
    geometry: Geometry | None = None,
    others: str = "loops",
    P: Sequence[float] = PAPER_P,
    step_limit: bool = True,
    continuous: bool = True,
    pool: PointPool | None = None,
    progress: Progress | None = None,
) -> GridAnalysis:
    """Worst-case margins per joint over ``points`` (continuous if ``continuous``, and at step h), the worst
    spectral radius of the coupled sampled loop and (``step_limit``) the largest stable step over the grid.

    The points are evaluated in ``pool`` (it must hold them; None: in this process), in one ``progress`` stage.
    """
    geometry = geometry or shared().geometry
    points = list(points)
    pool = pool or PointPool(points)
    idx = pool.indices(points)
    if progress:
        progress.stage("margins over the grid", len(points))
        progress.check("continuous and sampled" if continuous else "sampled", len(points))
    per_point = pool.map(_analyse_point, idx, (gains, geometry, h, others, tuple(P), continuous), progress)
    cont = [WorstCase(j) for j in (1, 2, 3)]
    samp = [WorstCase(j) for j in (1, 2, 3)]
    n_unstable = 0
    worst_rho, worst_at = 0.0, None
    for op, (mc, stable, ms, rho) in zip(points, per_point, strict=True):
        if mc is not None:
            for w, m in zip(cont, mc, strict=True):
                w.add(m, op)
        for w, m in zip(samp, ms, strict=True):
            w.add(m, op)
        if rho > worst_rho:
            worst_rho, worst_at = rho, op
        n_unstable += not stable
    out = GridAnalysis(gains, h, cont, samp, len(points), n_unstable, worst_rho, worst_at)
    if step_limit:
        if progress:
            progress.check("largest stable step", len(points))
        # One task: the search keeps a running minimum from point to point (grid_step_limit); ~1 s on the full grid.
        h_max, at = pool.call(_step_limit, idx, (gains, geometry, tuple(P)))
        out.h_max, out.h_max_at = h_max, None if at is None else points[at]
        if progress:
            progress.advance(len(points))
    return out


def _step_limit(points: Sequence[OperatingPoint], gains: PIDGains, geometry: Geometry,
                P: Sequence[float]) -> tuple[float, int | None]:
    """:func:`grid_step_limit` with the point that sets it as its position in ``points`` (a worker's points are
    copies of the caller's)."""
    h_max, at = grid_step_limit(gains, points, geometry, P)
    return h_max, None if at is None else next(k for k, op in enumerate(points) if op is at)


def grid_step_limit(
    gains: PIDGains, points: Sequence[OperatingPoint], geometry: Geometry | None = None,
    P: Sequence[float] = PAPER_P,
) -> tuple[float, OperatingPoint | None]:
    """The largest communication step at which the coupled sampled loop is stable at every point, and the
    point that sets it.  Each point is first checked at the running minimum, so most cost one evaluation."""
    geometry = geometry or shared().geometry
    best, at = math.inf, None
    for op in points:
        if math.isfinite(best) and spectral_radius(op, gains, geometry, best, P) < 1.0:
            # Stable at the current limit; it can only lower the limit if unstable somewhere below, which the
            # scan of largest_stable_step would find, but a loop stable at h and unstable below is rare: check
            # a few smaller steps.
            if all(spectral_radius(op, gains, geometry, best * f, P) < 1.0 for f in (0.1, 0.3, 0.6)):
                continue
        h = largest_stable_step(op, gains, geometry, P)
        if h < best:
            best, at = h, op
        if best == 0.0:  # unstable at every step somewhere: nothing lower to find
            break
    return best, at
