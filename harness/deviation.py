"""Path deviation: how far the tool is from the primitive's path curve, and its orientation error there.

The position curve of each primitive (Section 4) is a straight line in the plane, so the distance has a closed
form: Move's curve is the horizontal line y = y0, Lift's and Slide's the vertical line x = x0.  The orientation
error is taken at the point of the curve nearest the tool: theta0 for Move and Lift, and for Slide the theta at
which beta_Slide passes the tool's height, cos(theta*) = cos(theta0) + (y - y0) / h (the branch nearest the
reference) - so a Slide that holds x but lets the panel's bottom rise shows up as an orientation error.
"""

from __future__ import annotations

import numpy as np

from .primitives import Lift, Move, Primitive, Slide


def path_deviation(
    primitive: Primitive, x: np.ndarray, y: np.ndarray, theta: np.ndarray, s_ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(distance in m, orientation error in rad) of tool poses from ``primitive``'s path, vectorised."""
    x0, y0, th0 = primitive.xe0
    if isinstance(primitive, Move):
        return np.abs(y - y0), theta - th0
    if isinstance(primitive, Lift):
        return np.abs(x - x0), theta - th0
    if isinstance(primitive, Slide):
        c = np.clip(np.cos(th0) + (y - y0) / primitive.panel_height, -1.0, 1.0)
        th_ref = th0 + s_ref
        branch = np.where(np.sin(th_ref) >= 0.0, 1.0, -1.0)
        th_star = branch * np.arccos(c)
        return np.abs(x - x0), theta - th_star
    raise TypeError(f"no path deviation for {type(primitive).__name__}")
