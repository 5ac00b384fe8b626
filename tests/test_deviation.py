"""Path deviation (harness/deviation.py): zero on the path, the offset off it, well conditioned near vertical."""

from __future__ import annotations

import numpy as np
import pytest

from harness.deviation import path_deviation
from harness.kinematics import Geometry, forward
from harness.primitives import Lift, Move, Slide

Q0 = (0.6, 0.9, 0.9708)


@pytest.mark.parametrize("kind", [Move, Lift, Slide])
def test_zero_on_the_path(geom: Geometry, kind: type) -> None:
    prim = kind(geom, forward(geom, Q0))
    s = np.linspace(-0.2, 0.2, 41)
    poses = np.array([prim.beta(float(v)) for v in s])
    d, o = path_deviation(prim, poses[:, 0], poses[:, 1], poses[:, 2])
    assert np.abs(d).max() < 1e-12 and np.abs(o).max() < 1e-12


def test_move_and_lift_measure_the_perpendicular_offset(geom: Geometry) -> None:
    xe0 = forward(geom, Q0)
    move, lift = Move(geom, xe0), Lift(geom, xe0)
    x, y, th = (np.array([v]) for v in (xe0[0] + 0.3, xe0[1] + 0.002, xe0[2] - 0.01))
    assert path_deviation(move, x, y, th)[0][0] == pytest.approx(0.002, abs=1e-15)
    assert path_deviation(lift, x + 0.001 - 0.3, y + 0.5, th)[0][0] == pytest.approx(0.001, abs=1e-15)
    assert path_deviation(lift, x, y, th)[1][0] == pytest.approx(-0.01, abs=1e-15)


@pytest.mark.parametrize("theta0", [0.0, 0.15])
def test_slide_sees_a_raised_panel_bottom(geom: Geometry, theta0: float) -> None:
    """A tool 1 mm above the path at the path's own orientation is 1 mm off (up to the second-order pull of the
    nearest point), also for a vertical panel, where the path's height changes only to second order in s."""
    q = (Q0[0], Q0[1], Q0[2] + theta0)
    prim = Slide(geom, forward(geom, q))
    x, y, th = prim.beta(0.05)
    d, o = path_deviation(prim, np.array([x]), np.array([y + 1e-3]), np.array([th]))
    assert d[0] == pytest.approx(1e-3, rel=0.05)
    # The nearest point trades height for tilt at the weight h: never more than the 1 mm over h in radians.
    assert abs(o[0]) <= 1e-3 / geom.delta_y
