"""Tuning of the joint velocity PIDs for a communication step h and target margins over the whole grid.

Method (loop shaping on the worst-case plants, verified exactly on the sampled loop):

Seen from its torque, joint j is an inertia, P_j(s) ~ 1 / (J_j s) above a few rad/s (gravity and friction act
below 10 rad/s), with J_j between J_lo (the other joints free: 1 / (M^-1)_jj, the lightest) and J_hi (the other
joints locked: M_jj, the heaviest) over the grid.  The controller is a PI (kd = 0: on an inertia a derivative term
only adds high-frequency gain, which the sample-and-hold turns into lost gain margin):

    kp_j = alpha J_lo,j / h        (crossover w_c = alpha / h at the lightest inertia)
    ki_j = kp_j / T_i,j,  T_i,j = r J_hi,j / kp_j   (r / w_c at the heaviest inertia)

so alpha sets how close the fastest crossover comes to the sampling (the hold costs w h / 2 rad of phase and the
Nyquist frequency caps the gain margin) and r how far below the slowest crossover the PI zero sits (its phase lag
at the crossover is atan(1 / r)).  For each joint, alpha is searched from 0.8 down (geometric steps of 0.85) and
r over (1, 1.5, 2, 3, 4, 6, 8) for the first pair whose *sampled* loop (ZOH at h, the discrete PID exactly
as JointPIDs runs it, the other joints held by their loops, the outer loop closed) meets the targets at every
grid point with the coupled loop stable; the joints are searched in turn, three sweeps at most, until all pass
together.  With a coarse ``search_points`` grid the result is verified on the full grid and a joint that fails
there has its alpha lowered by 0.85 until all pass.

Integral refinement (``maximise_integral``, the default): the heuristic ki = kp^2 / (r J_hi) is conservative
(at 1 ms joint 1 keeps PM >= 60 deg up to ~3.7 x the heuristic's ki), and ki is what sets the position error
after a torque change: a torque step dT costs int(e) dt = dT / ki of joint position before the slow outer loop
corrects it, which is what takes the Lift scenario off its path.  So, with kp fixed, each ki_j in turn (joints
1, 2, 3) is raised to the largest value, by bisection on log ki between ki / 8 and 16 ki, whose sampled loop
still meets the targets at *every* point of the full grid (the coupled loop stable); the joints interact (a
larger ki_1 lowers joint 3's limit), so the later joints may come out lower.  The result is verified for all
joints on the full grid; if that fails the heuristic gains are kept.  kp is not raised: the gain margin at the
lightest inertia (0 kg, the arm folded) caps it, and a derivative term only adds to that capped
high-frequency gain (docs/tuning.md).

Each check of candidate gains is a pass over the grid that stops at the first failing point; the point that
failed last is tried first, since the same point usually fails the next candidate too.  The passes run in a
:class:`~harness.tuning.parallel.PointPool` (``pool=``) and report to a :class:`~harness.tuning.progress.Progress`
(``progress=``) in two stages: the proportional gains (the search and its verification) and the integral gains.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..controllers import PIDGains
from ..files import write_text
from ..schedule import GainSchedule
from .analysis import meets_targets
from .linearise import OperatingPoint, shared
from .parallel import PointPool
from .progress import Progress

__all__ = [
    "ALPHAS",
    "RATIOS",
    "Tuning",
    "gains_toml",
    "inertia_range",
    "loop_options_toml",
    "maximise_integral",
    "pi_gains",
    "toml_number",
    "tune",
    "write_gains",
]

ALPHAS = tuple(0.8 * 0.85**k for k in range(28))
RATIOS = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)


@dataclass(frozen=True)
class Tuning:
    """The result of :func:`tune`: the gains and the design parameters per joint."""

    gains: PIDGains
    h: float
    pm: float
    gm_db: float
    alpha: tuple[float, float, float]
    ratio: tuple[float, float, float]
    j_lo: tuple[float, float, float]
    j_hi: tuple[float, float, float]
    verified: bool


def inertia_range(points: Sequence[OperatingPoint]) -> tuple[np.ndarray, np.ndarray]:
    """(J_lo, J_hi) per joint over the points: min 1 / (M^-1)_jj and max M_jj."""
    lo = np.full(3, math.inf)
    hi = np.zeros(3)
    for op in points:
        minv = op.B[3:, :]
        lo = np.minimum(lo, 1.0 / np.diag(minv))
        hi = np.maximum(hi, np.diag(op.inertia()))
    return lo, hi


def pi_gains(alpha: Sequence[float], ratio: Sequence[float], j_lo: Sequence[float], j_hi: Sequence[float],
             h: float, base: PIDGains | None = None) -> PIDGains:
    """The PI gains of the method (module docstring); the other fields (filter, anti-windup, ...) from ``base``."""
    kp = tuple(float(alpha[j] * j_lo[j] / h) for j in range(3))
    ki = tuple(float(kp[j] ** 2 / (ratio[j] * j_hi[j])) for j in range(3))
    base = base or PIDGains()
    return replace(base, kp=kp, ki=ki, kd=(0.0, 0.0, 0.0))


def _passes(gains: PIDGains, h: float, pool: PointPool, idx: Sequence[int], joint: int, pm: float, gm_db: float,
            order: list[int], progress: Progress | None, note: str) -> bool:
    """Joint ``joint``'s sampled loop meets the targets at every point ``idx`` of the pool, in the order ``order``
    (positions in ``idx``; the first failing point is moved to its front); ``note`` for the progress line."""
    if progress:
        progress.check(note, len(order))
    args = (gains, shared().geometry, h, joint, pm, gm_db)
    k = pool.first_failure(meets_targets, [idx[i] for i in order], args, progress)
    if k is None:
        return True
    order.insert(0, order.pop(k))
    return False


def maximise_integral(gains: PIDGains, h: float, points: Sequence[OperatingPoint], pm: float = 60.0,
                      gm_db: float = 10.0, joints: Sequence[int] = (1, 2, 3), down: float = 8.0, up: float = 16.0,
                      iterations: int = 9, backoff: float = 0.97, pool: PointPool | None = None,
                      progress: Progress | None = None) -> tuple[PIDGains, bool]:
    """Raise each ki_j (in the order ``joints``) to the largest value in [ki / down, ki up] that meets the targets at
    every point (bisection on log ki, ``iterations`` halvings, then x ``backoff`` for a little room); returns the
    gains and whether all three joints then pass at every point (if not, ``gains`` is returned unchanged).  The
    points are evaluated in ``pool`` (None: in this process), as one ``progress`` stage."""
    points = list(points)
    pool = pool or PointPool(points)
    idx = pool.indices(points)
    n = len(points)
    if progress:
        progress.stage("integral gains", (len(joints) * iterations + 3) * n)
    g = gains
    orders = {j: list(range(n)) for j in (1, 2, 3)}
    for joint in joints:
        j = joint - 1

        def with_ki(v: float, g: PIDGains = g, j: int = j) -> PIDGains:
            return replace(g, ki=tuple(v if i == j else g.ki[i] for i in range(3)))

        lo, hi = math.log(g.ki[j] / down), math.log(g.ki[j] * up)
        best = None
        for step in range(iterations):
            mid = 0.5 * (lo + hi)
            note = f"joint {joint}, ki {math.exp(mid):.4g}, step {step + 1}/{iterations}"
            if _passes(with_ki(math.exp(mid)), h, pool, idx, joint, pm, gm_db, orders[joint], progress, note):
                lo, best = mid, math.exp(mid)
            else:
                hi = mid
        if best is not None:
            g = with_ki(best * backoff)
    ok = all(_passes(g, h, pool, idx, j, pm, gm_db, list(range(n)), progress, f"verifying joint {j}")
             for j in (1, 2, 3))
    return (g, True) if ok else (gains, False)


class _Search(NamedTuple):
    """What every candidate of :func:`tune` is judged with."""

    h: float
    pool: PointPool
    pm: float
    gm_db: float
    progress: Progress | None
    j_lo: np.ndarray
    j_hi: np.ndarray
    base: PIDGains | None

    def gains(self, alpha: Sequence[float], ratio: Sequence[float]) -> PIDGains:
        return pi_gains(alpha, ratio, self.j_lo, self.j_hi, self.h, self.base)

    def passes(self, g: PIDGains, idx: Sequence[int], joint: int, order: list[int], what: str) -> bool:
        """:func:`_passes` on the points ``idx`` in the order ``order`` (its first failure moved to the front)."""
        return _passes(g, self.h, self.pool, idx, joint, self.pm, self.gm_db, order, self.progress, what)


def _search_alphas(search: _Search, alpha: list[float], ratio: list[float], idx: Sequence[int], n: int) -> bool:
    """Up to three sweeps over the joints: each joint's largest alpha (ALPHAS, largest first) with the first ratio
    (RATIOS) that passes, the others held; True once the gains pass on every joint (``alpha``, ``ratio`` updated in
    place)."""
    for _sweep in range(3):
        for j in range(3):
            _search_joint(search, alpha, ratio, idx, n, j)
        g = search.gains(alpha, ratio)
        if all(search.passes(g, idx, j + 1, list(range(n)), f"checking joint {j + 1}") for j in range(3)):
            return True
    return False


def _search_joint(search: _Search, alpha: list[float], ratio: list[float], idx: Sequence[int], n: int,
                  j: int) -> None:  # fmt: skip
    """Joint j's first (alpha, r) of ALPHAS x RATIOS that passes, into ``alpha`` and ``ratio``; the points are
    tried from the last failure on."""
    order = list(range(n))
    for a in ALPHAS:
        for r in RATIOS:
            al, ra = list(alpha), list(ratio)
            al[j], ra[j] = a, r
            if search.passes(search.gains(al, ra), idx, j + 1, order, f"joint {j + 1}, alpha {a:.3g}, r {r:g}"):
                alpha[j], ratio[j] = a, r
                return


def _lower_until_verified(search: _Search, alpha: list[float], ratio: list[float], full_idx: Sequence[int],
                          n: int) -> bool:  # fmt: skip
    """The gains found on the search points verified on all ``n`` points, each failing joint's alpha lowered by
    15 % at a time (at most 20 times); True once they pass."""
    for _ in range(20):
        g = search.gains(alpha, ratio)
        failing = [j for j in range(3) if not search.passes(g, full_idx, j + 1, list(range(n)),
                                                            f"verifying joint {j + 1} on all {n} points")]
        if not failing:
            return True
        for j in failing:
            alpha[j] *= 0.85
    return False


def tune(h: float, points: Sequence[OperatingPoint], pm: float = 60.0, gm_db: float = 10.0,
         base: PIDGains | None = None, search_points: Sequence[OperatingPoint] | None = None,
         maximise_ki: bool = True, pool: PointPool | None = None, progress: Progress | None = None) -> Tuning:
    """PI gains for communication step h that meet phase margin >= pm deg and gain margin >= gm_db dB at every
    operating point in ``points`` (module docstring for the method).  ``search_points`` (e.g. a coarser grid)
    speeds up the search; the result is then verified on ``points`` and alpha lowered where it fails.  With
    ``maximise_ki`` each ki is then raised to its largest value that still meets the targets on ``points``
    (:func:`maximise_integral`; ``Tuning.ratio`` stays the heuristic's r).  The points are evaluated in ``pool``
    (it must hold both sets; None: in this process), reported to ``progress`` in two stages."""
    if not points:
        raise ValueError("no operating points to tune on")
    full = list(points)
    points = list(search_points) if search_points else full
    in_full = {id(op) for op in full}
    pool = pool or PointPool(full + [op for op in points if id(op) not in in_full])
    full_idx, idx = pool.indices(full), pool.indices(points)
    if progress:
        progress.stage("proportional gains")
    j_lo, j_hi = inertia_range(full)
    alpha = [0.2, 0.2, 0.2]
    ratio = [4.0, 4.0, 4.0]
    search = _Search(h, pool, pm, gm_db, progress, j_lo, j_hi, base)
    verified = _search_alphas(search, alpha, ratio, idx, len(points))
    if search_points:
        verified = _lower_until_verified(search, alpha, ratio, full_idx, len(full))
    g = pi_gains(alpha, ratio, j_lo, j_hi, h, base)
    if maximise_ki and verified:
        g, _ = maximise_integral(g, h, full, pm, gm_db, pool=pool, progress=progress)
    elif progress:
        progress.stage("integral gains: not raised" + ("" if verified else ", the gains were not verified"), 0)
    return Tuning(g, h, pm, gm_db, (alpha[0], alpha[1], alpha[2]), (ratio[0], ratio[1], ratio[2]),
                  (float(j_lo[0]), float(j_lo[1]), float(j_lo[2])), (float(j_hi[0]), float(j_hi[1]), float(j_hi[2])),
                  verified)


def toml_number(v: float) -> str:
    """A gain as a gains file writes it: the shortest repr that reads back exactly, ``inf`` for no filter."""
    if math.isinf(v):
        return "inf"
    return repr(float(v))


def loop_options_toml(gains: PIDGains | GainSchedule) -> list[str]:
    """The gains file lines of what a gains file and a schedule share: the derivative filter, anti-windup and
    derivative on the measurement."""
    return [
        f"derivative_filter = {toml_number(gains.derivative_filter)}",
        f"anti_windup = {'true' if gains.anti_windup else 'false'}",
        f"derivative_on_measurement = {'true' if gains.derivative_on_measurement else 'false'}",
    ]


def gains_toml(gains: PIDGains, comment: str = "") -> str:
    """The gains as a ``[control] gains = "file.toml"`` file (harness.scenario's format)."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines += [
        f"kp = [{', '.join(toml_number(v) for v in gains.kp)}]",
        f"ki = [{', '.join(toml_number(v) for v in gains.ki)}]",
        f"kd = [{', '.join(toml_number(v) for v in gains.kd)}]",
        *loop_options_toml(gains),
    ]
    return "\n".join(lines) + "\n"


def write_gains(path: str | Path, gains: PIDGains, comment: str = "") -> Path:
    """Write a gains file; returns its path."""
    return write_text(path, gains_toml(gains, comment))

