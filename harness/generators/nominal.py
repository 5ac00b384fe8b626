"""The nominal reference of Fig. 6: sd = alpha s_bar, s its integral, blind to the actuators."""

from __future__ import annotations

from collections.abc import Sequence

from .base import Rule, Triple

__all__ = [
    "Nominal",
]


class Nominal(Rule):
    """Fig. 6: sd = alpha s_bar and s = int sd dt, clipped to the target range [s_min, s_max]."""

    name = "nominal"
    summary = "Fig. 6: sd = alpha s_bar, blind to the actuators"

    def step(
        self, alpha: float, q: Triple, qd: Triple, saturated: Sequence[bool], tau: Triple = (0.0, 0.0, 0.0)
    ) -> tuple[float, float, int]:
        st = self.state
        st.i_star = 0
        st.s, st.sd = self.clip(st.s, alpha * self.s_bar)
        out = (st.s, st.sd, 0)
        st.s += self.h * st.sd
        return out
