"""The animation of a recorded run (harness.animate): the arm drawn where the FMU says the tool is, the frame count
and timing, the GIF written, saturated joints marked, and the clear refusals."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
from fmpy.model_description import ModelDescription
from matplotlib import animation
from matplotlib.colors import to_rgba
from PIL import Image

from harness.animate import (
    ARM_COLOUR,
    SATURATED_COLOUR,
    AnimationError,
    ArmScene,
    animate,
    arm_points,
    frame_rows,
    frame_times,
    panel_corners,
)
from harness.kinematics import Geometry, forward
from harness.master import run_scenario
from harness.scenario import Scenario, shipped

DURATION = 0.3
"""Length of the real run [s]: 6000 steps of the shipped Lift, into joint 1's saturation (from t = 4.5 ms)."""


@pytest.fixture(scope="module")
def lift() -> tuple[dict[str, np.ndarray], ModelDescription]:
    """The first 0.3 s of the shipped Lift run: its columns and the model description it ran with."""
    scenario = Scenario.load(shipped("lift")).with_overrides(duration=DURATION)
    return run_scenario(scenario).columns(), scenario.resolved_model_description()


@pytest.fixture
def axes():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


def synthetic(sat1: list[int]) -> dict[str, np.ndarray]:
    """A short recording at rest at the FMU's start pose, 0.1 s apart, joint 1 saturated where ``sat1`` is 1."""
    n = len(sat1)
    q = (0.6, 0.9, 0.9707963267948966)
    cols = {name: np.zeros(n) for name in ("sat2", "sat3", "deviation", "theta_ref")}
    cols["t"] = 0.1 * np.arange(n)
    cols["sat1"] = np.array(sat1, dtype=float)
    for name, v in zip(("q1", "q2", "q3"), q, strict=True):
        cols[name] = np.full(n, v)
    cols["x"] = cols["x_ref"] = np.full(n, 1.05)
    cols["y"] = cols["y_ref"] = np.full(n, 1.38)
    return cols


def expected_frames(duration: float, fps: float, speed: float) -> int:
    """fps duration / speed frames, the last one inside the run (rows at 0 .. duration - h)."""
    return math.ceil(fps * duration / speed - 1e-9)


def test_arm_ends_at_the_forward_kinematics(geom: Geometry) -> None:
    rng = np.random.default_rng(7)
    for q in rng.uniform(geom.q_min, geom.q_max, size=(200, 3)):
        pts = arm_points(geom, q)
        x, y, theta = forward(geom, q)
        assert pts.shape == (5, 2)
        np.testing.assert_allclose(pts[0], (0.0, 0.0), atol=0.0)
        np.testing.assert_allclose(pts[-1], (x, y), rtol=0.0, atol=1e-12)
        # The boom is q2 long, joint 3 a2 off it at a right angle, the panel delta_y long along theta + pi/2.
        assert np.hypot(*pts[1]) == pytest.approx(q[1], abs=1e-12)
        assert np.hypot(*(pts[2] - pts[1])) == pytest.approx(geom.a2, abs=1e-12)
        np.testing.assert_allclose(pts[4] - pts[3], geom.delta_y * np.array((-math.sin(theta), math.cos(theta))))
        corners = panel_corners(geom, q)
        assert np.hypot(*(corners[1] - corners[0])) == pytest.approx(0.012, abs=1e-12)
        assert np.hypot(*(corners[2] - corners[1])) == pytest.approx(geom.delta_y, abs=1e-12)


def test_frame_times_follow_fps_and_speed() -> None:
    h = 5e-5
    t = np.arange(20000) * h  # a 1 s run
    assert len(frame_times(t, 25.0, 1.0)) == 25
    assert len(frame_times(t, 25.0, 0.25)) == 100
    assert len(frame_times(t, 10.0, 2.0)) == 5
    assert len(frame_times(np.arange(20001) * h, 25.0, 1.0)) == 25  # with the end state's row at t = 1 s
    assert len(frame_times(np.array([2.0]), 25.0, 1.0)) == 1
    times = frame_times(t + 3.0, 25.0, 0.5)
    np.testing.assert_allclose(np.diff(times), 0.02)
    assert times[0] == 3.0
    rows = frame_rows(t, times - 3.0)
    assert np.max(np.abs(t[rows] - (times - 3.0))) <= 0.5 * h
    assert frame_rows(np.array([0.0, 1.0]), np.array([0.4, 0.5, 0.6])).tolist() == [0, 0, 1]


def test_drawn_tool_is_the_recorded_pose(lift, axes) -> None:
    columns, md = lift
    scene = ArmScene(axes, columns, md, fps=25.0, speed=1.0)
    assert len(scene) == expected_frames(DURATION, 25.0, 1.0) == 8
    assert np.max(np.abs(columns["t"][scene.rows] - scene.times)) <= 0.5 * 5e-5
    for k in range(len(scene)):
        scene.draw_frame(k)
        r = scene.rows[k]
        xs, ys = scene.arm.get_data()
        assert abs(xs[-1] - columns["x"][r]) < 1e-9 and abs(ys[-1] - columns["y"][r]) < 1e-9
        assert scene.tool.get_data() == ([columns["x"][r]], [columns["y"][r]])
        assert scene.reference.get_data() == ([columns["x_ref"][r]], [columns["y_ref"][r]])
        # The panel's top edge is centred on the tool.
        np.testing.assert_allclose(scene.panel.get_xy()[2:4].mean(axis=0), (xs[-1], ys[-1]), atol=1e-12)
        assert f"{1e3 * columns['deviation'][r]:.3f} mm" in scene.label.get_text()
    # Frames move the arm: the Lift raises the tool.
    assert scene.tool.get_data()[1][0] > columns["y"][0] + 0.01
    # Every frame fits in the fixed, equal-aspect view.
    assert axes.get_aspect() == 1.0
    (x0, x1), (y0, y1) = axes.get_xlim(), axes.get_ylim()
    assert x1 - x0 == pytest.approx(y1 - y0)


def test_saturated_joint_is_red(model_description, axes) -> None:
    scene = ArmScene(axes, synthetic([0, 1, 0, 0]), model_description, fps=10.0, speed=1.0)
    assert len(scene) == 3  # the last row (t = 0.3 s) ends the run
    colours = []
    for k in range(3):
        scene.draw_frame(k)
        colours.append([to_rgba(a.get_color()) for a in scene.joints])
        assert ("saturated: joint 1" in scene.label.get_text()) == (k == 1)
    assert colours[1][0] == to_rgba(SATURATED_COLOUR) != colours[0][0] == colours[2][0] == to_rgba(ARM_COLOUR)
    # Joints 2 and 3 did not saturate.
    assert colours[0][1:] == colours[1][1:] == colours[2][1:] == [to_rgba(ARM_COLOUR)] * 2


def test_writes_a_gif_with_every_frame(lift, tmp_path: Path) -> None:
    columns, md = lift
    calls: list[tuple[int, int]] = []
    out = tmp_path / "lift.gif"
    info = animate(columns, md, out, fps=25.0, speed=0.5, progress=lambda done, total: calls.append((done, total)))
    n = expected_frames(DURATION, 25.0, 0.5)
    assert n == 15
    assert (info.path, info.frames, info.fps, info.speed) == (out, n, 25.0, 0.5)
    assert info.size == out.stat().st_size > 0
    assert calls == [(k, n) for k in range(1, n + 1)]
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == n
        assert gif.size == (480, 480)
        assert gif.info["duration"] == 40  # ms: played at 25 fps


def test_refuses_bad_input(lift, tmp_path: Path) -> None:
    columns, md = lift
    gif = tmp_path / "a.gif"
    for fps in (0.0, -25.0, math.nan, math.inf):
        with pytest.raises(AnimationError, match=r"^fps = .* must be a positive finite number$"):
            animate(columns, md, gif, fps=fps)
    for speed in (0.0, -1.0, math.nan):
        with pytest.raises(AnimationError, match=r"^speed = .* must be a positive finite number$"):
            animate(columns, md, gif, speed=speed)
    with pytest.raises(AnimationError, match=r"fps = 30.0 does not play at its speed in a GIF"):
        animate(columns, md, gif, fps=30.0)
    with pytest.raises(AnimationError, match=r"^the recording has no column 'q2'$"):
        animate({k: v for k, v in columns.items() if k != "q2"}, md, gif)
    with pytest.raises(AnimationError, match=r"^the recording has no rows$"):
        animate({k: v[:0] for k, v in columns.items()}, md, gif)
    with pytest.raises(AnimationError, match=r"^column 'q1' is not finite at row 3 "):
        animate({**columns, "q1": np.where(np.arange(len(columns["t"])) == 3, np.nan, columns["q1"])}, md, gif)
    with pytest.raises(AnimationError, match=r"unknown animation format '\.avi'; use \.gif or \.mp4$"):
        animate(columns, md, tmp_path / "a.avi")
    with pytest.raises(AnimationError, match=r"no such folder"):
        animate(columns, md, tmp_path / "missing" / "a.gif")
    assert not gif.exists()


@pytest.mark.skipif(animation.writers.is_available("ffmpeg"), reason="ffmpeg is installed")
def test_mp4_without_ffmpeg_is_a_clear_error(lift, tmp_path: Path) -> None:
    columns, md = lift
    with pytest.raises(AnimationError, match=r"writing \.mp4 needs ffmpeg, which is not installed") as err:
        animate(columns, md, tmp_path / "lift.mp4")
    assert "\n" not in str(err.value)
    assert not (tmp_path / "lift.mp4").exists()
