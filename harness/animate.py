"""An animation of a recorded run: the arm drawn to scale, the glass panel it holds, the path and the tool.

:func:`animate` writes a GIF (matplotlib's PillowWriter) or, when ffmpeg is installed, an MP4 (FFMpegWriter) of a
run's recorded columns (a :class:`~harness.master.Recording` or the columns of its CSV file, name -> numpy array).
Frames are the recording's rows nearest to the times t0 + k speed / fps: the GIF plays at ``fps``, so ``speed``
1.0 is real time and 0.25 four times slower.  Nearest rows rather than interpolation, so that every frame shows a
configuration the arm had, with the saturation flags and the deviation of that very step.

What a frame shows (base frame of eq. 3, x horizontal, y up, metres, equal axes):

* the arm from the recorded q1, q2, q3 (:func:`arm_points`): the base under joint 1's axis, the boom along which
  joint 2 slides (q2), the offset a2 to joint 3, link 3 out to the panel (delta_x along x3) and the panel's axis
  up to the tool point (delta_y along y3);
* joint 1, joint 2 (the boom, its prismatic link) and joint 3 in red while its actuator saturates (sat1..sat3);
* the glass panel (:func:`panel_corners`): the tool frame is at the top of the panel and the harness reads delta_y
  as the panel's height along y3 (as :class:`harness.primitives.Slide` and :mod:`harness.deviation` do), so the
  panel spans y3 in [0, delta_y] at x3 = delta_x, seen edge on; its thickness is not an FMU parameter, it is drawn
  :data:`PANEL_THICKNESS` thick (the paper's 12 mm glass, Section 2);
* the path (the whole recorded x_ref, y_ref trace), the current reference point and the tool point (x, y);
* the target line instead of the wall rails: neither the FMU's parameters nor the recording say where the rails
  are (the paper only puts them at the top and bottom of the installed panel, Fig. 1), so the line on which the
  panel's axis lies at the final reference pose (x_ref, y_ref, theta_ref of the last row) stands in for the wall;
* the time and the path deviation in mm.

The artists are created once and only their data change from frame to frame.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from fmpy.model_description import ModelDescription

from .files import replacing
from .kinematics import Geometry
from .master import Recording
from .plant import element_view

if TYPE_CHECKING:
    from matplotlib.animation import AbstractMovieWriter
    from matplotlib.axes import Axes

__all__ = [
    "DPI",
    "FIGSIZE",
    "PANEL_THICKNESS",
    "REQUIRED_COLUMNS",
    "AnimationError",
    "AnimationInfo",
    "ArmScene",
    "Columns",
    "animate",
    "arm_points",
    "frame_rows",
    "frame_times",
    "panel_corners",
]

PANEL_THICKNESS = 0.012
"""Drawn thickness of the glass panel [m]: the paper's 12 mm glass (Section 2); the FMU has no such parameter."""
BASE_SIZE = 0.15
"""Width and height [m] of the triangle drawn for the base under joint 1 (a drawing size: the paper leaves the
mobile base out of the model)."""
FIGSIZE = (6.0, 6.0)
"""Figure size [in]: small, so that a render takes seconds (480 x 480 pixels at :data:`DPI`)."""
DPI = 80
MARGIN = 0.1
"""Space [m] left around everything the animation draws."""

REQUIRED_COLUMNS = (
    "t", "q1", "q2", "q3", "x", "y", "x_ref", "y_ref", "theta_ref", "sat1", "sat2", "sat3", "deviation",
)  # fmt: skip
"""The recorded columns a frame is drawn from."""

ARM_COLOUR = "0.25"
SATURATED_COLOUR = "red"
PANEL_COLOUR = "tab:cyan"

Columns = Mapping[str, np.ndarray] | Recording
"""A run's recorded columns: a Recording, or a mapping name -> array with master.COLUMNS' names plus
``deviation`` (what the run's CSV holds)."""


class AnimationError(ValueError):
    """An animation that cannot be made; the message (one line) says why."""


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`animate` wrote: ``frames`` frames at ``fps`` of the run slowed by ``speed`` into ``path``,
    ``size`` bytes, in ``seconds`` of wall time."""

    path: Path
    frames: int
    size: int
    fps: float
    speed: float
    seconds: float


def _positive(name: str, value: float) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise AnimationError(f"{name} = {value!r} must be a positive finite number") from None
    if not (number > 0.0 and math.isfinite(number)):
        raise AnimationError(f"{name} = {number!r} must be a positive finite number")
    return number


def frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """The run times t0 + k speed / fps (k = 0, 1, ...) of the frames in [t0, t[-1]), at least one.

    That is fps duration / speed frames, rounded up, whether the recording's last row is the last step's
    (t = duration - h) or the end state's (t = duration): a 1 s run at speed 1 and 25 fps gives 25 frames, at
    speed 0.25 100.
    """
    fps = _positive("fps", fps)
    speed = _positive("speed", speed)
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        raise AnimationError("the recording has no rows")
    dt = speed / fps
    # The tolerance keeps a rounding error from adding a frame at the last row's time.
    n = max(1, math.ceil((t[-1] - t[0]) / dt - 1e-9))
    return t[0] + np.arange(n) * dt


def frame_rows(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The index of the row of ``t`` (increasing) nearest to each of ``times`` (the earlier row on a tie)."""
    t = np.asarray(t, dtype=float)
    if len(t) == 1:
        return np.zeros(len(times), dtype=int)
    right = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    return np.where(times - t[right - 1] <= t[right] - times, right - 1, right)


def arm_points(geom: Geometry, q: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """The arm of configuration q as a 5 x 2 polyline (docs/dynamics.md, frames): joint 1's axis (the base
    frame's origin), the end of the boom q2 (c1, s1) (frame 2), joint 3 a2 (s1, -c1) further (frame 3), the
    panel's bottom delta_x along x3 = (s13, -c13), and the tool point delta_y along y3 = (c13, s13) at the top of
    the panel, which is (x, y) of :func:`harness.kinematics.forward`."""
    q1, q2, q3 = (float(v) for v in q)
    s1, c1 = math.sin(q1), math.cos(q1)
    s13, c13 = math.sin(q1 + q3), math.cos(q1 + q3)
    boom = (q2 * c1, q2 * s1)
    joint3 = (boom[0] + geom.a2 * s1, boom[1] - geom.a2 * c1)
    bottom = (joint3[0] + geom.delta_x * s13, joint3[1] - geom.delta_x * c13)
    tool = (bottom[0] + geom.delta_y * c13, bottom[1] + geom.delta_y * s13)
    return np.array([(0.0, 0.0), boom, joint3, bottom, tool])


def panel_corners(geom: Geometry, q: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """The four corners (4 x 2) of the glass panel seen edge on: y3 in [0, delta_y], x3 in delta_x +- half of
    :data:`PANEL_THICKNESS`, in the base frame."""
    q1, q3 = float(q[0]), float(q[2])
    points = arm_points(geom, q)
    bottom, tool = points[3], points[4]
    half = 0.5 * PANEL_THICKNESS * np.array((math.sin(q1 + q3), -math.cos(q1 + q3)))  # along x3
    return np.array([bottom - half, bottom + half, tool + half, tool - half])


def _read(columns: Columns) -> dict[str, np.ndarray]:
    """The required columns as float arrays of one length, checked (one-line AnimationError naming a column)."""
    source = columns.columns() if isinstance(columns, Recording) else columns
    out: dict[str, np.ndarray] = {}
    for name in REQUIRED_COLUMNS:
        try:
            out[name] = np.asarray(source[name], dtype=float)
        except KeyError:
            raise AnimationError(f"the recording has no column {name!r}") from None
        except (TypeError, ValueError):
            raise AnimationError(f"column {name!r} is not numeric") from None
        if out[name].ndim != 1:
            raise AnimationError(f"column {name!r} is not one-dimensional")
    n = len(out["t"])
    if n == 0:
        raise AnimationError("the recording has no rows")
    for name, values in out.items():
        if len(values) != n:
            raise AnimationError(f"column {name!r} has {len(values)} rows, column 't' {n}")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise AnimationError(f"column {name!r} is not finite at row {bad[0]} (t = {out['t'][bad[0]]!r})")
    if n > 1 and not np.all(np.diff(out["t"]) > 0.0):
        raise AnimationError("column 't' does not increase")
    return out


class ArmScene:
    """The artists of the animation on one Axes, created once; :meth:`draw_frame` moves them to frame k.

    ``times`` are the frames' run times (:func:`frame_times`) and ``rows`` the recorded rows they show
    (:func:`frame_rows`).  The artists are attributes, so a caller (or a test) can read what a frame shows:
    ``arm`` (the :func:`arm_points` polyline), ``joints`` (joint 1's marker, joint 2's boom, joint 3's marker,
    red while saturated), ``panel``, ``tool``, ``reference``, ``path``, ``target_line`` and ``label``.
    """

    def __init__(self, ax: Axes, columns: Columns, md: ModelDescription, fps: float = 25.0, speed: float = 1.0):
        from matplotlib.patches import Polygon

        self.columns = _read(columns)
        self.geom = Geometry.from_model_description(element_view(md)[0])
        c = self.columns
        self.times = frame_times(c["t"], fps, speed)
        self.rows = frame_rows(c["t"], self.times)
        self.q = np.column_stack((c["q1"], c["q2"], c["q3"]))
        self.ax = ax

        ax.add_patch(Polygon([(0.0, 0.0), (-0.5 * BASE_SIZE, -BASE_SIZE), (0.5 * BASE_SIZE, -BASE_SIZE)], color="0.6"))
        (self.path,) = ax.plot(c["x_ref"], c["y_ref"], "k--", linewidth=0.8, label="path (x_ref, y_ref)")
        x_end, y_end, th_end = c["x_ref"][-1], c["y_ref"][-1], c["theta_ref"][-1]
        # The panel's axis y3 = (c13, s13) = (-sin theta, cos theta).
        self.target_line = ax.axline(
            (x_end, y_end),
            (x_end - math.sin(th_end), y_end + math.cos(th_end)),
            color="tab:green",
            linestyle=":",
            linewidth=1.0,
            label="target line (no rail positions recorded)",
        )
        # The outline keeps the 12 mm panel visible at this scale (about 3 pixels thick).
        self.panel = Polygon(
            np.zeros((4, 2)),
            closed=True,
            facecolor=PANEL_COLOUR,
            edgecolor="tab:blue",
            linewidth=2.0,
            zorder=2.5,
            label="glass panel",
        )
        ax.add_patch(self.panel)
        # Beneath the panel: its last stretch, from the panel's bottom to the tool, is the panel's axis.
        (self.arm,) = ax.plot([], [], "-", color=ARM_COLOUR, linewidth=2.0, solid_capstyle="round", zorder=1.5)
        self.joints = (
            ax.plot([], [], "o", color=ARM_COLOUR, markersize=9)[0],
            ax.plot([], [], "-", color=ARM_COLOUR, linewidth=6.0, solid_capstyle="butt")[0],
            ax.plot([], [], "o", color=ARM_COLOUR, markersize=7)[0],
        )
        (self.reference,) = ax.plot([], [], "x", color="k", markersize=9, label="reference (x_ref, y_ref)", zorder=3)
        (self.tool,) = ax.plot([], [], "o", color="tab:purple", markersize=5, label="tool (x, y)", zorder=3)
        self.label = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", family="monospace", fontsize=9)

        ax.set_aspect("equal")
        ax.set(xlabel="x [m]", ylabel="y [m]", title="WallMo (red: joint saturated)")
        ax.grid(True, linewidth=0.5)
        ax.legend(loc="lower right", fontsize=7)
        self._set_limits()

    def _set_limits(self) -> None:
        """Fixed square limits around every frame's arm and panel, the path and the base, so the view holds
        still and the axes stay to scale."""
        c = self.columns
        drawn = [np.column_stack((c["x_ref"], c["y_ref"])), np.array([(-BASE_SIZE, -BASE_SIZE)])]
        for r in self.rows:
            drawn.append(arm_points(self.geom, self.q[r]))
            drawn.append(panel_corners(self.geom, self.q[r]))
        pts = np.vstack(drawn)
        lo, hi = pts.min(axis=0) - MARGIN, pts.max(axis=0) + MARGIN
        half = 0.5 * float(np.max(hi - lo))
        mid = 0.5 * (lo + hi)
        self.ax.set_xlim(mid[0] - half, mid[0] + half)
        self.ax.set_ylim(mid[1] - half, mid[1] + half)

    def __len__(self) -> int:
        return len(self.times)

    def draw_frame(self, k: int) -> None:
        """Move the artists to frame k (the recorded row ``rows[k]``)."""
        c = self.columns
        r = int(self.rows[k])
        q = self.q[r]
        pts = arm_points(self.geom, q)
        self.arm.set_data(pts[:, 0], pts[:, 1])
        self.panel.set_xy(panel_corners(self.geom, q))
        self.joints[0].set_data(pts[:1, 0], pts[:1, 1])
        self.joints[1].set_data(pts[:2, 0], pts[:2, 1])
        self.joints[2].set_data(pts[2:3, 0], pts[2:3, 1])
        saturated = [i + 1 for i in range(3) if c[f"sat{i + 1}"][r] > 0.5]
        for i, artist in enumerate(self.joints):
            artist.set_color(SATURATED_COLOUR if i + 1 in saturated else ARM_COLOUR)
        self.reference.set_data([c["x_ref"][r]], [c["y_ref"][r]])
        self.tool.set_data([c["x"][r]], [c["y"][r]])
        text = f"t = {c['t'][r]:7.3f} s\ndeviation = {1e3 * c['deviation'][r]:.3f} mm"
        if saturated:
            text += "\nsaturated: joint " + ", ".join(map(str, saturated))
        self.label.set_text(text)


def _writer(path: Path, fps: float) -> AbstractMovieWriter:
    """The movie writer for ``path``'s suffix: PillowWriter for .gif, FFMpegWriter for .mp4 if ffmpeg is there."""
    from matplotlib import animation

    suffix = path.suffix.lower()
    if suffix == ".gif":
        # A GIF stores each frame's delay in whole hundredths of a second, and browsers slow delays under 0.02 s
        # down to 0.1 s: any other fps would play at the wrong speed.
        delay_ms = 1000.0 / fps
        if delay_ms % 10.0 != 0.0 or delay_ms < 20.0:
            raise AnimationError(
                f"fps = {fps!r} does not play at its speed in a GIF (frame delays are whole hundredths of a second, "
                "at least 0.02 s): use 50, 25, 20, 12.5 or 10, or write an .mp4"
            )
        return animation.PillowWriter(fps=fps)
    if suffix == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise AnimationError(f"{path}: writing .mp4 needs ffmpeg, which is not installed; write a .gif instead")
        return animation.FFMpegWriter(fps=fps)
    raise AnimationError(f"{path}: unknown animation format {path.suffix!r}; use .gif or .mp4")


def animate(
    columns: Columns,
    md: ModelDescription,
    path: str | Path,
    fps: float = 25.0,
    speed: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
) -> AnimationInfo:
    """Write the animation of a recorded run to ``path`` (.gif, or .mp4 with ffmpeg) and say what was written.

    ``columns``: a Recording or the run's columns by name (:data:`Columns`); ``md``: the FMU's model description
    with the run's parameters as start values (the geometry comes from it); ``fps``: frames per second of the
    animation and of its playback; ``speed``: run time per second of playback (1.0 real time, 0.25 four times
    slower); ``progress(done, total)`` is called after each frame.  Every check (fps, speed, the format, ffmpeg,
    the columns, the output folder) is made before any frame is rendered; a failed one raises AnimationError
    (a ValueError) with a one-line message.

    PillowWriter keeps every frame in memory until it writes the GIF, about 0.7 MB a frame at 480 x 480 pixels
    (a 1 s run at 25 fps and speed 0.25: 100 frames, 70 MB).
    """
    fps = _positive("fps", fps)
    speed = _positive("speed", speed)
    path = Path(path)
    writer = _writer(path, fps)
    if not path.parent.is_dir():
        raise AnimationError(f"{path}: no such folder {path.parent}")
    data = _read(columns)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start = time.perf_counter()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    try:
        scene = ArmScene(ax, data, md, fps=fps, speed=speed)
        # Fixed margins, not tight_layout: that leaves a layout engine which makes every saved frame draw twice.
        fig.subplots_adjust(left=0.12, right=0.97, bottom=0.09, top=0.94)
        total = len(scene)
        with replacing(path) as tmp, writer.saving(fig, str(tmp), DPI):
            for k in range(total):
                scene.draw_frame(k)
                writer.grab_frame()
                if progress is not None:
                    progress(k + 1, total)
    finally:
        plt.close(fig)
    return AnimationInfo(path, total, path.stat().st_size, fps, speed, time.perf_counter() - start)
