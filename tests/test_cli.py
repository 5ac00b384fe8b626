"""The wallmo command: run, compare and demo write what they promise and refuse bad input clearly."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from harness.cli import main as wallmo
from harness.generators import GENERATORS


def test_run_writes_csv_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert wallmo(["run", "lift", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "PASS" in out and "target reached after" in out
    rows = list(csv.DictReader((tmp_path / "lift_adaptive.csv").open()))
    assert len(rows) == 20000
    assert max(float(r["deviation"]) for r in rows) < 1.5e-3
    assert (tmp_path / "lift_adaptive.png").stat().st_size > 10_000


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
    assert "no such parameter" in capsys.readouterr().err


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
