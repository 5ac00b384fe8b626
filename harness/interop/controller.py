"""The paper's controller as a stand-alone discrete block: one communication step in, one command out.

:func:`harness.master.simulate` runs the control chain inline, next to the FMU calls, for speed.  Another
co-simulation tool needs the chain as a block of its own: it hands the block the plant's outputs at t_k and
takes the command back.  :class:`ControllerChain` is that block, built from the same classes the master uses:

    joystick sample of step k                (harness.joystick, sampled as Scenario.sample does)
    -> path generator: s, sd, i*             (harness.generators, Fig. 6 / eqs. 6-10)
    -> primitive: x_ref = beta(s)            (harness.primitives, Section 4, eq. 5)
    -> operational-space control: qd_ref     (harness.controllers.operational_space, Fig. 7)
    -> joint velocity PIDs: tau_cmd          (harness.controllers.JointPIDs or harness.schedule.ScheduledPIDs,
                                              Table 5)

with the master's arithmetic, so that stepping it in the master's order (read the plant, step the chain, set
the command, step the plant) gives :func:`harness.master.simulate`'s run bit for bit (tests/test_interop.py).
The controller FMU (:mod:`harness.interop.fmu`) calls it from its doStep.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

from fmpy.model_description import ModelDescription

from ..controllers import JointPIDs, PIDGains, operational_space
from ..generators import GENERATORS, make_generator
from ..joystick import MODES
from ..kinematics import Geometry
from ..master import scenario_inputs
from ..plant import BOOLEAN_OUTPUTS, POSE, QD, REAL_OUTPUTS, TAU, TAU_HOLD, Q
from ..primitives import make_primitive
from ..scenario import Scenario
from ..schedule import GainSchedule, ScheduledPIDs

__all__ = [
    "FLAG_INPUTS",
    "REAL_INPUTS",
    "ControllerChain",
    "ControllerStep",
    "StepRefusedError",
    "tunable_parameters",
]

Triple = tuple[float, float, float]

REAL_INPUTS = REAL_OUTPUTS
"""The controller's Real inputs: the plant's Real outputs, by the plant's names and in the order of
harness.plant.REAL_OUTPUTS (q, qd, applied tau, holding effort, tool pose)."""
FLAG_INPUTS = BOOLEAN_OUTPUTS[:3]
"""The controller's Boolean inputs: the plant's saturation flags (which joints' command it clamped)."""


class StepRefusedError(ValueError):
    """A communication step the controller cannot take (another step size, a skipped or repeated step, past the
    scenario's end); the message says which and why."""


class ControllerStep(NamedTuple):
    """What one step of the chain produced: the path (s, sd, i*), the reference pose x_ref = beta(s), the joint
    velocity reference and the command to hold over the step."""

    s: float
    sd: float
    i_star: int
    x_ref: Triple
    qd_ref: Triple
    tau_cmd: Triple


def tunable_parameters(scenario: Scenario) -> dict[str, float | str]:
    """The controller's key settings by name, with the scenario's values: the generator, s_bar of each joystick
    mode (``s_bar_lift``), the operational-space gain ``P[i]`` and, for fixed PID gains, ``kp[i]``, ``ki[i]``,
    ``kd[i]`` (a gain schedule stays as the scenario has it)."""
    out: dict[str, float | str] = {"generator": scenario.generator}
    for mode in scenario.joystick.modes:
        out[f"s_bar_{mode}"] = float(scenario.joystick.s_bar[mode])
    out |= {f"P[{i}]": float(p) for i, p in enumerate(scenario.P, start=1)}
    if isinstance(scenario.pid, PIDGains):
        for gain in ("kp", "ki", "kd"):
            out |= {f"{gain}[{i}]": float(v) for i, v in enumerate(getattr(scenario.pid, gain), start=1)}
    return out


class ControllerChain:
    """The control chain of one scenario, stepped once per communication step by a caller that owns the plant.

    ``settings`` overrides :func:`tunable_parameters` by name (ValueError naming the setting for a value that is
    unusable).  Geometry and actuator bounds come from the FMU's model description with the scenario's parameters
    (:meth:`Scenario.resolved_model_description`); the step is the scenario's and no other.
    """

    def __init__(
        self,
        scenario: Scenario,
        settings: Mapping[str, float | str] | None = None,
        model_description: ModelDescription | None = None,
    ) -> None:
        known = tunable_parameters(scenario)
        values = {**known, **(settings or {})}
        unknown = [k for k in values if k not in known]
        if unknown:
            raise ValueError(f"controller setting {unknown[0]!r}: no such setting; settings: {', '.join(known)}")
        rule = values["generator"]
        if rule not in GENERATORS:
            raise ValueError(f"controller setting generator = {rule!r}: not one of {', '.join(GENERATORS)}")
        for name, v in values.items():
            if name != "generator" and not (isinstance(v, int | float) and math.isfinite(v)):
                raise ValueError(f"controller setting {name} = {v!r}: expected a finite number")
        for name in (n for n in values if n.startswith("s_bar_")):
            if not values[name] > 0.0:
                raise ValueError(f"controller setting {name} = {values[name]!r}: the path speed must be > 0")
        P = tuple(float(values[f"P[{i}]"]) for i in (1, 2, 3))
        if min(P) < 0.0:
            raise ValueError(f"controller setting P = {P}: the operational-space gain must be >= 0")
        gains: PIDGains | GainSchedule = scenario.pid
        if isinstance(gains, PIDGains):
            triples = {g: tuple(float(values[f"{g}[{i}]"]) for i in (1, 2, 3)) for g in ("kp", "ki", "kd")}
            if any(triples[g] != getattr(gains, g) for g in triples):
                gains = dataclasses.replace(gains, **triples)  # PIDGains checks the values
        _, control, self.modes, alpha = scenario_inputs(scenario, str(rule))
        self.control = dataclasses.replace(
            control, P=P, gains=gains, s_bar={m: float(values[f"s_bar_{m}"]) for m in control.s_bar}
        )
        self.alpha: list[float] = [float(a) for a in alpha]
        self.h = scenario.step
        md = scenario.resolved_model_description(model_description)
        self.geometry = Geometry.from_model_description(md)
        start = {v.name: v.start for v in md.modelVariables}
        self.tau_min: Triple = tuple(float(start[f"tau_min[{i}]"]) for i in (1, 2, 3))  # type: ignore[assignment]
        self.tau_max: Triple = tuple(float(start[f"tau_max[{i}]"]) for i in (1, 2, 3))  # type: ignore[assignment]
        self.k = 0
        """The next step's index: the steps done so far."""
        self._mode = -1
        self._segments = 0
        self._pid: JointPIDs | ScheduledPIDs | None = None

    @property
    def n_steps(self) -> int:
        """The steps the scenario has (its duration over its step)."""
        return len(self.alpha)

    def check_step(self, t: float, h: float, t0: float = 0.0) -> None:
        """Refuse a step from t of size h that is not the next step of the scenario (StepRefusedError): the controller
        is sampled at the scenario's step only, its state is that of the steps taken, and its joystick profile ends
        with the scenario."""
        if not abs(h - self.h) <= 1e-9 * self.h:
            raise StepRefusedError(
                f"communication step {h!r} s: this controller is sampled at its scenario's step {self.h!r} s only "
                "(its PIDs and path generator are discrete at that step); run the co-simulation at that step"
            )
        expected = t0 + self.k * self.h
        if not abs(t - expected) <= 1e-9 * max(1.0, abs(expected)):
            raise StepRefusedError(
                f"step from t = {t!r} s: the controller has taken {self.k} steps and expects the step from "
                f"t = {expected!r} s (it cannot go back or skip steps)"
            )
        if self.k >= self.n_steps:
            raise StepRefusedError(
                f"step from t = {t!r} s: the scenario's joystick profile ends at {t0 + self.n_steps * self.h!r} s "
                f"({self.n_steps} steps); set the stop time to it or export a longer scenario"
            )

    def step(self, real: Sequence[float], saturated: Sequence[bool]) -> ControllerStep:
        """Step k: the plant's outputs at t_k (``real`` laid out as REAL_INPUTS, ``saturated`` as FLAG_INPUTS) to
        the command held over [t_k, t_k+1].  The first step starts the PIDs at the holding effort, so that the
        first command holds the arm where it is; a step whose joystick mode differs from the last one's starts
        that mode's primitive from the tool pose of now, as the master does."""
        k = self.k
        if k >= self.n_steps:
            raise StepRefusedError(f"step {k}: the scenario has {self.n_steps} steps")
        control = self.control
        q = (real[Q], real[Q + 1], real[Q + 2])
        v1, v2, v3 = real[QD], real[QD + 1], real[QD + 2]
        pose = (real[POSE], real[POSE + 1], real[POSE + 2])
        if self._pid is None:
            u0 = (real[TAU_HOLD], real[TAU_HOLD + 1], real[TAU_HOLD + 2])
            if isinstance(control.gains, GainSchedule):
                self._pid = ScheduledPIDs(control.gains, self.h, q, u0, self.tau_min, self.tau_max)
            else:
                self._pid = JointPIDs(control.gains, self.h, u0, self.tau_min, self.tau_max)
        mode = int(self.modes[k])
        if mode != self._mode:
            name = MODES[mode]
            self._primitive = make_primitive(name, self.geometry, pose)
            self._generator = make_generator(
                control.rule, self._primitive, control.s_bar[name], self.h, control.path_range(self._segments),
                (self.tau_min, self.tau_max),
            )  # fmt: skip
            self._mode = mode
            self._segments += 1
        s, sd, i_star = self._generator.step(
            self.alpha[k], q, (v1, v2, v3), (saturated[0], saturated[1], saturated[2]),
            (real[TAU], real[TAU + 1], real[TAU + 2]),
        )  # fmt: skip
        x_ref = self._primitive.beta(s)
        b1, b2, b3 = self._primitive.dbeta_ds(s)
        w1, w2, w3 = operational_space(self.geometry, q, pose, x_ref, (b1 * sd, b2 * sd, b3 * sd), control.P)
        pid = self._pid
        if isinstance(pid, ScheduledPIDs):
            u = pid.step(q[0], q[1], q[2], w1 - v1, w2 - v2, w3 - v3, -v1, -v2, -v3)
        else:
            u = pid.update(w1 - v1, w2 - v2, w3 - v3, -v1, -v2, -v3)
        self.k = k + 1
        return ControllerStep(s, sd, int(i_star), tuple(x_ref), (w1, w2, w3), tuple(u))  # type: ignore[arg-type]
