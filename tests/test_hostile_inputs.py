"""Hostile, extreme and careless inputs: each is refused with one line that names it (exit 1, or 2 for a bad option
value), before any work and without writing anything; or it runs with an honest verdict."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import pytest

from harness.cli import main as wallmo
from harness.files import MAX_INPUT_BYTES, read_text
from harness.scenario import MAX_STEPS, Scenario, ScenarioError, shipped

LIFT = shipped("lift").read_text()


def _scenario(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _refused(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> str:
    """Run ``wallmo argv`` in an empty folder: exit 1, one line on stderr, no traceback, nothing written."""
    out = tmp_path / "work"
    out.mkdir()
    monkeypatch.chdir(out)
    assert wallmo(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("wallmo: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert not list(out.iterdir()), "a refused command writes nothing"
    return err


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('name = "lift"', 'name = "../escaped"'), "name: '../escaped': use a plain file name"),
        (('name = "lift"', 'name = "/abs"'), "use a plain file name"),
        (('name = "lift"', 'name = "a/b"'), "use a plain file name"),
        (("duration = 1.0", "duration = 1e5"),
         f"is 2e+09 steps, more than the {MAX_STEPS} a run may have (about 1.8e+03 GB"),
        (("duration = 1.0\nstep = 5e-5", "duration = 1e9\nstep = 1e-9"), "1e-09 s is too small for a duration of"),
        (("step = 5e-5", "step = 5e-324"), "5e-324 s is too small for a duration of 1.0 s"),
        (("h_int = 5e-5", "h_int = 1e-12"), "h_int = 1e-12 s makes 5e+07 integrator steps per communication step"),
        (('[parameters]', '[parameters]\n"q_start[1]" = 5.0'), "conflicts with [start]"),
    ],
)  # fmt: skip
def test_scenario_files_beyond_limits_or_escaping_are_refused(
    edit: tuple[str, str],
    message: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert edit[0] in LIFT
    path = _scenario(tmp_path, LIFT.replace(*edit))
    err = _refused(["run", str(path)], tmp_path, capsys, monkeypatch)
    assert message in err
    assert not (tmp_path / "escaped.csv").exists()


def test_q_start_from_parameters_is_checked_against_the_joint_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    text = LIFT.replace("[start]\nq = [0.6, 0.9, 0.9708]\n", "")
    # 2 rad is inside the FMU's range of q_start[1] ([-pi, pi]) but beyond joint 1's upper limit, 1.3216 rad.
    text = text.replace("[parameters]", '[parameters]\n"q_start[1]" = 2.0')
    assert "[start]" not in text
    err = _refused(["run", str(_scenario(tmp_path, text))], tmp_path, capsys, monkeypatch)
    assert "parameters: q_start: joint 1" in err


def test_force_lifts_the_step_limit(tmp_path: Path) -> None:
    text = LIFT.replace("duration = 1.0", "duration = 60.0")
    with pytest.raises(ScenarioError, match="or --force"):
        Scenario.load(_scenario(tmp_path, text))
    assert Scenario.load(_scenario(tmp_path, text), force=True).n_steps == 1_200_000


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.mkdir(), "is a folder, expected a file"),
        (lambda p: os.symlink(p, p), "cannot be read: Too many levels of symbolic links"),
        (lambda p: os.mkfifo(p), "not a regular file (a device, pipe or socket)"),
        (lambda p: p.write_bytes(b"k" * (MAX_INPUT_BYTES + 1)),
         f"more than the {MAX_INPUT_BYTES} an input file may have"),
        (lambda p: p.write_bytes(b"\xff\xfekp = [1, 1, 1]\n"), "not UTF-8 text (byte 0)"),
        (lambda p: p.write_text(""), "no gains in the file; a gains file sets at least one of kp, ki, kd"),
        (lambda p: p.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n"), "nested too deeply"),
        (lambda p: p.write_text("derivative_filter = 5e-324\n"), "must be at least 0.001 rad/s"),
    ],
)  # fmt: skip
def test_gains_files_that_are_not_gains_files(
    make: object, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    gains = tmp_path / "gains.toml"
    make(gains)  # type: ignore[operator]
    err = _refused(["run", "lift", "--gains", str(gains)], tmp_path, capsys, monkeypatch)
    assert message in err


def test_special_files_are_refused_without_reading_them() -> None:
    with pytest.raises(ValueError, match="/dev/zero: not a regular file"):
        read_text("/dev/zero")
    with pytest.raises(ValueError, match="cannot be read: File name too long"):
        read_text("x" * 5000)


def test_joystick_csv_with_a_huge_field_or_a_bom(tmp_path: Path) -> None:
    (tmp_path / "huge.csv").write_text("time,mode,alpha\n0," + "x" * 200_000 + ",0\n")
    text = LIFT.replace('profile = { kind = "ramp", mode = "lift", t_start = 0.0, t_end = 0.3, alpha_end = 1.0 }',
                        'profile = "huge.csv"')  # fmt: skip
    assert "huge.csv" in text
    with pytest.raises(ScenarioError, match=r"huge.csv line 2: not a CSV line: field larger than field limit"):
        Scenario.load(_scenario(tmp_path, text))
    (tmp_path / "bom.csv").write_bytes("\ufefftime,mode,alpha\n0,lift,0\n0.5,lift,1\n".encode())
    bom = Scenario.load(_scenario(tmp_path, text.replace("huge.csv", "bom.csv"), "bom.toml"))
    assert bom.joystick.profile.points[-1] == (0.5, "lift", 1.0)


def test_a_large_parameter_table_is_refused_at_its_first_unknown_key(tmp_path: Path) -> None:
    """100 000 unknown keys: refused at the first (the check was quadratic and took over a minute; how long it takes
    now is a benchmark's question, not a test's)."""
    keys = "".join(f"p{k} = 1.0\n" for k in range(100_000))
    path = _scenario(tmp_path, LIFT.replace("[parameters]", "[parameters]\n" + keys))
    with pytest.raises(ScenarioError, match="'p0': the FMU has no such parameter"):
        Scenario.load(path)


def test_output_folder_that_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "taken").write_text("")
    assert wallmo(["run", "lift", "--duration", "0.01", "--out", str(tmp_path / "taken"), "--quiet"]) == 1
    assert f"--out {tmp_path / 'taken'}: is a file, not a folder" in capsys.readouterr().err


def test_fmu_export_onto_the_installed_fmu_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from harness.plant import fmu_path

    assert wallmo(["fmu", "export", str(fmu_path())]) == 1
    assert "that is the installed FMU itself" in capsys.readouterr().err


def test_a_profile_after_the_run_warns(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = LIFT.replace("t_start = 0.0, t_end = 0.3", "t_start = 5.0, t_end = 5.3")
    assert "t_start = 5.0" in text
    code = wallmo(["run", str(_scenario(tmp_path, text)), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert "the joystick stays at 0 for the whole run (1 s), so the path does not move" in err
    # The arm held still and the operator asked for nothing: a pass by the verdict, now with the warning.
    assert code == 0


def test_zero_gains_fail_on_the_tracking_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With zero PID gains the arm does not move: its distance to the path line stays 0, but it ends far from its
    reference point, which the tracking error says and the verdict fails."""
    gains = tmp_path / "zero.toml"
    gains.write_text("kp = [0, 0, 0]\nki = [0, 0, 0]\nkd = [0, 0, 0]\n")
    argv = ["run", "lift", "--gains", str(gains), "--duration", "0.5", "--out", str(tmp_path), "--quiet"]
    assert wallmo(argv) == 1  # no feedback: no step at which the loop is stable
    assert "its gains do not stabilise the loop at any step" in capsys.readouterr().err
    assert wallmo([*argv, "--force"]) == 3
    assert "tracking: ends" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("parameter", "message"),
    [
        ('"qd_start[1]" = 1000.0', "'qd_start[1]': 1000 is outside the FMU's range [-10, 10] rad/s"),
        ("delta_y = 1e300", "'delta_y': 1e+300 is outside the FMU's range [0, 10] m"),
        ("a2 = -5.0", "'a2': -5 is outside the FMU's range [0, 10] m"),
        ("g = 1e6", "'g': 1e+06 is outside the FMU's range [0, 20] m/s2"),
    ],
)
def test_parameters_outside_the_fmus_ranges_are_refused_before_any_work(parameter: str, message: str) -> None:
    """The ranges are the FMU's model description's min and max: a sweep's cases are refused before any runs."""
    with pytest.raises(ScenarioError, match="parameters: " + message.replace("[", r"\[").replace("+", r"\+")):
        Scenario.loads(LIFT.replace("[parameters]", f"[parameters]\n{parameter}"), source="case")


def test_a_step_above_the_gains_stable_step_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The default gains are stable up to 5.4e-5 s (docs/tuning.md): at 1 ms the loop diverges (every joint at its
    bound and still moving after 1 s, 55 mm off the path), so the run is refused with the figure; --force runs it,
    and the verdict fails it."""
    argv = ["run", "lift", "--step", "1e-3", "--out", str(tmp_path / "o"), "--quiet"]
    assert wallmo(argv) == 1
    err = capsys.readouterr().err
    assert "--step 0.001: the step 0.001 s is above the largest stable step of its gains, 5.4e-05 s" in err
    assert not (tmp_path / "o").exists()
    assert wallmo([*argv, "--force"]) == 3
    out = capsys.readouterr().out
    assert "FAIL (off the path" in out and "still moving at the end" in out and "100 / 100 / 100 %" in out


def test_a_sweep_case_above_its_stable_step_is_refused_before_any_runs(tmp_path: Path) -> None:
    from harness.sweep.spec import check_cases, load_sweep
    from harness.tuning.stable_step import StepLimits

    path = tmp_path / "steps.toml"
    path.write_text('name = "steps"\nbase = "lift"\n[[axis]]\nkey = "step"\nvalues = [5e-5, 1e-3]\n')
    spec = load_sweep(path)
    assert len(check_cases(spec)) == 2  # parsing alone accepts both
    with pytest.raises(ScenarioError, match=r"case_00001: the step 0.001 s is above the largest stable step"):
        check_cases(spec, StepLimits())
    forced = replace(spec, force=True)  # `wallmo sweep --force`
    assert [c.index for c in check_cases(forced, StepLimits())] == [0, 1]
    assert all(c.force and c.scenario().force for c in forced.cases())
