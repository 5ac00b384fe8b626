"""The operator's joystick of Fig. 3 (Sloth and Pedersen, IFAC 2017): the selected motion primitive (the *mode*),
the stick deflection alpha(t) in [-1, 1] and the speed knob s_bar, the maximum path speed of each mode.

Section 5.1: the joystick sets the nominal path speed sd = alpha s_bar (sd_0 of eq. 7).  The knob's units differ by
mode, since the path parameter s of Section 4 is a length for Move and Lift (m/s) and an angle for Slide (rad/s).

Profiles of alpha(t) (immutable dataclasses, all with the same interface):

* :class:`Constant`, :class:`Ramp` (linear between two times), :class:`Step` and :class:`PiecewiseLinear`
  (through given (t, alpha) points) hold one mode for the whole run;
* :class:`Schedule` is piecewise linear through (t, mode, alpha) points and may switch mode, as in Fig. 5's
  three-step installation (Move, then Slide, then Lift).  :func:`read_csv` / :func:`write_csv` store it as CSV
  with the header ``time,mode,alpha``.

Every profile gives ``sample(times)`` -- the whole run at once, vectorised, for the co-simulation master to
evaluate up front -- the scalar ``at(t)`` (bit-for-bit the same values), and ``segments(times)``: the runs of
samples with one mode, where the master starts a new primitive from the tool pose the previous one left.

Interpolation rules: linear between points, the first value held before the first point and the last value held
after the last one.  A Schedule's mode is that of the last point at or before t (the first point's before it), so
a switch happens *at* the time of the first point of the new mode, and that point must have alpha = 0: the mode
may only change while the stick is at rest.
"""

from __future__ import annotations

import bisect
import csv
import io
import math
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import read_text

__all__ = [
    "CSV_COLUMNS",
    "MODES",
    "PROFILE_KINDS",
    "Constant",
    "Joystick",
    "PiecewiseLinear",
    "Profile",
    "Ramp",
    "Schedule",
    "Segment",
    "SpeedKnob",
    "Step",
    "mode_index",
    "read_csv",
    "write_csv",
]

MODES: tuple[str, str, str] = ("move", "slide", "lift")
"""The joystick's modes (Fig. 3), lower case; ``sample`` returns indices into this tuple."""

CSV_COLUMNS: tuple[str, str, str] = ("time", "mode", "alpha")
"""The columns of a joystick CSV file (header line required, any order)."""

_SPEED_UNITS = {"move": "m/s", "slide": "rad/s", "lift": "m/s"}


def mode_index(mode: str) -> int:
    """The index of ``mode`` (any case) in :data:`MODES`; ValueError naming the mode if it is not one."""
    try:
        return MODES.index(mode.strip().lower())
    except (ValueError, AttributeError):
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}") from None


def _check_alpha(value: float, what: str) -> float:
    """``value`` as a float in [-1, 1]; ValueError naming ``what`` otherwise (NaN told apart)."""
    if isinstance(value, bool):
        raise ValueError(f"{what} = {value!r} must be a number in [-1, 1]")
    try:
        a = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} = {value!r} is not a number") from None
    if math.isnan(a):
        raise ValueError(f"{what} is NaN; alpha must be a number in [-1, 1]")
    if not -1.0 <= a <= 1.0:
        raise ValueError(f"{what} = {a!r} is outside [-1, 1]")
    return a


def _check_time(value: float, what: str) -> float:
    """``value`` as a finite float; ValueError naming ``what`` otherwise."""
    if isinstance(value, bool):
        raise ValueError(f"{what} = {value!r} must be a time in s")
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} = {value!r} is not a number") from None
    if math.isnan(t):
        raise ValueError(f"{what} is NaN; times must be finite numbers")
    if not math.isfinite(t):
        raise ValueError(f"{what} = {t!r} must be finite")
    return t


def _as_times(times: np.ndarray | Sequence[float]) -> np.ndarray:
    """The sample times as a 1-D float array; ValueError for NaN or other non-finite entries."""
    t = np.asarray(times, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"sample times must be a 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"sample times must be finite; entry {int(np.argmin(np.isfinite(t)))} is not")
    return t


def _check_points(
    times: Sequence[float], alphas: Sequence[float], modes: Sequence[str] | None, where: Callable[[int], str]
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[str, ...] | None]:
    """Validate breakpoints: finite, strictly increasing times, alpha in [-1, 1], known modes and (with modes)
    every mode switch at rest.  ``where(k)`` names point k in the messages (a file line or a list index)."""
    if len(times) == 0:
        raise ValueError(f"{where(-1)}: no points")
    ts: list[float] = []
    als: list[float] = []
    ms: list[str] = []
    for k in range(len(times)):
        t = _check_time(times[k], f"{where(k)}: time")
        a = _check_alpha(alphas[k], f"{where(k)}: alpha")
        if ts and not t > ts[-1]:
            raise ValueError(
                f"{where(k)}: time {t!r} does not increase (previous point at {ts[-1]!r}); times must increase"
            )
        if modes is not None:
            m = modes[k]
            try:
                m = MODES[mode_index(m)]
            except ValueError as e:
                raise ValueError(f"{where(k)}: {e}") from None
            if ms and m != ms[-1] and a != 0.0:
                raise ValueError(
                    f"{where(k)}: mode switch from {ms[-1]} to {m} at t = {t!r} while alpha = {a!r}; "
                    "a switch must happen at rest (alpha = 0 at the first point of the new mode)"
                )
            ms.append(m)
        ts.append(t)
        als.append(a)
    return tuple(ts), tuple(als), (tuple(ms) if modes is not None else None)


@dataclass(frozen=True)
class Segment:
    """A run of consecutive samples with one mode: samples ``start`` to ``stop - 1`` of the sampled times.

    ``index`` counts the segments from 0; ``t_start`` is the time of the first sample and ``t_end`` that of the
    last one.  The master starts primitive ``mode`` at sample ``start`` from the pose the previous one left.
    """

    index: int
    mode: str
    start: int
    stop: int
    t_start: float
    t_end: float

    @property
    def mode_index(self) -> int:
        """The mode's index in :data:`MODES`."""
        return MODES.index(self.mode)

    @property
    def slice(self) -> slice:
        """The segment's samples as a slice of the sampled arrays."""
        return slice(self.start, self.stop)


def _segments_of(modes: np.ndarray, times: np.ndarray) -> tuple[Segment, ...]:
    if len(times) == 0:
        return ()
    switches = np.flatnonzero(modes[1:] != modes[:-1]) + 1
    starts = [0, *switches.tolist()]
    stops = [*switches.tolist(), len(times)]
    return tuple(
        Segment(k, MODES[int(modes[a])], a, b, float(times[a]), float(times[b - 1]))
        for k, (a, b) in enumerate(zip(starts, stops, strict=True))
    )


class Profile(ABC):
    """The joystick's output over time: the mode and alpha(t).  Subclasses are frozen dataclasses; the public
    interface is :meth:`sample`, :meth:`at`, :meth:`segments` and :attr:`modes`."""

    @property
    @abstractmethod
    def modes(self) -> tuple[str, ...]:
        """The modes the profile selects, in order of first use, each once."""

    @abstractmethod
    def _alphas(self, times: np.ndarray) -> np.ndarray:
        """alpha at every sample time (vectorised)."""

    @abstractmethod
    def _alpha_at(self, t: float) -> float:
        """alpha at time ``t`` (scalar; the same value :meth:`_alphas` gives)."""

    def mode_indices(self, times: np.ndarray) -> np.ndarray:
        """The mode index (into :data:`MODES`) at every sample time."""
        return np.full(len(times), MODES.index(self.modes[0]), dtype=np.intp)

    def mode_at(self, t: float) -> str:
        """The mode selected at time ``t``."""
        return self.modes[0]

    def sample(self, times: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """The whole run at once: (mode index into :data:`MODES` per sample, alpha per sample)."""
        t = _as_times(times)
        return self.mode_indices(t), self._alphas(t)

    def at(self, t: float) -> tuple[str, float]:
        """(mode, alpha) at time ``t``: the same values as :meth:`sample`, without numpy."""
        return self.mode_at(t), self._alpha_at(t)

    def segments(self, times: np.ndarray | Sequence[float]) -> tuple[Segment, ...]:
        """The runs of samples with one mode, in order: a new segment starts at every mode switch."""
        t = _as_times(times)
        return _segments_of(self.mode_indices(t), t)


@dataclass(frozen=True, kw_only=True)
class _SingleMode(Profile):
    """A profile that holds one mode for the whole run."""

    mode: str

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", MODES[mode_index(self.mode)])
        except ValueError as e:
            raise ValueError(f"{type(self).__name__}: mode: {e}") from None

    @property
    def modes(self) -> tuple[str, ...]:
        return (self.mode,)


class _Linear:
    """Piecewise-linear interpolation through strictly increasing points, ends held.  The vectorised and the
    scalar evaluation do the same floating-point operations, so they agree exactly; at a point the value is the
    point's alpha exactly."""

    __slots__ = ("_a", "_alphas", "_t", "_times")

    def __init__(self, times: tuple[float, ...], alphas: tuple[float, ...]) -> None:
        self._times = times
        self._alphas = alphas
        self._t = np.array(times, dtype=float)
        self._a = np.array(alphas, dtype=float)

    def index(self, times: np.ndarray) -> np.ndarray:
        """Index of the last point at or before each time (0 before the first point)."""
        return np.maximum(np.searchsorted(self._t, times, side="right") - 1, 0)

    def index_at(self, t: float) -> int:
        """Scalar :meth:`index`."""
        return max(bisect.bisect_right(self._times, t) - 1, 0)

    def values(self, times: np.ndarray) -> np.ndarray:
        """alpha at each time."""
        t, a = self._t, self._a
        n = len(t)
        if n == 1:
            return np.full(len(times), a[0])
        i = self.index(times)
        j = np.minimum(i, n - 2)
        w = np.clip((times - t[j]) / (t[j + 1] - t[j]), 0.0, 1.0)
        v = np.clip(a[j] + w * (a[j + 1] - a[j]), -1.0, 1.0)
        return np.where(i == n - 1, a[n - 1], v)

    def value_at(self, t: float) -> float:
        """Scalar :meth:`values`."""
        ts, als = self._times, self._alphas
        n = len(ts)
        if n == 1:
            return als[0]
        i = self.index_at(t)
        if i == n - 1:
            return als[n - 1]
        w = min(max((t - ts[i]) / (ts[i + 1] - ts[i]), 0.0), 1.0)
        return min(max(als[i] + w * (als[i + 1] - als[i]), -1.0), 1.0)


@dataclass(frozen=True, kw_only=True)
class Constant(_SingleMode):
    """alpha(t) = ``alpha`` in ``mode``."""

    alpha: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "alpha", _check_alpha(self.alpha, "Constant: alpha"))

    def _alphas(self, times: np.ndarray) -> np.ndarray:
        return np.full(len(times), self.alpha)

    def _alpha_at(self, t: float) -> float:
        return self.alpha


def _pairs(points: Iterable[object], size: int, what: str, where: Callable[[int], str]) -> list[tuple]:
    """``points`` as a list of tuples of ``size`` entries; ValueError naming the bad point."""
    if isinstance(points, (str, bytes)) or not isinstance(points, Iterable):
        raise ValueError(f"{where(-1)} = {points!r} must be a list of {what}")
    out = []
    for k, p in enumerate(points):
        if isinstance(p, (str, bytes)) or not isinstance(p, Iterable) or len(p := tuple(p)) != size:
            raise ValueError(f"{where(k)} = {p!r} must be {what}")
        out.append(p)
    return out


@dataclass(frozen=True, kw_only=True)
class PiecewiseLinear(_SingleMode):
    """alpha(t) linear through ``points`` = ((t0, alpha0), (t1, alpha1), ...) with strictly increasing times; the
    first alpha is held before t0 and the last one after the last time."""

    points: tuple[tuple[float, float], ...]
    _lin: _Linear = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()

        def where(k: int) -> str:
            return "PiecewiseLinear: points" if k < 0 else f"PiecewiseLinear: points[{k}]"

        pts = _pairs(self.points, 2, "a pair (t, alpha)", where)
        ts, als, _ = _check_points([p[0] for p in pts], [p[1] for p in pts], None, where)
        object.__setattr__(self, "points", tuple(zip(ts, als, strict=True)))
        object.__setattr__(self, "_lin", _Linear(ts, als))

    def _alphas(self, times: np.ndarray) -> np.ndarray:
        return self._lin.values(times)

    def _alpha_at(self, t: float) -> float:
        return self._lin.value_at(t)


@dataclass(frozen=True, kw_only=True)
class Ramp(_SingleMode):
    """alpha(t) = ``alpha_start`` until ``t_start``, then linear to ``alpha_end`` at ``t_end``, held after."""

    t_start: float
    t_end: float
    alpha_end: float
    alpha_start: float = 0.0
    _lin: _Linear = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        t0 = _check_time(self.t_start, "Ramp: t_start")
        t1 = _check_time(self.t_end, "Ramp: t_end")
        if not t1 > t0:
            raise ValueError(f"Ramp: t_end = {t1!r} must be after t_start = {t0!r} (times must increase)")
        a0 = _check_alpha(self.alpha_start, "Ramp: alpha_start")
        a1 = _check_alpha(self.alpha_end, "Ramp: alpha_end")
        for name, value in (("t_start", t0), ("t_end", t1), ("alpha_start", a0), ("alpha_end", a1)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_lin", _Linear((t0, t1), (a0, a1)))

    def _alphas(self, times: np.ndarray) -> np.ndarray:
        return self._lin.values(times)

    def _alpha_at(self, t: float) -> float:
        return self._lin.value_at(t)


@dataclass(frozen=True, kw_only=True)
class Step(_SingleMode):
    """alpha(t) = ``alpha_before`` for t < ``t_step`` and ``alpha_after`` from ``t_step`` on."""

    t_step: float
    alpha_after: float
    alpha_before: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "t_step", _check_time(self.t_step, "Step: t_step"))
        object.__setattr__(self, "alpha_before", _check_alpha(self.alpha_before, "Step: alpha_before"))
        object.__setattr__(self, "alpha_after", _check_alpha(self.alpha_after, "Step: alpha_after"))

    def _alphas(self, times: np.ndarray) -> np.ndarray:
        return np.where(times < self.t_step, self.alpha_before, self.alpha_after)

    def _alpha_at(self, t: float) -> float:
        return self.alpha_before if t < self.t_step else self.alpha_after


@dataclass(frozen=True, kw_only=True)
class Schedule(Profile):
    """alpha(t) linear through ``points`` = ((t, mode, alpha), ...) with strictly increasing times; the mode is
    that of the last point at or before t (the first point's before it).  The first point of a new mode must
    have alpha = 0: the mode switches at rest.

    ``source`` names where the points came from (a CSV file) for messages; it takes no part in comparisons.
    """

    points: tuple[tuple[float, str, float], ...]
    source: str | None = field(default=None, compare=False)
    _lin: _Linear = field(init=False, repr=False, compare=False)
    _mode_idx: np.ndarray = field(init=False, repr=False, compare=False)
    _mode_names: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        label = self.source or "Schedule"

        def where(k: int) -> str:
            return f"{label}: points" if k < 0 else f"{label}: points[{k}]"

        pts = _pairs(self.points, 3, "a triple (t, mode, alpha)", where)
        ts, als, ms = _check_points([p[0] for p in pts], [p[2] for p in pts], [p[1] for p in pts], where)
        assert ms is not None
        object.__setattr__(self, "points", tuple(zip(ts, ms, als, strict=True)))
        object.__setattr__(self, "_lin", _Linear(ts, als))
        object.__setattr__(self, "_mode_names", ms)
        object.__setattr__(self, "_mode_idx", np.array([MODES.index(m) for m in ms], dtype=np.intp))

    @property
    def modes(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self._mode_names))

    @property
    def switch_times(self) -> tuple[float, ...]:
        """The times at which the mode changes."""
        p = self.points
        return tuple(p[k][0] for k in range(1, len(p)) if p[k][1] != p[k - 1][1])

    def _alphas(self, times: np.ndarray) -> np.ndarray:
        return self._lin.values(times)

    def _alpha_at(self, t: float) -> float:
        return self._lin.value_at(t)

    def mode_indices(self, times: np.ndarray) -> np.ndarray:
        return self._mode_idx[self._lin.index(times)]

    def mode_at(self, t: float) -> str:
        return self._mode_names[self._lin.index_at(t)]


PROFILE_KINDS: dict[str, type[Profile]] = {
    "constant": Constant,
    "ramp": Ramp,
    "step": Step,
    "piecewise_linear": PiecewiseLinear,
    "schedule": Schedule,
}
"""The profile classes by the ``kind`` name scenario files use (``csv`` files load as :class:`Schedule`)."""


@dataclass(frozen=True)
class SpeedKnob:
    """s_bar of Section 5.1 for each mode: the path speed at full deflection, alpha = +-1 (Move and Lift in m/s,
    Slide in rad/s).  A mode left at None may not be selected by the profile."""

    move: float | None = None
    slide: float | None = None
    lift: float | None = None

    def __post_init__(self) -> None:
        for mode in MODES:
            v = getattr(self, mode)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"s_bar.{mode} = {v!r} must be a positive number ({_SPEED_UNITS[mode]})")
            object.__setattr__(self, mode, float(v))

    def __getitem__(self, mode: str) -> float:
        """s_bar of ``mode``; ValueError if it is not set."""
        v = getattr(self, MODES[mode_index(mode)])
        if v is None:
            raise ValueError(f"no s_bar set for mode {mode}")
        return v

    def as_array(self) -> np.ndarray:
        """s_bar per mode index of :data:`MODES` (NaN where not set)."""
        return np.array([math.nan if getattr(self, m) is None else getattr(self, m) for m in MODES])


@dataclass(frozen=True)
class Joystick:
    """The joystick of Fig. 3: the mode and deflection over time (``profile``) and the speed knob ``s_bar``.

    Every mode the profile selects must have its s_bar set.
    """

    profile: Profile
    s_bar: SpeedKnob

    def __post_init__(self) -> None:
        if not isinstance(self.profile, Profile):
            raise ValueError(f"profile = {self.profile!r} is not a joystick profile")
        missing = [m for m in self.profile.modes if getattr(self.s_bar, m) is None]
        if missing:
            raise ValueError(
                f"s_bar: the profile selects {', '.join(missing)} but s_bar has no value for "
                + ("it" if len(missing) == 1 else "them")
            )

    @property
    def modes(self) -> tuple[str, ...]:
        """The modes the profile selects."""
        return self.profile.modes

    def sample(self, times: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """(mode index into :data:`MODES`, alpha) per sample time, vectorised."""
        return self.profile.sample(times)

    def at(self, t: float) -> tuple[str, float]:
        """(mode, alpha) at time ``t``."""
        return self.profile.at(t)

    def segments(self, times: np.ndarray | Sequence[float]) -> tuple[Segment, ...]:
        """The runs of samples with one mode (see :meth:`Profile.segments`)."""
        return self.profile.segments(times)

    def path_speed(self, times: np.ndarray | Sequence[float]) -> np.ndarray:
        """The nominal path speed sd_0 = alpha s_bar of eq. (7) per sample, with the s_bar of the sample's mode."""
        modes, alpha = self.profile.sample(times)
        return alpha * self.s_bar.as_array()[modes]

    def path_speed_at(self, t: float) -> float:
        """sd_0 = alpha(t) s_bar(mode(t)) at time ``t``."""
        mode, alpha = self.profile.at(t)
        return alpha * self.s_bar[mode]


def _csv_header(row: list[str], at_line: str) -> dict[str, int]:
    """The column of each of CSV_COLUMNS in a joystick CSV's header row; ValueError for an unknown, missing or
    repeated column."""
    header = [c.strip().lower() for c in row]
    for c in header:
        if c not in CSV_COLUMNS:
            raise ValueError(
                f"{at_line}: unknown column {c!r} in the header {','.join(row)!r}; expected a header line "
                f"with the columns {','.join(CSV_COLUMNS)}"
            )
    for c in CSV_COLUMNS:
        if header.count(c) != 1:
            raise ValueError(
                f"{at_line}: the header {','.join(row)!r} must name the column {c!r} exactly once "
                f"(expected {','.join(CSV_COLUMNS)})"
            )
    return {c: header.index(c) for c in CSV_COLUMNS}


def _csv_rows(path: Path) -> tuple[dict[str, int] | None, list[tuple[int, list[str]]]]:
    """The header's columns (None: no header) and the (line, fields) of each data row of a joystick CSV, blank
    lines and ``#`` comments skipped; ValueError for a row with the wrong number of fields or no CSV at all."""
    reader = csv.reader(io.StringIO(read_text(path), newline=""))
    col: dict[str, int] | None = None
    rows: list[tuple[int, list[str]]] = []
    try:
        for row in reader:
            if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
                continue
            if col is None:
                col = _csv_header(row, f"{path} line {reader.line_num}")
            elif len(row) != len(col):
                raise ValueError(
                    f"{path} line {reader.line_num}: {len(row)} fields {','.join(row)!r}, expected {len(col)} "
                    f"({','.join(sorted(col, key=col.__getitem__))})"
                )
            else:
                rows.append((reader.line_num, row))
    except csv.Error as e:  # a field over the csv module's limit (128 KiB), a NUL byte
        raise ValueError(f"{path} line {reader.line_num}: not a CSV line: {e}") from None
    return col, rows


def read_csv(path: str | os.PathLike[str]) -> Schedule:
    """Read a joystick CSV file: a header line naming the columns time, mode, alpha (any order, any case), then
    one point per line.  Blank lines and lines starting with ``#`` are skipped.

    ValueError naming the file, the line and the value for: an empty file or no data rows, a missing, unknown or
    repeated column, a wrong number of fields, a time or alpha that is not a number, NaN, alpha outside [-1, 1],
    times that do not increase, an unknown mode, and a mode switch with alpha != 0.
    """
    path = Path(path)
    col, rows = _csv_rows(path)
    if col is None:
        raise ValueError(f"{path}: the file is empty; expected a header line {','.join(CSV_COLUMNS)} and data rows")
    if not rows:
        raise ValueError(f"{path}: the file has a header but no data rows")
    times, modes, alphas = ([row[col[c]].strip() for _, row in rows] for c in ("time", "mode", "alpha"))
    lines = [line for line, _ in rows]

    def where(k: int) -> str:
        return f"{path}" if k < 0 else f"{path} line {lines[k]}"

    ts, als, ms = _check_points(times, alphas, modes, where)
    assert ms is not None
    return Schedule(points=tuple(zip(ts, ms, als, strict=True)), source=str(path))


def write_csv(profile: Schedule, path: str | os.PathLike[str]) -> None:
    """Write a schedule as a joystick CSV file that :func:`read_csv` reads back to an equal schedule."""
    with Path(path).open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for t, mode, alpha in profile.points:
            w.writerow([repr(float(t)), mode, repr(float(alpha))])
