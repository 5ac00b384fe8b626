"""The README's result tables, generated: ``wallmo report readme`` runs what is behind each table of shipped-scenario
results and writes it between its markers, so that no figure is typed by hand and none goes stale.

A table in the README sits between ``<!-- report: NAME -->`` and ``<!-- /report -->``; :data:`TABLES` says how each
is made.  Timings and sweeps are not here: they depend on the machine and take minutes (their commands are next to
them in the README).  ``tests/test_report.py`` regenerates every table and compares it with the README.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable

from .generators import DEFAULT_GENERATOR, GENERATORS
from .master import run_scenario
from .scenario import Scenario, shipped
from .verdict import Verdict, judge

__all__ = ["MARKER", "TABLES", "regenerate", "stale", "table"]

MARKER = re.compile(r"(<!-- report: (?P<name>[a-z_]+) -->\n)(?P<body>.*?)(<!-- /report -->)", re.S)
"""A generated table in a Markdown file: its opening marker, its body and its closing marker."""

SAFE = ("repaired", "edge", "adaptive")
"""The rules that keep the tool on its path; the others are shown for what they do wrong."""


def _verdicts(scenario: Scenario, rules: Iterable[str] = GENERATORS) -> dict[str, Verdict]:
    """Each rule's verdict on the scenario."""
    return {rule: judge(run_scenario(scenario, rule=rule), scenario) for rule in rules}


def _mm(v: Verdict) -> str:
    d = v.max_deviation_mm
    text = f"{d:.3f}" if d < 10.0 else f"{d:.1f}"
    return f"**{text}**" if v.passed else text


def _saturating(v: Verdict, duration: float) -> str:
    """The joints whose actuator saturates under the default rule, "briefly" where under 2 % of the run."""
    times = (v.saturated_time1, v.saturated_time2, v.saturated_time3)
    main = [f"{j}" for j, t in enumerate(times, start=1) if t >= 0.02 * duration]
    brief = [f"{j}" for j, t in enumerate(times, start=1) if 0.0 < t < 0.02 * duration]
    text = ("joint " + ", ".join(main)) if main else ""
    if brief:
        text += (" (and briefly " if main else "briefly joint ") + ", ".join(brief) + (")" if main else "")
    return text or "none"


def _outcome(v: Verdict) -> str:
    if v.target_reached:
        return f"yes, after {v.time_to_target:.3f} s, at rest" if v.end_at_rest else "yes, still moving"
    if v.target_reached is None:
        return "at rest" if v.end_at_rest else "still moving"
    return "stopped at the edge" if v.stopped_at_edge else "no"


def _scenario_rows(names: Iterable[str], with_saturation: bool) -> list[str]:
    rows = []
    for name in names:
        scenario = Scenario.load(shipped(name))
        runs = _verdicts(scenario)
        default = runs[DEFAULT_GENERATOR]
        cells = [f"`{name}`"]
        if with_saturation:
            cells.append(_saturating(default, scenario.duration))
        for rule in GENERATORS:
            v = runs[rule]
            runaway = any(f.startswith("runaway") for f in v.failures)
            cells.append(_mm(v) + (" (runaway)" if runaway else ""))
        cells.append(_outcome(default))
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def _header(first: list[str], last: str) -> list[str]:
    cols = [*first, *(f"{r}{' (default)' if r == DEFAULT_GENERATOR else ''}" for r in GENERATORS), last]
    return ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]


def _smooth() -> str:
    rows = _scenario_rows(("lift", "move", "slide"), with_saturation=True)
    return "\n".join([*_header(["scenario", "saturating (default rule)"], "target reached (default rule)"), *rows])


def _abrupt() -> str:
    rows = _scenario_rows(("lift_abrupt", "move_abrupt", "slide_abrupt"), with_saturation=False)
    return "\n".join([*_header(["scenario"], "at the end (default rule)"), *rows])


def _payload() -> str:
    base = Scenario.load(shipped("lift_payload"))
    rules = ("nominal", *SAFE)
    lines = ["| glass | " + " | ".join(rules) + " |", "|" + "---|" * (len(rules) + 1)]
    for m in (0.0, 40.0, 90.0, 130.0):
        scenario = base.with_overrides(parameters={**base.parameters, "m_payload": m})
        runs = _verdicts(scenario, rules)
        lines.append(f"| {m:g} kg | " + " | ".join(_mm(runs[r]) for r in rules) + " |")
    return "\n".join(lines)


def _optimal() -> str:
    from .optimal import optimal_traversal

    base = Scenario.load(shipped("lift_fast"))
    lines = ["| glass | time-optimal bound | " + " | ".join(SAFE) + " |", "|" + "---|" * (len(SAFE) + 2)]
    for m in (0.0, 80.0, 130.0):
        scenario = base.with_overrides(parameters={**base.parameters, "m_payload": m})
        bound = optimal_traversal(scenario).time
        cells = []
        for rule in SAFE:
            t = _verdicts(scenario, (rule,))[rule].time_to_target
            cells.append(f"{t:.3f} s ({t / bound:.2f}x)" if math.isfinite(t) else "not reached")
        lines.append(f"| {m:g} kg | {bound:.3f} s | " + " | ".join(cells) + " |")
    return "\n".join(lines)


TABLES: dict[str, Callable[[], str]] = {
    "smooth": _smooth,
    "abrupt": _abrupt,
    "payload": _payload,
    "optimal": _optimal,
}
"""How each generated table is made: the shipped scenarios it runs, every generator on each."""


def table(name: str) -> str:
    """The Markdown of the generated table ``name``."""
    if name not in TABLES:
        raise ValueError(f"no generated table {name!r}; tables: {', '.join(TABLES)}")
    return TABLES[name]()


def _tables_in(text: str) -> list[str]:
    return [m["name"] for m in MARKER.finditer(text)]


def regenerate(text: str, make: Callable[[str], str] = table) -> str:
    """``text`` with every generated table between its markers made afresh."""

    def fill(m: re.Match[str]) -> str:
        return f"{m[1]}{make(m['name'])}\n{m[4]}"

    return MARKER.sub(fill, text)


def stale(text: str, make: Callable[[str], str] = table) -> list[str]:
    """The names of the generated tables in ``text`` whose body differs from a fresh run."""
    made = {name: make(name) for name in _tables_in(text)}
    return [m["name"] for m in MARKER.finditer(text) if m["body"] != made[m["name"]] + "\n"]

