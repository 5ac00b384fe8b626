"""Whether a run's communication step can be trusted with its gains: the largest step at which the coupled sampled
loop (the FMU linearised through Model Exchange, ZOH at h, the discrete PIDs and Fig. 7's outer loop closed,
:mod:`harness.tuning.loops`) is stable over the joint box at every payload, for the run's FMU parameters.

A run above that step diverges somewhere (the default gains, stable to 5.4e-5 s, run Lift at 1 ms with every joint
at its bound and still moving after 1 s, 55 mm off the path), so ``wallmo run`` refuses it with the figure unless
``--force``, and a sweep refuses such a case before any runs (unless ``wallmo sweep --force``).  The check uses
:data:`CHECK_GRID` (3 configurations per joint x 0, 65 and 130 kg): a fifth of a second against the full grid's
1.5 s, and for every gains file shipped or tuned here the same limit as the full grid.  A check is cached per
(gains, outer gain, FMU parameters but the payload and the start, step), so a sweep over poses and payloads pays
it once; ``StepLimits`` holds that cache, one per command, no state outside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from fmpy.fmi1 import FMICallException

from ..controllers import PIDGains
from ..kinematics import Geometry
from ..scenario import with_parameters
from ..schedule import GainSchedule
from .analysis import Grid, grid_step_limit
from .linearise import OperatingPoint, shared
from .loops import largest_stable_step, spectral_radius

__all__ = ["CHECK_GRID", "StepLimit", "StepLimits"]

CHECK_GRID = Grid(n=3, payloads=(0.0, 65.0, 130.0))
"""The operating points of the check: 27 configurations (2 % inside each joint limit) x 3 payloads, those the arm
can hold."""

_NOT_THE_PLANT = ("m_payload", "h_int", "q_start[1]", "q_start[2]", "q_start[3]", "qd_start[1]", "qd_start[2]",
                  "qd_start[3]")  # fmt: skip
"""Parameters the loop's stability over the grid does not depend on: the grid sweeps the payload itself, the start
is where a run begins, not the plant, and h_int is the Co-Simulation integrator (the check linearises the
equations)."""


@dataclass(frozen=True)
class StepLimit:
    """The largest stable communication step, s, and the operating point that sets it (None: stable everywhere up
    to the scan's end, 0.1 s)."""

    h_max: float
    at: OperatingPoint | None

    def refusal(self, step: float) -> str:
        """Why ``step`` cannot be trusted, or ``""`` if it can."""
        if step <= self.h_max:
            return ""
        where = ""
        if self.at is not None:
            q = ", ".join(f"{v:.3f}" for v in self.at.q)
            where = f" at q = ({q}), {self.at.payload:g} kg"
        if self.h_max == 0.0:
            return f"its gains do not stabilise the loop at any step (the coupled sampled loop{where})"
        return (
            f"the step {step:g} s is above the largest stable step of its gains, {self.h_max:.3g} s: the coupled "
            f"sampled loop is unstable at that step{where}, and a run that goes there diverges; use gains tuned "
            f"for the step (wallmo tune --step {step:g})"
        )


@dataclass
class StepLimits:
    """The check of a run's step against its gains, computed on demand: the grid's linearisations kept per plant
    parameters, the verdict per (gains, P, plant parameters, step)."""

    grid: Grid = CHECK_GRID
    _points: dict[tuple, tuple[list[OperatingPoint], Geometry]] = field(default_factory=dict)
    _refusals: dict[tuple, str] = field(default_factory=dict)

    def refusal(
        self, gains: PIDGains | GainSchedule, parameters: Mapping[str, float], P: Sequence[float], step: float
    ) -> str:
        """Why a run at ``step`` with ``gains``, outer gain ``P`` and the FMU ``parameters`` cannot be trusted, or
        ``""``.  The loop is checked at ``step`` at every grid point first (one eigenvalue problem each); only
        where it is unstable is the largest stable step searched, for the message."""
        plant = tuple(sorted((k, float(v)) for k, v in parameters.items() if k not in _NOT_THE_PLANT))
        P = tuple(float(p) for p in P)
        key = (gains, P, plant, float(step))
        if key not in self._refusals:
            points, geometry = self._grid(plant)
            stable = all(spectral_radius(op, _at(gains, op), geometry, step, P) < 1.0 for op in points)
            self._refusals[key] = "" if stable else self.limit(gains, dict(plant), P).refusal(step)
        return self._refusals[key]

    def limit(self, gains: PIDGains | GainSchedule, parameters: Mapping[str, float], P: Sequence[float]) -> StepLimit:
        """The largest stable step of ``gains`` (a schedule: its gains at each point, frozen) with outer gain ``P``
        on the FMU with ``parameters``."""
        plant = tuple(sorted((k, float(v)) for k, v in parameters.items() if k not in _NOT_THE_PLANT))
        points, geometry = self._grid(plant)
        if not points:  # nothing the arm can hold: no loop to judge, the verdict will say what happens
            return StepLimit(math.inf, None)
        P = tuple(float(p) for p in P)
        if isinstance(gains, PIDGains):
            return StepLimit(*grid_step_limit(gains, points, geometry, P))
        best, at = math.inf, None
        for op in points:
            h = largest_stable_step(op, _at(gains, op), geometry, P)
            if h < best:
                best, at = h, op
        return StepLimit(best, at)

    def _grid(self, plant: tuple[tuple[str, float], ...]) -> tuple[list[OperatingPoint], Geometry]:
        """The holdable points of the grid for these plant parameters, linearised once."""
        if plant not in self._points:
            lin = shared()
            params = dict(plant)
            # The joint box and the outer loop's Jacobian follow the run's parameters (its limits, its lengths).
            geometry = Geometry.from_model_description(with_parameters(lin.md, params))
            points = []
            try:
                for m in self.grid.payloads:
                    for q in self.grid.configurations(geometry):
                        op = lin.operating_point(q, (0.0, 0.0, 0.0), m, params)
                        if op.holdable:
                            points.append(op)
            except FMICallException:  # the FMU refuses these parameters: the run will say so, there is no loop
                points = []
            self._points[plant] = (points, geometry)
        return self._points[plant]


def _at(gains: PIDGains | GainSchedule, op: OperatingPoint) -> PIDGains:
    """The gains the controller runs at an operating point: a schedule's, frozen there (its payload class the one
    the effort held there gives)."""
    return gains if isinstance(gains, PIDGains) else gains.gains_held(op.q, op.tau0)
