"""Sweep files: a base scenario and axes over its fields, expanded into cases (docs/scenarios.md, "Sweep files").

A sweep file is TOML, read as strictly as a scenario (every key checked, every message naming the file and the
key).  Its cases are the base scenario with some fields changed:

* **grid axes** (``values = [...]`` or ``range = [start, stop, count]``, both ends included) are crossed with each
  other, except axes that share a ``zip`` name, which vary together (they must have equal lengths);
* **random axes** (``uniform = [low, high]``, ``log_uniform = [low, high]``, ``choice = [...]``, and for
  ``start.q`` ``joint_box = {...}``) are drawn ``samples`` times, zipped with each other, and that block is
  crossed with the grid.  Draw j of every random axis comes from numpy's PCG64 seeded with (``seed``, j), so the
  same file and seed give the same cases with the same package versions (recorded with the results);
  ``joint_box`` draws a start pose uniformly in the joint box shrunk by ``margin`` (a fraction of each range)
  and, with ``holdable = true``, only poses the arm can hold at rest at the case's parameters (payload included);
  every grid case of draw j draws its pose afresh from PCG64 seeded with (``seed``, j, 1), so grid cases with the
  same parameters start from the same pose.

An axis ``key`` is either a dotted scenario key (``step``, ``generator``, ``parameters.kf[1]``, ``start.q``,
``control.P``, ``control.pid.kp``, ...) or a *case key* (:data:`CASE_KEYS`), a knob that sets several scenario
keys at once: ``primitive`` (the mode), ``distance`` (the target s, signed: the stick pushes toward it),
``s_bar``, ``payload`` (``parameters.m_payload``) and ``operator.family`` / ``operator.<parameter>`` (the stick,
:mod:`harness.operators`).  The ``[case]`` table gives fixed values of case keys.  When any case key other than
``payload`` is given, the case's joystick, target and duration are built from them: the operator's profile in the
primitive's mode, ``target.s = [distance]``, and ``duration`` the operator's end (its release plus >= 1 s of
rest) rounded up to a whole step; an operator's ``hold`` defaults to 3 |distance| / (amplitude s_bar) + 1 s,
long enough for the stick held at full to carry the path to the target.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..files import absolute, shipped_file, shipped_names
from ..joystick import MODES
from ..kinematics import Geometry
from ..operators import FAMILIES, Operator
from ..plant import start_values
from ..scenario import Scenario, ScenarioError, TomlTable, installed_model_description, read_toml, shipped
from ..tuning.stable_step import StepLimits

if TYPE_CHECKING:  # the loop analysis (python-control) is imported only where a check runs
    from ..tuning.stable_step import StepLimits

__all__ = ["CASE_KEYS", "Axis", "Case", "SweepSpec", "list_shipped_sweeps", "load_sweep", "shipped_sweep"]

SWEEP_FOLDER = "sweeps"
"""The data folder of shipped sweeps inside the harness package."""

_OPERATOR_PARAMETERS = tuple(f.name for f in fields(Operator) if f.name != "family")
CASE_KEYS: tuple[str, ...] = (
    "primitive", "distance", "s_bar", "payload", "operator.family",
    *(f"operator.{p}" for p in _OPERATOR_PARAMETERS),
)  # fmt: skip
"""The case keys: knobs of a case that set several scenario keys at once (module docstring)."""
_TEMPLATE_KEYS = tuple(k for k in CASE_KEYS if k != "payload")
_GRID_KINDS = ("values", "range")
_RANDOM_KINDS = ("uniform", "log_uniform", "choice", "joint_box")
_MAX_CASES = 100_000
_HOLD_FACTOR = 3.0
_HOLD_EXTRA = 1.0
_POSE_TRIES = 10_000


@dataclass(frozen=True)
class Axis:
    """One swept key: a grid (``values``) or a random draw (``kind``, ``args``); ``zip`` groups grid axes."""

    key: str
    kind: str
    values: tuple[Any, ...] = ()
    args: tuple[Any, ...] = ()
    zip: str | None = None

    @property
    def random(self) -> bool:
        return self.kind in _RANDOM_KINDS

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value (not for joint_box, which the case draws itself)."""
        if self.kind == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.kind == "log_uniform":
            return float(math.exp(rng.uniform(math.log(self.args[0]), math.log(self.args[1]))))
        if self.kind == "choice":
            return self.args[int(rng.integers(len(self.args)))]
        raise AssertionError(self.kind)


@dataclass(frozen=True)
class Case:
    """One case of a sweep: its ``index``, the value of every axis by key, and the scenario's TOML tables
    (relative file names resolved against ``base_dir``)."""

    index: int
    axes: Mapping[str, Any]
    data: Mapping[str, Any]
    base_dir: str
    force: bool = False
    """Lift the limits ``wallmo run --force`` lifts (the resource limits, the step against the gains)."""

    @property
    def name(self) -> str:
        return f"case_{self.index:05d}"

    def scenario(self) -> Scenario:
        """The case's scenario, parsed and checked as any scenario file is."""
        return Scenario.from_dict({**self.data, "name": self.name}, self.base_dir, source=self.name,
                                  force=self.force)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file (module docstring); :meth:`cases` expands it."""

    name: str
    description: str
    source: str
    base: Mapping[str, Any]
    base_dir: str
    case: Mapping[str, Any]
    axes: tuple[Axis, ...]
    seed: int | None
    samples: int
    digest: str = field(compare=False)
    force: bool = field(default=False, compare=False)
    """``wallmo sweep --force``: every case forced (:attr:`Case.force`)."""

    @property
    def axis_keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    def _grid(self) -> list[dict[str, Any]]:
        """Every assignment of the grid axes: zip groups crossed with each other, in file order."""
        groups: dict[str, list[Axis]] = {}
        for k, a in enumerate(self.axes):
            if not a.random:
                groups.setdefault(a.zip if a.zip is not None else f"#{k}", []).append(a)
        out: list[dict[str, Any]] = [{}]
        for members in groups.values():
            rows = [{a.key: a.values[j] for a in members} for j in range(len(members[0].values))]
            out = [{**o, **r} for o in out for r in rows]
        return out

    def count(self) -> int:
        """How many cases the sweep has."""
        return len(self._grid()) * self.samples

    def cases(self) -> Iterator[Case]:
        """The cases in order: for each random draw j (outermost), every grid assignment."""
        grid = self._grid()
        random_axes = [a for a in self.axes if a.random and a.kind != "joint_box"]
        pose_axis = next((a for a in self.axes if a.kind == "joint_box"), None)
        holding = None
        index = 0
        try:
            for j in range(self.samples):
                rng = np.random.Generator(np.random.PCG64([self.seed or 0, j]))
                drawn = {a.key: a.draw(rng) for a in random_axes}
                for assignment in grid:
                    values = {**assignment, **drawn}
                    data = self._build(values, j)
                    if pose_axis is not None:
                        if holding is None and pose_axis.args[1]:
                            from ..tuning.linearise import Linearizer

                            holding = Linearizer()
                        # One stream per draw, not per grid assignment: grid cases with the same parameters (e.g. a
                        # generator axis) start from the same pose and compare like with like.
                        pose_rng = np.random.Generator(np.random.PCG64([self.seed or 0, j, 1]))
                        q = self._draw_pose(pose_axis, data, pose_rng, holding, index)
                        data["start"] = {"q": list(q)}
                        values[pose_axis.key] = list(q)
                    axes = {a.key: values[a.key] for a in self.axes}
                    yield Case(index, axes, data, self.base_dir, self.force)
                    index += 1
        finally:
            if holding is not None:
                holding.close()

    # ---- building one case ----------------------------------------------------------------------------------

    def _error(self, where: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {where}: {message}")

    def _build(self, values: Mapping[str, Any], sample: int) -> dict[str, Any]:
        data = copy.deepcopy(dict(self.base))
        case = {**self.case, **{k: v for k, v in values.items() if k in CASE_KEYS}}
        for key, value in values.items():
            if key not in CASE_KEYS:
                _set_dotted(data, key, value)
        if "payload" in case:
            data.setdefault("parameters", {})["m_payload"] = case["payload"]
        if any(k in case for k in _TEMPLATE_KEYS):
            self._template(data, case, sample)
        return data

    def _template(self, data: dict[str, Any], case: Mapping[str, Any], sample: int) -> None:
        """A case's stick built from its operator family: one mode, its s_bar, the distance to go (the base's
        target when the case gives none), the operator's profile and the duration it takes."""
        mode, s_bar = self._mode_and_s_bar(data, case)
        distance = self._distance(data, case)
        op = self._operator(case, distance, s_bar, sample)
        profile = op.profile(mode)
        step = data.get("step")
        if not isinstance(step, (int, float)) or isinstance(step, bool) or not step > 0:
            raise self._error("base.step", f"expected a positive number, got {step!r}")
        data["duration"] = math.ceil(op.duration / step - 1e-9) * step
        data["joystick"] = {
            "s_bar": {mode: s_bar},
            "profile": {"kind": "piecewise_linear", "mode": mode, "points": [list(p) for p in profile.points]},
        }
        if distance is None:
            data.pop("target", None)
        else:
            data["target"] = {"s": [distance]}

    def _mode_and_s_bar(self, data: Mapping[str, Any], case: Mapping[str, Any]) -> tuple[str, Any]:
        """The case's primitive (the base's only mode if the case names none) and its s_bar."""
        s_bars = dict(data.get("joystick", {}).get("s_bar", {}))
        mode = case.get("primitive")
        if mode is None:
            if len(s_bars) != 1:
                raise self._error("case.primitive", "missing: the base scenario has no single mode to keep")
            mode = next(iter(s_bars))
        s_bar = case.get("s_bar", s_bars.get(mode))
        if s_bar is None:
            raise self._error("case.s_bar", f"missing: the base scenario has no s_bar for {mode}")
        return mode, s_bar

    def _distance(self, data: Mapping[str, Any], case: Mapping[str, Any]) -> Any:
        """The case's distance, or the base scenario's single target (None: neither has one)."""
        distance = case.get("distance")
        if distance is not None:
            return distance
        target = data.get("target", {}).get("s")
        if isinstance(target, list) and len(target) != 1:
            raise self._error(
                "case.distance", f"missing: the base scenario's target.s has {len(target)} entries; a case with a "
                "built stick has one segment, so give its distance",
            )  # fmt: skip
        return target[0] if isinstance(target, list) else target

    def _operator(self, case: Mapping[str, Any], distance: Any, s_bar: Any, sample: int) -> Operator:
        """The case's operator: its family and parameters, the direction of the distance, a hold long enough to
        get there, a random walk's seed from the sweep's seed and the sample."""
        params = {k[len("operator.") :]: v for k, v in case.items() if k.startswith("operator.")}
        family = params.pop("family", None)
        if family is None:
            raise self._error("case.operator.family", f"missing: one of {', '.join(FAMILIES)}")
        if isinstance(distance, (int, float)) and not isinstance(distance, bool) and distance != 0.0:
            params.setdefault("direction", math.copysign(1.0, distance))
        if "hold" not in params:
            amp = float(params.get("amplitude", 1.0))
            travel = abs(float(distance)) / (amp * float(s_bar)) if isinstance(distance, (int, float)) else 0.0
            params["hold"] = _HOLD_FACTOR * travel + _HOLD_EXTRA
        if family == "random_walk" and "seed" not in params:
            params["seed"] = int(np.random.Generator(np.random.PCG64([self.seed or 0, sample, 2])).integers(2**31))
        try:
            return Operator(family=family, **{k: v if k == "seed" else _num(v) for k, v in params.items()})
        except (TypeError, ValueError) as e:
            raise self._error("operator", str(e)) from None

    def _draw_pose(
        self, axis: Axis, data: Mapping[str, Any], rng: np.random.Generator, holding: Any, index: int
    ) -> tuple[float, float, float]:
        """A start q uniform in the shrunk joint box; with holdable, one the arm holds at the case's parameters."""
        margin, holdable = axis.args
        params = {k: float(v) for k, v in data.get("parameters", {}).items()}
        md = installed_model_description()
        start = {**start_values(md), **params}
        geom = Geometry.from_model_description(md)
        lo = np.array([start.get(f"q_min[{i}]", geom.q_min[i - 1]) for i in (1, 2, 3)])
        hi = np.array([start.get(f"q_max[{i}]", geom.q_max[i - 1]) for i in (1, 2, 3)])
        span = hi - lo
        lo, hi = lo + margin * span, hi - margin * span
        tau_lo = np.array([start[f"tau_min[{i}]"] for i in (1, 2, 3)])
        tau_hi = np.array([start[f"tau_max[{i}]"] for i in (1, 2, 3)])
        for _ in range(_POSE_TRIES):
            q = rng.uniform(lo, hi)
            if not holdable:
                return (float(q[0]), float(q[1]), float(q[2]))
            tau = holding.holding_torque(q, params)
            if np.all((tau_lo < tau) & (tau < tau_hi)):
                return (float(q[0]), float(q[1]), float(q[2]))
        raise self._error(f"case {index}: start.q", f"no holdable pose in {_POSE_TRIES} draws of the joint box")


def _num(v: Any) -> Any:
    return float(v) if isinstance(v, int) and not isinstance(v, bool) else v


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``a.b.c`` in nested tables; start.q and start.pose replace each other."""
    parts = key.split(".")
    if parts[0] == "start":
        data["start"] = {}
    node = data
    for p in parts[:-1]:
        child = node.get(p)
        if not isinstance(child, dict):
            child = node[p] = {}
        node = child
    node[parts[-1]] = value


# ---- reading a sweep file ----------------------------------------------------------------------------------------


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _grid_values(tab: TomlTable, key: str, kind: str, raw: Any, zip_name: str | None) -> Axis:
    if not isinstance(raw, list) or not raw:
        raise tab.error(kind, f"expected a non-empty array, got {raw!r}")
    return Axis(key, kind, tuple(raw), zip=zip_name)


def _grid_range(tab: TomlTable, key: str, kind: str, raw: Any, zip_name: str | None) -> Axis:
    if not (isinstance(raw, list) and len(raw) == 3 and _is_number(raw[0]) and _is_number(raw[1])
            and isinstance(raw[2], int) and not isinstance(raw[2], bool) and raw[2] >= 1):  # fmt: skip
        raise tab.error(kind, f"expected [start, stop, count] (count an integer >= 1), got {raw!r}")
    return Axis(key, kind, tuple(np.linspace(float(raw[0]), float(raw[1]), raw[2]).tolist()), zip=zip_name)


def _random_interval(tab: TomlTable, key: str, kind: str, raw: Any, zip_name: str | None) -> Axis:
    if not (isinstance(raw, list) and len(raw) == 2 and all(_is_number(v) for v in raw) and raw[0] < raw[1]):
        raise tab.error(kind, f"expected [low, high] with low < high, got {raw!r}")
    if kind == "log_uniform" and raw[0] <= 0.0:
        raise tab.error(kind, f"log_uniform needs low > 0, got {raw!r}")
    return Axis(key, kind, args=(float(raw[0]), float(raw[1])))


def _random_choice(tab: TomlTable, key: str, kind: str, raw: Any, zip_name: str | None) -> Axis:
    if not isinstance(raw, list) or not raw:
        raise tab.error(kind, f"expected a non-empty array, got {raw!r}")
    return Axis(key, kind, args=tuple(raw))


def _random_joint_box(tab: TomlTable, key: str, kind: str, raw: Any, zip_name: str | None) -> Axis:
    if key != "start.q":
        raise tab.error(kind, "joint_box draws a start pose: only for key = 'start.q'")
    box = tab.table(kind)
    assert box is not None
    margin = box.number("margin", 0.0)
    if not 0.0 <= margin < 0.5:
        raise box.error("margin", f"must be in [0, 0.5), got {margin!r}")
    holdable = box.boolean("holdable", False)
    box.finish()
    return Axis(key, kind, args=(margin, holdable))


_AXIS_KINDS: dict[str, Callable[[TomlTable, str, str, Any, str | None], Axis]] = {
    "values": _grid_values,
    "range": _grid_range,
    "uniform": _random_interval,
    "log_uniform": _random_interval,
    "choice": _random_choice,
    "joint_box": _random_joint_box,
}
"""How each kind of axis is read: (its table, key, kind, the kind's value, zip name) -> the Axis."""


def _axis(tab: TomlTable) -> Axis:
    key = tab.string("key")
    if not key or any(not p for p in key.split(".")):
        raise tab.error("key", f"{key!r} is not a dotted key")
    if key.startswith("operator.") and key not in CASE_KEYS:
        raise tab.error("key", f"{key!r}: operators have the parameters {', '.join(_OPERATOR_PARAMETERS)}")
    if key in ("name", "description", "source"):
        raise tab.error("key", f"{key!r} cannot be swept")
    given = [k for k in (*_GRID_KINDS, *_RANDOM_KINDS) if k in tab.data]
    if len(given) != 1:
        raise tab.error(
            None,
            f"axis {key!r}: give exactly one of {', '.join((*_GRID_KINDS, *_RANDOM_KINDS))}, got {given or 'none'}",
        )
    kind = given[0]
    zip_name = tab.string("zip", None)
    if zip_name is not None and kind not in _GRID_KINDS:
        raise tab.error("zip", "only grid axes (values, range) are zipped; random axes are always drawn together")
    axis = _AXIS_KINDS[kind](tab, key, kind, tab.raw(kind), zip_name)
    tab.finish()
    return axis


def _case_table(tab: TomlTable) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in ("primitive", "distance", "s_bar", "payload"):
        v = tab.raw(key, None)
        if v is not None:
            out[key] = v
    op = tab.table("operator")
    if op is not None:
        for key, v in op.data.items():
            op.raw(key)
            if f"operator.{key}" not in CASE_KEYS:
                allowed = ", ".join(_OPERATOR_PARAMETERS)
                raise op.error(key, f"unknown operator parameter; expected one of: family, {allowed}")
            out[f"operator.{key}"] = v
        op.finish()
    tab.finish()
    return out


def _check_case_value(spec_source: str, key: str, value: Any) -> None:
    if key == "primitive" and value not in MODES:
        raise ScenarioError(f"{spec_source}: {key}: {value!r} is not one of {', '.join(MODES)}")
    if key == "operator.family" and value not in FAMILIES:
        raise ScenarioError(f"{spec_source}: {key}: {value!r} is not one of {', '.join(FAMILIES)}")
    if key in ("distance", "s_bar", "payload") and not _is_number(value):
        raise ScenarioError(f"{spec_source}: {key}: expected a number, got {value!r}")


def _base(top: TomlTable, folder: Path) -> tuple[dict[str, Any], Path]:
    raw = top.raw("base")
    if isinstance(raw, str):
        path = (folder / raw) if raw.endswith(".toml") else None
        if path is None or not path.is_file():
            try:
                path = shipped(raw)
            except ScenarioError:
                raise top.error("base", f"{raw!r} is neither a scenario file (relative to the sweep file) nor a "
                                        "shipped scenario") from None  # fmt: skip
        path = absolute(path)
        data = read_toml(path, f"{top.file}: base")
        data.pop("name", None)
        data.pop("description", None)
        return data, path.parent
    if isinstance(raw, dict):
        return dict(raw), folder
    raise top.error("base", f"expected a shipped scenario's name, a scenario file or a table, got {raw!r}")


def parse_sweep(data: Mapping[str, Any], folder: Path, source: str, default_name: str) -> SweepSpec:
    """A SweepSpec from a sweep file's tables, its keys and values checked; :func:`check_cases` then builds and
    parses every case as a scenario (run_sweep does, before any case runs)."""
    top = TomlTable(data, source)
    name = top.string("name", default_name)
    description = top.string("description", "")
    base, base_dir = _base(top, folder)
    seed = top.raw("seed", None)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise top.error("seed", f"expected a non-negative integer, got {seed!r}")
    samples = top.raw("samples", None)
    case_tab = top.table("case")
    case = _case_table(case_tab) if case_tab is not None else {}
    axes_raw = top.raw("axis", [])
    if not isinstance(axes_raw, list) or not all(isinstance(a, dict) for a in axes_raw):
        raise top.error("axis", "expected [[axis]] tables")
    axes = tuple(_axis(TomlTable(a, source, f"axis[{k}].")) for k, a in enumerate(axes_raw))
    top.finish()
    _check_axes(source, axes, case)
    samples = _samples(top, axes, seed, samples)
    digest = hashlib.sha256(json.dumps([data, str(base)], sort_keys=True, default=str).encode()).hexdigest()[:16]
    spec = SweepSpec(name, description, source, base, str(base_dir), case, axes, seed, samples, digest)
    n = spec.count()
    if n > _MAX_CASES:
        raise ScenarioError(f"{source}: {n} cases; a sweep has at most {_MAX_CASES}")
    return spec


def _check_axes(source: str, axes: tuple[Axis, ...], case: Mapping[str, Any]) -> None:
    """Axes that fit together and with [case]: no key swept twice, case values of their keys' kinds, zipped axes
    of one length, no duration axis where the operator sets the duration."""
    keys = [a.key for a in axes]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup is not None:
        raise ScenarioError(f"{source}: axis: {dup!r} is swept twice")
    for k, v in case.items():
        _check_case_value(f"{source}: case", k, v)
    for a in axes:
        if a.key in CASE_KEYS:
            for v in (*a.values, *(a.args if a.kind == "choice" else ())):
                _check_case_value(f"{source}: axis {a.key}", a.key, v)
    zips: dict[str, int] = {}
    for a in axes:
        if a.zip is not None and zips.setdefault(a.zip, len(a.values)) != len(a.values):
            raise ScenarioError(f"{source}: axis {a.key}: zip {a.zip!r} joins axes of different lengths")
    if "duration" in keys and any(k in _TEMPLATE_KEYS for k in (*keys, *case)):
        raise ScenarioError(f"{source}: axis duration: the operator sets a case's duration (its release + rest)")


def _samples(top: TomlTable, axes: tuple[Axis, ...], seed: Any, samples: Any) -> int:
    """The number of random draws: ``samples`` (with a seed) for a sweep with random axes, else 1."""
    if not any(a.random for a in axes):
        if samples is not None:
            raise top.error("samples", "only for sweeps with random axes (uniform, log_uniform, choice, joint_box)")
        return 1
    if seed is None:
        raise top.error("seed", "missing (required): the sweep draws random values")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise top.error("samples", f"expected the number of random draws (an integer >= 1), got {samples!r}")
    return samples


def load_sweep(path: str | Path) -> SweepSpec:
    """Read a sweep file (a path, or the name of a shipped sweep); ScenarioError naming the file and the key."""
    p = Path(path)
    if not p.is_file():
        names = list_shipped_sweeps()
        if str(path) in names:
            p = shipped_sweep(str(path))
        else:
            raise ScenarioError(f"{path}: no such sweep file or shipped sweep ({', '.join(names)})")
    p = absolute(p)
    data = read_toml(p, str(p))
    return parse_sweep(data, p.parent, str(p), p.stem)


def override_base(spec: SweepSpec, step: float | None = None, gains: str | Path | None = None) -> SweepSpec:
    """``spec`` with its base scenario's communication ``step`` and/or gains file replaced (``wallmo sweep --step
    --gains``: the same cases at another rate or with other gains, e.g. a gain schedule at 1 ms).  The name says
    what changed (so the default results folder differs) and the digest covers it (a folder is never resumed across
    an override); a base ``[control.pid]`` gives way to the gains file."""
    if step is None and gains is None:
        return spec
    base = copy.deepcopy(dict(spec.base))
    name = spec.name
    if step is not None:
        base["step"] = float(step)
        name += f"_step{step:g}"
    if gains is not None:
        path = absolute(gains)
        control = dict(base.get("control", {}))
        control.pop("pid", None)
        control["gains"] = str(path)
        base["control"] = control
        name += f"_{path.stem}"
    extra = json.dumps([spec.digest, step, None if gains is None else str(absolute(gains))])
    digest = hashlib.sha256(extra.encode()).hexdigest()[:16]
    return replace(spec, name=name, base=base, digest=digest)


def check_cases(spec: SweepSpec, steps: StepLimits | None = None) -> list[Case]:
    """Every case of ``spec``, each parsed as a scenario (the first bad one raises ScenarioError naming it); with
    ``steps``, also each case's step checked against its gains' largest stable step (what a run refuses, unless
    the sweep is forced)."""
    out = []
    for case in spec.cases():
        try:
            scenario = case.scenario()
            if steps is not None and not spec.force:
                why = steps.refusal(scenario.pid, scenario.fmu_parameters(), scenario.P, scenario.step)
                if why:
                    raise ScenarioError(f"{case.name}: {why}")
        except ScenarioError as e:
            axes = ", ".join(f"{k} = {v!r}" for k, v in case.axes.items())
            raise ScenarioError(f"{spec.source}: {e} (the case of {axes})") from None
        out.append(case)
    return out


def list_shipped_sweeps() -> list[str]:
    """The names of the sweeps shipped with the package (``harness/sweeps/*.toml``)."""
    return shipped_names(SWEEP_FOLDER)


def shipped_sweep(name: str) -> Path:
    """The file of a shipped sweep by name."""
    return shipped_file(SWEEP_FOLDER, name)


def as_json(value: Any) -> str:
    """An axis value as it stands in results.csv (JSON; floats exactly, as repr writes them)."""
    return json.dumps(value)

