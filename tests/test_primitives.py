"""Tests of harness/primitives.py: beta of Section 4, gamma_i of Section 5.2, Section 6's Lift formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.kinematics import Geometry, OutOfReach, forward, wrist_point
from harness.primitives import (
    PRIMITIVES,
    Lift,
    MotionPrimitive,
    Move,
    NotParameterizableError,
    OffPathError,
    Primitive,
    Slide,
    make_primitive,
)


@pytest.fixture(scope="module")
def q_start(model_description) -> tuple[float, float, float]:
    start = {v.name: v.start for v in model_description.modelVariables}
    return tuple(float(start[f"q_start[{i}]"]) for i in (1, 2, 3))


def start_configurations(geom: Geometry) -> list[tuple[float, float, float]]:
    """A 3 x 3 x 3 grid inside Table 3's box (10 % in from each limit) plus its centre."""
    grid = []
    for f1 in (0.1, 0.5, 0.9):
        for f2 in (0.1, 0.5, 0.9):
            for f3 in (0.1, 0.5, 0.9):
                f = (f1, f2, f3)
                grid.append(tuple(lo + fi * (hi - lo) for lo, hi, fi in zip(geom.q_min, geom.q_max, f, strict=True)))
    return grid


FACTORIES = {
    "Move": Move,
    "Lift": Lift,
    "Slide": Slide,
    "Slide(2 delta_y)": Slide.as_printed,
}


def path_samples(p: Primitive, geom: Geometry, i: int, n: int = 7) -> list[float]:
    """n values of s on joint i's branch where the whole arm is within Table 3 (and away from the branch's ends)."""
    lo, hi = p.domain(i)
    ss = np.linspace(lo, hi, 801)[20:-20]
    ok = []
    for s in ss:
        q = p.q_of_s(float(s))
        if all(a <= v <= b for a, v, b in zip(geom.q_min, q, geom.q_max, strict=True)):
            ok.append(float(s))
    assert ok, "no part of the path inside the joint limits"
    idx = np.linspace(0, len(ok) - 1, n).round().astype(int)
    return [ok[k] for k in idx]


def central_difference(f, x: float, h: float) -> float:
    """Fourth-order central difference (-f(x+2h) + 8 f(x+h) - 8 f(x-h) + f(x-2h)) / 12h."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


# ---- Section 4: beta --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", FACTORIES)
def test_beta_starts_at_xe0_and_dbeta_ds_is_its_derivative(geom, q_start, name):
    xe0 = forward(geom, q_start)
    p = FACTORIES[name](geom, xe0)
    assert isinstance(p, MotionPrimitive)
    assert p.beta(0.0) == pytest.approx(xe0, abs=1e-15)
    assert p.q_of_s(0.0) == pytest.approx(q_start, abs=1e-12)
    h = 1e-6
    for s in (-0.3, 0.0, 0.2):
        fd = (np.array(p.beta(s + h)) - np.array(p.beta(s - h))) / (2 * h)
        np.testing.assert_allclose(p.dbeta_ds(s), fd, atol=1e-9)
        fdq = (np.array(p.q_of_s(s + h)) - np.array(p.q_of_s(s - h))) / (2 * h)
        np.testing.assert_allclose(p.dq_ds(s), fdq, atol=1e-8)


def test_move_and_lift_paths(geom, q_start):
    xe0 = forward(geom, q_start)
    assert Move(geom, xe0).beta(0.25) == pytest.approx((xe0[0] + 0.25, xe0[1], xe0[2]), abs=1e-15)
    assert Lift(geom, xe0).beta(-0.1) == pytest.approx((xe0[0], xe0[1] - 0.1, xe0[2]), abs=1e-15)
    assert Lift(geom, xe0).dbeta_ds(0.3) == (0.0, 1.0, 0.0)  # Section 6


def panel_bottom(pose, height: float) -> tuple[float, float]:
    """The bottom of a panel of the given height below the tool frame along y3 = (-sin theta, cos theta)."""
    x, y, th = pose
    return (x + height * math.sin(th), y - height * math.cos(th))


def test_slide_keeps_the_panel_bottom_at_constant_height(geom, q_start):
    """Section 4: Slide turns the panel, the top at constant x and the bottom at constant height.  With the tool
    frame at the top and the panel delta_y tall (the default), beta_Slide does that; the paper's printed factor
    2 delta_y does it only for a panel 2 delta_y tall and raises a delta_y-tall panel's bottom by
    delta_y (cos theta - cos theta0)."""
    xe0 = forward(geom, q_start)
    default, printed = Slide(geom, xe0), Slide.as_printed(geom, xe0)
    assert default.panel_height == geom.delta_y
    assert printed.panel_height == 2 * geom.delta_y
    y_bottom0 = panel_bottom(xe0, geom.delta_y)[1]
    for s in np.linspace(-0.6, 0.6, 13):
        pose = default.beta(float(s))
        assert pose[0] == xe0[0]
        assert pose[2] == pytest.approx(xe0[2] + s, abs=1e-15)
        assert panel_bottom(pose, geom.delta_y)[1] == pytest.approx(y_bottom0, abs=1e-14)
        wrong = printed.beta(float(s))
        rise = geom.delta_y * (math.cos(xe0[2] + s) - math.cos(xe0[2]))
        assert panel_bottom(wrong, geom.delta_y)[1] - y_bottom0 == pytest.approx(rise, abs=1e-14)
        assert panel_bottom(wrong, 2 * geom.delta_y)[1] == pytest.approx(panel_bottom(xe0, 2 * geom.delta_y)[1])
    assert Slide(geom, xe0, panel_height=1.7).panel_height == 1.7


# ---- Section 5.2: gamma_i ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", FACTORIES)
def test_gamma_inverts_the_path_for_every_joint_that_parameterizes_it(geom, name):
    """gamma_i(q_i(s)) = s, with q(s) = inverse(beta(s)), from starts all over Table 3's box."""
    for q0 in start_configurations(geom):
        p = FACTORIES[name](geom, forward(geom, q0))
        assert p.parameterizing_joints == (1, 2, 3)
        for i in p.parameterizing_joints:
            for s in path_samples(p, geom, i, n=5):
                assert p.gamma(i, p.q_of_s(s)[i - 1]) == pytest.approx(s, abs=1e-11)


@pytest.mark.parametrize("name", FACTORIES)
def test_dgamma_dq_matches_finite_differences_and_the_numerical_solution(geom, q_start, name):
    h = 1e-7  # small: near a turning point gamma_i bends like a square root
    for q0 in [*start_configurations(geom)[::4], q_start]:
        p = FACTORIES[name](geom, forward(geom, q0))
        for i in p.parameterizing_joints:
            for s in path_samples(p, geom, i, n=4):
                qi = p.q_of_s(s)[i - 1]
                d = p.dgamma_dq(i, qi)
                fd = central_difference(lambda q, i=i, p=p: p.gamma(i, q), qi, h)
                assert d == pytest.approx(fd, rel=1e-6, abs=1e-8)
                assert d == pytest.approx(1.0 / p.dq_ds(s)[i - 1], rel=1e-9)
                # the closed forms agree with the root solve + implicit function theorem
                assert p.gamma_numeric(i, qi) == pytest.approx(s, abs=1e-11)
                assert p.dgamma_dq_numeric(i, qi) == pytest.approx(d, rel=1e-9)
                # the generators' one-call form gives the same two numbers bit for bit
                assert p.gamma_slope(i, qi) == (p.gamma(i, qi), d)


@pytest.mark.parametrize("name", FACTORIES)
def test_gamma_off_the_branch_raises_off_path(geom, q_start, name):
    p = FACTORIES[name](geom, forward(geom, q_start))
    for i in (1, 2, 3):
        lo, hi = p.domain(i)
        q_lo, q_hi = sorted((p.q_of_s(lo)[i - 1], p.q_of_s(hi)[i - 1]))
        with pytest.raises(OffPathError):
            p.gamma_numeric(i, q_hi + 0.01)
        with pytest.raises(OffPathError):
            p.gamma_numeric(i, q_lo - 0.01)
    with pytest.raises(ValueError, match="joint index"):
        p.gamma(0, 0.0)


def test_branch_ends_where_the_joint_turns(geom, q_start):
    """Lift: q2 turns at y~ = 0 (s = -y~0); gamma_Lift,2 covers the side of the start only."""
    xe0 = forward(geom, q_start)
    p = Lift(geom, xe0)
    _, yt0 = wrist_point(geom, xe0)
    lo, _ = p.domain(2)
    assert lo == pytest.approx(-yt0, abs=1e-9)
    q2_min = p.q_of_s(lo)[1]
    assert q2_min == pytest.approx(math.sqrt(wrist_point(geom, xe0)[0] ** 2 - geom.a2**2), abs=1e-9)
    with pytest.raises(OffPathError):
        p.gamma(2, q2_min - 1e-3)
    assert p.dgamma_dq(2, q2_min + 1e-9) > 1e3  # dq2/ds -> 0 at the end of the branch
    with pytest.raises(OffPathError):
        p.gamma_slope(2, q2_min - 1e-3)


def test_joints_that_do_not_move_cannot_parameterize(geom):
    """Move with the boom horizontal (q1 = 0, inside Table 3): y~ = -a2, the line is q1 = 0, only joint 2 moves.
    Lift from y~0 = 0 (q1 = atan(a2 / q2)): joint 2 is at its turning point."""
    move = Move(geom, forward(geom, (0.0, 0.9, 0.8)))
    assert move.parameterizing_joints == (2,)
    assert not move.can_parameterize(1)
    for s in (-0.2, 0.1):
        assert move.q_of_s(s)[0] == pytest.approx(0.0, abs=1e-14)
    for i in (1, 3):
        with pytest.raises(NotParameterizableError, match=f"joint {i} does not move along Move"):
            move.gamma(i, 0.0)
        with pytest.raises(NotParameterizableError):
            move.dgamma_dq(i, 0.0)
    assert move.gamma(2, 1.0) == pytest.approx(1.0 - 0.9, abs=1e-12)

    q2 = 0.9
    lift = Lift(geom, forward(geom, (math.atan2(geom.a2, q2), q2, 0.8)))
    assert lift.parameterizing_joints == (1, 3)
    with pytest.raises(NotParameterizableError, match="joint 2"):
        lift.dgamma_dq(2, 0.95)
    with pytest.raises(NotParameterizableError, match="joint 2"):
        lift.gamma_slope(2, 0.95)


def test_slide_gamma_1_closed_form_picks_the_start_branch(geom):
    """q1 is not monotone along Slide everywhere: the same q1 is met on two branches; the closed form keeps the
    start's (sigma), and agrees with the root solve."""
    for q0 in start_configurations(geom):
        for p in (Slide(geom, forward(geom, q0)), Slide.as_printed(geom, forward(geom, q0))):
            lo, hi = p.domain(1)
            for s in np.linspace(lo, hi, 15)[1:-1]:
                q1 = p.q_of_s(float(s))[0]
                assert p.gamma(1, q1) == pytest.approx(s, abs=1e-9)


def test_start_out_of_reach_raises(geom):
    th = 0.0
    with pytest.raises(OutOfReach):
        Lift(geom, (geom.delta_x * math.cos(th), geom.delta_y, th))


def test_make_primitive(geom, q_start):
    xe0 = forward(geom, q_start)
    for name in ("Move", "slide", "LIFT"):
        p = make_primitive(name, geom, xe0)
        assert p.name.lower() == name.lower()
        assert isinstance(p, PRIMITIVES[name.lower()])
    with pytest.raises(ValueError, match="unknown motion primitive"):
        make_primitive("Twist", geom, xe0)


# ---- Section 6: the printed Lift formulas -----------------------------------------------------------------------


def paper_tilde0(geom: Geometry, xe0) -> tuple[float, float]:
    x0, y0, th0 = xe0
    xt0 = x0 - geom.delta_y * math.cos(math.pi / 2 + th0) - geom.delta_x * math.sin(math.pi / 2 + th0)
    yt0 = y0 - geom.delta_y * math.sin(math.pi / 2 + th0) + geom.delta_x * math.cos(math.pi / 2 + th0)
    return xt0, yt0


def paper_gamma_lift(geom: Geometry, xe0, i: int, q: float) -> float:
    """gamma_Lift,i of Section 6 as printed (the + sign of gamma_Lift,2)."""
    a2, th0 = geom.a2, xe0[2]
    xt0, yt0 = paper_tilde0(geom, xe0)
    if i == 1:
        return (math.sin(q) * xt0 - a2) / math.cos(q) - yt0
    if i == 2:
        return math.sqrt(q**2 + a2**2 - xt0**2) - yt0
    u = math.pi / 2 + th0 - q
    return (math.sin(u) * xt0 - a2) / math.cos(u) - yt0


def paper_dgamma_lift(geom: Geometry, xe0, i: int, q: float) -> float:
    """d gamma_Lift,i / dq_i of Section 6 as printed."""
    a2, th0 = geom.a2, xe0[2]
    xt0, _ = paper_tilde0(geom, xe0)
    if i == 1:
        s1, c1 = math.sin(q), math.cos(q)
        return s1 * (xt0 * s1 - a2) / c1**2 + xt0
    if i == 2:
        return q / math.sqrt(q**2 + a2**2 - xt0**2)
    u = math.pi / 2 + th0 - q
    return math.sin(u) * (xt0 * math.sin(u) - a2) / math.cos(u) ** 2 - xt0  # printed; wrong


def test_paper_lift_formulas(geom, q_start):
    """gamma_Lift,1..3 and d gamma_Lift,1..2 / dq as printed equal ours on the branch y~ > 0 that the paper assumes;
    the printed d gamma_Lift,3 / dq3 differs from the finite difference (a sign typo, see harness/primitives.py)."""
    h = 1e-6
    checked_typo = 0
    for q0 in [q_start, *start_configurations(geom)]:
        xe0 = forward(geom, q0)
        if paper_tilde0(geom, xe0)[1] <= 0.05:
            continue  # the paper's y~ > 0 restriction
        p = Lift(geom, xe0)
        for i in (1, 2, 3):
            for s in path_samples(p, geom, i, n=4):
                q = p.q_of_s(s)[i - 1]
                assert paper_gamma_lift(geom, xe0, i, q) == pytest.approx(p.gamma(i, q), abs=1e-12)
                fd = (p.gamma(i, q + h) - p.gamma(i, q - h)) / (2 * h)
                if i in (1, 2):
                    assert paper_dgamma_lift(geom, xe0, i, q) == pytest.approx(p.dgamma_dq(i, q), rel=1e-12)
                else:
                    printed = paper_dgamma_lift(geom, xe0, 3, q)
                    assert printed != pytest.approx(fd, rel=1e-3)
                    assert p.dgamma_dq(3, q) == pytest.approx(fd, rel=1e-6)
                    # the correction: minus the (correct) d gamma_Lift,1 / dq1 at q1 = pi/2 + theta0 - q3
                    q1 = math.pi / 2 + xe0[2] - q
                    assert p.dgamma_dq(3, q) == pytest.approx(-paper_dgamma_lift(geom, xe0, 1, q1), rel=1e-12)
                    checked_typo += 1
    assert checked_typo > 0


def test_paper_lift_typo_at_the_default_start(geom, q_start):
    p = Lift(geom, forward(geom, q_start))
    q3 = q_start[2]
    h = 1e-6
    fd = (p.gamma(3, q3 + h) - p.gamma(3, q3 - h)) / (2 * h)
    assert p.dgamma_dq(3, q3) == pytest.approx(fd, rel=1e-7)
    assert abs(paper_dgamma_lift(geom, p.xe0, 3, q3) - fd) > 0.1


def test_lift_joint_2_below_the_axis_takes_the_minus_branch(geom):
    """y~ < 0 occurs inside Table 3 (q1 near q_min1): gamma_Lift,2 then takes the - sign of the +-, and so does
    its derivative, which the paper prints without the sign."""
    q0 = (geom.q_min[0] + 0.01, geom.q_min[1] + 0.05, 0.8)
    xe0 = forward(geom, q0)
    assert paper_tilde0(geom, xe0)[1] < 0.0
    p = Lift(geom, xe0)
    assert p.dq0[1] < 0.0  # lifting shortens the slide here
    h = 1e-6
    for s in (-0.05, 0.0, 0.05):
        q2 = p.q_of_s(s)[1]
        assert p.gamma(2, q2) == pytest.approx(s, abs=1e-12)
        assert paper_gamma_lift(geom, xe0, 2, q2) != pytest.approx(s, abs=1e-3)
        fd = (p.gamma(2, q2 + h) - p.gamma(2, q2 - h)) / (2 * h)
        assert p.dgamma_dq(2, q2) == pytest.approx(fd, rel=1e-6)
        assert p.dgamma_dq(2, q2) == pytest.approx(-paper_dgamma_lift(geom, xe0, 2, q2), rel=1e-12)
