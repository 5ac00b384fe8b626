"""The ``wallmo`` command line."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from .generators import GENERATORS
from .plant import FMI_VERSIONS, FMUCallError, fmu_path
from .scenario import Scenario, ScenarioError, list_shipped, shipped
from .tuning.cli import add_margins_parser, add_tune_parser


def _fmu_export(args: argparse.Namespace) -> int:
    source = fmu_path(args.fmi_version)
    dest = Path(args.path)
    if dest.is_dir():
        dest = dest / source.name
    if dest.suffix != ".fmu":
        print(f"wallmo: {dest} should end in .fmu", file=sys.stderr)
        return 2
    shutil.copyfile(source, dest)
    print(f"wrote {dest}")
    return 0


def _parse_sets(items: list[str]) -> dict[str, float]:
    """NAME=VALUE pairs of --set as FMU parameters."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise ScenarioError(f"--set {item!r}: expected NAME=NUMBER, e.g. m_payload=130")
    return out


def _scenario(name_or_path: str, sets: list[str] | None = None) -> Scenario:
    path = Path(name_or_path)
    if not path.is_file():
        if name_or_path not in list_shipped():
            raise ScenarioError(f"{name_or_path}: no such file or shipped scenario ({', '.join(list_shipped())})")
        path = shipped(name_or_path)
    scenario = Scenario.load(path)
    if sets:
        scenario = scenario.with_overrides(parameters={**scenario.parameters, **_parse_sets(sets)})
        scenario.check_fmu()
    return scenario


def _run(args: argparse.Namespace) -> int:
    from .master import run_scenario
    from .plots import plot_run

    scenario = _scenario(args.scenario, args.set)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rule = args.generator or scenario.generator
    rec = run_scenario(
        scenario, rule=rule, progress=not args.quiet, realtime=args.realtime, fmi_version=args.fmi_version
    )
    from .verdict import judge

    stem = f"{scenario.name}_{rule}"
    rec.write_csv(out / f"{stem}.csv")
    plot_run(rec, scenario.resolved_model_description(), out / f"{stem}.png", title=f"{scenario.name}: {rule}")
    verdict = judge(rec, scenario)
    print(f"{scenario.name} ({rule}): {verdict.summary()}")
    print(f"wrote {out / (stem + '.csv')} and {out / (stem + '.png')}")
    return 0 if verdict.passed else 3


def _compare(args: argparse.Namespace) -> int:
    from .master import run_scenario
    from .verdict import judge

    scenario = _scenario(args.scenario, args.set)
    rows = []
    for rule in GENERATORS:
        rec = run_scenario(scenario, rule=rule, progress=False, fmi_version=args.fmi_version)
        v = judge(rec, scenario)
        sat = rec.data[:, -3:].any(axis=1)
        verdict = "pass" if v.passed else "fail: " + ", ".join(f.split(":", 1)[0] for f in v.failures)
        rows.append(
            f"| {rule} | {v.max_deviation_mm:.3f} | {v.max_orientation_error_mrad:.3f} | "
            f"{100 * sat.mean():.0f} % | {rec['s'][-1]:.4f} | {verdict} |"
        )
    print("| generator | max deviation [mm] | max orientation error [mrad] | saturated steps | s at the end | "
          "verdict |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


def _optimal(args: argparse.Namespace) -> int:
    import math

    from .master import run_scenario
    from .optimal import NoTargetError, ToppraMissingError, optimal_traversal
    from .verdict import judge

    scenario = _scenario(args.scenario, args.set)
    try:
        opt = optimal_traversal(scenario)
    except NoTargetError as e:
        print(f"wallmo optimal: {e}", file=sys.stderr)
        return 2
    except ToppraMissingError as e:
        print(f"wallmo optimal: {e}", file=sys.stderr)
        return 1
    if not opt.ok:
        print(f"wallmo optimal: {scenario.name}: no time-optimal bound: {opt.reason}", file=sys.stderr)
        return 1
    print(f"{scenario.name}, segment {opt.segment}: {opt.summary()}")
    rows = []
    for rule in GENERATORS:
        rec = run_scenario(scenario, rule=rule, progress=False, fmi_version=args.fmi_version)
        v = judge(rec, scenario)
        t = v.time_to_target
        reached = (f"{t:.4f}", f"{t / opt.time:.3f}") if math.isfinite(t) else ("not reached", "-")
        verdict = "pass" if v.passed else "fail: " + ", ".join(f.split(":", 1)[0] for f in v.failures)
        rows.append(f"| {rule} | {reached[0]} | {reached[1]} | {verdict} |")
    print("| generator | time to target [s] | ratio to the bound | verdict |")
    print("|---|---|---|---|")
    print("\n".join(rows))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import load_sweep, run_sweep
    from .sweep.engines import DaskMissingError

    if args.workers is not None and (args.scheduler or args.dask_local):
        print("wallmo sweep: --workers is for the local engine; give it or --scheduler / --dask-local",
              file=sys.stderr)
        return 2
    for name in ("workers", "dask_local"):
        v = getattr(args, name)
        if v is not None and v < 1:
            print(f"wallmo sweep: --{name.replace('_', '-')} must be at least 1, got {v}", file=sys.stderr)
            return 2
    if not args.timeout > 0:
        print(f"wallmo sweep: --timeout must be a positive number of seconds, got {args.timeout}", file=sys.stderr)
        return 2
    spec = load_sweep(args.spec)
    out = Path(args.out) if args.out else Path("out") / f"sweep_{spec.name}"
    try:
        outcome = run_sweep(
            spec, out, workers=args.workers, scheduler=args.scheduler, dask_local=args.dask_local,
            timeout=args.timeout, keep_runs=args.keep_runs, progress=not args.quiet,
            log=lambda line: print(line, file=sys.stderr),
        )  # fmt: skip
    except DaskMissingError as e:
        print(f"wallmo sweep: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"\nwallmo sweep: interrupted; the finished cases are kept in {out / 'results.csv'}, and "
            f"`wallmo sweep {args.spec} --out {out}` runs the rest",
            file=sys.stderr,
        )
        return 130
    print(
        f"{spec.name}: {outcome.passed} of {outcome.total} cases passed"
        + (f" ({outcome.not_ok} did not run to the end: error or timeout)" if outcome.not_ok else "")
        + (f"; {outcome.resumed} were already done" if outcome.resumed else "")
    )
    print(f"wrote {out / 'results.csv'}, {out / 'summary.md'} and plots")
    return 0 if outcome.all_passed else 3


def _demo(args: argparse.Namespace) -> int:
    args.scenario, args.generator, args.realtime, args.set, args.fmi_version = "lift", None, False, [], 2
    return _run(args)


def _bench(args: argparse.Namespace) -> int:
    from . import bench

    if args.sweep:
        from .sweep import bench as sweep_bench

        print(sweep_bench.report(quick=args.quick))
    else:
        print(bench.report(quick=args.quick))
    return 0


def _add_fmi_version(
    parser: argparse.ArgumentParser, text: str = "co-simulate WallMo.fmu (2, default) or WallMo3.fmu (3)"
) -> None:
    """Add ``--fmi-version {2,3}`` to one subcommand's parser."""
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, default=2, help=text)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="wallmo", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    fmu = sub.add_parser("fmu", help="the arm FMU").add_subparsers(dest="fmu_command", required=True)
    export = fmu.add_parser("export", help="write WallMo.fmu (or WallMo3.fmu) for other FMI tools")
    _add_fmi_version(export, "which FMU: 2 for WallMo.fmu (default), 3 for WallMo3.fmu")
    export.add_argument("path", help="file (.fmu) or folder to write to")
    export.set_defaults(func=_fmu_export)

    run = sub.add_parser("run", help="co-simulate a scenario: CSV and plot")
    run.add_argument("scenario", help=f"a scenario TOML file or a shipped one ({', '.join(list_shipped())})")
    run.add_argument("--generator", choices=GENERATORS, help="override the scenario's generator")
    run.add_argument("--out", default="out", help="output folder (default: out)")
    run.add_argument("--realtime", action="store_true", help="pace the run at wall-clock speed")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_fmi_version(run)
    run.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="an FMU parameter, e.g. m_payload=130"
    )
    run.set_defaults(func=_run)

    compare = sub.add_parser("compare", help="run a scenario with every generator and print a table")
    compare.add_argument("scenario", help="a scenario TOML file or a shipped one")
    compare.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="an FMU parameter")
    _add_fmi_version(compare)
    compare.set_defaults(func=_compare)

    optimal = sub.add_parser(
        "optimal",
        help="the time-optimal bound (TOPP-RA) of a scenario's targeted path, and each generator's time against it",
    )
    optimal.add_argument("scenario", help="a scenario TOML file or a shipped one, with a target")
    optimal.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="an FMU parameter")
    _add_fmi_version(
        optimal, "co-simulate WallMo.fmu (2, default) or WallMo3.fmu (3); the bound comes from WallMo.fmu's Model "
        "Exchange interface",
    )  # fmt: skip
    optimal.set_defaults(func=_optimal)

    demo = sub.add_parser("demo", help="the paper's Lift experiment with the saturation-aware generator")
    demo.add_argument("--out", default="out", help="output folder (default: out)")
    demo.add_argument("--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=_demo)

    sweep = sub.add_parser("sweep", help="run a sweep file's cases on local cores or a Dask cluster")
    sweep.add_argument("spec", help="a sweep TOML file or a shipped one (harness/sweeps: smoke, acceptance)")
    sweep.add_argument("--out", help="results folder (default: out/sweep_NAME); run again to resume it")
    sweep.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    sweep.add_argument("--dask-local", type=int, metavar="N", help="run on a Dask LocalCluster of N workers")
    sweep.add_argument("--timeout", type=float, default=600.0, help="time limit of one case, s (default: 600)")
    sweep.add_argument("--keep-runs", action="store_true", help="also write each case's per-step CSV (DIR/runs)")
    sweep.add_argument("--quiet", action="store_true", help="no progress")
    sweep.set_defaults(func=_sweep)

    add_margins_parser(sub)
    add_tune_parser(sub)

    bench = sub.add_parser("bench", help="benchmarks of the plant FMU (medians, printed)")
    bench.add_argument("--quick", action="store_true", help="a short smoke run")
    bench.add_argument("--sweep", action="store_true", help="the sweep engines instead: cases per second, scaling")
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
