"""Tests of harness/scenario.py: TOML scenario files, every key, their errors, relative paths, shipped files."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from fmpy.model_description import ModelDescription

from harness.controllers import PAPER_P, PIDGains
from harness.generators import GENERATORS
from harness.joystick import (
    MODES,
    Constant,
    Joystick,
    PiecewiseLinear,
    Ramp,
    Schedule,
    SpeedKnob,
    Step,
    read_csv,
)
from harness.kinematics import Geometry, forward, inverse
from harness.scenario import (
    Scenario,
    ScenarioError,
    list_shipped,
    shipped,
)

DATA = Path(__file__).parent / "data"

MINIMAL = """
name = "mini"
duration = 1.0
step = 0.01

[joystick]
s_bar = { lift = 0.1 }
profile = { kind = "constant", mode = "lift", alpha = 0.5 }
"""
PROFILE = '{ kind = "constant", mode = "lift", alpha = 0.5 }'


def with_profile(profile: str) -> str:
    """MINIMAL with another joystick.profile value."""
    return MINIMAL.replace(PROFILE, profile)


def _write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(tmp_path: Path, text: str, match: str, md: ModelDescription | None = None) -> str:
    """Load ``text`` from a file and expect a ScenarioError that names the file and matches ``match``."""
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError, match=match) as info:
        Scenario.load(path, md)
    message = str(info.value)
    assert str(path) in message or "gains" in message
    return message


@pytest.fixture(scope="module")
def md_start(model_description: ModelDescription) -> dict[str, float]:
    """The FMU's parameter start values by name."""
    return {v.name: float(v.start) for v in model_description.modelVariables if v.causality == "parameter"}


# ---- every field ----------------------------------------------------------------------------------------------


def test_load_every_field(model_description: ModelDescription) -> None:
    s = Scenario.load(DATA / "installation.toml", model_description)
    assert s.name == "installation"
    assert s.description == "Move, Slide, Lift from a pose"
    assert (s.duration, s.step, s.n_steps) == (9.0, 0.01, 900)
    assert s.generator == "paper"
    assert s.start_q is None and s.start_pose == (1.05, 1.38, 0.0)
    assert dict(s.parameters) == {"m_payload": 60.0, "kf[3]": 0.5}
    # the CSV path is relative to the scenario file
    assert s.joystick == Joystick(read_csv(DATA / "installation.csv"), SpeedKnob(move=0.05, slide=0.1, lift=0.08))
    assert s.s_target == (0.1, None, -0.2)
    assert [s.target(k) for k in range(3)] == [0.1, None, -0.2]
    assert s.target(s.segments()[2]) == -0.2
    assert [s.path_range(k) for k in range(3)] == [(-math.inf, 0.1), (-math.inf, math.inf), (-0.2, math.inf)]
    assert s.P == (1.0, 2.0, 3.0)
    # the gains file is relative to the scenario file; the key it leaves out (kd) takes PIDGains' default
    assert s.pid == PIDGains(kp=(40e3, 45e3, 30e3), ki=(10e6, 20e6, 30e6), derivative_filter=2000.0, anti_windup=True)
    assert s.pid.kd == PIDGains().kd
    assert s.gains_file == (DATA / "gains.toml").resolve()
    assert s.source == (DATA / "installation.toml").resolve()


def test_defaults(model_description: ModelDescription, md_start: dict[str, float]) -> None:
    s = Scenario.loads(MINIMAL, model_description=model_description)
    assert s.generator == "adaptive" and "adaptive" in GENERATORS
    assert s.description == "" and s.start_q is None and s.start_pose is None and dict(s.parameters) == {}
    assert s.s_target is None and s.target(0) is None and s.path_range(0) == (-math.inf, math.inf)
    assert s.P == PAPER_P == (0.5, 0.5, 1.0)
    assert s.pid == PIDGains()  # the harness's default gains
    # the start defaults to the FMU's q_start, read from the model description
    assert s.start_joints(model_description) == tuple(md_start[f"q_start[{i}]"] for i in (1, 2, 3))
    assert s.fmu_parameters(model_description) == {}
    assert s.source == "<scenario text>" and s.gains_file is None


def test_run_axis(model_description: ModelDescription) -> None:
    s = Scenario.loads(MINIMAL, model_description=model_description)
    t = s.times()
    assert len(t) == 101 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    modes, alpha = s.sample()
    assert np.all(modes == MODES.index("lift")) and np.all(alpha == 0.5)
    (seg,) = s.segments()
    assert (seg.mode, seg.start, seg.stop) == ("lift", 0, 101)


def test_name_defaults_to_the_file_stem(tmp_path: Path, model_description: ModelDescription) -> None:
    path = _write(tmp_path, MINIMAL.replace('name = "mini"', ""), "my_run.toml")
    assert Scenario.load(path, model_description).name == "my_run"
    with pytest.raises(ScenarioError, match=r"<scenario text>: name: missing \(required\)"):
        Scenario.loads(MINIMAL.replace('name = "mini"', ""), model_description=model_description)


PROFILE_TABLES = {
    "constant": ('{ kind = "constant", mode = "move", alpha = -0.5 }', Constant(mode="move", alpha=-0.5)),
    "ramp": (
        '{ kind = "ramp", mode = "move", t_start = 0.1, t_end = 0.4, alpha_start = 0.2, alpha_end = 1 }',
        Ramp(mode="move", t_start=0.1, t_end=0.4, alpha_start=0.2, alpha_end=1.0),
    ),
    "ramp_default_start": (
        '{ kind = "ramp", mode = "move", t_start = 0, t_end = 1, alpha_end = -1 }',
        Ramp(mode="move", t_start=0.0, t_end=1.0, alpha_end=-1.0),
    ),
    "step": (
        '{ kind = "step", mode = "Slide", t_step = 0.5, alpha_after = 0.25 }',
        Step(mode="slide", t_step=0.5, alpha_after=0.25),
    ),
    "step_before": (
        '{ kind = "step", mode = "move", t_step = 0.5, alpha_before = -0.1, alpha_after = 0.25 }',
        Step(mode="move", t_step=0.5, alpha_before=-0.1, alpha_after=0.25),
    ),
    "piecewise_linear": (
        '{ kind = "piecewise_linear", mode = "move", points = [[0, 0], [0.5, 1], [1, 0]] }',
        PiecewiseLinear(mode="move", points=((0.0, 0.0), (0.5, 1.0), (1.0, 0.0))),
    ),
    "schedule": (
        '{ kind = "schedule", points = [[0, "move", 0], [0.4, "move", 1], [0.5, "move", 0], [0.6, "slide", 0]] }',
        Schedule(points=((0.0, "move", 0.0), (0.4, "move", 1.0), (0.5, "move", 0.0), (0.6, "slide", 0.0))),
    ),
}


@pytest.mark.parametrize("kind", PROFILE_TABLES)
def test_every_profile_kind(kind: str, model_description: ModelDescription) -> None:
    table, expected = PROFILE_TABLES[kind]
    text = f"""
name = "k"
duration = 1.0
step = 0.01
[joystick]
s_bar = {{ move = 0.1, slide = 0.2 }}
profile = {table}
"""
    s = Scenario.loads(text, model_description=model_description)
    assert s.joystick.profile == expected


def test_csv_profile_relative_to_base_dir(tmp_path: Path, model_description: ModelDescription) -> None:
    sub = tmp_path / "inputs"
    sub.mkdir()
    (sub / "stick.csv").write_text("time,mode,alpha\n0,lift,0\n0.5,lift,1\n")
    expected = Schedule(points=((0.0, "lift", 0.0), (0.5, "lift", 1.0)))
    as_string = with_profile('"inputs/stick.csv"')
    as_table = with_profile('{ kind = "csv", file = "inputs/stick.csv" }')
    for text in (as_string, as_table):
        # loads: relative to base_dir
        assert Scenario.loads(text, tmp_path, model_description=model_description).joystick.profile == expected
        # load: relative to the scenario file's folder, wherever the working directory is
        assert Scenario.load(_write(tmp_path, text), model_description).joystick.profile == expected
    with pytest.raises(ScenarioError, match=r"joystick.profile: no such file .*stick.csv"):
        Scenario.loads(as_string, tmp_path / "elsewhere", model_description=model_description)


def test_csv_errors_name_both_files(tmp_path: Path, model_description: ModelDescription) -> None:
    (tmp_path / "bad.csv").write_text("time,mode,alpha\n0,move,0\n1,move,3\n")
    text = with_profile('"bad.csv"')
    msg = _error(tmp_path, text, r"joystick.profile: .*bad\.csv line 3: alpha = 3\.0 is outside", model_description)
    assert "case.toml" in msg


def test_start_q(tmp_path: Path, model_description: ModelDescription) -> None:
    s = Scenario.load(_write(tmp_path, MINIMAL + "[start]\nq = [0.5, 1.0, 0.8]\n"), model_description)
    assert s.start_q == (0.5, 1.0, 0.8)
    assert s.start_joints(model_description) == (0.5, 1.0, 0.8)
    assert s.fmu_parameters(model_description) == {"q_start[1]": 0.5, "q_start[2]": 1.0, "q_start[3]": 0.8}


def test_start_pose_is_solved_with_the_fmu_geometry(model_description: ModelDescription) -> None:
    geom = Geometry.from_model_description(model_description)
    q = (0.7, 1.0, 0.6)
    pose = forward(geom, q)
    s = Scenario.loads(MINIMAL + f"[start]\npose = {list(pose)!r}\n", model_description=model_description)
    assert s.start_joints(model_description) == pytest.approx(q, abs=1e-12)
    params = s.fmu_parameters(model_description)
    assert [params[f"q_start[{i}]"] for i in (1, 2, 3)] == pytest.approx(q, abs=1e-12)
    # the geometry follows the scenario's parameters
    moved = Scenario.loads(
        MINIMAL + f"[start]\npose = {list(pose)!r}\n[parameters]\ndelta_y = 0.9\n", model_description=model_description
    )
    assert moved.geometry(model_description).delta_y == 0.9
    g2 = dataclasses.replace(geom, delta_y=0.9)
    assert moved.start_joints(model_description) == pytest.approx(inverse(g2, pose), abs=1e-12)


def test_q_start_parameter_moves_the_default_start(model_description: ModelDescription) -> None:
    s = Scenario.loads(MINIMAL + '[parameters]\n"q_start[2]" = 1.0\n', model_description=model_description)
    assert s.start_joints(model_description)[1] == 1.0
    assert s.fmu_parameters(model_description) == {"q_start[2]": 1.0}


def test_inline_pid_gains(model_description: ModelDescription) -> None:
    text = MINIMAL + "[control.pid]\nkd = [1, 2, 3]\nderivative_filter = inf\nanti_windup = true\n"
    s = Scenario.loads(text, model_description=model_description)
    assert s.pid == PIDGains(kd=(1.0, 2.0, 3.0), derivative_filter=math.inf, anti_windup=True)
    assert s.pid.kp == PIDGains().kp and math.isinf(s.pid.derivative_filter)
    assert s.P == PAPER_P  # [control] without P keeps the paper's gain


def test_targets(model_description: ModelDescription) -> None:
    assert Scenario.loads(MINIMAL + "[target]\ns = 0.25\n", model_description=model_description).s_target == (0.25,)
    assert Scenario.loads(MINIMAL + "[target]\ns = [nan]\n", model_description=model_description).target(0) is None


# ---- shipped scenarios ----------------------------------------------------------------------------------------


def test_shipped_example(model_description: ModelDescription) -> None:
    assert "example_lift" in list_shipped()
    path = shipped("example_lift")
    assert path == shipped("example_lift.toml") and path.is_file() and path.parent.name == "scenarios"
    s = Scenario.load(path)  # against the installed FMU's model description
    assert s.name == "example_lift" and s.joystick.modes == ("lift",)
    assert s.s_target == (0.3,)
    assert s.start_joints(model_description) == Scenario.load(path, model_description).start_joints()


def test_every_shipped_scenario_loads() -> None:
    for name in list_shipped():
        Scenario.load(shipped(name))


def test_unknown_shipped_scenario() -> None:
    with pytest.raises(ScenarioError, match=r"no shipped scenario 'nope'; shipped: .*example_lift"):
        shipped("nope")


# ---- with_overrides, pickling ---------------------------------------------------------------------------------


def test_with_overrides(model_description: ModelDescription) -> None:
    s = Scenario.load(DATA / "installation.toml", model_description)
    t = s.with_overrides(generator="nominal", duration=8.5, parameters={**s.parameters, "m_payload": 120.0})
    assert (t.generator, t.duration, t.n_steps) == ("nominal", 8.5, 850)
    assert dict(t.parameters) == {"m_payload": 120.0, "kf[3]": 0.5}
    assert dict(s.parameters)["m_payload"] == 60.0  # the original is untouched
    assert t.joystick is s.joystick and t.source == s.source
    assert s.with_overrides() == s
    u = s.with_overrides(start_pose=None, start_q=[0.6, 0.9, 0.97], P=[1, 1, 1])
    assert u.start_q == (0.6, 0.9, 0.97) and u.P == (1.0, 1.0, 1.0)
    with pytest.raises(ScenarioError, match=r"with_overrides: unknown field 'gen'"):
        s.with_overrides(gen="paper")
    with pytest.raises(ScenarioError, match=r"installation\.toml: duration: must be a positive number"):
        s.with_overrides(duration=-1.0)
    with pytest.raises(ScenarioError, match=r"installation\.toml: generator: 'fast' is not one of"):
        s.with_overrides(generator="fast")
    with pytest.raises(ScenarioError, match=r"target\.s: 3 limit\(s\) for 1 joystick segment"):
        s.with_overrides(joystick=Joystick(Constant(mode="lift", alpha=1.0), SpeedKnob(lift=0.1)))
    with pytest.raises(ScenarioError, match=r"start\.q: give either start\.q or start\.pose, not both"):
        s.with_overrides(start_q=(0.6, 0.9, 0.97))
    with pytest.raises(ScenarioError, match=r"parameters: 'q_start\[1\]' conflicts with \[start\]"):
        s.with_overrides(parameters={"q_start[1]": 0.5})
    bad = s.with_overrides(parameters={"m_payloda": 1.0})  # FMU names are checked against the model description
    with pytest.raises(ScenarioError, match=r"parameters: 'm_payloda': the FMU has no such parameter"):
        bad.fmu_parameters(model_description)


def test_immutable_pickle_copy_hash(model_description: ModelDescription) -> None:
    s = Scenario.load(DATA / "installation.toml", model_description)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.duration = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        s.parameters["m_payload"] = 1.0  # type: ignore[index]
    for other in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s)):
        assert other == s and hash(other) == hash(s)
        assert dict(other.parameters) == dict(s.parameters)


# ---- errors ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (
            "durration = 2.0\n" + MINIMAL,
            r": durration: unknown key \(did you mean 'duration'\?\); expected one of: name, description, duration",
        ),
        (MINIMAL + "[start]\nqq = [0, 0, 0]\n", r": start\.qq: unknown key; expected one of: q, pose"),
        (MINIMAL.replace("s_bar = {", "speed = 1\ns_bar = {"), r": joystick\.speed: unknown key"),
        (MINIMAL.replace("{ lift = 0.1 }", "{ lift = 0.1, lfit = 0.1 }"), r": joystick\.s_bar\.lfit: unknown key"),
        (MINIMAL.replace("alpha = 0.5", "alpha = 0.5, t = 1"), r": joystick\.profile\.t: unknown key"),
        (MINIMAL + "[target]\ns = 0.1\nsmax = 1\n", r": target\.smax: unknown key"),
        (MINIMAL + "[control]\np = [1, 1, 1]\n", r": control\.p: unknown key; expected one of: P, pid, gains"),
        (MINIMAL + "[control.pid]\nKp = [1, 1, 1]\n", r": control\.pid\.Kp: unknown key; expected one of: kp, ki"),
    ],
)
def test_unknown_keys(tmp_path: Path, text: str, key: str, model_description: ModelDescription) -> None:
    _error(tmp_path, text, key, model_description)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (MINIMAL.replace("duration = 1.0", ""), r": duration: missing \(required\)$"),
        (
            MINIMAL.replace("duration = 1.0", "duraton = 1.0"),
            r": duration: missing \(required\); the table has the unknown key 'duraton': a misspelling of 'duration'\?",
        ),
        (MINIMAL.replace('name = "mini"', 'name = "../escaped"'), r": name: '\.\./escaped': use a plain file name"),
        (MINIMAL.replace("duration = 1.0", 'duration = "1 s"'), r": duration: expected a number, got '1 s'"),
        (MINIMAL.replace("duration = 1.0", "duration = true"), r": duration: expected a number, got True"),
        (MINIMAL.replace("duration = 1.0", "duration = -1.0"), r": duration: must be a positive number"),
        (MINIMAL.replace("step = 0.01", "step = 0.0"), r": step: must be a positive number"),
        (MINIMAL.replace("step = 0.01", "step = 0.3"), r": step: duration = 1.0 s is not a whole number of steps"),
        (MINIMAL.replace("step = 0.01", "step = 2.0"), r": step: duration = 1.0 s is not a whole number"),
        ('generator = "fast"\n' + MINIMAL, r": generator: 'fast' is not one of " + ", ".join(GENERATORS)),
        ("name2 = 1\n" + MINIMAL, r": name2: unknown key"),
        ("name = 3\nduration = 1\nstep = 0.1\n", r": name: expected a string, got 3"),
        ('name = "x"\nduration = 1\nstep = 0.1\n', r": joystick: missing \(required\)"),
        (MINIMAL + "[start]\nq = [0.6, 0.9]\n", r": start\.q: expected three finite numbers"),
        (MINIMAL + "[start]\nq = [0.6, 0.9, nan]\n", r": start\.q: expected three finite numbers"),
        (MINIMAL + "[start]\nq = [0.6, 0.9, 0.9]\npose = [1, 1, 0]\n", r": start\.q: give either start\.q or"),
        (MINIMAL + "[start]\nq = [0.6, 2.0, 0.9]\n", r": start\.q: .*joint 2"),
        (MINIMAL + "[start]\npose = [0.2262, 1.0, 0.0]\n", r": start\.pose: .*out of reach"),
        (MINIMAL + "[start]\npose = [0.0, 0.0, 0.0]\n", r": start\.pose: .*outside the joint limits: joint 1"),
        ("start = 1\n" + MINIMAL, r": start: expected a table, got 1"),
        (MINIMAL + "[parameters]\nm_paylaod = 1.0\n", r": parameters: 'm_paylaod': the FMU has no such parameter"),
        (MINIMAL + "[parameters]\nI1_33 = 1.0\n", r": parameters: 'I1_33' is a calculatedParameter of the FMU"),
        (MINIMAL + "[parameters]\nlc1 = 0.3\n", r": parameters: 'lc1' is a calculatedParameter .*h1/2 \+ lc1_offset"),
        (MINIMAL + '[parameters]\n"q[1]" = 1.0\n', r": parameters: 'q\[1\]' is a output of the FMU"),
        (MINIMAL + '[parameters]\nm_payload = "heavy"\n', r": parameters\.m_payload: expected a number"),
        (MINIMAL + "[parameters]\nm_payload = inf\n", r": parameters\.m_payload: must be finite"),
        (
            MINIMAL + '[start]\nq = [0.6, 0.9, 0.9]\n[parameters]\n"q_start[3]" = 1.0\n',
            r": parameters: 'q_start\[3\]' conflicts with \[start\]",
        ),
        (MINIMAL.replace("s_bar = { lift = 0.1 }\n", ""), r": joystick\.s_bar: missing \(required\)"),
        (MINIMAL.replace("{ lift = 0.1 }", "{ lift = -0.1 }"), r": joystick\.s_bar\.lift: must be a positive number"),
        (MINIMAL.replace("{ lift = 0.1 }", "{ move = 0.1 }"), r": joystick: s_bar: the profile selects lift but"),
        (MINIMAL.replace("{ lift = 0.1 }", '{ lift = "fast" }'), r": joystick\.s_bar\.lift: expected a number"),
        (MINIMAL.replace('kind = "constant"', 'kind = "sine"'), r": joystick\.profile\.kind: 'sine' is not one of"),
        (MINIMAL.replace('kind = "constant", ', ""), r": joystick\.profile\.kind: missing \(required\)"),
        (MINIMAL.replace("alpha = 0.5", "alpha = 1.5"), r": joystick\.profile: \(constant\) Constant: alpha = 1\.5"),
        (MINIMAL.replace("alpha = 0.5", "alpha = nan"), r": joystick\.profile: \(constant\) Constant: alpha is NaN"),
        (MINIMAL.replace('mode = "lift"', 'mode = "hover"'), r": joystick\.profile: .*unknown mode 'hover'"),
        (MINIMAL.replace("alpha = 0.5", 'alpha = "half"'), r": joystick\.profile\.alpha: expected a number"),
        (MINIMAL.replace(", alpha = 0.5", ""), r": joystick\.profile\.alpha: missing \(required\)"),
        (
            with_profile('{ kind = "ramp", mode = "lift", t_start = 1 }'),
            r": joystick\.profile\.t_end: missing \(required\)",
        ),
        (
            with_profile('{ kind = "ramp", mode = "lift", t_start = 1, t_end = 0.5, alpha_end = 1 }'),
            r": joystick\.profile: \(ramp\) Ramp: t_end = 0\.5 must be after t_start = 1\.0",
        ),
        (
            with_profile(
                '{ kind = "schedule", points = [[0, "lift", 0], [0.5, "lift", 1], [0.6, "move", 1]] }',
            ).replace("{ lift = 0.1 }", "{ lift = 0.1, move = 0.1 }"),
            r": joystick\.profile: .*points\[2\]: mode switch from lift to move at t = 0\.6 while alpha = 1\.0",
        ),
        (
            with_profile(
                '{ kind = "piecewise_linear", mode = "lift", points = [[0, 0], [0, 1]] }',
            ),
            r": joystick\.profile: .*points\[1\]: time 0\.0 does not increase",
        ),
        (
            with_profile('{ kind = "piecewise_linear", mode = "lift", points = [] }'),
            r": joystick\.profile\.points: expected a non-empty array",
        ),
        (with_profile("3"), r": joystick\.profile: expected a table"),
        (MINIMAL + "[target]\ns = [0.1, 0.2]\n", r": target\.s: 2 limit\(s\) for 1 joystick segment\(s\) \(lift\)"),
        (MINIMAL + "[target]\ns = [inf]\n", r": target\.s: inf: each limit must be a finite number"),
        (MINIMAL + '[target]\ns = ["far"]\n', r": target\.s: expected a number or an array of numbers"),
        (MINIMAL + "[target]\n", r": target\.s: missing \(required\)"),
        (MINIMAL + "[control]\nP = [1, 1]\n", r": control\.P: expected three finite numbers"),
        (MINIMAL + "[control]\nP = [1, -1, 1]\n", r": control\.P: expected three finite numbers >= 0"),
        (MINIMAL + "[control.pid]\nkp = [1, 2]\n", r": control\.pid\.kp: expected three finite numbers"),
        (MINIMAL + "[control.pid]\nki = [-1, 2, 3]\n", r": control\.pid: PID gains ki = .* must be three finite"),
        (MINIMAL + "[control.pid]\nderivative_filter = 0\n", r": control\.pid: derivative_filter = 0\.0 must be"),
        (MINIMAL + "[control.pid]\nanti_windup = 1\n", r": control\.pid\.anti_windup: expected true or false"),
        (MINIMAL + '[control]\ngains = "none.toml"\n', r": control\.gains: no such file .*none\.toml"),
        (
            MINIMAL + '[control]\ngains = "g.toml"\n[control.pid]\nkp = [1, 1, 1]\n',
            r": control\.gains: give either control\.gains \(a file\) or \[control\.pid\], not both",
        ),
        (MINIMAL + "[control\n", r"not valid TOML"),
    ],
)
def test_errors_name_the_file_and_the_key(
    tmp_path: Path, text: str, match: str, model_description: ModelDescription
) -> None:
    _error(tmp_path, text, match, model_description)


@pytest.mark.parametrize(
    ("gains", "match"),
    [
        (
            "kp = [1, 1, 1]\nkdd = [1, 1, 1]\n",
            r"gains_file\.toml: kdd: unknown key \(did you mean 'kd'\?\); expected one of: kp, ki, kd",
        ),
        ("kp = [1, 1]\n", r"gains_file\.toml: kp: expected three finite numbers"),
        ("derivative_filter = -5\n", r"gains_file\.toml: derivative_filter = -5\.0 must be at least 0\.001 rad/s"),
        ("kp = [1, 1, 1\n", r"gains_file\.toml: not valid TOML"),
    ],
)
def test_gains_file_errors_name_the_gains_file(
    tmp_path: Path, gains: str, match: str, model_description: ModelDescription
) -> None:
    (tmp_path / "gains_file.toml").write_text(gains)
    with pytest.raises(ScenarioError, match=match):
        Scenario.load(_write(tmp_path, MINIMAL + '[control]\ngains = "gains_file.toml"\n'), model_description)


def test_loads_errors_use_the_source_label(model_description: ModelDescription) -> None:
    with pytest.raises(ScenarioError, match=r"^sweep #3: duration: must be a positive"):
        Scenario.loads(MINIMAL.replace("1.0", "0.0", 1), source="sweep #3", model_description=model_description)
    with pytest.raises(ScenarioError, match=r"^<scenario text>: not valid TOML"):
        Scenario.loads("name = ", model_description=model_description)


def test_missing_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"absent.toml: no such file"):
        Scenario.load(tmp_path / "absent.toml")
