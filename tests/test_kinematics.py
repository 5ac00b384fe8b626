"""Tests of harness/kinematics.py: eq. (3), eq. (4), the Jacobian and the joint limits (Section 3.1, Table 3)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from harness.kinematics import (
    Geometry,
    JointLimitError,
    OutOfReach,
    check_limits,
    forward,
    inverse,
    jacobian,
    jacobian_rows,
    joint_rates,
    limit_violations,
    wrist_point,
)


def joint_samples(geom: Geometry, n: int, seed: int = 0) -> list[tuple[float, float, float]]:
    """Random configurations over Table 3's ranges plus all eight corners of the box."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(geom.q_min), np.array(geom.q_max)
    qs = [tuple(float(v) for v in lo + (hi - lo) * u) for u in rng.random((n, 3))]
    qs += [(a, b, c) for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])]
    return qs


def paper_inverse(geom: Geometry, pose) -> tuple[float, float, float]:
    """Eq. (4) exactly as printed (asin branch, q2 > 0 root)."""
    x, y, th = pose
    xt = x - geom.delta_y * math.cos(math.pi / 2 + th) - geom.delta_x * math.sin(math.pi / 2 + th)
    yt = y - geom.delta_y * math.sin(math.pi / 2 + th) + geom.delta_x * math.cos(math.pi / 2 + th)
    q2 = math.sqrt(xt**2 + yt**2 - geom.a2**2)
    q1 = math.asin((q2 * yt + geom.a2 * xt) / (q2**2 + geom.a2**2))
    return (q1, q2, math.pi / 2 + th - q1)


def test_geometry_is_read_from_the_model_description(model_description, geom):
    start = {v.name: float(v.start) for v in model_description.modelVariables if v.start is not None}
    assert geom.a2 == start["a2"]
    assert geom.delta_x == start["delta_x"]
    assert geom.delta_y == start["delta_y"]
    assert geom.q_min == tuple(start[f"q_min[{i}]"] for i in (1, 2, 3))
    assert geom.q_max == tuple(start[f"q_max[{i}]"] for i in (1, 2, 3))
    assert geom.q_min[1] > 0.0  # Table 3: q2 > 0 selects the root of eq. (4a)


def test_geometry_names_a_missing_variable(model_description):
    kept = [v for v in model_description.modelVariables if v.name != "q_max[2]"]
    with pytest.raises(KeyError, match=r"q_max\[2\]"):
        Geometry.from_model_description(SimpleNamespace(modelVariables=kept))


def test_geometry_is_frozen(geom):
    with pytest.raises(AttributeError):
        geom.a2 = 1.0  # type: ignore[misc]


def test_forward_matches_the_transform_of_eq3(geom):
    """Eq. (3): the last column of 0T_e = 0T_3 3T_e, with 0T_3 from docs/dynamics.md's frame table."""
    for q1, q2, q3 in joint_samples(geom, 50):
        s1, c1, s13, c13 = math.sin(q1), math.cos(q1), math.sin(q1 + q3), math.cos(q1 + q3)
        origin3 = np.array([geom.a2 * s1 + q2 * c1, -geom.a2 * c1 + q2 * s1])
        rot3 = np.array([[s13, c13], [-c13, s13]])  # columns: x3, y3
        tool = origin3 + rot3 @ np.array([geom.delta_x, geom.delta_y])
        x, y, th = forward(geom, (q1, q2, q3))
        assert (x, y) == pytest.approx(tuple(tool), abs=1e-14)
        assert th == pytest.approx(q1 + q3 - math.pi / 2, abs=1e-15)


def test_forward_takes_any_sequence(geom):
    q = (0.6, 0.9, 0.97)
    assert forward(geom, np.array(q)) == pytest.approx(forward(geom, list(q)), abs=0.0)
    assert all(type(v) is float for v in forward(geom, q))


def test_inverse_of_forward_is_identity_over_table3(geom):
    for q in joint_samples(geom, 2000):
        assert inverse(geom, forward(geom, q)) == pytest.approx(q, abs=1e-12)


def test_forward_of_inverse_is_identity(geom):
    """Poses drawn in the workspace (not from forward) that eq. (4) maps into Table 3's box."""
    rng = np.random.default_rng(1)
    n = 0
    while n < 500:
        pose = (rng.uniform(-0.5, 1.6), rng.uniform(0.0, 2.4), rng.uniform(-1.7, 1.4))
        try:
            q = inverse(geom, pose)
        except OutOfReach:
            continue
        assert forward(geom, q) == pytest.approx(pose, abs=1e-12)
        n += 1


def test_inverse_agrees_with_the_printed_asin_formula(geom):
    """Eq. (4b) as printed (asin) equals the atan2 form on Table 3's range of q1, inside asin's (-pi/2, pi/2)."""
    assert -math.pi / 2 < geom.q_min[0] < geom.q_max[0] < math.pi / 2
    for q in joint_samples(geom, 500, seed=2):
        pose = forward(geom, q)
        assert inverse(geom, pose) == pytest.approx(paper_inverse(geom, pose), abs=1e-12)


def test_the_other_root_of_eq4a_is_a_valid_but_excluded_configuration(geom):
    """q2 < 0 also solves eq. (3): the branch q2 > 0 is a choice, enforced by Table 3's q_min2 > 0."""
    q = (0.6, 0.9, 0.97)
    pose = forward(geom, q)
    xt, yt = wrist_point(geom, pose)
    r2 = xt**2 + yt**2
    q2m = -q[1]
    q1m = math.atan2(q2m * yt + geom.a2 * xt, q2m * xt - geom.a2 * yt)
    qm = (q1m, q2m, math.pi / 2 + pose[2] - q1m)
    assert r2 == pytest.approx(q[1] ** 2 + geom.a2**2)
    assert forward(geom, qm) == pytest.approx(pose, abs=1e-12)
    assert inverse(geom, pose) == pytest.approx(q, abs=1e-12)


def test_wrist_point_is_q2_along_the_boom_plus_a2_across(geom):
    for q1, q2, q3 in joint_samples(geom, 50, seed=3):
        xt, yt = wrist_point(geom, forward(geom, (q1, q2, q3)))
        assert xt == pytest.approx(geom.a2 * math.sin(q1) + q2 * math.cos(q1), abs=1e-14)
        assert yt == pytest.approx(-geom.a2 * math.cos(q1) + q2 * math.sin(q1), abs=1e-14)


def test_jacobian_matches_central_differences(geom):
    h = 1e-6
    for q in joint_samples(geom, 100, seed=4):
        J = jacobian(geom, q)
        assert J.shape == (3, 3)
        for k in range(3):
            qp, qm = list(q), list(q)
            qp[k] += h
            qm[k] -= h
            fd = (np.array(forward(geom, qp)) - np.array(forward(geom, qm))) / (2 * h)
            np.testing.assert_allclose(J[:, k], fd, atol=1e-9)
        assert np.linalg.det(J) == pytest.approx(-q[1], abs=1e-12)
        assert np.array(jacobian_rows(geom, q)) == pytest.approx(J, abs=0.0)


def test_joint_rates_solve_the_jacobian(geom):
    rng = np.random.default_rng(5)
    for q in joint_samples(geom, 100, seed=5):
        v = rng.normal(size=3)
        qd = joint_rates(geom, q, tuple(v))
        np.testing.assert_allclose(jacobian(geom, q) @ np.array(qd), v, atol=1e-12)


def test_unreachable_pose_raises_out_of_reach(geom):
    # the wrist point at joint 1's axis: closer than a2, eq. (4a) has no real root
    th = 0.3
    x = -geom.delta_y * math.sin(th) + geom.delta_x * math.cos(th)
    y = geom.delta_y * math.cos(th) + geom.delta_x * math.sin(th)
    pose = (x, y, th)
    assert wrist_point(geom, pose) == pytest.approx((0.0, 0.0), abs=1e-15)
    with pytest.raises(OutOfReach, match="out of reach") as info:
        inverse(geom, pose)
    assert not isinstance(info.value, JointLimitError)
    assert isinstance(info.value, ValueError)
    with pytest.raises(OutOfReach):
        inverse(geom, pose, check=False)


@pytest.mark.parametrize(("joint", "bound", "excess"), [(1, "max", 0.05), (2, "min", 0.01), (3, "max", 0.2)])
def test_pose_outside_the_joint_limits_names_the_joint_and_the_excess(geom, joint, bound, excess):
    q = [0.5 * (lo + hi) for lo, hi in zip(geom.q_min, geom.q_max, strict=True)]
    k = joint - 1
    q[k] = geom.q_max[k] + excess if bound == "max" else geom.q_min[k] - excess
    pose = forward(geom, q)
    side = "above q_max" if bound == "max" else "below q_min"
    with pytest.raises(JointLimitError, match=f"joint {joint}: q{joint} = .* {side}") as info:
        inverse(geom, pose)
    err = info.value
    assert isinstance(err, OutOfReach)
    assert err.joint == joint
    assert err.excess == pytest.approx(excess, abs=1e-12)
    assert err.limit == (geom.q_max[k] if bound == "max" else geom.q_min[k])
    assert inverse(geom, pose, check=False) == pytest.approx(tuple(q), abs=1e-12)


def test_check_limits(geom):
    check_limits(geom, geom.q_min)
    check_limits(geom, geom.q_max)
    assert limit_violations(geom, geom.q_max) == []
    q = (geom.q_min[0] - 1e-6, geom.q_max[1] + 2e-3, geom.q_max[2])
    with pytest.raises(JointLimitError) as info:
        check_limits(geom, q)
    assert info.value.joint == 1
    assert "joint 2" in str(info.value)  # every violated joint is named
    assert [e.joint for e in limit_violations(geom, q)] == [1, 2]
    check_limits(geom, q, tol=1e-2)


def test_inverse_accepts_a_pose_exactly_at_a_limit(geom):
    q = (geom.q_max[0], geom.q_min[1], geom.q_max[2])
    assert inverse(geom, forward(geom, q)) == pytest.approx(q, abs=1e-12)


def test_forward_agrees_with_the_fmu_tool_pose(geom):
    """The harness's eq. (3) and the FMU's x, y, theta outputs (two implementations, C and Python) agree to 1e-12
    at random configurations over Table 3's ranges, each set as the FMU's start pose."""
    from harness.plant import POSE, Plant

    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(20):
        q = [float(rng.uniform(lo, hi)) for lo, hi in zip(geom.q_min, geom.q_max, strict=True)]
        with Plant(parameters={f"q_start[{i + 1}]": q[i] for i in range(3)}) as plant:
            fmu_pose = [plant.real[POSE + k] for k in range(3)]
        worst = max(worst, *(abs(a - b) for a, b in zip(forward(geom, q), fmu_pose, strict=True)))
    assert worst <= 1e-12
