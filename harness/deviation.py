"""Path deviation: how far the tool is from the primitive's path curve, and its orientation error there.

The nearest point of the path is taken in pose space, with the orientation weighted by the panel's length h
(delta_y, the tool frame's height above the panel's bottom edge along y3), so that one radian counts as the
h metres the panel's far end moves: s* minimises

    (x - x_beta(s))^2 + (y - y_beta(s))^2 + h^2 (theta - theta_beta(s))^2.

The deviation is the position part, |(x, y) - (x_beta(s*), y_beta(s*))|, and the orientation error
theta - theta_beta(s*) stands beside it.  Move and Lift have closed forms (s* = x - x0, resp. y - y0: distance
|y - y0|, resp. |x - x0|; orientation error theta - theta0).  For Slide, whose y changes only to second order in s
near a vertical panel, a distance to the position curve alone (the vertical line x = x0) would leave the panel's
tilt undetermined by its height; the weighted nearest point is found by Newton's method from s = theta - theta0.
"""

from __future__ import annotations

import numpy as np

from .primitives import Lift, Move, Primitive, Slide

__all__ = [
    "path_deviation",
]

_NEWTON_STEPS = 8


def path_deviation(
    primitive: Primitive, x: np.ndarray, y: np.ndarray, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(distance in m, orientation error in rad) of tool poses from ``primitive``'s path, vectorised."""
    x0, y0, th0 = primitive.xe0
    if isinstance(primitive, Move):
        return np.abs(y - y0), theta - th0
    if isinstance(primitive, Lift):
        return np.abs(x - x0), theta - th0
    if isinstance(primitive, Slide):
        h = primitive.panel_height
        w2 = primitive.geom.delta_y**2
        s = theta - th0
        for _ in range(_NEWTON_STEPS):
            ey = y - (y0 + h * (np.cos(th0 + s) - np.cos(th0)))
            dy = -h * np.sin(th0 + s)  # d y_beta / ds
            grad = -ey * dy - w2 * (theta - th0 - s)
            curv = dy * dy + ey * h * np.cos(th0 + s) + w2
            s = s - grad / curv
        ey = y - (y0 + h * (np.cos(th0 + s) - np.cos(th0)))
        return np.hypot(x - x0, ey), theta - th0 - s
    raise TypeError(f"no path deviation for {type(primitive).__name__}")
