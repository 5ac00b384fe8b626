"""Property-based fuzzing of what users write: every shipped scenario and sweep file, mutated, gives a clean error
(exit 1, one line, no traceback) or a valid run (exit 0 or 3, a finite CSV), never anything else.

Mutations act on the parsed tables (a value replaced by a hostile one, a key deleted, renamed or added) and on the
text (a slice cut out, a byte changed).  Each run is capped so the fuzzing stays cheap: at most MAX_SIM_TIME
simulated seconds and a step of at least MIN_STEP where the mutated file asks for more.  The budget is
WALLMO_FUZZ_EXAMPLES examples a test (default 30, CI's); a longer hunt is ``WALLMO_FUZZ_EXAMPLES=500 pytest
tests/test_fuzz_inputs.py``.  Every input that once broke the harness is kept in tests/data/fuzz and run each time.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import shutil
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness.cli import main as wallmo
from harness.master import read_csv
from harness.scenario import ScenarioError, list_shipped, shipped
from harness.sweep.spec import check_cases, list_shipped_sweeps, load_sweep, shipped_sweep

MAX_SIM_TIME = 0.1
"""Simulated seconds a fuzzed run may take at most (longer durations are cut to it)."""
MIN_STEP = 5e-5
"""The smallest communication step a fuzzed run takes (smaller ones are raised to it)."""
EXAMPLES = int(os.environ.get("WALLMO_FUZZ_EXAMPLES", "30"))
CORPUS = Path(__file__).parent / "data" / "fuzz"

SCENARIOS = {name: tomllib.loads(shipped(name).read_text()) for name in list_shipped()}
SWEEPS = {name: tomllib.loads(shipped_sweep(name).read_text()) for name in list_shipped_sweeps()}

HOSTILE = st.one_of(
    st.sampled_from([
        0, -1, 1, 0.0, -0.0, 1e300, -1e300, 5e-324, math.nan, math.inf, -math.inf, 2**63, -(2**63), True, False,
        "", "../escaped", "/abs", "a/b", "lift", "nominal", "move", "x" * 300, "\u00e9", [], [0, 0, 0], [1e300] * 3,
        [math.nan, 0, 0], [1, 2], {}, {"kind": "ramp"}, {"lift": -1.0}, [[0.0, 1.0]],
    ]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**64), max_value=2**64),
    st.text(max_size=12),
    st.lists(st.floats(min_value=-10, max_value=10), max_size=4),
)  # fmt: skip


SCALES = (0.0, -1.0, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e-3)
"""Factors a numeric value is scaled by: nearby values, a sign flip, zero, orders of magnitude."""


def _numbers(value: object) -> bool:
    """A number or a non-empty array of numbers (not booleans)."""
    items = value if isinstance(value, list) and value else [value]
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in items)


def _scaled(value: float, factor: float) -> float:
    return type(value)(value * factor) if isinstance(value, float) else round(value * factor)


def _paths(table: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every key path of a nested table (tables inside arrays are left whole)."""
    out = []
    for key, value in table.items():
        out.append((*prefix, key))
        if isinstance(value, dict):
            out.extend(_paths(value, (*prefix, key)))
    return out


@st.composite
def mutated(draw: st.DrawFn, tables: dict[str, dict[str, Any]]) -> tuple[str, str]:
    """(name, TOML text) of a shipped file with one to three mutations."""
    name = draw(st.sampled_from(sorted(tables)))
    data = tomllib.loads(tomli_w.dumps(tables[name]))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(data)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        op = draw(st.sampled_from(["perturb", "perturb", "perturb", "replace", "replace", "delete", "rename", "add"]))
        value = parent[key]
        if op == "perturb" and _numbers(value):  # scaled, so most such files still parse and run
            factor = draw(st.sampled_from(SCALES))
            if isinstance(value, list):
                k = draw(st.integers(0, len(value) - 1))
                value[k] = _scaled(value[k], factor)
            else:
                parent[key] = _scaled(value, factor)
        elif op in ("replace", "perturb"):
            parent[key] = draw(HOSTILE)
        elif op == "delete":
            del parent[key]
        elif op == "rename":
            parent[key[:-1] + draw(st.sampled_from(["x", "_", key[-1] * 2]))] = parent.pop(key)
        else:
            parent[draw(st.text(min_size=1, max_size=8))] = draw(HOSTILE)
    text = tomli_w.dumps(data)
    if draw(st.booleans()):  # a text-level mutation as well: a slice cut out or one byte changed
        k = draw(st.integers(0, max(0, len(text) - 1)))
        if draw(st.booleans()):
            text = text[:k] + text[k + draw(st.integers(1, 40)) :]
        else:
            text = text[:k] + draw(st.characters()) + text[k + 1 :]
    return name, text


def _capped(text: str) -> str:
    """``text`` with its duration cut to MAX_SIM_TIME and its step raised to MIN_STEP where it parses as such."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return text
    changed = False
    step = data.get("step")
    if isinstance(step, float | int) and not isinstance(step, bool) and 0 < step < MIN_STEP:
        data["step"], changed = MIN_STEP, True
    duration, step = data.get("duration"), data.get("step")
    if isinstance(duration, float | int) and not isinstance(duration, bool) and duration > MAX_SIM_TIME:
        whole = isinstance(step, float | int) and not isinstance(step, bool) and step > 0 and step <= MAX_SIM_TIME
        data["duration"] = math.floor(MAX_SIM_TIME / step) * step if whole else MAX_SIM_TIME
        changed = True
    return tomli_w.dumps(data) if changed else text


def check_run(text: str, folder: Path) -> None:
    """``wallmo run`` on a scenario text, in a copy of the shipped folder (its gains files beside it): a clean
    error or a valid run."""
    path = folder / "fuzzed.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    out = folder / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = wallmo(["run", str(path), "--out", str(out), "--quiet"])
    lines = [line for line in err.getvalue().splitlines() if line and not line.startswith("wallmo: warning:")]
    if code == 1:
        assert len(lines) == 1 and lines[0].startswith("wallmo: "), err.getvalue()
        assert not out.exists(), "a refused run writes nothing"
        return
    assert code in (0, 3), (code, err.getvalue())
    (csv,) = out.glob("*.csv")
    columns = read_csv(csv)
    assert all(np.isfinite(v).all() for v in columns.values())
    shutil.rmtree(out)


@pytest.fixture(scope="module")
def folder() -> Any:
    with tempfile.TemporaryDirectory() as tmp:
        dest = Path(tmp) / "scenarios"
        shutil.copytree(shipped("lift").parent, dest)
        yield dest


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated(SCENARIOS))
def test_mutated_scenarios_give_a_clean_error_or_a_valid_run(case: tuple[str, str], folder: Path) -> None:
    check_run(_capped(case[1]), folder)


def check_sweep(text: str, folder: Path) -> None:
    """Every case of a sweep text is built and parsed as a scenario (what `wallmo sweep` does before any run), or
    the file is refused with one line.  Running the cases is the scenario test's job."""
    path = folder / "fuzzed_sweep.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        spec = load_sweep(path)
        if spec.count() <= 600:  # building 100 000 cases is allowed but not cheap
            check_cases(spec)
    except ScenarioError as e:
        assert "\n" not in str(e) and str(e), repr(e)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated(SWEEPS))
def test_mutated_sweeps_parse_or_give_a_clean_error(case: tuple[str, str], folder: Path) -> None:
    check_sweep(case[1], folder)


@pytest.mark.parametrize("path", sorted(CORPUS.glob("*.toml")), ids=lambda p: p.name)
def test_fuzz_regressions(path: Path, folder: Path) -> None:
    """The inputs the fuzzing found, each once a traceback, a hang or a wrong exit (``*.sweep.toml``: sweep files)."""
    if path.name.endswith(".sweep.toml"):
        check_sweep(path.read_text(), folder)
    else:
        check_run(_capped(path.read_text()), folder)
