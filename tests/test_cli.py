"""The wallmo command: run, compare and demo write what they promise and refuse bad input clearly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.cli import main as wallmo
from harness.generators import GENERATORS
from harness.master import read_csv


def test_run_writes_csv_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert wallmo(["run", "lift", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "PASS" in out and "target reached after" in out
    columns = read_csv(tmp_path / "lift_adaptive_fmi2.csv")
    assert len(columns["t"]) == 20001 and columns["t"][-1] == pytest.approx(1.0, rel=1e-12)
    assert max(columns["deviation"]) < 1.5e-3
    assert (tmp_path / "lift_adaptive_fmi2.png").stat().st_size > 10_000
    assert not list(tmp_path.glob("*.part*"))


def test_run_overrides_step_duration_gains_and_thins_the_csv(tmp_path: Path) -> None:
    """--gains, --step and --duration replace the scenario's; --every 10 keeps every 10th step and the end."""
    from harness.scenario import shipped

    gains = shipped("lift_1ms").parent / "gains" / "tuned_1ms.toml"
    argv = ["run", "lift", "--gains", str(gains), "--step", "1e-3", "--duration", "0.5", "--every", "10"]
    wallmo([*argv, "--out", str(tmp_path), "--quiet"])
    columns = read_csv(tmp_path / "lift_adaptive_fmi2.csv")
    np.testing.assert_allclose(columns["t"], [*np.arange(0, 500, 10) * 1e-3, 0.5], rtol=0, atol=1e-12)


def test_fmi_versions_write_separate_files(tmp_path: Path) -> None:
    for v in ("2", "3"):
        wallmo(["run", "lift", "--duration", "0.05", "--fmi-version", v, "--out", str(tmp_path), "--quiet"])
    assert {p.name for p in tmp_path.glob("*.csv")} == {"lift_adaptive_fmi2.csv", "lift_adaptive_fmi3.csv"}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "lift", "--set", "nonexistent=1"], "--set nonexistent=1: the FMU has no parameter 'nonexistent'"),
        (["run", "lift", "--set", "m_paylod=1"], "no parameter 'm_paylod' (did you mean 'm_payload'?)"),
        (["run", "lift", "--set", "q_start=1"], "it is an array: set one element, q_start[1], q_start[2], q_start[3]"),
        (["run", "lift", "--set", "q[1]=1"], "--set q[1]=1: q[1] is an output of the FMU, not a parameter"),
        (["run", "lift", "--set", "lc3=0.5"],
         "--set lc3=0.5: lc3 is a calculatedParameter of the FMU, not a parameter (lc3: Centre of mass of link 3 "
         "along y3: 2 h3/3 + lc3_offset (Table 4: 2 h3/3))"),
        (["run", "lift", "--set", "q_start[1]=0.5"], "the scenario sets the start in its [start] table"),
        (["run", "lift", "--set", "m_payload=-5"],
         "--set m_payload=-5: -5 is outside the FMU's range [0, 130] kg (m_payload: Mass of the glass panel carried "
         "by link 3, 0 to 130 kg)"),
        (["compare", "lift", "--set", "m_payload=131"], "--set m_payload=131: 131 is outside the FMU's range"),
        # An open end of a range is known to the FMU only: its own check names it.
        (["run", "lift", "--set", "tau_max[1]=0"],
         "--set tau_max[1]=0: the FMU refuses it: tau_max[1] = 0 is outside its range (0.0, 1.0e5] N.m"),
        (["run", "lift", "--set", "g=1e6"], "--set g=1e+06: 1e+06 is outside the FMU's range [0, 20] m/s2"),
        (["run", "lift", "--set", "m_payload=nan"], "--set m_payload=nan: the value must be a finite number"),
        (["run", "lift", "--gains", "no_such_gains.toml"], "--gains no_such_gains.toml: no such file"),
        (["run", "lift", "--step", "3e-5"], "--step 3e-05: the duration 1 s is not a whole number of steps of 3e-05 s"),
        (["fmu", "export", "no_such_folder/x.fmu"], "fmu export no_such_folder/x.fmu: no such folder no_such_folder"),
        (["fmu", "export", "no_such_folder/"], "fmu export no_such_folder/: no such folder"),
        (["fmu", "export", "arm.zip"], "give a file name ending in .fmu, or an existing folder"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_naming_what_was_typed(
    argv: list[str], message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert wallmo([*argv]) == 1
    err = capsys.readouterr().err
    assert err == f"wallmo: {err.removeprefix('wallmo: ')}" and err.count("\n") == 1
    assert message in err
    assert "site-packages" not in err and "Traceback" not in err
    assert not list(tmp_path.iterdir()), "a refused command writes nothing"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "lift", "--step", "-1"], "argument --step: must be positive, got '-1'"),
        (["run", "lift", "--every", "0"], "argument --every: must be at least 1, got '0'"),
        (["margins", "--step", "-1"], "argument --step: must be positive, got '-1'"),
        (["tune", "--step", "0"], "argument --step: must be positive, got '0'"),
        (["margins", "--pm", "nan"], "argument --pm: expected a finite number, got 'nan'"),
        (["tune", "--gm", "-5"], "argument --gm: must be above 0 dB, got '-5'"),
        (["sweep", "smoke", "--workers", "0"], "argument --workers: must be at least 1, got '0'"),
    ],
)
def test_bad_option_values_are_usage_errors(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        wallmo(argv)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_version_and_plain_help(capsys: pytest.CaptureFixture[str]) -> None:
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exit_:
        wallmo(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"wallmo {version('wallmo')}"
    with pytest.raises(SystemExit):
        wallmo(["--help"])
    text = capsys.readouterr().out
    assert "``" not in text and ":func:" not in text
    for code in ("0", "1", "2", "3", "130"):
        assert f"\n  {code} " in text, f"exit code {code} is explained in the help"


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    from harness.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="no parameter 'nonexistent'"):
        wallmo(["--debug", "run", "lift", "--set", "nonexistent=1"])


def test_ctrl_c_keeps_finished_files_and_leaves_no_partial_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Ctrl-C while the plot is drawn: the CSV written before it is kept whole, no PNG or partial file exists."""
    import harness.plots

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(harness.plots, "plot_run", interrupted)
    assert wallmo(["run", "lift", "--duration", "0.05", "--out", str(tmp_path), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert f"interrupted; kept {tmp_path / 'lift_adaptive_fmi2.csv'}; no partial file left" in err
    assert [p.name for p in tmp_path.iterdir()] == ["lift_adaptive_fmi2.csv"]
    assert len(read_csv(tmp_path / "lift_adaptive_fmi2.csv")["t"]) == 1001


def test_ctrl_c_while_the_csv_is_written_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import harness.master

    calls = {"n": 0}
    real = harness.master.csv.writer

    class Interrupting:
        def __init__(self, f: object) -> None:
            self.w = real(f)

        def writerow(self, row: list[str]) -> None:
            calls["n"] += 1
            if calls["n"] == 500:
                raise KeyboardInterrupt
            self.w.writerow(row)

    monkeypatch.setattr(harness.master.csv, "writer", Interrupting)
    assert wallmo(["run", "lift", "--duration", "0.05", "--out", str(tmp_path), "--quiet"]) == 130
    assert not list(tmp_path.iterdir())


def test_compare_prints_a_row_per_generator(capsys: pytest.CaptureFixture[str]) -> None:
    assert wallmo(["compare", "lift"]) == 0
    table = capsys.readouterr().out.splitlines()
    rows = {line.split("|")[1].strip(): float(line.split("|")[2]) for line in table[2:]}
    assert set(rows) == set(GENERATORS)
    assert rows["nominal"] > 5.0 > 1.5 > max(rows["repaired"], rows["edge"], rows["adaptive"])


def test_unknown_scenario_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert wallmo(["run", "no_such_scenario"]) == 1
    assert "no such file or shipped scenario" in capsys.readouterr().err


@pytest.mark.parametrize("payload", [0.0, 40.0, 90.0, 130.0])
def test_unknown_payload_needs_no_controller_change(payload: float) -> None:
    """The glass mass changed in the FMU only: the saturation-aware run stays on the path and reaches the target
    (acceptance of the controller issue; the figures are in the README)."""
    from harness.cli import _scenario
    from harness.master import run_scenario

    scenario = _scenario("lift_payload", [f"m_payload={payload}"])
    rec = run_scenario(scenario)
    assert rec.deviation.max() < 1.5e-3
    assert rec["s"][-1] == pytest.approx(scenario.target(0), abs=5e-4)


def test_set_refuses_bad_pairs(capsys: pytest.CaptureFixture[str]) -> None:
    assert wallmo(["compare", "lift", "--set", "m_payload=heavy"]) == 1
    assert "expected NAME=NUMBER" in capsys.readouterr().err
    assert wallmo(["compare", "lift", "--set", "no_such_parameter=1"]) == 1
    assert "no parameter 'no_such_parameter'" in capsys.readouterr().err


def test_three_step_installation_of_fig5() -> None:
    """Move, Slide, Lift in sequence (mode switches at rest): each primitive starts where the last one left the
    tool, stays on its path and reaches its target; the panel ends vertical."""
    from harness.cli import _scenario
    from harness.master import run_scenario

    scenario = _scenario("installation")
    rec = run_scenario(scenario)
    assert [seg.mode for seg in rec.segments] == ["move", "slide", "lift"]
    for k, seg in enumerate(rec.segments):
        assert rec["s"][seg.stop - 1] == pytest.approx(scenario.target(k), abs=5e-4)
        assert rec.segments[k].primitive.xe0 == pytest.approx(
            (rec["x"][seg.start], rec["y"][seg.start], rec["theta"][seg.start]), abs=1e-12
        )
    assert rec.deviation.max() < 1.5e-3
    assert rec["theta"][-1] == pytest.approx(0.0, abs=1e-3)


def test_realtime_pace_follows_the_wall_clock() -> None:
    """With the real-time pace on, a 1 s scenario takes at least 1 s of wall time (it runs ~7x faster without)."""
    import time

    from harness.cli import _scenario
    from harness.master import run_scenario

    t0 = time.perf_counter()
    run_scenario(_scenario("lift"), realtime=True)
    assert time.perf_counter() - t0 >= 0.99
