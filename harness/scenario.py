"""Scenario files: one co-simulation run described in TOML (read with the standard library's ``tomllib``).

A scenario names the run, its length and communication step, the trajectory generator, where the arm starts,
plant parameters to set on the FMU, the operator's joystick (Fig. 3 of the paper; :mod:`harness.joystick`), an
optional per-segment limit on the path parameter, and the controller gains (Fig. 7's P and Table 5's PIDs).
Relative file names (a joystick CSV, a gains file) are relative to the scenario file.  Every key is checked:
an unknown key is an error (typos are not ignored), and every message names the file and the key.

Defaults come from their single sources: the PID gains from :class:`harness.controllers.PIDGains`, the plant's
parameters and start position from the FMU's model description.  The schema, with every key::

    name = "lift_demo"            # required (load() defaults it to the file name without .toml)
    description = "free text"     # optional
    duration = 5.0                # s, > 0
    step = 1e-3                   # communication step, s; duration must be a whole number of steps
    generator = "adaptive"        # "nominal", "paper" (eqs. 6-10 as printed), "repaired", "edge" or "adaptive"

    [start]                       # optional, at most one key; default: the FMU's q_start
    q = [0.6, 0.9, 0.97]          # joint positions (rad, m, rad) ...
    # pose = [1.05, 1.38, 0.0]    # ... or the tool pose (x m, y m, theta rad), solved with eq. (4)

    [parameters]                  # optional: FMU parameters by name (quote names with brackets)
    m_payload = 80.0
    "kf[3]" = 0.6

    [joystick]
    s_bar = { lift = 0.1 }        # path speed at |alpha| = 1 per mode: move, lift in m/s, slide in rad/s
    profile = { kind = "ramp", mode = "lift", t_start = 0.5, t_end = 1.0, alpha_end = 1.0 }
    # profile kinds and keys (alpha in [-1, 1], times in s):
    #   constant          mode, alpha
    #   ramp              mode, t_start, t_end, alpha_end, alpha_start (= 0)
    #   step              mode, t_step, alpha_after, alpha_before (= 0)
    #   piecewise_linear  mode, points = [[t, alpha], ...]
    #   schedule          points = [[t, "move", alpha], ...]   (mode switches at rest, as in a CSV file)
    #   csv               file = "install.csv"                 (columns time, mode, alpha)
    # profile = "install.csv" is short for { kind = "csv", file = "install.csv" }

    [target]                      # optional
    s = [0.3, nan, -0.2]          # per segment (mode run) of the joystick: the generator stops the path at
                                  # s_target (m or rad from the segment's start) while the stick still pushes;
                                  # >= 0: going forward, < 0: going backward (Scenario.path_range); nan: no
                                  # limit; a single number is allowed for a single segment

    [control]                     # optional
    P = [0.5, 0.5, 1.0]           # operational-space gain, diag(P); default: the paper's diag(0.5, 0.5, 1)
    gains = "gains.toml"          # PID gains file with the keys of [control.pid], or a [schedule] of gains
                                  # over q (docs/scenarios.md section 2) ...
    # [control.pid]               # ... or inline (not both); missing keys take PIDGains' defaults
    # kp = [50e3, 50e3, 50e3]
    # ki = [50e6, 50e6, 50e6]
    # kd = [500.0, 500.0, 50.0]
    # derivative_filter = inf     # rad/s; inf: no filter
    # anti_windup = false
    #                             # (any other field of harness.controllers.PIDGains is read the same way)

Shipped scenarios are the ``*.toml`` files in the package folder ``harness/scenarios`` (:func:`list_shipped`,
:func:`shipped`); gains files they share belong in a subfolder (e.g. ``harness/scenarios/gains/``) so that they
are not listed as scenarios.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import math
import os
import tomllib
import types
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import read_model_description
from fmpy.model_description import ModelDescription

from .controllers import PAPER_P, PIDGains
from .files import InputFileError, absolute, read_text, shipped_file, shipped_names
from .generators import DEFAULT_GENERATOR, GENERATORS
from .joystick import PROFILE_KINDS, Joystick, Profile, Segment, SpeedKnob, read_csv
from .kinematics import Geometry, KinematicsError, check_limits, inverse
from .plant import fmu_path
from .schedule import GainSchedule

__all__ = [
    "Scenario",
    "ScenarioError",
    "TomlTable",
    "installed_model_description",
    "list_shipped",
    "range_error",
    "read_gains",
    "read_toml",
    "shipped",
    "with_parameters",
]

Triple = tuple[float, float, float]



MAX_STEPS = 1_000_000
"""The most communication steps a run may have unless forced (``wallmo run --force``): each step costs about
0.9 kB of memory and 0.5 kB of CSV (measured), so 0.9 GB and 0.5 GB at the limit (50 s at 5e-5 s, 1000 s at 1 ms)."""

MAX_SUBSTEPS = 1000
"""The most internal integrator steps per communication step (step / h_int) unless forced: each costs four
evaluations of the dynamics; the shipped scenarios take one."""

SCENARIO_FOLDER = "scenarios"
"""The data folder of shipped scenarios inside the harness package."""

_START_PARAMETERS = ("q_start[1]", "q_start[2]", "q_start[3]")
"""The FMU parameters that hold the start position (set from [start] when it is given)."""

_TOML_KEY = {
    "name": "name",
    "description": "description",
    "duration": "duration",
    "step": "step",
    "generator": "generator",
    "start_q": "start.q",
    "start_pose": "start.pose",
    "parameters": "parameters",
    "joystick": "joystick",
    "s_target": "target.s",
    "P": "control.P",
    "pid": "control.pid",
}
"""The TOML key of each Scenario field, for messages."""


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the file and the key."""


_MISSING: Any = object()


@functools.lru_cache(maxsize=8)
def _read_md(path: str) -> ModelDescription:
    return read_model_description(path)


def installed_model_description() -> ModelDescription:
    """The model description of the FMU the harness uses (:func:`harness.plant.fmu_path`), read once.

    Treat it as read-only: it is shared."""
    return _read_md(str(fmu_path()))


def with_parameters(md: ModelDescription, parameters: Mapping[str, float]) -> ModelDescription:
    """A copy of ``md`` whose start values carry ``parameters`` (so Geometry and q_start see the overrides)."""
    if not parameters:
        return md
    out = copy.deepcopy(md)
    for v in out.modelVariables:
        if v.name in parameters:
            v.start = repr(float(parameters[v.name]))
    return out


def range_error(var: Any, value: float) -> str:
    """Why ``value`` is outside the FMU variable's [min, max] (its model description's bounds), or ``""``.  The FMU
    checks the same bounds, and whether an end is open, when it initialises; reading them here refuses a bad value
    before any work, a sweep's before any case runs."""
    lo = float(var.min) if var.min is not None else -math.inf
    hi = float(var.max) if var.max is not None else math.inf
    if lo <= value <= hi:
        return ""
    return f"{value:g} is outside the FMU's range [{lo:g}, {hi:g}]{f' {var.unit}' if var.unit else ''}"


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _triple(value: object) -> Triple | None:
    """``value`` as three finite floats, or None if it is not."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        return None
    items = tuple(value)
    if len(items) != 3 or not all(_is_number(v) and math.isfinite(v) for v in items):
        return None
    return (float(items[0]), float(items[1]), float(items[2]))


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the candidate closest to a mistyped ``word``, or ``""`` if none is close."""
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.75)
    return f" (did you mean {close[0]!r}?)" if close else ""


class TomlTable:
    """One TOML table being read: remembers which keys were asked for, so :meth:`finish` can refuse the rest."""

    def __init__(self, data: Mapping[str, Any], file: str, prefix: str = "") -> None:
        self.data = data
        self.file = file
        self.prefix = prefix
        self.asked: dict[str, None] = {}  # an ordered set: finish() looks up every key of a large table

    def key(self, key: str) -> str:
        # A key as the user sees it; one that is empty or holds control characters is quoted, so that a message
        # stays one readable line.
        return f"{self.prefix}{key}" if key.isprintable() and key.strip() == key and key else f"{self.prefix}{key!r}"

    def error(self, key: str | None, message: str) -> ScenarioError:
        where = self.prefix.rstrip(".") if key is None else self.key(key)
        return ScenarioError(f"{self.file}: {where}: {message}" if where else f"{self.file}: {message}")

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self.asked[key] = None
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            # A required key is most often missing because it is misspelt: name the misspelling.
            typo = difflib.get_close_matches(key, [k for k in self.data if k not in self.asked], n=1, cutoff=0.75)
            hint = f"; the table has the unknown key {typo[0]!r}: a misspelling of {key!r}?" if typo else ""
            raise self.error(key, f"missing (required){hint}")
        return default

    def number(self, key: str, default: Any = _MISSING) -> Any:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if not _is_number(value):
            raise self.error(key, f"expected a number, got {value!r}")
        return float(value)

    def string(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> Any:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"{value!r} is not one of {', '.join(choices)}")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> Any:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}")
        return value

    def triple(self, key: str, default: Any = _MISSING) -> Any:
        value = self.raw(key, default)
        if value is default and key not in self.data:
            return value
        t = _triple(value)
        if t is None:
            raise self.error(key, f"expected three finite numbers, got {value!r}")
        return t

    def table(self, key: str) -> TomlTable | None:
        value = self.raw(key, None)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {value!r}")
        return TomlTable(value, self.file, f"{self.key(key)}.")

    def finish(self) -> None:
        unknown = [k for k in self.data if k not in self.asked]
        if unknown:
            allowed = list(self.asked)
            hint = did_you_mean(unknown[0], allowed)
            raise self.error(unknown[0], f"unknown key{hint}; expected one of: {', '.join(allowed) or 'none'}")


def read_toml(path: Path, label: str) -> dict[str, Any]:
    """A TOML file's tables (:func:`harness.files.read_text`'s checks first); ScenarioError naming ``label``."""
    try:
        text = read_text(path, label)
    except InputFileError as e:
        raise ScenarioError(str(e)) from None
    return _loads(text, label)


def _loads(text: str, label: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{label}: not valid TOML: {e}") from None
    except RecursionError:
        raise ScenarioError(f"{label}: not valid TOML here: nested too deeply") from None


def _pid_gains(tab: TomlTable, file: bool = False) -> PIDGains:
    """PIDGains from a table whose keys are PIDGains' fields (kp, ki, kd, derivative_filter, anti_windup, ...);
    a missing key takes PIDGains' default.  Each key is read by the type of its default: a triple, a number or
    a boolean.  ``file``: a gains file's top level, which may also hold a ``[schedule]`` (read by
    :func:`read_gains` before this; named last among the allowed keys)."""
    given: dict[str, Any] = {}
    for f in dataclasses.fields(PIDGains):
        if not f.init:
            continue
        default = f.default if f.default is not dataclasses.MISSING else None
        if isinstance(default, bool):
            v = tab.boolean(f.name, None)
        elif isinstance(default, tuple):
            v = tab.triple(f.name, None)
        else:
            v = tab.number(f.name, None)
        if v is not None:
            given[f.name] = v
    if file:
        tab.raw("schedule", None)
    tab.finish()
    try:
        return PIDGains(**given)
    except ValueError as e:
        raise tab.error(None, str(e)) from None


def _schedule(top: TomlTable, tab: TomlTable) -> GainSchedule:
    """A GainSchedule from a gains file's ``[schedule]`` table (axes q1, q2, q3, per-node kp, ki, kd triples,
    ``every``; payload classes: ``payload``, ``held``, ``settle``) and the file's top-level shared fields
    (derivative_filter, anti_windup, derivative_on_measurement; defaults: PIDGains')."""
    base = PIDGains()
    shared_fields = {"derivative_filter": top.number("derivative_filter", base.derivative_filter),
                     "anti_windup": top.boolean("anti_windup", base.anti_windup),
                     "derivative_on_measurement": top.boolean("derivative_on_measurement",
                                                              base.derivative_on_measurement)}
    for name in ("kp", "ki", "kd"):
        if name in top.data:
            raise top.error(name, "a gains file with a [schedule] gives kp, ki and kd per node in it, not here")
    top.finish()
    axes = []
    for j in (1, 2, 3):
        ax = tab.raw(f"q{j}")
        if not (isinstance(ax, list) and ax and all(_is_number(v) for v in ax)):
            raise tab.error(f"q{j}", f"expected an array of node values, got {ax!r}")
        axes.append(tuple(float(v) for v in ax))
    tables = _schedule_gains(tab)
    every = tab.raw("every", 1)
    payload = tab.raw("payload", [])
    if not (isinstance(payload, list) and all(_is_number(v) for v in payload)):
        raise tab.error("payload", f"expected an array of class boundaries in kg, got {payload!r}")
    held_rows = tab.raw("held", [])
    if not (isinstance(held_rows, list) and all(isinstance(r, list) and len(r) == 4 and all(_is_number(v) for v in r)
                                                for r in held_rows)):
        raise tab.error("held", "expected an array of [j1 at 0 kg, j2 at 0 kg, j1 per kg, j2 per kg] rows, one per "
                        "node")
    settle = tab.number("settle", 0.2)
    tab.finish()
    try:
        return GainSchedule((axes[0], axes[1], axes[2]), tables["kp"], tables["ki"], tables["kd"],
                            every=every, payload=tuple(float(v) for v in payload),
                            held=tuple((float(a), float(b), float(c), float(d)) for a, b, c, d in held_rows),
                            settle=settle, **shared_fields)
    except ValueError as e:
        raise tab.error(None, str(e)) from None


def _schedule_gains(tab: TomlTable) -> dict[str, tuple[Triple, ...]]:
    """The ``[schedule]`` table's kp, ki and kd: one [j1, j2, j3] triple per node (kd zero where it is left out)."""
    tables: dict[str, tuple[Triple, ...]] = {}
    for name in ("kp", "ki", "kd"):
        rows = tab.raw(name, None) if name == "kd" else tab.raw(name)
        if rows is None:
            continue
        if not isinstance(rows, list):
            raise tab.error(name, f"expected an array of [j1, j2, j3] triples, one per node, got {rows!r}")
        triples = [_triple(r) for r in rows]
        bad = next((k for k, t in enumerate(triples) if t is None), None)
        if bad is not None:
            raise tab.error(name, f"node {bad}: expected three finite numbers, got {rows[bad]!r}")
        tables[name] = tuple(triples)  # type: ignore[arg-type]
    tables.setdefault("kd", tuple((0.0, 0.0, 0.0) for _ in tables["kp"]))
    return tables


def read_gains(path: str | os.PathLike[str], label: str | None = None) -> PIDGains | GainSchedule:
    """Read a gains file exactly as a scenario's ``[control] gains = "file.toml"`` is read: the keys of PIDGains
    (fixed gains), or a ``[schedule]`` table (a :class:`harness.schedule.GainSchedule`); ScenarioError naming
    ``label`` (default: the file) and the key."""
    path = absolute(path)
    label = label or str(path)
    data = read_toml(path, label)
    if not data:  # an empty file meaning "the defaults" would hide a wrong path or a failed write
        fields = ", ".join(f.name for f in dataclasses.fields(PIDGains) if f.init)
        raise ScenarioError(f"{label}: no gains in the file; a gains file sets at least one of {fields}")
    top = TomlTable(data, label)
    if "schedule" in data:
        sched = top.table("schedule")
        assert sched is not None
        return _schedule(top, sched)
    return _pid_gains(top, file=True)


def _profile(tab: TomlTable, base_dir: Path) -> Profile:
    """The joystick profile from ``joystick.profile``: a CSV path or a table with a ``kind``."""
    value = tab.raw("profile")
    if isinstance(value, str):
        return _csv_profile(tab, "profile", value, base_dir)
    prof = tab.table("profile")
    assert prof is not None
    kinds = (*PROFILE_KINDS, "csv")
    kind = prof.string("kind", choices=kinds)
    if kind == "csv":
        file = prof.string("file")
        prof.finish()
        return _csv_profile(prof, "file", file, base_dir)
    cls = PROFILE_KINDS[kind]
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if not f.init or f.name == "source":
            continue
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        default = _MISSING if required else None
        if f.name == "mode":
            v = prof.string("mode", default)
        elif f.name == "points":
            v = prof.raw("points", default)
            if not isinstance(v, list) or not v:
                raise prof.error("points", f"expected a non-empty array of points, got {v!r}")
        else:
            v = prof.number(f.name, default)
        if v is not None:
            kwargs[f.name] = v
    prof.finish()
    try:
        return cls(**kwargs)
    except ValueError as e:
        raise prof.error(None, f"({kind}) {e}") from None


def _csv_profile(tab: TomlTable, key: str, name: str, base_dir: Path) -> Profile:
    path = absolute(base_dir / name)
    if not path.is_file():
        raise tab.error(key, f"no such file {path}")
    try:
        return read_csv(path)
    except ValueError as e:
        raise tab.error(key, str(e)) from None


def _joystick(tab: TomlTable, base_dir: Path) -> Joystick:
    knob = tab.table("s_bar")
    if knob is None:
        raise tab.error("s_bar", "missing (required): the path speed at |alpha| = 1 of each mode used")
    speeds: dict[str, float] = {}
    for mode in ("move", "slide", "lift"):
        v = knob.number(mode, None)
        if v is None:
            continue
        if not (math.isfinite(v) and v > 0.0):
            raise knob.error(mode, f"must be a positive number, got {v!r}")
        speeds[mode] = v
    knob.finish()
    profile = _profile(tab, base_dir)
    tab.finish()
    try:
        return Joystick(profile, SpeedKnob(**speeds))
    except ValueError as e:
        raise tab.error(None, str(e)) from None


def _parameters(params: TomlTable) -> dict[str, float]:
    values = {}
    for name in params.data:
        v = params.number(name)
        if not math.isfinite(v):
            raise params.error(name, f"must be finite, got {v!r}")
        values[name] = v
    params.finish()
    return values


def _targets(target: TomlTable) -> tuple[float | None, ...]:
    s = target.raw("s")
    items = s if isinstance(s, list) else [s]
    if not items or not all(_is_number(v) for v in items):
        raise target.error("s", f"expected a number or an array of numbers (nan: no limit), got {s!r}")
    target.finish()
    return tuple(None if math.isnan(v) else float(v) for v in items)


def _control(control: TomlTable, base_dir: Path) -> dict[str, Any]:
    """The Scenario fields of [control]: P and the PID gains, inline or from a gains file."""
    out: dict[str, Any] = {"P": control.triple("P", PAPER_P)}
    pid = control.table("pid")
    gains = control.string("gains", None)
    if pid is not None and gains is not None:
        raise control.error("gains", "give either control.gains (a file) or [control.pid], not both")
    if pid is not None:
        out["pid"] = _pid_gains(pid)
    elif gains is not None:
        path = absolute(base_dir / gains)
        if not path.is_file():
            raise control.error("gains", f"no such file {path}")
        out["pid"] = read_gains(path)
        out["gains_file"] = path
    control.finish()
    return out


def _parse(
    data: Mapping[str, Any],
    base_dir: Path,
    label: str,
    source: Path | str,
    default_name: str | None,
    force: bool = False,
) -> Scenario:
    top = TomlTable(data, label)
    kw: dict[str, Any] = {"source": source, "force": force}
    kw["name"] = top.string("name", _MISSING if default_name is None else default_name)
    kw["description"] = top.string("description", "")
    kw["duration"] = top.number("duration")
    kw["step"] = top.number("step")
    kw["generator"] = top.string("generator", DEFAULT_GENERATOR, choices=GENERATORS)

    start = top.table("start")
    if start is not None:
        kw["start_q"] = start.triple("q", None)
        kw["start_pose"] = start.triple("pose", None)
        start.finish()

    params = top.table("parameters")
    if params is not None:
        kw["parameters"] = _parameters(params)

    joy = top.table("joystick")
    if joy is None:
        raise top.error("joystick", "missing (required)")
    kw["joystick"] = _joystick(joy, base_dir)

    target = top.table("target")
    if target is not None:
        kw["s_target"] = _targets(target)

    control = top.table("control")
    if control is not None:
        kw |= _control(control, base_dir)
    top.finish()
    try:
        return Scenario(**kw)
    except ScenarioError:
        raise
    except ValueError as e:  # pragma: no cover - Scenario raises ScenarioError itself
        raise ScenarioError(f"{label}: {e}") from None


@dataclass(frozen=True)
class Scenario:
    """One co-simulation run (see the module docstring for the TOML schema).

    ``start_q`` / ``start_pose``: at most one; neither means the FMU's ``q_start``.  ``parameters``: FMU parameters
    by name (read-only mapping).  ``s_target``: per joystick segment the path-parameter limit or None (the
    tuple has one entry per segment of :meth:`segments`), or None for no limits at all.  ``source``: the file the
    scenario came from (a Path; for :meth:`loads` the ``source`` label, a str) and ``gains_file`` the PID gains
    file, if any; neither takes part in comparisons.  ``pid`` defaults to ``PIDGains()`` (or is a
    :class:`harness.schedule.GainSchedule`).
    """

    name: str
    duration: float
    step: float
    joystick: Joystick
    description: str = ""
    generator: str = DEFAULT_GENERATOR
    start_q: Triple | None = None
    start_pose: Triple | None = None
    parameters: Mapping[str, float] = field(default_factory=dict)
    s_target: tuple[float | None, ...] | None = None
    P: Triple = PAPER_P
    pid: PIDGains | GainSchedule = field(default_factory=PIDGains)
    source: Path | str | None = field(default=None, compare=False)
    gains_file: Path | None = field(default=None, compare=False)
    force: bool = field(default=False, compare=False)
    """Allow a run beyond the resource limits (MAX_STEPS, MAX_SUBSTEPS): the one override, ``--force``."""

    # ---- construction -------------------------------------------------------------------------------------------

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], model_description: ModelDescription | None = None, *, force: bool = False
    ) -> Scenario:
        """Read a scenario file; relative file names in it are relative to its folder.  ``name`` defaults to the
        file name without ``.toml``.  Parameters and the start are checked against ``model_description``
        (default: :func:`installed_model_description`); ``force`` lifts the resource limits (MAX_STEPS,
        MAX_SUBSTEPS).  Raises ScenarioError naming the file and the key."""
        path = absolute(path)
        data = read_toml(path, str(path))
        scenario = _parse(data, path.parent, str(path), path, path.stem, force)
        scenario.check_fmu(model_description)
        return scenario

    @classmethod
    def loads(
        cls,
        text: str,
        base_dir: str | os.PathLike[str] = ".",
        *,
        source: str = "<scenario text>",
        model_description: ModelDescription | None = None,
    ) -> Scenario:
        """Parse scenario TOML from a string; relative file names are relative to ``base_dir``; ``source`` labels
        the text in messages.  Otherwise as :meth:`load` (``name`` is required)."""
        data = _loads(text, source)
        scenario = _parse(data, Path(base_dir).resolve(), source, source, None)
        scenario.check_fmu(model_description)
        return scenario

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        base_dir: str | os.PathLike[str] = ".",
        *,
        source: str = "<scenario>",
        model_description: ModelDescription | None = None,
        force: bool = False,
    ) -> Scenario:
        """A scenario from its TOML tables as read (e.g. by tomllib), checked as :meth:`loads` checks text: how a
        sweep builds its cases (``force``: as :meth:`load`'s)."""
        scenario = _parse(data, Path(base_dir).resolve(), source, source, None, force)
        scenario.check_fmu(model_description)
        return scenario

    def with_overrides(self, **fields: Any) -> Scenario:
        """A copy with the given fields replaced (e.g. ``generator="paper"``, ``duration=2.0``,
        ``parameters={**s.parameters, "m_payload": 120.0}``), validated like a loaded scenario except for the
        FMU checks (run by :meth:`check_fmu`, :meth:`fmu_parameters` and :meth:`start_joints`)."""
        names = [f.name for f in dataclasses.fields(self) if f.init]
        for key in fields:
            if key not in names:
                raise ScenarioError(f"{self._label}: with_overrides: unknown field {key!r}; fields: {', '.join(names)}")
        return dataclasses.replace(self, **fields)

    def __post_init__(self) -> None:
        # One check per concern, in the order a reader of the file meets the keys; each normalises its fields.
        self._check_text()
        self._check_timing()
        if self.generator not in GENERATORS:
            raise self._error("generator", f"{self.generator!r} is not one of {', '.join(GENERATORS)}")
        self._check_start()
        self._check_parameters()
        if not isinstance(self.joystick, Joystick):
            raise self._error("joystick", f"expected a Joystick, got {self.joystick!r}")
        self._check_targets()
        p = _triple(self.P)
        if p is None or min(p) < 0.0:
            raise self._error("P", f"expected three finite numbers >= 0, got {self.P!r}")
        object.__setattr__(self, "P", p)
        if not isinstance(self.pid, PIDGains | GainSchedule):
            raise self._error("pid", f"expected PIDGains or a GainSchedule, got {self.pid!r}")

    def _check_text(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise self._error("name", f"must be a non-empty string, got {self.name!r}")
        if any(c in self.name for c in '/\\:') or self.name.startswith(".") or not self.name.isprintable():
            # The name becomes the output files' names: it must not lead out of the output folder.
            raise self._error("name", f"{self.name!r}: use a plain file name (no /, \\, :, leading dot)")
        if not isinstance(self.description, str):
            raise self._error("description", f"must be a string, got {self.description!r}")

    def _check_timing(self) -> None:
        """Duration and step: positive, a whole number of steps, within MAX_STEPS unless forced."""
        for key in ("duration", "step"):
            v = getattr(self, key)
            if not (_is_number(v) and math.isfinite(v) and v > 0.0):
                raise self._error(key, f"must be a positive number of seconds, got {v!r}")
            object.__setattr__(self, key, float(v))
        ratio = self.duration / self.step
        if not ratio < 1e15:  # beyond this a whole number of steps cannot be told apart (nor run)
            raise self._error("step", f"{self.step!r} s is too small for a duration of {self.duration!r} s")
        if ratio > MAX_STEPS + 0.5 and not self.force:
            raise self._error(
                "duration", f"{self.duration!r} s at a step of {self.step!r} s is {ratio:.4g} steps, more than the "
                f"{MAX_STEPS} a run may have (about {0.9e-6 * ratio:.3g} GB of memory, {0.5e-6 * ratio:.3g} GB of "
                "CSV); shorten it, lengthen the step, or --force",
            )  # fmt: skip
        n = round(ratio)
        if n < 1 or abs(n * self.step - self.duration) > 1e-9 * self.duration:
            raise self._error(
                "step", f"duration = {self.duration!r} s is not a whole number of steps of {self.step!r} s"
            )

    def _check_start(self) -> None:
        for key in ("start_q", "start_pose"):
            v = getattr(self, key)
            if v is not None:
                t = _triple(v)
                if t is None:
                    raise self._error(key, f"expected three finite numbers, got {v!r}")
                object.__setattr__(self, key, t)
        if self.start_q is not None and self.start_pose is not None:
            raise self._error("start_q", "give either start.q or start.pose, not both")

    def _check_parameters(self) -> None:
        """Names and finite values (their ranges are the FMU's: :meth:`check_fmu`); the start set in one place;
        at most MAX_SUBSTEPS integrator steps per step unless forced."""
        if not isinstance(self.parameters, Mapping):
            raise self._error("parameters", f"expected a mapping of names to numbers, got {self.parameters!r}")
        params: dict[str, float] = {}
        for name, v in self.parameters.items():
            if not isinstance(name, str) or not (_is_number(v) and math.isfinite(v)):
                raise self._error("parameters", f"{name!r} = {v!r}: expected a name and a finite number")
            if name in _START_PARAMETERS and (self.start_q is not None or self.start_pose is not None):
                raise self._error("parameters", f"{name!r} conflicts with [start]; set the start in one place")
            params[name] = float(v)
        h_int = params.get("h_int")
        if h_int is not None and h_int > 0.0 and self.step / h_int > MAX_SUBSTEPS and not self.force:
            raise self._error(
                "parameters", f"h_int = {h_int!r} s makes {self.step / h_int:.4g} integrator steps per communication "
                f"step of {self.step!r} s, more than {MAX_SUBSTEPS}; raise h_int (the shipped scenarios set it to the "
                "step), or --force",
            )  # fmt: skip
        object.__setattr__(self, "parameters", types.MappingProxyType(params))

    def _check_targets(self) -> None:
        """One finite limit (or none) per joystick segment."""
        if self.s_target is None:
            return
        targets = tuple(self.s_target)
        for v in targets:
            if v is not None and not (_is_number(v) and math.isfinite(v)):
                raise self._error("s_target", f"{v!r}: each limit must be a finite number (or none)")
        segments = self.segments()
        if len(targets) != len(segments):
            raise self._error(
                "s_target",
                f"{len(targets)} limit(s) for {len(segments)} joystick segment(s) "
                f"({', '.join(s.mode for s in segments)}); give one per segment, nan for none",
            )
        object.__setattr__(self, "s_target", tuple(None if v is None else float(v) for v in targets))

    def __hash__(self) -> int:
        return hash(
            tuple(
                tuple(sorted(self.parameters.items())) if f.name == "parameters" else getattr(self, f.name)
                for f in dataclasses.fields(self)
                if f.compare
            )
        )

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["parameters"] = dict(self.parameters)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state = dict(state)
        state["parameters"] = types.MappingProxyType(dict(state["parameters"]))
        self.__dict__.update(state)

    @property
    def _label(self) -> str:
        return str(self.source) if self.source is not None else f"scenario {self.name!r}"

    def _error(self, fieldname: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self._label}: {_TOML_KEY.get(fieldname, fieldname)}: {message}")

    # ---- the run ------------------------------------------------------------------------------------------------

    @property
    def n_steps(self) -> int:
        """Number of communication steps, duration / step."""
        return round(self.duration / self.step)

    def times(self) -> np.ndarray:
        """The communication points 0, step, ..., duration (n_steps + 1 samples)."""
        return np.arange(self.n_steps + 1) * self.step

    def sample(self) -> tuple[np.ndarray, np.ndarray]:
        """The joystick over the whole run: (mode index into joystick.MODES, alpha) per communication point."""
        return self.joystick.sample(self.times())

    def segments(self) -> tuple[Segment, ...]:
        """The joystick's runs of one mode over :meth:`times`; the master starts a new primitive at each."""
        return self.joystick.segments(self.times())

    def target(self, segment: int | Segment) -> float | None:
        """The path-parameter limit s_target of a segment (by index or Segment), None for no limit."""
        k = segment.index if isinstance(segment, Segment) else int(segment)
        if self.s_target is None:
            return None
        return self.s_target[k]

    def path_range(self, segment: int | Segment) -> tuple[float, float]:
        """The segment's limit as a range (s_min, s_max) of the path parameter: a target s_target >= 0 stops the
        path there going forward, (-inf, s_target); a negative one going backward, (s_target, inf); no target,
        (-inf, inf)."""
        s = self.target(segment)
        if s is None:
            return (-math.inf, math.inf)
        return (-math.inf, s) if s >= 0.0 else (s, math.inf)

    # ---- resolved against the FMU -------------------------------------------------------------------------------

    def check_fmu(self, model_description: ModelDescription | None = None) -> None:
        """Check the parameter names and the start against the FMU (default: the installed one); ScenarioError
        naming the file and the key."""
        md = model_description if model_description is not None else installed_model_description()
        variables = {v.name: v for v in md.modelVariables}
        for name in self.parameters:
            var = variables.get(name)
            if var is None:
                raise self._error("parameters", f"{name!r}: the FMU has no such parameter")
            if var.causality != "parameter":
                raise self._error(
                    "parameters",
                    f"{name!r} is a {var.causality} of the FMU, not a settable parameter ({name}: {var.description})",
                )
            outside = range_error(var, self.parameters[name])
            if outside:
                raise self._error("parameters", f"{name!r}: {outside}")
        self.start_joints(md)

    def resolved_model_description(self, model_description: ModelDescription | None = None) -> ModelDescription:
        """The FMU's model description with this scenario's parameters as start values (a copy if any are set)."""
        md = model_description if model_description is not None else installed_model_description()
        return with_parameters(md, self.parameters)

    def geometry(self, model_description: ModelDescription | None = None) -> Geometry:
        """The arm's kinematic parameters and joint limits, from the FMU with this scenario's parameters."""
        return Geometry.from_model_description(self.resolved_model_description(model_description))

    def start_joints(self, model_description: ModelDescription | None = None) -> Triple:
        """The joint positions at t = 0: start.q, the inverse kinematics of start.pose, or the FMU's q_start
        (with this scenario's parameters); checked against the joint limits."""
        md = self.resolved_model_description(model_description)
        geom = Geometry.from_model_description(md)
        if self.start_pose is not None:
            try:
                return inverse(geom, self.start_pose)
            except KinematicsError as e:
                raise self._error("start_pose", str(e)) from None
        if self.start_q is not None:
            try:
                check_limits(geom, self.start_q)
            except KinematicsError as e:
                raise self._error("start_q", str(e)) from None
            return self.start_q
        start = {v.name: v.start for v in md.modelVariables}
        q = []
        for name in _START_PARAMETERS:
            if start.get(name) is None:
                raise ScenarioError(f"{self._label}: start: the FMU has no start value for {name}")
            q.append(float(start[name]))
        try:
            check_limits(geom, q)
        except KinematicsError as e:
            raise self._error("parameters", f"q_start: {e}") from None
        return (q[0], q[1], q[2])

    def fmu_parameters(self, model_description: ModelDescription | None = None) -> dict[str, float]:
        """The parameters to set on the FMU before initialisation: ``parameters`` plus ``q_start[1..3]`` from
        [start] when it is given (checked as in :meth:`check_fmu`)."""
        self.check_fmu(model_description)
        out = dict(self.parameters)
        if self.start_q is not None or self.start_pose is not None:
            q = self.start_joints(model_description)
            out.update(zip(_START_PARAMETERS, q, strict=True))
        return out


def list_shipped() -> list[str]:
    """The names of the scenarios shipped with the package (``harness/scenarios/*.toml``), sorted."""
    return shipped_names(SCENARIO_FOLDER)


def shipped(name: str) -> Path:
    """The file of a shipped scenario by name (with or without ``.toml``); ScenarioError listing the names if
    there is none.  Load it with :meth:`Scenario.load`."""
    stem = name[: -len(".toml")] if name.endswith(".toml") else name
    names = list_shipped()
    if stem not in names:
        raise ScenarioError(f"no shipped scenario {name!r}; shipped: {', '.join(names) or 'none'}")
    return shipped_file(SCENARIO_FOLDER, stem)
