"""Tests of harness/joystick.py: the profiles of alpha(t), the speed knob, segments at mode switches, CSV files."""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest

from harness.joystick import (
    MODES,
    PROFILE_KINDS,
    Constant,
    Joystick,
    PiecewiseLinear,
    Profile,
    Ramp,
    Schedule,
    Segment,
    SpeedKnob,
    Step,
    mode_index,
    read_csv,
    write_csv,
)

DATA = Path(__file__).parent / "data"
INSTALLATION = DATA / "installation.csv"

FIG5 = Schedule(
    points=(
        (0.0, "move", 0.0),
        (0.5, "move", 1.0),
        (2.0, "move", 1.0),
        (2.5, "move", 0.0),
        (3.0, "slide", 0.0),
        (3.5, "slide", -0.5),
        (5.0, "slide", -0.5),
        (5.5, "slide", 0.0),
        (6.0, "lift", 0.0),
        (6.5, "lift", -1.0),
        (8.0, "lift", -1.0),
        (8.5, "lift", 0.0),
    )
)
"""The content of tests/data/installation.csv: Fig. 5's Move, Slide, Lift."""

PROFILES: list[Profile] = [
    Constant(mode="move", alpha=0.4),
    Ramp(mode="lift", t_start=0.5, t_end=1.5, alpha_end=-0.8),
    Ramp(mode="slide", t_start=0.0, t_end=0.3, alpha_start=0.2, alpha_end=1.0),
    Step(mode="lift", t_step=1.0, alpha_after=1.0),
    Step(mode="move", t_step=0.25, alpha_before=-0.5, alpha_after=0.5),
    PiecewiseLinear(mode="slide", points=((0.1, 0.0), (0.7, 0.9), (1.3, 0.3), (2.0, -0.1))),
    PiecewiseLinear(mode="move", points=((1.0, 0.5),)),
    FIG5,
]


def _ids(p: Profile) -> str:
    return type(p).__name__


# ---- the profile kinds ----------------------------------------------------------------------------------------


def test_constant() -> None:
    p = Constant(mode="Lift", alpha=-0.25)
    assert p.mode == "lift" and p.modes == ("lift",)
    modes, alpha = p.sample(np.array([0.0, 1.0, 100.0]))
    assert modes.tolist() == [MODES.index("lift")] * 3
    assert alpha.tolist() == [-0.25] * 3
    assert p.at(-3.0) == ("lift", -0.25)


def test_ramp() -> None:
    p = Ramp(mode="move", t_start=1.0, t_end=3.0, alpha_start=0.2, alpha_end=1.0)
    _, alpha = p.sample([0.0, 1.0, 2.0, 3.0, 4.0])
    assert alpha.tolist() == pytest.approx([0.2, 0.2, 0.6, 1.0, 1.0], abs=1e-15)
    assert p.at(3.0) == ("move", 1.0)  # the end value exactly
    assert Ramp(mode="lift", t_start=0.0, t_end=1.0, alpha_end=1.0).at(0.25) == ("lift", 0.25)


def test_step() -> None:
    p = Step(mode="slide", t_step=0.5, alpha_after=-1.0)
    _, alpha = p.sample([0.0, 0.49, 0.5, 2.0])
    assert alpha.tolist() == [0.0, 0.0, -1.0, -1.0]
    assert p.at(0.5) == ("slide", -1.0)
    assert Step(mode="move", t_step=0.0, alpha_before=0.3, alpha_after=0.7).at(-1.0) == ("move", 0.3)


def test_piecewise_linear() -> None:
    p = PiecewiseLinear(mode="lift", points=[[1.0, 0.0], [2.0, 1.0], [4.0, -1.0]])
    assert p.points == ((1.0, 0.0), (2.0, 1.0), (4.0, -1.0))  # lists become tuples: immutable and hashable
    _, alpha = p.sample([0.0, 1.0, 1.5, 2.0, 3.0, 3.5, 4.0, 9.0])
    assert alpha.tolist() == pytest.approx([0.0, 0.0, 0.5, 1.0, 0.0, -0.5, -1.0, -1.0], abs=1e-15)
    single = PiecewiseLinear(mode="move", points=((2.0, 0.5),))
    assert single.sample([0.0, 5.0])[1].tolist() == [0.5, 0.5]


def test_schedule_modes_and_switches() -> None:
    assert FIG5.modes == ("move", "slide", "lift")
    assert FIG5.switch_times == (3.0, 6.0)
    assert FIG5.at(2.99)[0] == "move"
    assert FIG5.at(3.0) == ("slide", 0.0)  # the switch happens at the first point of the new mode, at rest
    assert FIG5.at(-1.0) == ("move", 0.0)
    assert FIG5.at(100.0) == ("lift", 0.0)
    assert FIG5.at(1.0) == ("move", 1.0)
    assert FIG5.at(4.0) == ("slide", -0.5)
    assert FIG5.at(7.0) == ("lift", -1.0)


@pytest.mark.parametrize("profile", PROFILES, ids=_ids)
def test_vectorised_sample_equals_scalar_at(profile: Profile) -> None:
    rng = np.random.default_rng(7)
    breaks = [p[0] for p in getattr(profile, "points", ())]
    times = np.sort(np.concatenate([rng.uniform(-1.0, 10.0, 500), np.arange(0.0, 9.0, 0.001), breaks]))
    modes, alpha = profile.sample(times)
    assert modes.dtype.kind == "i" and alpha.dtype == np.float64
    assert modes.shape == alpha.shape == times.shape
    scalar = [profile.at(float(t)) for t in times]
    assert [MODES[m] for m in modes] == [m for m, _ in scalar]
    assert np.array_equal(alpha, np.array([a for _, a in scalar]))  # bit for bit
    assert np.all(np.abs(alpha) <= 1.0)


@pytest.mark.parametrize("profile", PROFILES, ids=_ids)
def test_profiles_are_immutable_and_hashable(profile: Profile) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        profile.mode = "move"  # type: ignore[misc]
    assert hash(profile) == hash(dataclasses.replace(profile))
    assert profile == dataclasses.replace(profile)


def test_profile_kinds_table() -> None:
    assert set(PROFILE_KINDS) == {"constant", "ramp", "step", "piecewise_linear", "schedule"}
    assert all(issubclass(c, Profile) for c in PROFILE_KINDS.values())


# ---- segments -------------------------------------------------------------------------------------------------


def test_segments_of_a_single_mode_profile() -> None:
    times = np.linspace(0.0, 2.0, 201)
    (seg,) = Ramp(mode="lift", t_start=0.0, t_end=1.0, alpha_end=1.0).segments(times)
    assert seg == Segment(0, "lift", 0, 201, 0.0, 2.0)
    assert seg.mode_index == MODES.index("lift") and seg.slice == slice(0, 201)


def test_segments_split_at_mode_switches() -> None:
    times = np.arange(0, 901) * 0.01
    segs = FIG5.segments(times)
    assert [s.mode for s in segs] == ["move", "slide", "lift"]
    assert [s.index for s in segs] == [0, 1, 2]
    assert segs[0].start == 0 and segs[-1].stop == len(times)
    for a, b in itertools.pairwise(segs):
        assert a.stop == b.start
    modes, alpha = FIG5.sample(times)
    for s in segs:
        assert np.all(modes[s.slice] == s.mode_index)
        assert s.t_start == times[s.start] and s.t_end == times[s.stop - 1]
        assert alpha[s.start] == 0.0  # each primitive starts at rest
    assert segs[1].t_start == pytest.approx(3.0) and segs[2].t_start == pytest.approx(6.0)
    assert FIG5.segments([]) == ()


def test_sample_times_are_checked() -> None:
    p = Constant(mode="move", alpha=0.0)
    with pytest.raises(ValueError, match="finite"):
        p.sample([0.0, math.nan])
    with pytest.raises(ValueError, match="1-D"):
        p.sample(np.zeros((2, 2)))


# ---- validation of the profiles -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Constant(mode="move", alpha=1.5), r"Constant: alpha = 1.5 is outside \[-1, 1\]"),
        (lambda: Constant(mode="move", alpha=math.nan), r"Constant: alpha is NaN"),
        (lambda: Constant(mode="move", alpha="x"), r"alpha = 'x' is not a number"),
        (lambda: Constant(mode="move", alpha=True), r"alpha = True must be a number"),
        (lambda: Constant(mode="hover", alpha=0.0), r"Constant: mode: unknown mode 'hover'; expected one of move"),
        (lambda: Ramp(mode="lift", t_start=1.0, t_end=1.0, alpha_end=1.0), r"t_end = 1.0 must be after t_start"),
        (lambda: Ramp(mode="lift", t_start=0.0, t_end=1.0, alpha_end=-1.01), r"alpha_end = -1.01 is outside"),
        (lambda: Ramp(mode="lift", t_start=math.nan, t_end=1.0, alpha_end=1.0), r"t_start is NaN"),
        (lambda: Step(mode="lift", t_step=math.inf, alpha_after=1.0), r"t_step = inf must be finite"),
        (lambda: Step(mode="lift", t_step=0.0, alpha_before=2.0, alpha_after=1.0), r"alpha_before = 2.0"),
        (lambda: PiecewiseLinear(mode="move", points=()), r"PiecewiseLinear: points: no points"),
        (lambda: PiecewiseLinear(mode="move", points=((0.0, 0.0), (0.0, 1.0))), r"points\[1\]: time 0.0 does not"),
        (lambda: PiecewiseLinear(mode="move", points=((1.0, 0.0), (0.5, 1.0))), r"does not increase"),
        (lambda: PiecewiseLinear(mode="move", points=((0.0, math.nan),)), r"points\[0\]: alpha is NaN"),
        (lambda: PiecewiseLinear(mode="move", points=((0.0,),)), r"points\[0\] = \(0.0,\) must be a pair"),
        (lambda: PiecewiseLinear(mode="move", points=5), r"must be a list of"),
        (lambda: Schedule(points=((0.0, "move", 0.0), (1.0, "fly", 0.0))), r"points\[1\]: unknown mode 'fly'"),
        (lambda: Schedule(points=((0.0, "move", 0.0), (1.0, "move"))), r"points\[1\] .* must be a triple"),
        (
            lambda: Schedule(points=((0.0, "move", 0.5), (1.0, "lift", 0.2))),
            r"points\[1\]: mode switch from move to lift at t = 1.0 while alpha = 0.2; a switch must happen at rest",
        ),
    ],
)
def test_profile_validation(make, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make()


def test_mode_index() -> None:
    assert [mode_index(m) for m in ("Move", " slide ", "LIFT")] == [0, 1, 2]
    with pytest.raises(ValueError, match="unknown mode 'jump'"):
        mode_index("jump")


# ---- speed knob and joystick ----------------------------------------------------------------------------------


def test_speed_knob() -> None:
    knob = SpeedKnob(move=0.1, lift=1)
    assert knob["Move"] == 0.1 and knob["lift"] == 1.0 and isinstance(knob.lift, float)
    assert np.array_equal(knob.as_array(), np.array([0.1, math.nan, 1.0]), equal_nan=True)
    with pytest.raises(ValueError, match="no s_bar set for mode slide"):
        knob["slide"]
    for bad in (0.0, -1.0, math.inf, math.nan, True, "1"):
        with pytest.raises(ValueError, match=r"s_bar\.slide = .* must be a positive number \(rad/s\)"):
            SpeedKnob(slide=bad)  # type: ignore[arg-type]


def test_joystick_path_speed() -> None:
    stick = Joystick(FIG5, SpeedKnob(move=0.05, slide=0.2, lift=0.1))
    times = np.arange(0, 901) * 0.01
    modes, alpha = stick.sample(times)
    sd = stick.path_speed(times)
    assert np.array_equal(sd, alpha * np.array([0.05, 0.2, 0.1])[modes])
    assert np.array_equal(sd, np.array([stick.path_speed_at(float(t)) for t in times]))
    assert stick.path_speed_at(1.0) == 0.05 and stick.path_speed_at(4.0) == -0.1 and stick.path_speed_at(7.0) == -0.1
    assert stick.at(4.0) == FIG5.at(4.0) and stick.modes == FIG5.modes
    assert stick.segments(times) == FIG5.segments(times)


def test_joystick_needs_s_bar_for_every_mode_used() -> None:
    with pytest.raises(ValueError, match="the profile selects move, slide but s_bar has no value for them"):
        Joystick(FIG5, SpeedKnob(lift=0.1))
    with pytest.raises(ValueError, match="not a joystick profile"):
        Joystick("ramp", SpeedKnob(lift=0.1))  # type: ignore[arg-type]


# ---- CSV files ------------------------------------------------------------------------------------------------


def test_read_csv_fig5() -> None:
    schedule = read_csv(INSTALLATION)
    assert schedule == FIG5
    assert schedule.source == str(INSTALLATION)
    assert [s.mode for s in schedule.segments(np.arange(0, 901) * 0.01)] == ["move", "slide", "lift"]


def test_csv_round_trip(tmp_path: Path) -> None:
    odd = Schedule(
        points=((0.0, "lift", 0.0), (0.1, "lift", 1 / 3), (0.7, "lift", 0.0), (0.9, "move", 0.0), (1.3, "move", -0.7))
    )
    for schedule in (FIG5, odd):
        path = tmp_path / "round.csv"
        write_csv(schedule, path)
        again = read_csv(path)
        assert again == schedule and again.points == schedule.points
        times = np.linspace(-1.0, 10.0, 1101)
        assert all(np.array_equal(a, b) for a, b in zip(again.sample(times), schedule.sample(times), strict=True))


def test_csv_header_in_any_order_comments_and_blank_lines(tmp_path: Path) -> None:
    path = tmp_path / "order.csv"
    path.write_text("# comment\n\n Alpha , TIME,Mode\n0.0,0.0,Move\n\n# more\n1.0,1.0,move\n0.0,2.0,SLIDE\n")
    assert read_csv(path) == Schedule(points=((0.0, "move", 0.0), (1.0, "move", 1.0), (2.0, "slide", 0.0)))


def _bad_csv(tmp_path: Path, text: str, message: str) -> str:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        read_csv(path)
    text = str(info.value)
    assert str(path) in text  # every message names the file
    return text


HEAD = "time,mode,alpha\n"


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("0,move,0\n0.5,move,1.5\n", r"line 3: alpha = 1.5 is outside \[-1, 1\]"),
        ("0,move,0\n0.5,move,-2\n", r"line 3: alpha = -2.0 is outside"),
        ("0,move,nan\n", r"line 2: alpha is NaN"),
        ("nan,move,0\n", r"line 2: time is NaN"),
        ("0,move,abc\n", r"line 2: alpha = 'abc' is not a number"),
        ("zero,move,0\n", r"line 2: time = 'zero' is not a number"),
        ("0,move,0\n1,move,0.5\n1,move,0.2\n", r"line 4: time 1.0 does not increase \(previous point at 1.0\)"),
        ("0,move,0\n2,move,0.5\n1,move,0.2\n", r"line 4: time 1.0 does not increase"),
        ("0,move,0\n1,hover,0\n", r"line 3: unknown mode 'hover'; expected one of move, slide, lift"),
        (
            "0,move,0\n1,move,1\n2,slide,0.5\n",
            r"line 4: mode switch from move to slide at t = 2.0 while alpha = 0.5; a switch must happen at rest",
        ),
        ("0,move,0\n1,move\n", r"line 3: 2 fields '1,move', expected 3 \(time,mode,alpha\)"),
        ("0,move,0,9\n", r"line 2: 4 fields"),
    ],
)
def test_csv_validation(tmp_path: Path, body: str, message: str) -> None:
    _bad_csv(tmp_path, HEAD + body, message)


def test_csv_switch_error_names_the_time(tmp_path: Path) -> None:
    text = _bad_csv(tmp_path, HEAD + "0,lift,0\n1.25,lift,-1\n2.5,move,-0.5\n", "mode switch")
    assert "t = 2.5" in text and "alpha = -0.5" in text and "line 4" in text


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", r"the file is empty"),
        ("\n\n# only a comment\n", r"the file is empty"),
        (HEAD, r"header but no data rows"),
        ("0,move,0\n1,move,1\n", r"line 1: unknown column '0' in the header"),
        ("time,mode\n0,move\n", r"line 1: the header 'time,mode' must name the column 'alpha' exactly once"),
        ("time,mode,alpha,alpha\n", r"must name the column 'alpha' exactly once"),
        ("time,mode,speed\n", r"unknown column 'speed'"),
    ],
)
def test_csv_file_structure(tmp_path: Path, text: str, message: str) -> None:
    _bad_csv(tmp_path, text, message)


def test_csv_errors_name_the_line_of_the_value(tmp_path: Path) -> None:
    text = _bad_csv(tmp_path, "# header follows\n" + HEAD + "0,move,0\n\n0.5,move,7\n", "outside")
    assert re.search(r"bad\.csv line 5: alpha = 7\.0", text)
