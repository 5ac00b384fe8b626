"""The FMU as other FMI tools see it: valid, simulable as CS and ME, rebuildable from its shipped sources, with a
range for every parameter that the FMU itself enforces."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.model_description import ModelDescription
from fmpy.validation import validate_fmu

from harness import bench
from harness.cli import main as wallmo
from harness.plant import FMUCallError, Plant, fmu_path


def test_validate_fmu_reports_no_problem(fmu_file: Path) -> None:
    assert validate_fmu(str(fmu_file)) == []


def test_archive_layout(fmu_file: Path, model_description: ModelDescription) -> None:
    names = set(zipfile.ZipFile(fmu_file).namelist())
    assert "modelDescription.xml" in names
    assert "binaries/linux64/WallMo.so" in names
    listed = {f for b in model_description.buildConfigurations for s in b.sourceFileSets for f in s.sourceFiles}
    assert listed == {"model.c", "variables.c", "instance.c", "fmi2.c"}
    for source in listed | {"model.h", "variables.h"}:
        assert f"sources/{source}" in names
    assert model_description.coSimulation.modelIdentifier == "WallMo"
    assert model_description.modelExchange.modelIdentifier == "WallMo"


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmpy_simulates_both_interfaces(fmu_file: Path, fmi_type: str) -> None:
    """fmpy's own simulate_fmu with its defaults (zero torque: the arm falls into its end stops) runs to the
    end with finite states."""
    result = simulate_fmu(
        str(fmu_file), fmi_type=fmi_type, stop_time=0.1, output_interval=1e-3, output=["q[1]", "q[2]", "q[3]"]
    )
    assert len(result) > 50
    assert np.all(np.isfinite(result["q[2]"]))


def test_cs_and_me_agree_through_fmpy(fmu_file: Path) -> None:
    kwargs = {"stop_time": 0.2, "output_interval": 1e-2, "output": ["q[1]", "q[2]", "q[3]"]}
    cs = simulate_fmu(str(fmu_file), fmi_type="CoSimulation", step_size=1e-4, **kwargs)
    me = simulate_fmu(str(fmu_file), fmi_type="ModelExchange", relative_tolerance=1e-10, **kwargs)
    for name in ("q[1]", "q[2]", "q[3]"):
        assert np.interp(0.2, me["time"], me[name]) == pytest.approx(np.interp(0.2, cs["time"], cs[name]), abs=1e-6)


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs cmake")
@pytest.mark.parametrize(
    ("fmi_version", "scalar", "binary", "output"),
    [(2, False, "linux64/WallMo.so", "q[2]"), (3, False, "x86_64-linux/WallMo3.so", "q"),
     (3, True, "x86_64-linux/WallMo3s.so", "q[2]")],
)  # fmt: skip
def test_fmpy_compile_rebuilds_from_shipped_sources(
    fmi_version: int, scalar: bool, binary: str, output: str, tmp_path: Path
) -> None:
    """The sources inside each FMU build a working binary with fmpy's own build (all warnings as errors), which
    simulates exactly as the shipped one (WallMo3s.fmu: built with the buildDescription's WM3_ARRAYS=0, without
    which q[2] would be no variable)."""
    original = fmu_path(fmi_version, scalar=scalar)
    copy = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(original) as src, zipfile.ZipFile(copy, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    subprocess.run(
        [sys.executable, "-m", "fmpy", "compile", "--all-warnings", "--warning-as-error", str(copy)],
        check=True,
        capture_output=True,
    )
    assert f"binaries/{binary}" in zipfile.ZipFile(copy).namelist()
    ref = simulate_fmu(str(original), stop_time=0.05, output=[output])
    rebuilt = simulate_fmu(str(copy), stop_time=0.05, output=[output])
    assert rebuilt[ref.dtype.names[-1]][-1] == pytest.approx(ref[ref.dtype.names[-1]][-1], rel=1e-12)


def test_wallmo_fmu_export(tmp_path: Path, fmu_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert wallmo(["fmu", "export", str(tmp_path)]) == 0
    assert (tmp_path / "WallMo.fmu").read_bytes() == fmu_file.read_bytes()
    # Bad input (a path that is neither a .fmu file nor a folder), not a usage error.
    assert wallmo(["fmu", "export", str(tmp_path / "wrong.zip")]) == 1
    # The FMI 3.0 FMU without arrays; --scalar without --fmi-version 3 is a usage error.
    assert wallmo(["fmu", "export", "--fmi-version", "3", "--scalar", str(tmp_path)]) == 0
    assert (tmp_path / "WallMo3s.fmu").read_bytes() == fmu_path(3, scalar=True).read_bytes()
    capsys.readouterr()
    assert wallmo(["fmu", "export", "--scalar", str(tmp_path / "arm.fmu")]) == 2
    assert capsys.readouterr().err.strip() == (
        "wallmo fmu export: --scalar is for FMI 3.0 (--fmi-version 3); WallMo.fmu (FMI 2.0) has no arrays"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["WallMo.fmu", "WallMo3s.fmu"]


def test_benchmark_runs() -> None:
    """The benchmark is run by hand for its figures; this only checks that it runs and prints them."""
    text = bench.report(quick=True)
    assert "ns" in text and "us" in text and "closed loop" in text and len(text.splitlines()) == 18
    # the FMU-only replay and the generator replayed alone did the run's own work
    assert "(replay identical: yes)" in text and "(generator replay identical: yes)" in text


# ---- parameter ranges: the MIN, MAX and INTERVAL columns of fmu_src/variables.h


def _parameters(md: ModelDescription) -> list:
    return [v for v in md.modelVariables if v.causality == "parameter"]


def test_every_parameter_has_a_range_that_holds_its_start(model_description: ModelDescription) -> None:
    """Every model description gives every parameter a min and a max with min <= start <= max; an FMI 3.0 array has
    one min and max for all its elements, the loosest of its FMI 2.0 elements'; the FMI 3.0 FMU without arrays has
    the FMI 2.0 ones.  Nothing else has a range (the FMU clamps tau_cmd to the actuator bounds: a command beyond
    them is physics, not an invalid input)."""
    md3 = read_model_description(str(fmu_path(3)))
    md3s = read_model_description(str(fmu_path(3, scalar=True)))
    assert [(v.name, v.min, v.max) for v in _parameters(md3s)] == [
        (v.name, v.min, v.max) for v in _parameters(model_description)
    ]
    for md in (model_description, md3, md3s):
        for v in md.modelVariables:
            if v.causality != "parameter":
                assert v.min is None and v.max is None, (md.fmiVersion, v.name)
                continue
            assert v.min is not None and v.max is not None, (md.fmiVersion, v.name)
            for start in v.start.split():
                assert float(v.min) <= float(start) <= float(v.max), (md.fmiVersion, v.name, start)
    elements = {v.name: v for v in _parameters(model_description)}
    for v in _parameters(md3):
        rows = [elements[n] for n in elements if n == v.name or n.startswith(f"{v.name}[")]
        assert len(rows) == (int(v.dimensions[0].start) if v.dimensions else 1), v.name
        assert float(v.min) == min(float(e.min) for e in rows), v.name
        assert float(v.max) == max(float(e.max) for e in rows), v.name


@pytest.mark.parametrize(("fmi_version", "scalar"), [(2, False), (3, False), (3, True)])
def test_a_start_value_outside_its_range_is_refused(
    fmi_version: int, scalar: bool, model_description: ModelDescription
) -> None:
    """For each parameter, one ulp below its min and one ulp above its max: the FMU refuses to initialise, and its
    message names the parameter, the value and the range as the FMI 2.0 model description gives it, with the unit
    (for FMI 3.0 too, whose arrays carry only the loosest bounds of their elements: the FMU checks each element
    against its own)."""
    path = fmu_path(fmi_version, scalar=scalar)
    wrong = []
    for v in _parameters(model_description):
        unit = f" {v.unit}" if v.unit else ""
        pattern = re.compile(
            rf"invalid parameter: {re.escape(v.name)} = (\S+) is outside its range "
            rf"[\[(]{re.escape(v.min)}, {re.escape(v.max)}[\])]{re.escape(unit)}$"
        )
        for value in (math.nextafter(float(v.min), -math.inf), math.nextafter(float(v.max), math.inf)):
            try:
                Plant(path, parameters={v.name: value}).close()
            except FMUCallError as e:
                found = pattern.search(str(e))
                if not (found and float(found.group(1)) == value):
                    wrong.append(f"{v.name} = {value!r}: {e}")
            else:
                wrong.append(f"{v.name} = {value!r} was accepted")
    assert not wrong, "\n".join(wrong)
