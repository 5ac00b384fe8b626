"""The discrete joint velocity PIDs (Table 5) and the stability of the sampled closed loop (harness/tuning/loops.py
on the FMU linearised by harness/tuning/linearise.py)."""

from __future__ import annotations

import math

import pytest

from harness.controllers import DEFAULT_STEP, PAPER_GAINS, JointPIDs, PIDGains

H = 1e-3
BIG = (1e9, 1e9, 1e9)


def pid(gains: PIDGains, h: float = H, u0: tuple[float, float, float] = (0.0, 0.0, 0.0),
        lo: tuple[float, float, float] = (-BIG[0],) * 3, hi: tuple[float, float, float] = BIG) -> JointPIDs:
    return JointPIDs(gains, h, u0, lo, hi)


def test_step_response_matches_hand_computation() -> None:
    """A unit error step: u_k = kp + ki h k + derivative, with d_k = a d_{k-1} + b (e_k - e_{k-1}) (backward Euler
    of kd N s / (s + N)) on the error; the first sample has no previous error, so no kick on it."""
    kp, ki, kd, n = 2.0, 10.0, 0.5, 100.0
    g = PIDGains(kp=(kp,) * 3, ki=(ki,) * 3, kd=(kd,) * 3, derivative_filter=n, anti_windup=False,
                 derivative_on_measurement=False)
    c = pid(g)
    a = 1.0 / (1.0 + n * H)
    b = kd / H * (1.0 - a)
    u = [c.update(0.0, 0.0, 0.0)[0]]
    for _ in range(4):
        u.append(c.update(1.0, 1.0, 1.0)[0])
    d = b * 1.0
    expected = [0.0, kp + 0.0 + d, kp + ki * H + a * d, kp + 2 * ki * H + a * a * d, kp + 3 * ki * H + a**3 * d]
    assert u == pytest.approx(expected, rel=1e-12)


def test_unfiltered_derivative_is_backward_difference() -> None:
    g = PIDGains(kp=(0.0,) * 3, ki=(0.0,) * 3, kd=(3.0,) * 3, derivative_filter=math.inf, anti_windup=False,
                 derivative_on_measurement=False)
    c = pid(g)
    c.update(0.0, 0.0, 0.0)
    assert c.update(0.5, 0.5, 0.5)[0] == pytest.approx(3.0 * 0.5 / H)
    assert c.update(0.5, 0.5, 0.5)[0] == pytest.approx(0.0)


def test_derivative_on_measurement_has_no_reference_kick() -> None:
    """A step of the error with the measurement unchanged (a jump of qd_ref) moves only the P term."""
    g = PIDGains(kp=(1.0,) * 3, ki=(0.0,) * 3, kd=(5.0,) * 3, derivative_filter=200.0, derivative_on_measurement=True)
    c = pid(g)
    c.update(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert c.update(1.0, 1.0, 1.0, 0.0, 0.0, 0.0)[0] == pytest.approx(1.0)


def test_anti_windup_stops_integrating_beyond_the_bound() -> None:
    """Conditional integration: beyond tau_max with a positive error the integrator holds; an error of the other
    sign unwinds it at once.  Without anti-windup it keeps growing."""
    g_aw = PIDGains(kp=(1.0,) * 3, ki=(100.0,) * 3, kd=(0.0,) * 3, anti_windup=True)
    g_no = PIDGains(kp=(1.0,) * 3, ki=(100.0,) * 3, kd=(0.0,) * 3, anti_windup=False)
    lo, hi = (-5.0,) * 3, (5.0,) * 3
    c_aw, c_no = pid(g_aw, lo=lo, hi=hi), pid(g_no, lo=lo, hi=hi)
    for _ in range(200):
        c_aw.update(2.0, 2.0, 2.0)
        c_no.update(2.0, 2.0, 2.0)
    assert c_aw.integral[0] <= hi[0]  # stopped once kp e + I reached the bound
    assert c_no.integral[0] == pytest.approx(200 * 100.0 * H * 2.0)
    u_back = c_aw.update(-1.0, -1.0, -1.0)[0]
    assert u_back < hi[0]  # the command leaves the bound as soon as the error reverses


def test_filter_bandwidth_is_n() -> None:
    """The filtered derivative of a ramp error e = t settles at kd (the derivative of t times kd) with time
    constant 1/N: after 1/N it has covered 1 - 1/e of the way (within the discretisation error)."""
    n, kd = 50.0, 2.0
    g = PIDGains(kp=(0.0,) * 3, ki=(0.0,) * 3, kd=(kd,) * 3, derivative_filter=n, derivative_on_measurement=False)
    c = pid(g, h=1e-4)
    c.update(0.0, 0.0, 0.0)
    steps = round(1.0 / n / 1e-4)
    for k in range(1, steps + 1):
        u = c.update(k * 1e-4, 0.0, 0.0)[0]
    assert u == pytest.approx(kd * (1.0 - math.exp(-1.0)), rel=0.01)


def test_paper_gains_are_table_5_unfiltered() -> None:
    assert PAPER_GAINS.kp == (50e3,) * 3 and PAPER_GAINS.ki == (50e6,) * 3 and PAPER_GAINS.kd == (500.0, 500.0, 50.0)
    assert math.isinf(PAPER_GAINS.derivative_filter) and not PAPER_GAINS.anti_windup


# -- the coupled sampled loop (FMU linearised) ------------------------------------------------------------------
GRID_Q = [(q1, q2, q3) for q1 in (-0.07, 0.6, 1.29) for q2 in (0.712, 0.95, 1.19) for q3 in (0.03, 0.97, 1.54)]


@pytest.mark.parametrize("payload", [0.0, 40.0, 90.0, 130.0])
def test_default_loop_is_stable_over_grid(payload: float) -> None:
    """Default gains at h = 5e-5 s: spectral radius < 1 at every holdable grid configuration and payload."""
    from harness.tuning.linearise import holdable, linearise, shared
    from harness.tuning.loops import fast_mode_radius, spectral_radius

    worst = 0.0
    for q in GRID_Q:
        if not holdable(q, payload):
            continue
        op = linearise(q, payload=payload)
        rho = spectral_radius(op, PIDGains(), shared().geometry, DEFAULT_STEP)
        assert rho < 1.0, (q, payload, rho)
        worst = max(worst, fast_mode_radius(op, PIDGains(), shared().geometry, DEFAULT_STEP))
    assert 0.0 < worst < 0.999


def test_table5_unfiltered_and_n500_light_payload_are_unstable() -> None:
    """The lead's finding, and ours: the unfiltered derivative is unstable; N = 500 is too at 0 kg payload."""
    from harness.tuning.linearise import linearise, shared
    from harness.tuning.loops import spectral_radius

    def radius(h: float, gains: PIDGains, q: tuple[float, float, float], payload: float) -> float:
        return spectral_radius(linearise(q, payload=payload), gains, shared().geometry, h)

    q = (0.6, 0.9, 0.9708)
    assert radius(DEFAULT_STEP, PAPER_GAINS, q, 80.0) > 1.5
    assert radius(DEFAULT_STEP, PIDGains(derivative_filter=500.0), (-0.07, 0.712, 0.03), 0.0) > 1.0
    assert radius(1e-4, PIDGains(derivative_filter=500.0), q, 80.0) > 1.0
