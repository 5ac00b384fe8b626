"""The ``wallmo`` command line."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from . import openloop
from .plant import FMUCallError, Plant, fmu_path


def _fmu_export(args: argparse.Namespace) -> int:
    dest = Path(args.path)
    if dest.is_dir():
        dest = dest / "WallMo.fmu"
    if dest.suffix != ".fmu":
        print(f"wallmo: {dest} should end in .fmu", file=sys.stderr)
        return 2
    shutil.copyfile(fmu_path(), dest)
    print(f"wrote {dest}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with Plant() as plant:
        run = openloop.hold_and_wiggle(plant, duration=args.duration, step=args.step)
    openloop.write_csv(run, out / "openloop.csv")
    openloop.plot(run, out / "openloop.png")
    q = run.real[:, 0:3]
    print(f"open-loop run of {args.duration} s at step {args.step} s: {len(run.t)} samples")
    print("joint excursion (max - min): " + ", ".join(f"q{i + 1} {np.ptp(q[:, i]):.4g}" for i in range(3)))
    print(f"wrote {out / 'openloop.csv'} and {out / 'openloop.png'}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from . import bench

    print(bench.report(quick=args.quick))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="wallmo", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    fmu = sub.add_parser("fmu", help="the arm FMU").add_subparsers(dest="fmu_command", required=True)
    export = fmu.add_parser("export", help="write WallMo.fmu for other FMI tools")
    export.add_argument("path", help="file (.fmu) or folder to write to")
    export.set_defaults(func=_fmu_export)

    demo = sub.add_parser("demo", help="open-loop run of the arm: CSV and plot")
    demo.add_argument("--out", default="out", help="output folder (default: out)")
    demo.add_argument("--duration", type=float, default=2.0, help="seconds (default: 2)")
    demo.add_argument("--step", type=float, default=1e-3, help="communication step in s (default: 1e-3)")
    demo.set_defaults(func=_demo)

    bench = sub.add_parser("bench", help="benchmarks of the plant FMU (medians, printed)")
    bench.add_argument("--quick", action="store_true", help="a short smoke run")
    bench.set_defaults(func=_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``wallmo`` command."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (FMUCallError, FileNotFoundError, ValueError) as e:
        print(f"wallmo: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
