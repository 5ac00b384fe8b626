"""The kinematic edges of a primitive's path: how far it can go either way before a joint would leave its
Table 3 range (or the tool the workspace), found from the kinematics alone (eq. 4), no dynamics.

The edge-aware and adaptive rules brake to these ends as they brake to a target, so the arm stops on the path
short of the end stops instead of running into them (issue: Move -0.1 m from q = (1.0, 0.75, 0.5708), where q2
reaches its lower limit after -0.07 m, ran into the end stops at 2179 mm off the path under the repaired rule).
"""

from __future__ import annotations

import math

from ..kinematics import JOINT_UNITS, KinematicsError
from ..primitives import Primitive, PrimitiveError
from .base import Edge

__all__ = [
    "JOINT_MARGIN",
    "REACH",
    "SCAN_STEP",
    "kinematic_edges",
]

JOINT_MARGIN = (2e-3, 2e-3, 2e-3)
"""How far inside each joint's Table 3 range the path stops (rad, m, rad).  Braking at an edge, a joint at its
torque bound sets the path and carries it past the edge by up to ~1 mm (acceptance sweep case 2, Lift at 90 kg:
q2 1.05 mm beyond a 0.5 mm margin); 2 mm keeps the end stops clear.  It is also as little as that can be: the
verdict counts a target as reachable up to the range's end, and a path stopped 10 mm short (the first margin,
(0.02, 0.01, 0.02)) failed such targets (case 298: Move 0.089 m at 100 kg stopped at 0.079 m)."""
SCAN_STEP = 2e-3
"""Spacing (m or rad of s) of the scan for the first point outside; the crossing is then bisected."""
REACH = 2.5
"""How far (m or rad of s) an unlimited path is scanned: farther than any joint range allows along any
primitive (joint 2 spans 0.70-1.59 m, joints 1 and 3 under 2.3 rad)."""


def _violation(prim: Primitive, s: float, q0: tuple[float, float, float], margin: tuple) -> str | None:
    """Why s is beyond the edge (a joint past its range shrunk by ``margin`` and moving further out than at the
    start, or the tool off the workspace), or None if s is inside."""
    g = prim.geom
    try:
        q = prim.q_of_s(s)
    except (KinematicsError, PrimitiveError, ValueError):
        return "the tool would leave the arm's workspace"
    for i in range(3):
        lo = g.q_min[i] + margin[i]
        hi = g.q_max[i] - margin[i]
        # A start already within the margin may still move inward; only moving further out is refused.
        if q[i] < lo and q[i] < q0[i]:
            return f"joint {i + 1} would leave its range (q{i + 1} >= {g.q_min[i]:g} {JOINT_UNITS[i]})"
        if q[i] > hi and q[i] > q0[i]:
            return f"joint {i + 1} would leave its range (q{i + 1} <= {g.q_max[i]:g} {JOINT_UNITS[i]})"
    return None


def _edge_toward(prim: Primitive, end: float, margin: tuple) -> Edge | None:
    """The first edge between s = 0 and ``end`` (either sign), or None if the path stays inside up to it."""
    if end == 0.0:
        return None
    d = 1.0 if end > 0.0 else -1.0
    reach = min(abs(end), REACH)
    q0 = prim.q_of_s(0.0)
    n = max(1, math.ceil(reach / SCAN_STEP))
    good = 0.0
    for k in range(1, n + 1):
        s = d * min(k * SCAN_STEP, reach)
        why = _violation(prim, s, q0, margin)
        if why is None:
            good = s
            continue
        bad = s
        for _ in range(30):  # bisect to ~1e-12 of the scan step
            mid = 0.5 * (good + bad)
            w = _violation(prim, mid, q0, margin)
            if w is None:
                good = mid
            else:
                bad, why = mid, w
        return Edge(good, why)
    return None


def kinematic_edges(
    prim: Primitive, s_range: tuple[float, float], margin: tuple[float, float, float] = JOINT_MARGIN
) -> tuple[Edge | None, Edge | None]:
    """The (lower, upper) kinematic edges of ``prim``'s path within ``s_range`` (None: no edge before the end of
    the range, or within :data:`REACH` of the start)."""
    lo, hi = s_range
    return _edge_toward(prim, lo if math.isfinite(lo) else -REACH, margin), _edge_toward(
        prim, hi if math.isfinite(hi) else REACH, margin
    )
