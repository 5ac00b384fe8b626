"""The paper's saturation-aware rule exactly as printed (eqs. 6-10), kept to show where it fails
(docs/trajectory_generation.md)."""

from __future__ import annotations

from collections.abc import Sequence

from .base import Rule, Triple

__all__ = [
    "Paper",
]


class Paper(Rule):
    """Eqs. (6)-(10) as printed.  While a joint is saturated, the slowest of alpha s_bar and the path speeds the
    saturated joints imply, sd_i = dgamma_i/dq_i qd_i (eq. 7), sets the path: i* = argmin sd_i (eq. 6),
    s = gamma_i*(q_i*) and sd = sd_i* (eqs. 8, 10); once no joint is saturated, s integrates alpha s_bar again
    from the last value the saturated joint gave (eqs. 8-9).  s is clipped to the target range."""

    name = "paper"
    summary = "eqs. 6-10 as printed (runs away on stick steps and at targets)"

    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        st = self.state
        sd0 = alpha * self.s_bar
        candidates = self.joint_speeds(q, qd, saturated) if any(saturated) else ()
        st.i_star = 0
        st.sd = sd0
        if candidates:
            sd_star, i_star, s_star, _ = min(candidates)  # eq. (7)
            if sd_star < sd0:  # eq. (6): the argmin over I_sat, the joystick being i = 0
                st.i_star = i_star
                st.s = s_star  # eq. (8) at t*: s = gamma_i*(q_i*)
                st.sd = sd_star  # eq. (10)
        st.s, st.sd = self.clip(st.s, st.sd)
        # The reference of this step uses s; the next step starts from s + h sd (eq. 8's integral).
        out = (st.s, st.sd, st.i_star)
        st.s += self.h * st.sd
        return out
