"""The run plot (harness.plots) on short real runs: it draws what moves against its reference, keeps readable
scales and units, labels every limit, and writes its PNG atomically."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from fmpy.model_description import ModelDescription
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from PIL import Image

from harness.joystick import MODES
from harness.master import COLUMNS, Control, Recording, run_scenario, scenario_inputs, simulate
from harness.plant import Plant, start_values
from harness.plots import _saturated_spans, draw_run, plot_run
from harness.scenario import Scenario, shipped

Run = tuple[Recording, ModelDescription]


@pytest.fixture(scope="module")
def move() -> Run:
    """The shipped abrupt Move (stick on, released, reversed, released), in which joint 1 saturates under the
    default rule, and its model description (the smooth move.toml no longer saturates: the default holds its path
    accelerations to what the loops' swing leaves each joint)."""
    scenario = Scenario.load(shipped("move_abrupt"))
    return run_scenario(scenario), scenario.resolved_model_description()


@pytest.fixture(scope="module")
def move_fig(move: Run) -> Figure:
    fig = draw_run(*move)
    fig.canvas.draw()
    return fig


def _axis(fig: Figure, title_start: str) -> Axes:
    """The one axis whose title starts so."""
    found = [a for a in fig.axes if a.get_title().startswith(title_start)]
    assert len(found) == 1, [a.get_title() for a in fig.axes]
    return found[0]


def _lines_equal(fig: Figure, values: np.ndarray) -> list[Line2D]:
    return [ln for a in fig.axes for ln in a.get_lines() if np.array_equal(ln.get_ydata(), values)]


def _legend_texts(fig: Figure) -> list[str]:
    return [t.get_text() for a in fig.axes if a.get_legend() for t in a.get_legend().get_texts()]


def test_move_draws_x_against_x_ref(move: Run, move_fig: Figure) -> None:
    rec, _ = move
    assert np.ptp(rec["x"]) > 0.01, "the run should move x"
    (x,) = _lines_equal(move_fig, rec["x"])
    (x_ref,) = _lines_equal(move_fig, rec["x_ref"])
    assert x.axes is x_ref.axes
    assert x.axes.get_ylabel() == "x [m]"
    assert "Move" in x.axes.get_title()
    (theta,) = _lines_equal(move_fig, rec["theta"])
    assert theta.axes.get_ylabel() == "theta [rad]" and theta.axes is not x.axes


@pytest.mark.parametrize(("name", "drawn", "not_drawn"), [("lift", "y", "x"), ("slide", "y", "x")])
def test_a_primitive_draws_the_position_it_moves(name: str, drawn: str, not_drawn: str) -> None:
    scenario = Scenario.load(shipped(name)).with_overrides(duration=0.2)
    rec = run_scenario(scenario)
    fig = draw_run(rec, scenario.resolved_model_description())
    (line,) = _lines_equal(fig, rec[drawn])
    assert line.axes.get_ylabel() == f"{drawn} [m]" and name.capitalize() in line.axes.get_title()
    assert len(_lines_equal(fig, rec[f"{drawn}_ref"])) == 1
    assert not _lines_equal(fig, rec[not_drawn])
    (theta,) = _lines_equal(fig, rec["theta"])
    assert theta.axes.get_title().startswith("theta against" if name == "slide" else "theta held (no Slide)")


def test_no_axis_uses_offset_notation(move_fig: Figure) -> None:
    for a in move_fig.axes:
        assert a.yaxis.get_major_formatter().get_offset() == "", a.get_title() or a.get_ylabel()
        assert a.xaxis.get_major_formatter().get_offset() == "", a.get_title() or a.get_ylabel()


def test_no_offset_even_for_a_large_coordinate_that_barely_moves(move: Run) -> None:
    """At 11.38 m +- 10 um matplotlib's default would label the ticks as offsets from "+1.138e1"."""
    rec, md = move
    barely = copy.copy(rec)
    barely.data = rec.data.copy()
    ramp = np.linspace(0.0, 1.0, len(rec))
    barely.data[:, COLUMNS.index("x_ref")] = 11.3827 + 1e-5 * ramp
    barely.data[:, COLUMNS.index("x")] = 11.3827 + 1e-5 * ramp**2
    fig = draw_run(barely, md)
    fig.canvas.draw()
    for a in fig.axes:
        assert a.yaxis.get_major_formatter().get_offset() == "", a.get_ylabel()
    (x,) = _lines_equal(fig, barely["x"])
    assert all(t.get_text().startswith("11.38") for t in x.axes.get_yticklabels() if t.get_text())


def test_joint_axes_have_one_unit_each_and_labelled_limits(move: Run, move_fig: Figure) -> None:
    rec, md = move
    p = start_values(md)
    assert not any("rad, m" in a.get_ylabel() for a in move_fig.axes)
    for i, unit in ((1, "rad"), (2, "m"), (3, "rad")):
        (q,) = _lines_equal(move_fig, rec[f"q{i}"])
        assert q.axes.get_ylabel().endswith(f"[{unit}]")
        levels = {float(ln.get_ydata()[0]) for ln in q.axes.get_lines() if ln.get_color() == q.get_color()}
        assert {p[f"q_min[{i}]"], p[f"q_max[{i}]"]} <= levels
    assert _lines_equal(move_fig, rec["q1"])[0].axes is _lines_equal(move_fig, rec["q3"])[0].axes
    assert _lines_equal(move_fig, rec["q1"])[0].axes is not _lines_equal(move_fig, rec["q2"])[0].axes
    texts = _legend_texts(move_fig)
    assert all(texts.count(f"q{i} limits") == 1 for i in (1, 2, 3)), texts


def test_effort_is_relative_to_its_bound_and_saturation_is_shaded(move: Run, move_fig: Figure) -> None:
    rec, md = move
    p = start_values(md)
    ax = _axis(move_fig, "applied effort")
    sat = rec["sat1"] == 1.0
    assert sat.any(), "joint 1 should saturate on the shipped abrupt Move"
    (rel,) = [ln for ln in ax.get_lines() if ln.get_label() == "tau1 / bound"]
    y = np.asarray(rel.get_ydata())
    np.testing.assert_allclose(y[rec["tau1"] >= 0], (rec["tau1"] / p["tau_max[1]"])[rec["tau1"] >= 0])
    np.testing.assert_allclose(np.abs(y[sat]), 1.0, atol=1e-9)
    assert np.all(np.abs(y) <= 1.0 + 1e-9)
    bounds = {float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_color() == "red"}
    assert bounds == {1.0, -1.0}
    (shade,) = [c for c in ax.collections if c.get_label() == "tau1 saturated"]
    widths = sum(np.ptp(path.vertices[:, 0]) for path in shade.get_paths())
    assert widths == pytest.approx(np.count_nonzero(sat) * (rec["t"][1] - rec["t"][0]))
    assert "tau1 saturated" in _legend_texts(move_fig)


def test_a_single_saturated_step_gets_one_steps_width() -> None:
    t = np.arange(6) * 0.1
    assert _saturated_spans(t, np.array([0, 1, 0, 0, 1, 1])) == [
        (pytest.approx(0.1), pytest.approx(0.1)),
        (pytest.approx(0.4), pytest.approx(0.2)),
    ]
    assert _saturated_spans(t, np.zeros(6)) == []


def _with_deviation(rec: Recording, deviation: np.ndarray) -> Recording:
    out = copy.copy(rec)
    out.deviation = deviation
    return out


def _limit_lines(ax: Axes) -> list[Line2D]:
    return [ln for ln in ax.get_lines() if np.all(np.asarray(ln.get_ydata()) == 1.5)]


def test_a_tiny_deviation_keeps_its_scale_and_states_the_limit(move: Run) -> None:
    rec, md = move
    tiny = 4e-5 * rec.deviation / rec.deviation.max()
    ax = _axis(draw_run(_with_deviation(rec, tiny), md), "path deviation")
    assert ax.get_ylim()[1] == pytest.approx(1.2 * 0.04)
    assert not _limit_lines(ax)
    assert "max 0.04 mm" in ax.get_title() and "1.5 mm" in ax.get_title() and "off scale" in ax.get_title()


def test_a_large_deviation_is_drawn_with_the_limit_line(move: Run) -> None:
    rec, md = move
    large = np.linspace(0.0, 2e-3, len(rec))
    ax = _axis(draw_run(_with_deviation(rec, large), md), "path deviation")
    assert len(_limit_lines(ax)) == 1
    assert ax.get_ylim()[1] >= 2.0
    assert "off scale" not in ax.get_title()
    assert "limit 1.5 mm" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_a_zero_deviation_still_has_a_scale(move: Run) -> None:
    rec, md = move
    ax = _axis(draw_run(_with_deviation(rec, np.zeros(len(rec))), md), "path deviation")
    assert 0.0 < ax.get_ylim()[1] < 1.5


def test_lift_then_move_draws_x_and_y_on_twin_axes() -> None:
    lift = Scenario.load(shipped("lift"))
    parameters, control, _, _ = scenario_inputs(lift)
    control = Control(control.rule, {"lift": 1.0, "move": 0.5}, control.P, control.gains)
    modes = np.full(1200, MODES.index("lift"))
    modes[500:] = MODES.index("move")
    with Plant(parameters=parameters) as plant:
        rec = simulate(plant, control, modes, np.full(1200, 0.3), lift.step)
    fig = draw_run(rec, lift.resolved_model_description())
    fig.canvas.draw()
    (x,) = _lines_equal(fig, rec["x"])
    (y,) = _lines_equal(fig, rec["y"])
    assert x.axes is not y.axes and x.axes.bbox.bounds == y.axes.bbox.bounds
    assert (x.axes.get_ylabel(), y.axes.get_ylabel()) == ("x [m]", "y [m]")
    assert "Lift, Move" in x.axes.get_title()
    legends = [a.get_legend() for a in (x.axes, y.axes) if a.get_legend()]
    assert len(legends) == 1, "one legend for the twin axes, not two covering each other"
    assert {"x", "x_ref", "y", "y_ref"} <= {t.get_text() for t in legends[0].get_texts()}
    for a in fig.axes:
        assert a.yaxis.get_major_formatter().get_offset() == ""


def test_plot_run_writes_a_png_and_no_temporary_file(move: Run, tmp_path: Path) -> None:
    path = tmp_path / "move.png"
    plot_run(*move, path, title="move: adaptive")
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (1170, 900)
    assert [p.name for p in tmp_path.iterdir()] == ["move.png"]


def test_a_failed_save_leaves_the_old_plot_and_no_temporary_file(
    move: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "move.png"
    path.write_bytes(b"the previous plot")

    def half_written(self: Figure, fname: Path, **kwargs: object) -> None:
        Path(fname).write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", half_written)
    with pytest.raises(KeyboardInterrupt):
        plot_run(*move, path)
    assert path.read_bytes() == b"the previous plot"
    assert [p.name for p in tmp_path.iterdir()] == ["move.png"]
