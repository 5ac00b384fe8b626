"""The ``wallmo margins`` and ``wallmo tune`` subcommands (registered by harness/cli.py's parser through
:func:`add_margins_parser` and :func:`add_tune_parser`).

Both report their progress on stderr (:mod:`harness.tuning.progress`; ``--quiet``: none) and evaluate the grid
points on ``--workers`` processes (default: one per core; :mod:`harness.tuning.parallel`).
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..controllers import DEFAULT_STEP, PAPER_GAINS, PIDGains
from ..files import Interrupted, replacing
from ..options import between, positive, positive_int
from ..schedule import GainSchedule

__all__ = [
    "GRID_NAMES",
    "add_margins_parser",
    "add_tune_parser",
    "grid",
]

if TYPE_CHECKING:
    from .analysis import Grid, GridAnalysis
    from .progress import Progress

GRID_NAMES = ("coarse", "full", "small")
"""The operating-point grids of ``--grid`` (:func:`grid`)."""


def grid(name: str) -> Grid:
    """The grid of a ``--grid`` name.  The analysis (python-control, matplotlib) is imported here, not with the
    command line, so that ``wallmo --version`` and every other command start fast."""
    from .analysis import FULL_GRID, SMALL_GRID, Grid

    return {"full": FULL_GRID, "coarse": Grid(n=3, payloads=(0.0, 65.0, 130.0)), "small": SMALL_GRID}[name]


def _gains(args: argparse.Namespace) -> tuple[PIDGains | GainSchedule, str]:
    from ..scenario import read_gains

    if args.gains == "paper":
        return PAPER_GAINS, "Table 5 as printed (PAPER_GAINS)"
    if args.gains == "default":
        return PIDGains(), "the default gains PIDGains()"
    return read_gains(args.gains), str(args.gains)


def _progress(command: str, stages: int, args: argparse.Namespace) -> Progress:
    from .progress import Progress

    return Progress(command, stages, None if args.quiet else sys.stderr)


def _workers(args: argparse.Namespace) -> int:
    from .parallel import default_workers

    return args.workers or default_workers()


def _report(a: GridAnalysis, title: str, out: Path, pm: float, gm_db: float) -> tuple[Path, str]:
    """Write the margins report (table and plots) to ``out``; returns its path and its text."""
    from .report import margins_markdown, plot_loops

    out.mkdir(parents=True, exist_ok=True)
    text = margins_markdown(a, title, pm, gm_db)
    worst = min(a.sampled, key=lambda w: w.pm.pm if w.pm else 0.0)
    op = worst.at.get("pm")
    if op is not None and worst.pm is not None:
        about = f"the worst phase margin over the grid: joint {worst.joint}, {worst.pm.pm:.1f} deg"
        files = plot_loops(op, a.gains, a.h, out, about=about)
        text += f"\nPlots of all three joint loops at {about}: " + ", ".join(f.name for f in files) + "\n"
    path = out / "margins.md"
    with replacing(path) as tmp:
        tmp.write_text(text)
    return path, text


def _margins(args: argparse.Namespace) -> int:
    gains, label = _gains(args)
    if isinstance(gains, GainSchedule):
        from .schedule import margins_command

        return margins_command(args, gains, label)
    from .analysis import analyse
    from .parallel import PointPool

    progress = _progress("margins", 2, args)
    g = grid(args.grid)
    progress.stage("linearising the grid", g.size())
    points = g.points(progress=progress)
    with PointPool(points, _workers(args)) as pool:
        a = analyse(gains, args.step, points, step_limit=not args.no_step_limit, pool=pool, progress=progress)
    path, text = _report(a, f"Margins of {label}", Path(args.out), args.pm, args.gm)
    progress.close()
    print(text)
    print(f"wrote {path}")
    return 0 if a.meets(args.pm, args.gm) else 3


def _tune(args: argparse.Namespace) -> int:
    if args.schedule:
        from .schedule import tune_command

        return tune_command(args)
    from .analysis import analyse
    from .parallel import PointPool
    from .tune import tune, write_gains

    progress = _progress("tune", 4, args)
    g = grid(args.grid)
    coarse = grid("coarse") if args.grid == "full" else None
    progress.stage("linearising the grids" if coarse else "linearising the grid",
                   g.size() + (coarse.size() if coarse else 0))
    points = g.points(progress=progress)
    search = coarse.points(progress=progress) if coarse else None
    with PointPool(points + (search or []), _workers(args)) as pool:
        result = tune(args.step, points, args.pm, args.gm, search_points=search, pool=pool, progress=progress)
        comment = (
            f"PI gains tuned by `wallmo tune --step {args.step:g}` for PM >= {args.pm:g} deg, GM >= {args.gm:g} dB "
            f"over the {args.grid} grid ({len(points)} points)\nalpha = {result.alpha}, ratio = {result.ratio}; "
            f"verified: {result.verified} (docs/tuning.md)"
        )
        path = write_gains(args.out, result.gains, comment)
        try:
            a = analyse(result.gains, args.step, points, step_limit=True, pool=pool, progress=progress)
            report, text = _report(a, f"Margins of the tuned gains ({path.name})", Path(args.report), args.pm, args.gm)
        except KeyboardInterrupt:
            raise Interrupted([path]) from None
    progress.close()
    print(f"wrote {path} (verified on the grid: {result.verified})")
    print(text)
    print(f"wrote {report}")
    return 0 if result.verified else 3


def _common(p: argparse.ArgumentParser, step: float) -> None:
    p.add_argument("--step", type=positive, default=step, help=f"communication step h in s (default {step:g})")
    p.add_argument("--grid", choices=GRID_NAMES, default="full",
                   help="operating-point grid (full: 5x5x5 configurations x 7 payloads 0-130 kg)")
    p.add_argument("--pm", type=between(0.0, 180.0, "deg"), default=60.0, help="target phase margin, deg (default 60)")
    p.add_argument("--gm", type=between(0.0, math.inf, "dB"), default=10.0, help="target gain margin, dB (default 10)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="processes evaluating the grid points (default: one per core; 1: this process alone)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def add_margins_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``margins``: the loop analysis of a gains file over the grid (table, plots)."""
    p = subparsers.add_parser("margins", help="gain/phase/delay margins and stability of the joint PIDs over a grid")
    p.add_argument("gains", nargs="?", default="default",
                   help="a gains TOML file, 'default' (PIDGains()) or 'paper' (Table 5 as printed)")
    _common(p, DEFAULT_STEP)
    p.add_argument("--out", default="out/margins", help="report folder (default: out/margins)")
    p.add_argument("--no-step-limit", action="store_true", help="skip the largest-stable-step search")
    p.add_argument("--between", type=positive_int, default=100,
                   help="a schedule's random in-between configurations to analyse (default 100)")
    p.set_defaults(func=_margins)
    return p


def _class_bounds(text: str) -> tuple[float, ...]:
    """``--classes``: 'none' or increasing payloads in kg, comma-separated."""
    if text.strip().lower() == "none":
        return ()
    try:
        bounds = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected payloads in kg, comma-separated, or 'none', got {text!r}"
                                         ) from None
    if not all(0.0 < b < math.inf for b in bounds) or any(b <= a for a, b in itertools.pairwise(bounds)):
        raise argparse.ArgumentTypeError(f"expected increasing payloads > 0 kg, got {text!r}")
    return bounds


def add_tune_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``tune``: PI gains for a communication step and target margins, written as a gains file."""
    p = subparsers.add_parser("tune", help="tune the joint PIDs for a communication step and target margins")
    _common(p, 1e-3)
    p.add_argument("--out", default="gains.toml", help="gains file to write (default: gains.toml)")
    p.add_argument("--report", default="out/tune", help="report folder (default: out/tune)")
    p.add_argument("--schedule", action="store_true",
                   help="tune a gain schedule on q (every node of the 5x5x5 grid over its holdable payloads)")
    p.add_argument("--between", type=positive_int, default=100,
                   help="random in-between configurations of --schedule's analysis (default 100)")
    p.add_argument("--classes", type=_class_bounds, default=None,
                   help="--schedule's payload class boundaries in kg, comma-separated, or 'none' for a schedule on "
                        "q alone (default 15,30,45,60,75,90,105,120)")
    p.set_defaults(func=_tune)
    return p
