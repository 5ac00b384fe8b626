"""``wallmo fmu export --controller SCENARIO PATH``: the controller of a scenario as an FMI 2.0 Co-Simulation FMU.

The FMU is built with pythonfmu from :mod:`harness.interop.wallmo_controller`, whose doStep is one step of
:class:`harness.interop.controller.ControllerChain` (the master's classes; no second copy of the chain).  The
scenario travels inside the FMU as ``resources/scenario/scenario.toml``, made self-contained: a gains file or a
joystick CSV it names is copied beside it and the key rewritten to the copy.  Its key scalars are the FMU's
parameters (:func:`harness.interop.controller.tunable_parameters`), its step the FMU's DefaultExperiment step
and the only communication step the FMU accepts.

The FMU needs its host to run Python with this package (and pythonfmu) installed: pythonfmu's binary calls into
the Python of the process that loads it (see the README, "The closed loop in other tools").
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from ..files import replacing
from ..scenario import Scenario, ScenarioError

__all__ = ["CONTROLLER_MODEL", "export_controller", "self_contained"]

CONTROLLER_MODEL = "WallMoController"
"""The controller FMU's model name and model identifier (its binary's name)."""

_SCRIPT = Path(__file__).with_name("wallmo_controller.py")


def _require_pythonfmu() -> Any:
    try:
        from pythonfmu import FmuBuilder
    except ImportError:
        raise ScenarioError(
            "fmu export --controller needs pythonfmu: pip install 'wallmo[interop]'"
        ) from None
    if not FmuBuilder.has_binary():
        raise ScenarioError("fmu export --controller: pythonfmu has no FMU binary for this platform")
    return FmuBuilder


def self_contained(scenario: Scenario) -> dict[str, bytes]:
    """The scenario's file and the files it names, as file name -> content for one folder: ``scenario.toml`` with
    a gains file renamed ``gains.toml`` and a joystick CSV ``joystick.csv`` (the keys rewritten to them)."""
    source = scenario.source
    if not isinstance(source, Path):
        raise ScenarioError(f"{source}: the controller FMU embeds a scenario file; this scenario has none")
    data: dict[str, Any] = tomllib.loads(source.read_text(encoding="utf-8"))
    files: dict[str, bytes] = {}
    data.setdefault("name", scenario.name)
    control = data.get("control")
    if isinstance(control, dict) and isinstance(control.get("gains"), str):
        files["gains.toml"] = (source.parent / control["gains"]).read_bytes()
        control["gains"] = "gains.toml"
    joystick = data.get("joystick")
    profile = joystick.get("profile") if isinstance(joystick, dict) else None
    if isinstance(profile, str):
        files["joystick.csv"] = (source.parent / profile).read_bytes()
        joystick["profile"] = "joystick.csv"  # type: ignore[index]
    elif isinstance(profile, dict) and profile.get("kind") == "csv" and isinstance(profile.get("file"), str):
        files["joystick.csv"] = (source.parent / profile["file"]).read_bytes()
        profile["file"] = "joystick.csv"
    files["scenario.toml"] = tomli_w.dumps(data).encode("utf-8")
    return files


def export_controller(scenario: Scenario, dest: Path) -> Path:
    """Write the controller FMU of ``scenario`` to ``dest`` (a .fmu file), whole or not at all; returns dest."""
    builder = _require_pythonfmu()
    files = self_contained(scenario)
    with tempfile.TemporaryDirectory(prefix="wallmo-controller-") as tmp:
        folder = Path(tmp) / "scenario"
        folder.mkdir()
        for name, content in files.items():
            (folder / name).write_bytes(content)
        # The embedded copy must read back as the scenario it came from (same run), or the FMU would run another.
        copy = Scenario.load(folder / "scenario.toml")
        if copy != scenario:
            raise ScenarioError(f"{scenario.source}: the self-contained copy of the scenario reads differently")
        build = Path(tmp) / "build"
        path, imported = list(sys.path), _SCRIPT.stem in sys.modules
        try:
            built = builder.build_FMU(
                _SCRIPT, dest=build, project_files=[folder], canHandleVariableCommunicationStepSize=False
            )
        finally:
            # pythonfmu leaves the model's folder on sys.path and its module imported under a top-level name.
            sys.path[:] = path
            if not imported:
                sys.modules.pop(_SCRIPT.stem, None)
        with replacing(dest) as out:
            shutil.copyfile(built, out)
    return dest
