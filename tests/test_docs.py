"""docs/scenarios.md (sections 1-4) against the parsers: every key the parsers accept is documented where a user
looks for it, every documented key is accepted, and every example on the page parses.

The accepted keys are not listed here by hand.  Every reader of :class:`harness.scenario.TomlTable` goes through
``TomlTable.raw``, which the test wraps to record each key the parsers ask for (asked for even when absent), while
they parse inputs that take every branch: each profile kind, each axis kind, every table.  A key added to a parser
therefore shows up here without this file changing, and fails until docs/scenarios.md documents it.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import re
import tomllib
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from harness.controllers import PIDGains
from harness.generators import GENERATORS
from harness.joystick import CSV_COLUMNS, MODES, PROFILE_KINDS, Profile, Schedule, read_csv
from harness.operators import FAMILIES, Operator
from harness.scenario import Scenario, TomlTable, read_gains
from harness.sweep.spec import _GRID_KINDS, _RANDOM_KINDS, CASE_KEYS, SweepSpec, check_cases, load_sweep

DOC_PATH = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"
DOC = DOC_PATH.read_text(encoding="utf-8")

REQUIRED: Any = inspect.signature(TomlTable.raw).parameters["default"].default
"""The default of ``TomlTable.raw``: a key asked for with it (or with none) is required."""

Place = tuple[str, str]
"""Where the docs document a key: (table, name), e.g. ("scenario", "start.q") or ("profile:ramp", "t_start")."""


# ---- the page: sections, tables, examples -------------------------------------------------------------------------


@functools.cache
def _chunks() -> dict[tuple[str, str], str]:
    """The page's text by (section number, subsection title); "" is the text before a section's first ###."""
    out: dict[tuple[str, str], list[str]] = defaultdict(list)
    section, sub, fenced = "", "", False
    for line in DOC.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        if not fenced and (m := re.match(r"## (\d+)\.", line)):
            section, sub = m[1], ""
        elif not fenced and line.startswith("### "):
            sub = line[4:].strip()
        else:
            out[(section, sub)].append(line)
    return {k: "\n".join(v) for k, v in out.items()}


def _ticked(text: str) -> list[str]:
    """The backticked spans of ``text``."""
    return re.findall(r"`([^`]+)`", text)


def _prose(text: str) -> str:
    """``text`` without its tables and code blocks."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)
    return "\n".join(line for line in text.splitlines() if not line.startswith("|"))


@dataclass(frozen=True)
class Table:
    """A markdown table: its header cells and rows of cells (escaped pipes, ``\\|``, stay inside a cell)."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]

    def column(self, title: str) -> int:
        return self.header.index(title)

    def names(self, column: int = 0) -> list[str]:
        """The backticked names in a column, over all rows."""
        return [name for row in self.rows for name in _ticked(row[column])]

    def row(self, name: str) -> tuple[str, ...]:
        """The row whose first column has the backticked ``name``."""
        (row,) = (r for r in self.rows if name in _ticked(r[0]))
        return row


def _tables(text: str) -> list[Table]:
    out = []
    for block in re.findall(r"(?:^\|.*\n?)+", text, flags=re.M):
        lines = [[c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])] for line in block.splitlines()]
        out.append(Table(tuple(lines[0]), tuple(tuple(r) for r in lines[2:])))
    return out


@functools.cache
def _table(section: str, sub: str, first_header: str) -> Table:
    """The table in (section, subsection) whose first column is titled ``first_header``."""
    (table,) = (t for t in _tables(_chunks()[(section, sub)]) if t.header[0] == first_header)
    return table


def _scenario_table() -> Table:
    return _table("1", "", "key")


def _profile_table() -> Table:
    return _table("1", "", "kind")


def _gains_table() -> Table:
    return _table("2", "", "key")


def _sweep_table() -> Table:
    return _table("4", "Top-level keys", "key")


def _axes_table() -> Table:
    return _table("4", "Axes", "kind")


def _case_table() -> Table:
    return _table("4", "Case keys and `[case]`", "case key")


def _operator_table() -> Table:
    return _table("4", "Operator families", "parameter")


def _families_table() -> Table:
    return _table("4", "Operator families", "family")


def _joint_box_value() -> str:
    """The inline table that the axes table gives as joint_box's value, e.g. ``{ margin = 0.0, holdable = false }``."""
    (value,) = (span for span in _ticked(_axes_table().row("joint_box")[1]) if span.startswith("{"))
    return value


def _profile_keys(row: tuple[str, ...]) -> list[str]:
    """The keys in a profile-table row: the name each backticked span of the keys column starts with."""
    return [m[0] for span in _ticked(row[1]) if (m := re.match(r"[A-Za-z_]\w*", span))]


@functools.cache
def _documented() -> dict[str, frozenset[str]]:
    """Every documented key by table (see :data:`Place`)."""
    places: dict[str, set[str]] = {
        "scenario": set(_scenario_table().names()),
        "gains": set(_gains_table().names()),
        "sweep": set(_sweep_table().names()),
        "axes": set(_axes_table().names()),
        "case": set(_case_table().names()),
        "operator": set(_operator_table().names()),
        # The key that picks a profile's kind is the profile table's first column.
        "profile": {"kind"} if _profile_table().header[0] == "kind" else set(),
        # An axis's `key` and `zip` are described in the prose of "Axes", not in its table of kinds.
        "axis": set(_ticked(_prose(_chunks()[("4", "Axes")]))),
        # joint_box's keys are those of the inline table in its value column.
        "joint_box": set(re.findall(r"(\w+)\s*=", _joint_box_value())),
    }
    for row in _profile_table().rows:
        (kind,) = _ticked(row[0])
        places[f"profile:{kind}"] = set(_profile_keys(row))
    return {k: frozenset(v) for k, v in places.items()}


REVERSE_CHECKED = ("scenario", "gains", "sweep", "axes", "case", "operator", "profile", "joint_box")
"""The tables whose every entry must be a key the parsers accept (plus every profile:<kind> row)."""


@dataclass(frozen=True)
class Example:
    """A fenced code block of the page: its language, text, line and the paragraph just before it."""

    lang: str
    text: str
    line: int
    before: str

    @property
    def id(self) -> str:
        return f"{self.lang}-line{self.line}"


@functools.cache
def _examples() -> tuple[Example, ...]:
    out = []
    for m in re.finditer(r"^```(\w*)\n(.*?)^```", DOC, flags=re.M | re.S):
        head = DOC[: m.start()]
        paragraphs = [p for p in re.split(r"\n\s*\n", head) if p.strip()]
        out.append(Example(m[1], m[2], head.count("\n") + 1, paragraphs[-1] if paragraphs else ""))
    return tuple(out)


def _example(kind: Callable[[Example], bool]) -> Example:
    """The first example of a kind: the contents of files that other examples name."""
    return next(e for e in _examples() if kind(e))


def _is_scenario(e: Example) -> bool:
    return e.lang == "toml" and "joystick" in tomllib.loads(e.text)


def _is_gains(e: Example) -> bool:
    names = {f.name for f in dataclasses.fields(PIDGains)}
    return e.lang == "toml" and set(tomllib.loads(e.text)) <= names


def _write_named_files(text: str, folder: Path) -> None:
    """Create the files an example names, from the page's own examples of such files."""
    for name in re.findall(r'"([^"]+\.csv)"', text):
        (folder / name).write_text(_example(lambda e: e.lang == "csv").text)
    for name in re.findall(r'gains\s*=\s*"([^"]+)"', text):
        (folder / name).write_text(_example(_is_gains).text)
    for name in re.findall(r'base\s*=\s*"([^"]+\.toml)"', text):
        (folder / name).write_text(_example(_is_scenario).text)


# ---- recording the keys the parsers accept -----------------------------------------------------------------------


@dataclass(frozen=True)
class Context:
    """What was being parsed when a key was asked for: the parser and, for a scenario, its profile's kind."""

    parser: str
    profile_kind: str | None = None


@dataclass(frozen=True)
class Asked:
    """One call of ``TomlTable.raw``: the dotted full key and the default it was given (REQUIRED if none)."""

    context: Context
    key: str
    default: Any


STICK_CSV = """time,mode,alpha
0.0,move,0.0
0.5,move,1.0
1.0,move,0.0
1.2,lift,0.0
1.5,lift,0.5
"""

GAINS = """kp = [4e3, 5e3, 1e3]
ki = [1e5, 1e5, 1e4]
kd = [0.0, 0.0, 0.0]
derivative_filter = inf
anti_windup = false
derivative_on_measurement = false
"""

START_Q = "[1.0, 0.8, 0.5708]"
"""A start inside the joint box where the arm holds any payload (harness/scenarios/lift_payload.toml)."""

EVERY_TABLE = f"""
name = "every_table"
description = "every table of a scenario"
duration = 1.0
step = 0.01
generator = "nominal"

[start]
q = {START_Q}

[parameters]
m_payload = 40.0
"kf[3]" = 0.6

[joystick]
s_bar = {{ move = 0.1, slide = 0.2, lift = 0.3 }}
profile = {{ kind = "constant", mode = "lift", alpha = 0.5 }}

[target]
s = [0.1]

[control]
P = [0.5, 0.5, 1.0]

[control.pid]
{GAINS}"""

MINIMAL = """
name = "minimal"
duration = 3.0
step = 0.01

[joystick]
s_bar = { move = 0.1, slide = 0.2, lift = 0.3 }
profile = PROFILE
"""

PROFILES: tuple[tuple[str, str], ...] = (
    ("constant", '{ kind = "constant", mode = "lift", alpha = 0.5 }'),
    ("ramp", '{ kind = "ramp", mode = "lift", t_start = 0.1, t_end = 0.5, alpha_end = 1.0, alpha_start = 0.2 }'),
    ("step", '{ kind = "step", mode = "slide", t_step = 0.1, alpha_after = -1.0, alpha_before = 0.0 }'),
    ("piecewise_linear", '{ kind = "piecewise_linear", mode = "move", points = [[0.0, 0.0], [0.5, 1.0]] }'),
    ("schedule", '{ kind = "schedule", points = [[0.0, "move", 0.5], [0.4, "move", 0.0], [0.5, "lift", 0.0]] }'),
    ("csv", '{ kind = "csv", file = "stick.csv" }'),
    ("csv", '"stick.csv"'),
)
"""A profile of every kind, in every form (csv as a table and as the short string)."""

BASE = f"""
name = "base"
duration = 1.0
step = 0.01

[start]
q = {START_Q}

[joystick]
s_bar = {{ lift = 0.5 }}
profile = {{ kind = "ramp", mode = "lift", t_start = 0.0, t_end = 0.3, alpha_end = 1.0 }}

[target]
s = [0.05]
"""


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def _every_case_key_sweep() -> str:
    """A sweep with every top-level key, every case key in [case] and [case.operator], and every axis kind.

    The [case.operator] keys come from CASE_KEYS, the list the parser checks them against: it asks only for the
    keys a file gives, so the file must give them all."""
    defaults = {f.name: f.default for f in dataclasses.fields(Operator) if f.name != "family"}
    operator = {"family": "ramp", **defaults}
    assert {f"operator.{k}" for k in operator} == {k for k in CASE_KEYS if k.startswith("operator.")}
    lines = "\n".join(f"{k} = {_toml_value(v)}" for k, v in operator.items())
    families = ", ".join(f'"{f}"' for f in FAMILIES)
    return f"""
name = "every_key"
description = "every key of a sweep file"
base = "base.toml"
seed = 3
samples = 2

[case]
primitive = "lift"
distance = 0.05
s_bar = 0.5
payload = 40.0

[case.operator]
{lines}

[[axis]]
key = "operator.family"
values = [{families}]
zip = "family"
[[axis]]
key = "operator.amplitude"
range = [0.5, 1.0, {len(FAMILIES)}]
zip = "family"
[[axis]]
key = "distance"
uniform = [0.01, 0.05]
[[axis]]
key = "s_bar"
log_uniform = [0.1, 1.0]
[[axis]]
key = "payload"
choice = [0.0, 130.0]
[[axis]]
key = "start.q"
joint_box = {{ margin = 0.1, holdable = false }}
"""


INLINE_BASE_SWEEP = """
name = "inline_base"

[base]
duration = 1.0
step = 0.01

[base.joystick]
s_bar = { lift = 0.5 }
profile = { kind = "constant", mode = "lift", alpha = 0.5 }

[[axis]]
key = "generator"
values = ["nominal", "adaptive"]
"""

SHIPPED_BASE_SWEEP = """
base = "lift_payload"

[[axis]]
key = "control.pid.kp"
values = [[1e3, 1e3, 1e3], [2e3, 2e3, 2e3]]
"""


@dataclass(frozen=True)
class Recording:
    """What the parsers asked for while parsing the inputs, and what the inputs covered."""

    asked: tuple[Asked, ...]
    profile_kinds: frozenset[str]
    axis_kinds: frozenset[str]


def _kind_of(profile: Profile) -> str:
    """The ``kind`` a parsed profile was given as: its class's name in PROFILE_KINDS, or csv for a file's."""
    if isinstance(profile, Schedule) and profile.source is not None:
        return "csv"
    (kind,) = (k for k, cls in PROFILE_KINDS.items() if type(profile) is cls)
    return kind


def _inputs(folder: Path) -> Iterator[tuple[Context, Callable[[], Any]]]:
    """(context, parse) for every input; each parse must succeed, or keys after the error go unrecorded."""
    (folder / "stick.csv").write_text(STICK_CSV)
    (folder / "gains.toml").write_text(GAINS)
    (folder / "base.toml").write_text(BASE)
    yield Context("scenario", "constant"), lambda: Scenario.loads(EVERY_TABLE, folder)
    for kind, profile in PROFILES:
        yield Context("scenario", kind), lambda p=profile: Scenario.loads(MINIMAL.replace("PROFILE", p), folder)
    constant = MINIMAL.replace("PROFILE", PROFILES[0][1])
    pose = constant + "\n[start]\npose = [1.05, 1.38, 0.0]\n"
    yield Context("scenario", "constant"), lambda: Scenario.loads(pose, folder)
    gains = constant + '\n[control]\nP = [1.0, 1.0, 1.0]\ngains = "gains.toml"\n'
    yield Context("scenario", "constant"), lambda: Scenario.loads(gains, folder)
    yield Context("gains"), lambda: read_gains(folder / "gains.toml")
    sweeps = {"every": _every_case_key_sweep(), "inline": INLINE_BASE_SWEEP, "shipped": SHIPPED_BASE_SWEEP}
    for name, text in sweeps.items():
        path = folder / f"sweep_{name}.toml"
        path.write_text(text)
        yield Context("sweep"), lambda p=path: load_sweep(p)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    """Parse every input with ``TomlTable.raw`` wrapped to record each key asked for."""
    folder = tmp_path_factory.mktemp("inputs")
    gains_file = (folder / "gains.toml").resolve()
    asked: list[Asked] = []
    context: list[Context] = []
    original = TomlTable.raw

    def raw(self: TomlTable, key: str, *args: Any, **kwargs: Any) -> Any:
        default = args[0] if args else kwargs.get("default", REQUIRED)
        # A scenario's gains file is read by read_gains, inside the scenario's parse: its keys are a gains file's.
        ctx = Context("gains") if Path(self.file).resolve() == gains_file else context[-1]
        asked.append(Asked(ctx, self.key(key), default))
        return original(self, key, *args, **kwargs)

    specs: list[SweepSpec] = []
    kinds: set[str] = set()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(TomlTable, "raw", raw)
        for ctx, parse in _inputs(folder):
            context.append(ctx)
            result = parse()
            context.pop()
            if isinstance(result, SweepSpec):
                specs.append(result)
            if isinstance(result, Scenario):
                kind = _kind_of(result.joystick.profile)
                assert kind == ctx.profile_kind, f"an input meant as a {ctx.profile_kind} profile parsed as {kind}"
                kinds.add(kind)
    for spec in specs:
        # The sweeps' keys are only honest inputs if their cases are valid scenarios too.
        assert len(check_cases(spec)) == spec.count()
    return Recording(tuple(asked), frozenset(kinds), frozenset(a.kind for s in specs for a in s.axes))


def _tables_of(asked: tuple[Asked, ...]) -> frozenset[str]:
    """The keys that are tables: those that other recorded keys are inside."""
    keys = {a.key for a in asked}
    return frozenset(k for k in keys if any(o.startswith(f"{k}.") for o in keys))


def _scenario_places(key: str, profile_kind: str | None, tables: frozenset[str]) -> tuple[Place, ...]:
    if key.startswith("parameters."):
        return (("scenario", "parameters.NAME"),)
    if key.startswith("joystick.s_bar."):
        return (("scenario", "joystick.s_bar.MODE"),)
    if key == "joystick.profile":
        return (("scenario", "joystick.profile"),)
    if key == "joystick.profile.kind":
        return (("profile", "kind"),)
    if key.startswith("joystick.profile."):
        return ((f"profile:{profile_kind}", key.removeprefix("joystick.profile.")),)
    if key == "control.pid":
        return (("scenario", "control.pid.*"),)
    if key.startswith("control.pid."):
        return (("gains", key.removeprefix("control.pid.")),)
    if key in tables:
        return ()  # documented through the keys inside it ([start] by start.q, ...)
    return (("scenario", key),)


def _sweep_places(key: str) -> tuple[Place, ...]:
    if m := re.fullmatch(r"axis\[\d+\]\.(.+)", key):
        rest = m[1]
        if rest in ("key", "zip"):
            return (("axis", rest),)
        if rest.startswith("joint_box."):
            return (("joint_box", rest.removeprefix("joint_box.")),)
        return (("axes", rest),)
    if key in ("case", "axis"):
        return (("sweep", {"case": "[case]", "axis": "[[axis]]"}[key]),)
    if key == "case.operator":
        return ()  # documented through its keys
    if key == "case.operator.family":
        return (("case", "operator.family"),)
    if key.startswith("case.operator."):
        return (("case", "operator.<parameter>"), ("operator", key.removeprefix("case.operator.")))
    if key.startswith("case."):
        return (("case", key.removeprefix("case.")),)
    return (("sweep", key),)


def _places(recording: Recording) -> dict[Place, list[Asked]]:
    """Every recorded key by the place the docs should document it."""
    scenario_tables = _tables_of(tuple(a for a in recording.asked if a.context.parser == "scenario"))
    out: dict[Place, list[Asked]] = defaultdict(list)
    for a in recording.asked:
        if a.context.parser == "gains":
            places: tuple[Place, ...] = (("gains", a.key),)
        elif a.context.parser == "scenario":
            places = _scenario_places(a.key, a.context.profile_kind, scenario_tables)
        else:
            places = _sweep_places(a.key)
        for place in places:
            out[place].append(a)
    return out


# ---- every key accepted is documented, and every key documented is accepted --------------------------------------


def test_inputs_cover_every_branch(recording: Recording) -> None:
    """The inputs use every profile kind and every axis kind the parsers know (a new one must be added here)."""
    assert recording.profile_kinds == {*PROFILE_KINDS, "csv"}
    assert recording.axis_kinds == {*_GRID_KINDS, *_RANDOM_KINDS}
    parsers = {a.context.parser for a in recording.asked}
    assert parsers == {"scenario", "gains", "sweep"}


def test_every_accepted_key_is_documented(recording: Recording) -> None:
    documented = _documented()
    missing = sorted(
        f"{asked[0].key} ({asked[0].context.parser}) -> {table}: {name}"
        for (table, name), asked in _places(recording).items()
        if name not in documented.get(table, ())
    )
    assert not missing, "accepted by the parsers but not documented in docs/scenarios.md:\n" + "\n".join(missing)


def test_every_documented_key_is_accepted(recording: Recording) -> None:
    accepted: dict[str, set[str]] = defaultdict(set)
    for table, name in _places(recording):
        accepted[table].add(name)
    extra = sorted(
        f"{table}: {name}"
        for table, names in _documented().items()
        if table in REVERSE_CHECKED or table.startswith("profile:")
        for name in names - accepted[table]
    )
    assert not extra, "documented in docs/scenarios.md but not accepted by the parsers:\n" + "\n".join(extra)


def test_documented_choices() -> None:
    """The values a key takes from a fixed list are the parsers' lists: generators, modes, kinds, families."""
    generator = _scenario_table().row("generator")[-1]
    assert set(re.findall(r'"(\w+)"', generator)) == set(GENERATORS)
    assert set(_ticked(_scenario_table().row("joystick.s_bar.MODE")[-1])) >= set(MODES)
    assert set(_profile_table().names()) == {*PROFILE_KINDS, "csv"}
    assert set(re.findall(r'"(\w+)"', _case_table().row("primitive")[1])) == set(MODES)
    assert set(_families_table().names()) == set(FAMILIES)
    uses = {p.strip() for row in _families_table().rows for p in row[-1].split(",")}
    assert uses <= set(_operator_table().names())
    assert set(_axes_table().names()) == {*_GRID_KINDS, *_RANDOM_KINDS}


def test_csv_columns_are_documented() -> None:
    assert set(CSV_COLUMNS) <= set(_ticked(_chunks()[("3", "")]))


def _normalised(value: Any) -> Any:
    """TOML arrays as tuples, so a documented default compares equal to a dataclass's."""
    return tuple(_normalised(v) for v in value) if isinstance(value, list) else value


def _toml_literal(text: str) -> Any:
    """``text`` read as a TOML value, or REQUIRED when it is not one (prose such as "file name without .toml")."""
    try:
        return _normalised(tomllib.loads(f"v = {text}")["v"])
    except tomllib.TOMLDecodeError:
        return REQUIRED


def test_documented_defaults(recording: Recording) -> None:
    """A default the docs give as a literal is the parser's (or the dataclass's the parser defers to)."""
    places = _places(recording)
    wrong = [*_wrong_table_defaults(places), *_wrong_gains_defaults(), *_wrong_operator_defaults(),
             *_wrong_profile_defaults(), *_wrong_joint_box_defaults(places)]  # fmt: skip
    assert not wrong, "\n".join(wrong)


def _wrong_table_defaults(places: dict[Place, list[Asked]]) -> list[str]:
    """The scenario and sweep tables' defaults against the parsers'."""
    wrong = []
    for table_name, table in (("scenario", _scenario_table()), ("sweep", _sweep_table())):
        col = table.column("default")
        for row in table.rows:
            (name,) = _ticked(row[0])
            given = {repr(a.default): a.default for a in places[(table_name, name)]}
            if row[col] == "required":
                if REQUIRED not in given.values():
                    wrong.append(f"{table_name}: {name}: documented as required, the parser has a default")
                continue
            m = re.fullmatch(r"`([^`]+)`( \(.*\))?", row[col])
            doc = _toml_literal(m[1]) if m else REQUIRED
            parser = [v for v in given.values() if v is not REQUIRED and v is not None]
            if doc is not REQUIRED and parser and any(_normalised(v) != doc for v in parser):
                wrong.append(f"{table_name}: {name}: documented default {doc!r}, the parser's {parser!r}")
    return wrong


def _wrong_gains_defaults() -> list[str]:
    """The gains table's defaults against PIDGains'."""
    wrong = []
    pid = {f.name: f.default for f in dataclasses.fields(PIDGains)}
    for row in _gains_table().rows:
        (name,) = _ticked(row[0])
        if name == "schedule":  # a table, no PIDGains field: its keys have their own table
            continue
        doc = _toml_literal(_ticked(row[_gains_table().column("default")])[0])
        if doc != pid[name]:
            wrong.append(f"gains: {name}: documented default {doc!r}, PIDGains' {pid[name]!r}")
    return wrong


def _wrong_operator_defaults() -> list[str]:
    """The operator table's plain-number defaults against Operator's."""
    wrong = []
    operator = {f.name: f.default for f in dataclasses.fields(Operator)}
    for row in _operator_table().rows:
        (name,) = _ticked(row[0])
        cell = row[_operator_table().column("default")]
        # Only plain numbers: the sweep sets hold, direction and seed per case (as the docs say in words).
        if re.fullmatch(r"[-+\d.e]+", cell) and float(cell) != operator[name]:
            wrong.append(f"operator: {name}: documented default {cell}, Operator's {operator[name]!r}")
    return wrong


def _wrong_profile_defaults() -> list[str]:
    """The profile kinds' documented defaults (and required keys) against the classes'."""
    wrong = []
    for row in _profile_table().rows:
        (kind,) = _ticked(row[0])
        if kind not in PROFILE_KINDS:
            continue
        fields = {f.name: f for f in dataclasses.fields(PROFILE_KINDS[kind]) if f.init}
        marked = dict(re.findall(r"`(\w+)[^`]*` \(= ([^)]+)\)", row[1]))
        for name in _profile_keys(row):
            f = fields[name]
            if name in marked and float(marked[name]) != f.default:
                wrong.append(f"profile {kind}: {name}: documented default {marked[name]}, the class's {f.default!r}")
            if name not in marked and f.default is not dataclasses.MISSING:
                wrong.append(f"profile {kind}: {name}: documented as required, the class's default is {f.default!r}")
    return wrong


def _wrong_joint_box_defaults(places: dict[Place, list[Asked]]) -> list[str]:
    """The joint_box value's documented defaults against the parser's."""
    wrong = []
    for name, doc in _toml_literal(_joint_box_value()).items():
        parser = {a.default for a in places[("joint_box", name)]}
        if parser != {doc}:
            wrong.append(f"joint_box: {name}: documented default {doc!r}, the parser's {parser!r}")
    return wrong


# ---- every example parses ------------------------------------------------------------------------------------------


def test_every_example_is_parsed() -> None:
    """Every fenced block is one the examples test parses: a new kind of block (```python, say) fails here."""
    fences = len(re.findall(r"^```", DOC, flags=re.M))
    assert fences % 2 == 0
    parsed = [e for e in _examples() if e.lang in ("toml", "csv")]
    assert len(parsed) == len(_examples()) == fences // 2
    kinds = [_example_kind(e) for e in parsed]
    assert sorted(kinds) == ["csv", "gains", "scenario", "scenario", "sweep", "sweep"], kinds


def _example_kind(e: Example) -> str:
    """What an example is: a joystick CSV, or a sweep, scenario or gains file (told apart by their keys)."""
    if e.lang == "csv":
        return "csv"
    if e.lang != "toml":
        raise AssertionError(f"docs/scenarios.md line {e.line}: a ```{e.lang} block; this test parses toml and csv")
    data = tomllib.loads(e.text)
    if "base" in data:
        return "sweep"
    if "joystick" in data:
        return "scenario"
    if _is_gains(e):
        return "gains"
    raise AssertionError(f"docs/scenarios.md line {e.line}: a TOML block that is no scenario, gains or sweep file")


@pytest.mark.parametrize("example", _examples(), ids=lambda e: e.id)
def test_example_parses(example: Example, tmp_path: Path) -> None:
    _write_named_files(example.text, tmp_path)
    kind = _example_kind(example)
    path = tmp_path / f"example.{example.lang}"
    path.write_text(example.text)
    if kind == "csv":
        assert len(read_csv(path).points) >= 1
    elif kind == "gains":
        assert read_gains(path) == PIDGains(**{k: _normalised(v) for k, v in tomllib.loads(example.text).items()})
    elif kind == "scenario":
        Scenario.loads(example.text, tmp_path, source=str(DOC_PATH))
    else:
        spec = load_sweep(path)
        counts = re.findall(r"(\d+) cases\b", example.before)
        cases = check_cases(spec)
        assert len(cases) == spec.count()
        if counts:
            assert spec.count() == int(counts[-1]), f"the text before the example says {counts[-1]} cases"


def _inline_profiles() -> list[Any]:
    """The profile values written inline in sections 1-4: ``{ kind = ... }``, ``profile = ...`` and ``"x.csv"``."""
    text = "\n".join(text for (section, _), text in _chunks().items() if section in ("1", "2", "3", "4"))
    values = []
    for span in _ticked(re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)):
        if span.startswith("{ kind ="):
            value = span
        elif m := re.fullmatch(r"profile = (.+)", span):
            value = m[1]
        elif re.fullmatch(r'"[^"]+\.csv"', span):
            value = span
        else:
            continue
        if value not in values:
            values.append(value)
    return values


@pytest.mark.parametrize("profile", _inline_profiles())
def test_inline_profile_parses(profile: str, tmp_path: Path) -> None:
    _write_named_files(profile, tmp_path)
    s = Scenario.loads(MINIMAL.replace("PROFILE", profile), tmp_path, source=str(DOC_PATH))
    assert s.joystick.modes


def test_inline_profiles_are_found() -> None:
    """The search for inline profiles still finds the page's examples (guards against a silent empty list)."""
    values = [p if isinstance(p, str) else p.values[0] for p in _inline_profiles()]
    assert '{ kind = "constant", mode = "lift", alpha = 0.5 }' in values
    assert sum(v.startswith("{ kind =") for v in values) >= 3
