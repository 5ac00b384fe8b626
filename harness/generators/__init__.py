"""Path-parameter generation (Section 5.2): the joystick, the measured joints and the actuators' saturation turn
into the path parameter s and its rate sd once per communication step.  One class per rule:

* :class:`Nominal` (Fig. 6): sd = alpha s_bar, blind to the actuators;
* :class:`Paper` (eqs. 6-10 as printed): the saturated joint sets the path; kept to show its failures;
* :class:`Repaired`: eqs. 6-10 made safe both ways, with fixed path accelerations (slow, blind to the edges);
* :class:`EdgeAware`: the repaired rule with the path stopped at the kinematic edges of the
  workspace (the joint ranges of Table 3), reported where it stops;
* :class:`Adaptive` (the default): the edge-aware rule braking within the effort margins it learns online, so it
  stops before a joint runs out of room to brake or hold the arm.

:data:`GENERATORS` (the rule names) and :data:`RULES` are derived from the classes.
"""

from __future__ import annotations

import math

from ..primitives import Primitive
from .adaptive import Adaptive
from .base import Edge, PathState, Rule
from .edge_aware import EdgeAware
from .nominal import Nominal
from .paper import Paper
from .repaired import A_BRAKE, A_RATE, Repaired

__all__ = [
    "A_BRAKE",
    "A_RATE",
    "DEFAULT_GENERATOR",
    "GENERATORS",
    "RULES",
    "Adaptive",
    "Edge",
    "EdgeAware",
    "Nominal",
    "Paper",
    "PathState",
    "Repaired",
    "Rule",
    "make_generator",
]

RULES: dict[str, type[Rule]] = {cls.name: cls for cls in (Nominal, Paper, Repaired, EdgeAware, Adaptive)}
"""The rules by name."""
GENERATORS: tuple[str, ...] = tuple(RULES)
"""The rule names, in the order tables list them."""
DEFAULT_GENERATOR = Adaptive.name


def make_generator(
    rule: str,
    primitive: Primitive,
    s_bar: float,
    h: float,
    s_range: tuple[float, float] = (-math.inf, math.inf),
    tau_bounds: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None,
    **options: object,
) -> Rule:
    """A generator of rule ``rule`` for one primitive; ``tau_bounds`` = (tau_min, tau_max), the actuator bounds
    (handed to the rules that read them, :attr:`Rule.reads_bounds`), ``options`` the rule's own keywords."""
    if rule not in RULES:
        raise ValueError(f"unknown generator {rule!r}; choose one of {', '.join(GENERATORS)}")
    cls = RULES[rule]
    if cls.reads_bounds:
        if tau_bounds is None:
            raise ValueError(f"the {rule} generator needs the actuator bounds (tau_bounds)")
        options = {**options, "tau_min": tau_bounds[0], "tau_max": tau_bounds[1]}
    return cls(primitive, s_bar, h, s_range, **options)
