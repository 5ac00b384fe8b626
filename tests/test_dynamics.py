"""Physics of the Co-Simulation FMU through harness.plant.Plant, checked with the independent body model of
tests/newton_euler.py: energy conservation, holding torque, tool pose, actuator clamp and flags, end stops,
calculated centres of mass and inertias and the independence of two instances."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import newton_euler as ne
import numpy as np
import pytest
from fmpy.model_description import ModelDescription
from scipy.integrate import solve_ivp

from harness.plant import POSE, QD, TAU, TAU_HOLD, FMUCallError, Plant, Q

NO_FRICTION = {"kf[1]": 0.0, "kf[2]": 0.0, "kf[3]": 0.0}


def joint_params(name: str, values: Sequence[float]) -> dict[str, float]:
    """{"name[1]": v1, "name[2]": v2, "name[3]": v3}."""
    return {f"{name}[{i + 1}]": float(v) for i, v in enumerate(values)}


def q_of(plant: Plant) -> np.ndarray:
    """Joint positions from the plant's last read."""
    return np.array(plant.real[Q : Q + 3])


def qd_of(plant: Plant) -> np.ndarray:
    """Joint velocities from the plant's last read."""
    return np.array(plant.real[QD : QD + 3])


def at_limit_of(plant: Plant) -> list[bool]:
    """The at_limit flags from the plant's last read (the second half of Plant.flags)."""
    return [bool(f) for f in plant.flags[3:6]]


def saturated_of(plant: Plant) -> list[bool]:
    """The saturated flags from the plant's last read (the first half of Plant.flags)."""
    return [bool(f) for f in plant.flags[0:3]]


def eq3(arm: ne.Arm, q: Sequence[float]) -> np.ndarray:
    """The tool pose of eq. (3), written out."""
    q1, q2, q3 = q
    s1, c1, s13, c13 = math.sin(q1), math.cos(q1), math.sin(q1 + q3), math.cos(q1 + q3)
    x = arm.a2 * s1 + arm.delta_y * c13 + arm.delta_x * s13 + q2 * c1
    y = -arm.a2 * c1 - arm.delta_x * c13 + arm.delta_y * s13 + q2 * s1
    return np.array([x, y, q1 + q3 - math.pi / 2.0])


@pytest.fixture(scope="module")
def arm(model_description: ModelDescription) -> ne.Arm:
    """The independent model with the FMU's default parameters."""
    return ne.Arm.from_model_description(model_description)


def make_arm(md: ModelDescription, parameters: Mapping[str, float]) -> ne.Arm:
    """The independent model with the parameters a Plant was given."""
    return ne.Arm.from_model_description(md, parameters)


# --------------------------------------------------------------------------- the independent model itself


def test_dh_frames_are_the_spec_table(arm: ne.Arm) -> None:
    """The modified-DH product gives the frames of docs/dynamics.md's table, and the tool frame gives eq. (3)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, 3)
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s13, c13 = math.sin(q[0] + q[2]), math.cos(q[0] + q[2])
        boom = np.array([c1, s1, 0.0])
        table = [
            (np.zeros(3), [s1, -c1, 0.0], [c1, s1, 0.0], [0.0, 0.0, 1.0]),
            (q[1] * boom, [s1, -c1, 0.0], [0.0, 0.0, -1.0], boom),
            (arm.a2 * np.array([s1, -c1, 0.0]) + q[1] * boom, [s13, -c13, 0.0], [c13, s13, 0.0], [0.0, 0.0, 1.0]),
        ]
        for T, (origin, x_axis, y_axis, z_axis) in zip(arm.frames(q), table, strict=True):
            np.testing.assert_allclose(T[:3, 3], origin, atol=1e-14)
            np.testing.assert_allclose(T[:3, :3], np.column_stack([x_axis, y_axis, z_axis]), atol=1e-14)
        np.testing.assert_allclose(arm.tool_pose(q)[:2], eq3(arm, q)[:2], atol=1e-14)


def test_newton_euler_mass_matrix_is_symmetric_positive_definite(arm: ne.Arm) -> None:
    """M from the unit-acceleration columns is symmetric positive definite, and qd' M qd / 2 is the kinetic
    energy summed over the bodies (two independent routes through the recursion)."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(arm.q_min, arm.q_max)
        qd = rng.normal(size=3)
        M = arm.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
        assert np.all(np.linalg.eigvalsh(M) > 0.0)
        assert 0.5 * qd @ M @ qd == pytest.approx(arm.kinetic_energy(q, qd), rel=1e-13)


# --------------------------------------------------------------------------- 3a: energy


def _energy_run(
    model_description: ModelDescription, parameters: Mapping[str, float], duration: float, h: float
) -> tuple[float, bool, np.ndarray]:
    """Run the plant with tau_cmd held at its holding torque at the start (zero when g = 0); return the largest
    relative drift of T + U - tau_cmd . q (the constant command's work is its potential), whether any joint
    entered a stop, and the range of q visited."""
    arm = make_arm(model_description, parameters)
    with Plant(parameters=parameters) as plant:
        tau = np.array(plant.real[TAU_HOLD : TAU_HOLD + 3])
        plant.set_tau_cmd(*tau)
        plant.read()

        def energy() -> float:
            q = q_of(plant)
            return arm.energy(q, qd_of(plant)) - float(tau @ q)

        e0 = energy()
        assert arm.kinetic_energy(q_of(plant), qd_of(plant)) > 0.0
        scale = max(abs(e0), arm.kinetic_energy(q_of(plant), qd_of(plant)))
        drift, hit = 0.0, False
        qs = [q_of(plant)]
        for _ in range(round(duration / h)):
            plant.step(h)
            drift = max(drift, abs(energy() - e0) / scale)
            hit |= any(at_limit_of(plant))
            qs.append(q_of(plant))
    qs_arr = np.array(qs)
    return drift, hit, np.vstack([qs_arr.min(axis=0), qs_arr.max(axis=0)])


def test_energy_is_conserved_without_friction_and_gravity(model_description: ModelDescription) -> None:
    """kf = 0, g = 0, tau_cmd = 0, a moving start that stays clear of the stops: the kinetic energy of the
    bodies, computed from the outputs q, qd, stays within 1e-6 relative over 5 s (RK4 with the default
    h_int = 1e-4 s)."""
    parameters = {**NO_FRICTION, "g": 0.0, **joint_params("qd_start", [0.1, 0.03, -0.1])}
    drift, hit, q_range = _energy_run(model_description, parameters, duration=5.0, h=0.01)
    assert not hit, f"the run entered a stop: q range {q_range}"
    assert np.ptp(q_range, axis=0).min() > 0.03, "every joint must move"
    assert drift <= 1e-6
    print(f"energy drift over 5 s (g = 0): {drift:.3e}")


def test_energy_is_conserved_with_gravity_and_constant_effort(model_description: ModelDescription) -> None:
    """With gravity the unpowered arm falls into a stop at once, so hold it with the constant command g(q0) and
    give it a push: T + U - g(q0) . q is conserved while it drifts off the (unstable) equilibrium, here 0.4 s,
    clear of the stops.  This checks the potential of the bodies against the FMU's gravity."""
    parameters = {**NO_FRICTION, **joint_params("q_start", [0.3, 0.8, 1.2]),
                  **joint_params("qd_start", [0.05, -0.02, 0.05])}
    drift, hit, q_range = _energy_run(model_description, parameters, duration=0.4, h=0.01)
    assert not hit, f"the run entered a stop: q range {q_range}"
    assert drift <= 1e-6
    print(f"energy drift over 0.4 s (gravity on, constant effort): {drift:.3e}")


# --------------------------------------------------------------------------- 3b: holding torque


@pytest.mark.parametrize(
    ("q_start", "payload"),
    [((0.6, 0.9, 0.9707963267948966), None), ((0.2, 1.1, 0.4), 0.0), ((1.1, 0.75, 1.3), 40.0)],
    ids=["default-pose", "low-boom-no-glass", "high-boom-40kg"],
)
def test_holding_torque_holds_the_arm(
    model_description: ModelDescription, q_start: tuple[float, float, float], payload: float | None
) -> None:
    """At rest with tau_cmd = tau_hold (read once at the start, gravity on) the arm stays within 1e-8 of its
    start over 5 s; tau_hold is the RNE model's g(q)."""
    parameters = joint_params("q_start", q_start) | ({} if payload is None else {"m_payload": payload})
    arm = make_arm(model_description, parameters)
    with Plant(parameters=parameters) as plant:
        q0 = q_of(plant)
        tau_hold = np.array(plant.real[TAU_HOLD : TAU_HOLD + 3])
        np.testing.assert_allclose(tau_hold, arm.holding_torque(q0), rtol=1e-12, atol=1e-9)
        assert not any(arm.saturated(tau_hold)), "the pose must be holdable within the actuator bounds"
        plant.set_tau_cmd(*tau_hold)
        drift = 0.0
        for _ in range(500):
            plant.step(0.01)
            drift = max(drift, float(np.abs(q_of(plant) - q0).max()))
        assert drift <= 1e-8
        assert plant.time == pytest.approx(5.0)
    print(f"holding drift over 5 s at {q_start}: {drift:.3e}")


def test_arm_falls_without_holding_torque(model_description: ModelDescription, arm: ne.Arm) -> None:
    """Counter-check of the holding test: with tau_cmd = 0 the arm leaves its start at once, with the RNE
    acceleration g(q) / M."""
    with Plant() as plant:
        q0 = q_of(plant)
        h = 1e-3
        plant.step(h)
        expected = arm.forward_dynamics(q0, np.zeros(3), np.zeros(3))
        np.testing.assert_allclose(qd_of(plant) / h, expected, rtol=1e-2)
        assert np.abs(q_of(plant) - q0).max() > 1e-7


# --------------------------------------------------------------------------- free motion against RNE


def test_free_motion_follows_newton_euler(model_description: ModelDescription) -> None:
    """A quarter second of motion under gravity, friction and a constant command (clear of the stops and the
    bounds) agrees with an adaptive high-order integration of the RNE forward dynamics to 1e-9."""
    x0 = np.array([0.5, 1.0, 0.8, 0.2, 0.1, -0.3])
    parameters = {**joint_params("q_start", x0[:3]), **joint_params("qd_start", x0[3:]), "m_payload": 30.0}
    arm = make_arm(model_description, parameters)
    tau_cmd = np.array([594.0, 180.0, 80.0])

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[3:], arm.forward_dynamics(x[:3], x[3:], tau_cmd)])

    times = np.arange(1, 6) * 0.05
    sol = solve_ivp(rhs, (0.0, times[-1]), x0, method="DOP853", t_eval=times, rtol=1e-10, atol=1e-12)
    assert sol.success
    with Plant(parameters=parameters) as plant:
        plant.set_tau_cmd(*tau_cmd)
        for k, t in enumerate(times):
            plant.step(0.05)
            assert plant.time == pytest.approx(t)
            assert not any(at_limit_of(plant)) and not any(saturated_of(plant))
            np.testing.assert_allclose(q_of(plant), sol.y[:3, k], rtol=0, atol=1e-9)
            np.testing.assert_allclose(qd_of(plant), sol.y[3:, k], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- 3c: outputs and flags


def test_tool_pose_is_eq3(model_description: ModelDescription, arm: ne.Arm) -> None:
    """x, y, theta of the FMU equal eq. (3) and the DH tool frame at random poses inside and beyond Table 3's
    limits (there with the limits widened to hold the start, which must lie inside them)."""
    rng = np.random.default_rng(17)
    lo, hi = np.array(arm.q_min), np.array(arm.q_max)
    for k in range(6):
        margin = 0.05 * (hi - lo) * (k % 2)
        q = rng.uniform(lo - margin, hi + margin)
        limits = joint_params("q_min", lo - margin) | joint_params("q_max", hi + margin)
        with Plant(parameters=joint_params("q_start", q) | limits) as plant:
            pose = np.array(plant.real[POSE : POSE + 3])
        np.testing.assert_allclose(pose, eq3(arm, q), rtol=0, atol=1e-13)
        np.testing.assert_allclose(pose, arm.tool_pose(q), rtol=0, atol=1e-13)


def test_tool_pose_follows_geometry(model_description: ModelDescription) -> None:
    """With other offsets a2, delta_x, delta_y the pose still follows eq. (3)."""
    parameters = {"a2": 0.3, "delta_x": -0.1, "delta_y": 0.6, **joint_params("q_start", [0.9, 1.1, 0.2])}
    arm = make_arm(model_description, parameters)
    with Plant(parameters=parameters) as plant:
        pose = np.array(plant.real[POSE : POSE + 3])
    np.testing.assert_allclose(pose, eq3(arm, [0.9, 1.1, 0.2]), rtol=0, atol=1e-13)


def test_applied_effort_is_the_clamped_command(arm: ne.Arm) -> None:
    """tau = clamp(tau_cmd, tau_min, tau_max), and saturated follows tau_cmd <= tau_min or tau_cmd >= tau_max,
    at the bounds exactly, just inside them, beyond them and well inside; before and after a step."""
    tmin, tmax = np.array(arm.tau_min), np.array(arm.tau_max)
    commands = [
        np.zeros(3),
        0.5 * tmax,
        0.5 * tmin,
        tmax.copy(),
        tmin.copy(),
        np.nextafter(tmax, 0.0),
        np.nextafter(tmin, 0.0),
        1.5 * tmax,
        2.0 * tmin,
        np.array([1.5 * tmax[0], 0.3 * tmin[1], tmin[2]]),
        np.array([tmin[0] * 0.999, 1.01 * tmax[1], -1e9]),
    ]
    with Plant() as plant:
        for cmd in commands:
            plant.set_tau_cmd(*cmd)
            for stepped in (False, True):
                if stepped:
                    plant.step(1e-3)
                else:
                    plant.read()
                np.testing.assert_array_equal(np.array(plant.real[TAU : TAU + 3]), arm.applied_effort(cmd))
                expected_flags = [bool(c <= lo or c >= hi) for c, lo, hi in zip(cmd, tmin, tmax, strict=True)]
                assert saturated_of(plant) == expected_flags, f"tau_cmd = {cmd} (after a step: {stepped})"


def test_actuator_bounds_are_parameters(model_description: ModelDescription) -> None:
    """Changed actuator bounds change the clamp and the flags."""
    parameters = {**joint_params("tau_min", [-10.0, -20.0, -30.0]), **joint_params("tau_max", [5.0, 50.0, 7.0])}
    arm = make_arm(model_description, parameters)
    cmd = np.array([6.0, -20.0, 6.9])
    with Plant(parameters=parameters) as plant:
        plant.set_tau_cmd(*cmd)
        plant.read()
        np.testing.assert_array_equal(np.array(plant.real[TAU : TAU + 3]), [5.0, -20.0, 6.9])
        assert saturated_of(plant) == arm.saturated(cmd) == [True, True, False]


@pytest.mark.parametrize("joint", [0, 1, 2])
@pytest.mark.parametrize("side", ["below", "above"])
def test_at_limit_inside_a_stop(model_description: ModelDescription, arm: ne.Arm, joint: int, side: str) -> None:
    """A joint started exactly at its limit is not at_limit; moving outwards it is past the limit after a
    millisecond, at_limit (only that one), and the stop pushes it back. (A start past a limit is refused.)"""
    mid = 0.5 * (np.array(arm.q_min) + np.array(arm.q_max))
    limit = arm.q_min[joint] if side == "below" else arm.q_max[joint]
    outward = -1.0 if side == "below" else 1.0
    q, qd = mid.copy(), np.zeros(3)
    q[joint], qd[joint] = limit, outward * 0.5
    parameters = {**joint_params("q_start", q), **joint_params("qd_start", qd), "g": 0.0}
    with Plant(parameters=parameters) as plant:
        assert at_limit_of(plant) == [False] * 3
        assert arm.at_limit(q) == [False] * 3
        plant.step(1e-3)
        expected = [i == joint for i in range(3)]
        assert at_limit_of(plant) == expected
        assert arm.at_limit(np.array(plant.real[Q : Q + 3])) == expected
        for _ in range(30):
            plant.step(1e-3)
        assert outward * qd_of(plant)[joint] < 0.0, "the stop must push the joint back"


def test_calculated_inertias(model_description: ModelDescription) -> None:
    """I1_33, I2_22, I3_33 equal m1 r1^2/12, m2 (3 r2^2 + h2^2)/12, (m3 + m_payload)(w3^2 + h3^2)/12,
    recomputed here, for the default and changed dimensions and payloads."""
    cases: list[dict[str, float]] = [
        {},
        {"m_payload": 0.0},
        {"m_payload": 130.0},
        {"m1": 4.0, "r1": 0.3, "m2": 12.0, "r2": 0.1, "h2": 0.8, "m3": 3.0, "w3": 1.2, "h3": 0.7},
    ]
    for overrides in cases:
        arm = make_arm(model_description, overrides)
        with Plant(parameters=overrides) as plant:
            got = plant.get(["I1_33", "I2_22", "I3_33"])
        expected = [
            arm.m1 * arm.r1**2 / 12.0,
            arm.m2 * (3.0 * arm.r2**2 + arm.h2**2) / 12.0,
            (arm.m3 + arm.m_payload) * (arm.w3**2 + arm.h3**2) / 12.0,
        ]
        np.testing.assert_allclose(got, expected, rtol=1e-15)
        np.testing.assert_allclose(arm.inertias(), expected, rtol=1e-15)


def test_calculated_centres_of_mass(model_description: ModelDescription) -> None:
    """lc1, lc2, lc3 are Table 4's h1/2, h2/2, 2 h3/3 plus their offsets, recomputed here, for changed dimensions
    and offsets; by default they are, bit for bit, the start values they had as free parameters."""
    with Plant() as plant:
        assert plant.get(["lc1", "lc2", "lc3"]) == [0.3135, 0.25, 0.6666666666666666]
    cases: list[dict[str, float]] = [
        {"h1": 0.8, "h2": 0.3, "h3": 1.4},
        {"lc1_offset": 0.05, "lc2_offset": -0.1, "lc3_offset": -0.25},
        {"h3": 0.6, "lc3_offset": 0.1},
    ]
    for overrides in cases:
        arm = make_arm(model_description, overrides)
        with Plant(parameters=overrides) as plant:
            got = plant.get(["lc1", "lc2", "lc3"])
        expected = [arm.h1 / 2.0 + arm.lc1_offset, arm.h2 / 2.0 + arm.lc2_offset, 2.0 * arm.h3 / 3.0 + arm.lc3_offset]
        np.testing.assert_allclose(got, expected, rtol=1e-15)
        np.testing.assert_allclose(arm.centres_of_mass(), expected, rtol=1e-15)


@pytest.mark.parametrize(
    ("parameters", "refused"),
    [
        ({"w3": 0.0, "h3": 0.0}, True),
        ({"w3": 0.0, "h3": 0.0, "lc3_offset": 0.3}, False),
        ({"w3": 0.0, "h3": 0.3, "lc3_offset": -0.2}, False),
    ],
)
def test_link_3_inertia_check_takes_the_calculated_lc3(parameters: dict[str, float], refused: bool) -> None:
    """Link 3 needs inertia about joint 3, I3_33 + m3t lc3^2 > 0, with lc3 = 2 h3/3 + lc3_offset: an offset alone
    gives it some, and an lc3 of 0 leaves the box's own."""
    if refused:
        with pytest.raises(FMUCallError, match="link 3 has no inertia about joint 3"):
            Plant(parameters=parameters)
    else:
        with Plant(parameters=parameters) as plant:
            assert plant.get(["lc3"]) == [2.0 * parameters["h3"] / 3.0 + parameters["lc3_offset"]]


def _command(k: int) -> tuple[float, float, float]:
    """A varying command for the interleaving test: it saturates joint 1 now and then."""
    return (900.0 + 300.0 * math.sin(0.1 * k), 700.0 + 100.0 * math.cos(0.07 * k), 60.0 * math.sin(0.05 * k))


def test_two_instances_do_not_share_state(model_description: ModelDescription) -> None:
    """Two plants with different payloads stepped interleaved give, bit for bit, what each gives alone."""
    params_a = {"m_payload": 0.0}
    params_b = {"m_payload": 130.0, **joint_params("q_start", [0.4, 1.0, 1.1])}
    n, h = 60, 0.01

    def alone(parameters: Mapping[str, float]) -> list[list[float]]:
        with Plant(parameters=parameters, instance_name="alone") as plant:
            out = []
            for k in range(n):
                plant.set_tau_cmd(*_command(k))
                plant.step(h)
                out.append([*plant.real, *plant.flags])
            return out

    ref_a, ref_b = alone(params_a), alone(params_b)
    with Plant(parameters=params_a, instance_name="a") as a, Plant(parameters=params_b, instance_name="b") as b:
        assert a.get(["I3_33"]) != b.get(["I3_33"])
        got_a, got_b = [], []
        for k in range(n):
            a.set_tau_cmd(*_command(k))
            b.set_tau_cmd(*_command(k))
            b.step(h)
            a.step(h)
            got_a.append([*a.real, *a.flags])
            got_b.append([*b.real, *b.flags])
    assert got_a == ref_a
    assert got_b == ref_b
    assert got_a != got_b


def test_two_instances_keep_their_own_logs() -> None:
    """An error of one plant is logged to that plant, not to another one alive at the same time."""
    with Plant(instance_name="first") as first, Plant(instance_name="second") as second:
        with pytest.raises(FMUCallError) as error:
            first.step(-1.0)
        assert not second.log, f"the second plant received the first one's message: {second.log}"
        assert any("communicationStepSize" in m for m in first.log)
        assert "communicationStepSize" in str(error.value)
