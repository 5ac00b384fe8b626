"""wallmo: co-simulate the WallMo glass-installation arm (the arm as an FMU, the paper's saturation-aware
controller as the Python master), study generators and operator inputs, tune the joint loops."""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from dataclasses import replace
from importlib import metadata
from pathlib import Path

from fmpy.model_description import ModelDescription

from .files import Interrupted, absolute, read_text, replacing
from .generators import GENERATORS
from .master import ORDERINGS
from .options import positive, positive_int
from .plant import FMI_VERSIONS, FMUCallError, fmu_path, refused_parameter
from .scenario import (
    MAX_STEPS,
    MAX_SUBSTEPS,
    Scenario,
    ScenarioError,
    did_you_mean,
    installed_model_description,
    list_shipped,
    range_error,
    read_gains,
    shipped,
    with_parameters,
)
from .tuning.cli import add_margins_parser, add_tune_parser

__all__ = [
    "EXIT_CODES",
    "EXIT_ERROR",
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "build_parser",
    "main",
]

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
"""The exit codes of every subcommand (the README lists them)."""

EXIT_CODES = f"""exit codes:
  {EXIT_OK}    ok: the command ran and its result passed its check
  {EXIT_ERROR}    bad input (a file, a key, a value) or an error while running; one line on stderr says which
  {EXIT_USAGE}    usage: an unknown option or a value of the wrong kind
  {EXIT_FAILED}    ran, but the result fails its check (the verdict of a run, the margins of a loop)
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C); finished outputs are kept, no partial file is left"""


def _version() -> str:
    try:
        return metadata.version("wallmo")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def _fmu_export(args: argparse.Namespace) -> int:
    if args.controller is not None:
        if args.fmi_version != 2 or args.scalar:
            raise ScenarioError(f"fmu export --controller: --fmi-version {args.fmi_version}: the controller FMU is FMI "
                                "2.0 (pythonfmu writes no other)")  # fmt: skip
        return _interop_export(args, "fmu export --controller", ".fmu")
    if args.scalar and args.fmi_version != 3:
        print("wallmo fmu export: --scalar is for FMI 3.0 (--fmi-version 3); WallMo.fmu (FMI 2.0) has no arrays",
              file=sys.stderr)  # fmt: skip
        return EXIT_USAGE
    source = fmu_path(args.fmi_version, scalar=args.scalar)
    dest = Path(args.path)
    if args.path.endswith(("/", "\\")) or dest.is_dir():
        if not dest.is_dir():
            raise ScenarioError(f"fmu export {args.path}: no such folder")
        dest = dest / source.name
    elif dest.suffix != ".fmu":
        raise ScenarioError(f"fmu export {args.path}: give a file name ending in .fmu, or an existing folder")
    elif not dest.parent.is_dir():
        raise ScenarioError(f"fmu export {args.path}: no such folder {dest.parent}")
    if dest.exists() and dest.resolve() == source.resolve():
        raise ScenarioError(f"fmu export {args.path}: that is the installed FMU itself; choose another path")
    with replacing(dest) as tmp:
        shutil.copyfile(source, tmp)
    print(f"wrote {dest}")
    return EXIT_OK


def _interop_export(args: argparse.Namespace, command: str, suffix: str) -> int:
    """The controller FMU (``fmu export --controller``) or the SSP package (``ssp export``) of a scenario."""
    if not args.path.endswith(suffix):
        raise ScenarioError(f"{command} {args.path}: give a file name ending in {suffix}")
    dest = Path(args.path)
    if not dest.parent.is_dir():
        raise ScenarioError(f"{command} {args.path}: no such folder {dest.parent}")
    scenario = _scenario(args.controller if suffix == ".fmu" else args.scenario)
    if suffix == ".fmu":
        from .interop.fmu import export_controller

        export_controller(scenario, dest)
    else:
        from .interop.ssp import export_ssp

        export_ssp(scenario, dest)
    print(f"wrote {dest}")
    return EXIT_OK


def _parse_sets(items: list[str]) -> dict[str, float]:
    """NAME=VALUE pairs of --set as FMU parameters."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise ScenarioError(f"--set {item!r}: expected NAME=NUMBER, e.g. m_payload=130")
        if not math.isfinite(number):
            raise ScenarioError(f"--set {item}: the value must be a finite number")
        out[name.strip()] = number
    return out


def _check_set_names(md: ModelDescription, sets: dict[str, float], start_given: bool = False) -> None:
    """Each --set names a settable parameter of the FMU (not q_start when the scenario has a [start]); the message
    says what the user may have meant."""
    variables = {v.name: v for v in md.modelVariables}
    parameters = [v.name for v in md.modelVariables if v.causality == "parameter"]
    for name, value in sets.items():
        given = f"--set {name}={value:g}"
        var = variables.get(name)
        if var is None:
            elements = [p for p in parameters if p.startswith(f"{name}[")]
            hint = (
                f"; it is an array: set one element, {', '.join(elements)}"
                if elements
                else did_you_mean(name, parameters) or f"; parameters: {', '.join(parameters)}"
            )
            raise ScenarioError(f"{given}: the FMU has no parameter {name!r}{hint}")
        if var.causality != "parameter":
            article = "an" if var.causality[0] in "aeiou" else "a"
            # The description says what a calculated parameter follows from, so what to set instead.
            raise ScenarioError(
                f"{given}: {name} is {article} {var.causality} of the FMU, not a parameter ({name}: {var.description})"
            )
        outside = range_error(var, value)
        if outside:
            raise ScenarioError(f"{given}: {outside} ({name}: {var.description})")
        if name.startswith("q_start[") and start_given:
            raise ScenarioError(f"{given}: the scenario sets the start in its [start] table; change it there")


def _check_values(scenario: Scenario, sets: dict[str, float]) -> None:
    """The FMU's own check of the parameter values, named by where they came from (an option or the file)."""
    refused = refused_parameter(scenario.fmu_parameters())
    if refused is None:
        return
    name, reason = refused
    md = scenario.resolved_model_description()
    var = next((v for v in md.modelVariables if v.name == name), None)
    about = f" ({name}: {var.description})" if var is not None and var.description else ""
    if name in sets:
        raise ScenarioError(f"--set {name}={sets[name]:g}: the FMU refuses it: {reason}{about}")
    if name is not None and name in scenario.parameters:
        raise ScenarioError(f"{_where(scenario)}: parameters.{name}: the FMU refuses it: {reason}{about}")
    raise ScenarioError(f"{_where(scenario)}: the FMU refuses the scenario's parameters: {reason}{about}")


def _where(scenario: Scenario) -> str:
    """The scenario as the user named it: a shipped one by its name, not by where the package is installed."""
    source = Path(str(scenario.source))
    if scenario.name in list_shipped() and source == shipped(scenario.name):
        return f"the shipped scenario {scenario.name!r}"
    return str(source)


def _scenario(
    name_or_path: str,
    sets: list[str] | None = None,
    *,
    step: float | None = None,
    duration: float | None = None,
    gains: str | None = None,
    force: bool = False,
) -> Scenario:
    """A scenario file or shipped name, with the command line's overrides, checked against the FMU; ``force`` lifts
    the resource limits (harness.scenario.MAX_STEPS, MAX_SUBSTEPS)."""
    path = Path(name_or_path)
    if not path.is_file():
        if name_or_path not in list_shipped():
            raise ScenarioError(f"{name_or_path}: no such file or shipped scenario ({', '.join(list_shipped())})")
        path = shipped(name_or_path)
    scenario = Scenario.load(path, force=force)
    overrides: dict[str, object] = {}
    if step is not None or duration is not None:
        h = step if step is not None else scenario.step
        t = duration if duration is not None else scenario.duration
        n = round(t / h)
        if n < 1 or abs(n * h - t) > 1e-9 * t:
            given = " ".join(f"--{k} {v:g}" for k, v in (("step", step), ("duration", duration)) if v is not None)
            raise ScenarioError(f"{given}: the duration {t:g} s is not a whole number of steps of {h:g} s")
        overrides |= {"step": h, "duration": t}
    if gains is not None:
        overrides |= {"pid": read_gains(gains, f"--gains {gains}"), "gains_file": absolute(gains)}
    parsed = _parse_sets(sets or [])
    if parsed:
        start_given = scenario.start_q is not None or scenario.start_pose is not None
        _check_set_names(scenario.resolved_model_description(), parsed, start_given)
        overrides["parameters"] = {**scenario.parameters, **parsed}
    if overrides:
        scenario = scenario.with_overrides(**overrides)
        scenario.check_fmu()
    _check_values(scenario, parsed)
    if not force:
        from .tuning.stable_step import StepLimits

        why = StepLimits().refusal(scenario.pid, scenario.fmu_parameters(), scenario.P, scenario.step)
        if why:
            given = (f"--step {step:g}" if step is not None else f"--gains {gains}" if gains is not None
                     else f"{_where(scenario)}: step")  # fmt: skip
            raise ScenarioError(f"{given}: {why}; or --force to run it anyway")
    return scenario


def _stem(scenario: Scenario, rule: str, fmi_version: int) -> str:
    """The name of a run's output files: scenario, generator and FMI version, so that no run overwrites another's."""
    return f"{scenario.name}_{rule}_fmi{fmi_version}"


def _run(args: argparse.Namespace) -> int:
    from .master import run_scenario
    from .plots import plot_run
    from .verdict import judge

    scenario = _scenario(
        args.scenario, args.set, step=args.step, duration=args.duration, gains=args.gains, force=args.force
    )
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"--out {args.out}: is a file, not a folder")
    rule = args.generator or scenario.generator
    if not scenario.sample()[1].any():
        print(f"wallmo: warning: {scenario.name}: the joystick stays at 0 for the whole run ({scenario.duration:g} s), "
              "so the path does not move; is the profile's time within the run?", file=sys.stderr)  # fmt: skip
    rec = run_scenario(
        scenario, rule=rule, progress=not args.quiet, realtime=args.realtime, fmi_version=args.fmi_version,
        ordering=args.ordering,
    )
    verdict = judge(rec, scenario)
    stem = _stem(scenario, rule, args.fmi_version) + ("" if args.ordering == ORDERINGS[0] else f"_{args.ordering}")
    kept: list[Path] = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        rec.write_csv(out / f"{stem}.csv", every=args.every)
        kept.append(out / f"{stem}.csv")
        plot_run(rec, scenario.resolved_model_description(), out / f"{stem}.png", title=f"{scenario.name}: {rule}")
        kept.append(out / f"{stem}.png")
        if args.animate:
            from .animate import animate

            info = animate(rec.columns(), scenario.resolved_model_description(), out / f"{stem}.gif")
            kept.append(info.path)
    except KeyboardInterrupt:
        raise Interrupted(kept) from None
    print(f"{scenario.name} ({rule}): {verdict.summary()}")
    if verdict.stopped_at_edge:
        print(f"wallmo: warning: the path stopped short of its target at the workspace edge: {verdict.edge}",
              file=sys.stderr)  # fmt: skip
    print(f"wrote {', '.join(str(p) for p in kept)}")
    return EXIT_OK if verdict.passed else EXIT_FAILED


def _compare(args: argparse.Namespace) -> int:
    from .master import run_scenario
    from .verdict import judge

    scenario = _scenario(args.scenario, args.set, force=args.force)
    rows = []
    for rule in GENERATORS:
        rec = run_scenario(scenario, rule=rule, progress=False, fmi_version=args.fmi_version)
        v = judge(rec, scenario)
        sat = (rec["sat1"] != 0) | (rec["sat2"] != 0) | (rec["sat3"] != 0)
        verdict = "pass" if v.passed else "fail: " + ", ".join(f.split(":", 1)[0] for f in v.failures)
        rows.append(
            f"| {rule} | {v.max_deviation_mm:.3f} | {v.max_orientation_error_mrad:.3f} | "
            f"{100 * sat.mean():.0f} % | {rec['s'][-1]:.4f} | {verdict} |"
        )
    print("| generator | max deviation [mm] | max orientation error [mrad] | saturated steps | s at the end | "
          "verdict |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))
    return EXIT_OK


def _optimal(args: argparse.Namespace) -> int:
    from .master import run_scenario
    from .optimal import NoTargetError, ToppraMissingError, optimal_traversal
    from .verdict import judge

    scenario = _scenario(args.scenario, args.set, force=args.force)
    try:
        opt = optimal_traversal(scenario)
    except NoTargetError as e:
        print(f"wallmo optimal: {e}", file=sys.stderr)
        return EXIT_USAGE
    except ToppraMissingError as e:
        print(f"wallmo optimal: {e}", file=sys.stderr)
        return EXIT_ERROR
    if not opt.ok:
        print(f"wallmo optimal: {scenario.name}: no time-optimal bound: {opt.reason}", file=sys.stderr)
        return EXIT_ERROR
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
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import load_sweep, run_sweep
    from .sweep.engines import DaskMissingError
    from .sweep.spec import override_base

    if args.workers is not None and (args.scheduler or args.dask_local):
        print("wallmo sweep: --workers is for the local engine; give it or --scheduler / --dask-local",
              file=sys.stderr)
        return EXIT_USAGE
    spec = replace(override_base(load_sweep(args.spec), args.step, args.gains), force=args.force)
    out = Path(args.out) if args.out else Path("out") / f"sweep_{spec.name}"
    try:
        outcome = run_sweep(
            spec, out, workers=args.workers, scheduler=args.scheduler, dask_local=args.dask_local,
            timeout=args.timeout, keep_runs=args.keep_runs, progress=not args.quiet,
            log=lambda line: print(line, file=sys.stderr),
        )  # fmt: skip
    except DaskMissingError as e:
        print(f"wallmo sweep: {e}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(
            f"\nwallmo sweep: interrupted; the finished cases are kept in {out / 'results.csv'}, and "
            f"`wallmo sweep {args.spec} --out {out}` runs the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(
        f"{spec.name}: {outcome.passed} of {outcome.total} cases passed"
        + (f" ({outcome.not_ok} did not run to the end: error or timeout)" if outcome.not_ok else "")
        + (f"; {outcome.resumed} were already done" if outcome.resumed else "")
    )
    print(f"wrote {out / 'results.csv'}, {out / 'summary.md'} and plots")
    return EXIT_OK if outcome.all_passed else EXIT_FAILED


def _animate(args: argparse.Namespace) -> int:
    from .animate import animate
    from .master import read_csv
    source = Path(args.run)
    if not source.is_file():
        raise ScenarioError(f"{args.run}: no such run CSV (wallmo run writes one)")
    columns = read_csv(source)
    dest = Path(args.out) if args.out else source.with_suffix(".gif")
    sets = _parse_sets(args.set)
    _check_set_names(installed_model_description(), sets)
    md = with_parameters(installed_model_description(), sets)
    try:
        info = animate(columns, md, dest, fps=args.fps, speed=args.speed)
    except KeyboardInterrupt:
        raise Interrupted([]) from None
    print(f"wrote {info.path}: {info.frames} frames, {info.size / 1024:.0f} KiB")
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from .report import regenerate, stale

    path = Path(args.path)
    text = read_text(path)
    if args.check:
        old = stale(text)
        if old:
            print(f"{path}: stale tables: {', '.join(old)} (wallmo report readme {args.path} writes them)")
            return EXIT_FAILED
        print(f"{path}: every generated table matches a fresh run")
        return EXIT_OK
    new = regenerate(text)
    with replacing(path) as tmp:
        tmp.write_text(new, encoding="utf-8")
    print(f"wrote {path}" if new != text else f"{path}: unchanged")
    return EXIT_OK


def _demo(args: argparse.Namespace) -> int:
    argv = ["run", "lift", "--out", args.out, *(["--quiet"] if args.quiet else [])]
    return _run(build_parser().parse_args(argv))


def _bench(args: argparse.Namespace) -> int:
    from . import bench

    if args.sweep:
        from .sweep import bench as sweep_bench

        print(sweep_bench.report(quick=args.quick))
    else:
        print(bench.report(quick=args.quick))
    return EXIT_OK


def _add_fmi_version(
    parser: argparse.ArgumentParser, text: str = "co-simulate WallMo.fmu (2, default) or WallMo3.fmu (3)"
) -> None:
    """Add ``--fmi-version {2,3}`` to one subcommand's parser."""
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, default=2, help=text)


def _add_set(parser: argparse.ArgumentParser) -> None:
    """``--set NAME=VALUE`` and ``--force``, the options of every command that runs a scenario."""
    parser.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE",
        help="an FMU parameter, e.g. m_payload=130 or \"kf[3]=0.6\" (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--force", action="store_true",
        help=f"run what would be refused: beyond the resource limits ({MAX_STEPS} steps, {MAX_SUBSTEPS} integrator "
        "steps per step) or at a step above the gains' largest stable step",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(
        prog="wallmo", description=__doc__, epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"wallmo {_version()}")
    parser.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    fmu = sub.add_parser("fmu", help="the arm FMU").add_subparsers(dest="fmu_command", required=True)
    export = fmu.add_parser("export", help="write WallMo.fmu (or WallMo3.fmu, WallMo3s.fmu) for other FMI tools")
    _add_fmi_version(export, "which FMU: 2 for WallMo.fmu (default), 3 for WallMo3.fmu")
    export.add_argument(
        "--scalar", action="store_true",
        help="with --fmi-version 3: WallMo3s.fmu, the FMI 3.0 FMU without arrays (the FMI 2.0 names q[1], ...), "
        "for importers that do not support FMI 3.0 arrays",
    )  # fmt: skip
    export.add_argument("--controller", metavar="SCENARIO", help="write the scenario's controller as an FMI 2.0 "
                        "Co-Simulation FMU instead (built with pythonfmu; its host needs Python with wallmo)")
    export.add_argument("path", help="file (.fmu) or existing folder to write to (--controller: a .fmu file)")
    export.set_defaults(func=_fmu_export)

    ssp = sub.add_parser("ssp", help="the closed loop as an SSP package").add_subparsers(
        dest="ssp_command", required=True)
    ssp_export = ssp.add_parser("export", help="write an SSP 1.0 file: the plant FMU, the scenario's controller "
                                "FMU, their connections, parameters and step")  # fmt: skip
    ssp_export.add_argument("scenario", help="a scenario TOML file or a shipped one")
    ssp_export.add_argument("path", help="the .ssp file to write")
    ssp_export.set_defaults(func=lambda args: _interop_export(args, "ssp export", ".ssp"))

    run = sub.add_parser(
        "run", help="co-simulate a scenario: verdict, CSV and plot",
        description="Co-simulate a scenario and judge the run (exit 3 if it fails: off the path by more than "
        "1.5 mm, an end stop, a runaway, a reachable target not reached). Writes NAME_GENERATOR_fmiV.csv and .png "
        "into --out.", epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    run.add_argument("scenario", help=f"a scenario TOML file or a shipped one ({', '.join(list_shipped())})")
    run.add_argument("--generator", choices=GENERATORS, help="override the scenario's generator")
    run.add_argument("--gains", metavar="FILE", help="a gains TOML file instead of the scenario's gains")
    run.add_argument("--step", type=positive, metavar="H", help="communication step in s instead of the scenario's")
    run.add_argument("--duration", type=positive, metavar="T", help="run length in s instead of the scenario's")
    _add_set(run)
    _add_fmi_version(run)
    run.add_argument("--out", default="out", help="output folder (default: out)")
    run.add_argument("--every", type=positive_int, default=1, metavar="N",
                     help="record every N-th step in the CSV (default 1: every step; the end state is always there)")
    run.add_argument("--animate", action="store_true", help="also write an animation of the arm (GIF)")
    run.add_argument("--realtime", action="store_true", help="pace the run at wall-clock speed")
    run.add_argument("--ordering", choices=ORDERINGS, default=ORDERINGS[0],
                     help="controller and plant in a step: gauss-seidel (default: the plant gets the command of its "
                     "outputs at t_k) or jacobi (both step in parallel, the command one step late, as libcosim runs "
                     "an SSP of the loop)")  # fmt: skip
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_run)

    compare = sub.add_parser("compare", help="run a scenario with every generator and print a table")
    compare.add_argument("scenario", help="a scenario TOML file or a shipped one")
    _add_set(compare)
    _add_fmi_version(compare)
    compare.set_defaults(func=_compare)

    optimal = sub.add_parser(
        "optimal",
        help="the time-optimal bound (TOPP-RA) of a scenario's targeted path, and each generator's time against it",
    )
    optimal.add_argument("scenario", help="a scenario TOML file or a shipped one, with a target")
    _add_set(optimal)
    _add_fmi_version(
        optimal, "co-simulate WallMo.fmu (2, default) or WallMo3.fmu (3); the bound comes from WallMo.fmu's Model "
        "Exchange interface",
    )  # fmt: skip
    optimal.set_defaults(func=_optimal)

    demo = sub.add_parser("demo", help="the paper's Lift experiment with the saturation-aware generator")
    demo.add_argument("--out", default="out", help="output folder (default: out)")
    demo.add_argument("--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=_demo)

    animate = sub.add_parser("animate", help="an animation (GIF) of the arm from a run's CSV")
    animate.add_argument("run", help="a CSV written by wallmo run")
    animate.add_argument("--out", help="the animation file, .gif (or .mp4 where ffmpeg is installed); default: "
                         "the CSV's name with .gif")  # fmt: skip
    animate.add_argument("--fps", type=positive, default=25.0, help="frames per second (default 25)")
    animate.add_argument("--speed", type=positive, default=1.0,
                         help="1 for real time (default), 0.25 for four times slower")  # fmt: skip
    animate.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE",
        help="a geometry parameter the run was made with, where it differs from the FMU's (e.g. a2=0.2)",
    )  # fmt: skip
    animate.set_defaults(func=_animate)

    sweep = sub.add_parser("sweep", help="run a sweep file's cases on local cores or a Dask cluster")
    sweep.add_argument("spec", help="a sweep TOML file or a shipped one (harness/sweeps: smoke, acceptance)")
    sweep.add_argument("--out", help="results folder (default: out/sweep_NAME); run again to resume it")
    sweep.add_argument("--workers", type=positive_int, help="local worker processes (default: one per core)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786)")
    sweep.add_argument("--dask-local", type=positive_int, metavar="N", help="run on a Dask LocalCluster of N workers")
    sweep.add_argument("--timeout", type=positive, default=600.0, help="time limit of one case, s (default: 600)")
    sweep.add_argument("--step", type=positive, metavar="H", help="every case's communication step in s instead of "
                       "the base scenario's")
    sweep.add_argument("--gains", metavar="FILE", help="a gains TOML file (fixed gains or a schedule) for every case "
                       "instead of the base scenario's gains")
    sweep.add_argument("--keep-runs", action="store_true", help="also write each case's per-step CSV (DIR/runs)")
    sweep.add_argument("--force", action="store_true", help="run the cases `wallmo run` would refuse without "
                       "--force (beyond the resource limits, or a step above the gains' largest stable step)")
    sweep.add_argument("--quiet", action="store_true", help="no progress")
    sweep.set_defaults(func=_sweep)

    report = sub.add_parser("report", help="regenerate the README's result tables from fresh runs")
    report.add_argument("what", choices=("readme",), help="readme: the tables between <!-- report: NAME --> markers")
    report.add_argument("path", nargs="?", default="README.md", help="the Markdown file (default: README.md)")
    report.add_argument("--check", action="store_true", help="only compare; exit 3 if a table is stale")
    report.set_defaults(func=_report)

    add_margins_parser(sub)
    add_tune_parser(sub)

    bench = sub.add_parser("bench", help="benchmarks of the plant FMU (medians, printed)")
    bench.add_argument("--quick", action="store_true", help="a short smoke run")
    bench.add_argument("--sweep", action="store_true", help="the sweep engines instead: cases per second, scaling")
    bench.set_defaults(func=_bench)
    return parser


def _one_line(message: str) -> str:
    """A message as one line: control characters from what the user typed (a key, a file name) escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``wallmo`` command: one line on stderr for an error (``--debug``: the traceback)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except Interrupted as e:
        kept = f"kept {', '.join(str(p) for p in e.kept)}" if e.kept else "nothing written"
        print(f"\nwallmo: interrupted; {kept}; no partial file left", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("\nwallmo: interrupted; outputs finished before it are kept, no partial file left", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (FMUCallError, OSError, ValueError) as e:
        if args.debug:
            raise
        print(f"wallmo: {_one_line(str(e))}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
