"""``wallmo ssp export SCENARIO PATH.ssp``: the closed loop of a scenario as an SSP 1.0 package.

The package (a zip) holds ``SystemStructure.ssd`` and, under ``resources/``, the plant FMU (FMI 2.0, the one the
harness runs) and the scenario's controller FMU (:mod:`harness.interop.fmu`).  The system has two components,
``plant`` and ``controller``; every plant output the controller reads is connected to the controller input of
the same name (q, qd, applied tau, holding effort, pose, saturation flags), the controller's ``tau_cmd[i]`` to the
plant's.  The parameter bindings are inline parameter sets, both named after the scenario (a tool that applies a set by
name, as ecos does, applies both with one name): the plant's are the FMU parameters the master sets
for the scenario (:func:`harness.master.scenario_inputs`: its ``[parameters]``, the start, ``h_int``), the
controller's its settings (:func:`harness.interop.controller.tunable_parameters`).  The DefaultExperiment runs
the scenario's duration; the step is given as the OSP annotation libcosim reads (``osp:FixedStepAlgorithm
baseStepSize``), since SSP 1.0 has no attribute for it, and is also the controller FMU's DefaultExperiment step.

What SSP 1.0 leaves to the tool is the master algorithm: in what order the components step and exchange values.
libcosim steps both in parallel from the values of the last exchange (see the README for what that changes).
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..files import replacing
from ..master import scenario_inputs
from ..plant import BOOLEAN_OUTPUTS, INPUTS, REAL_OUTPUTS, fmu_path
from ..scenario import Scenario
from .controller import FLAG_INPUTS, REAL_INPUTS, tunable_parameters
from .fmu import CONTROLLER_MODEL, export_controller

__all__ = ["CONTROLLER", "NAMESPACES", "PLANT", "export_ssp", "system_structure"]

PLANT, CONTROLLER = "plant", "controller"
"""The component names in the system."""

NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
"""SSP 1.0's namespaces and OSP's (for the step); the prefixes are the ones tools expect literally (libcosim
matches element names with their prefix)."""

_OSP_ANNOTATION = "com.opensimulationplatform"


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NAMESPACES[prefix]}}}{name}"


def _sub(parent: ET.Element, tag: str, **attrib: str) -> ET.Element:
    return ET.SubElement(parent, _q(tag), attrib)


def _connector(parent: ET.Element, name: str, kind: str, type_: str) -> None:
    _sub(_sub(parent, "ssd:Connector", name=name, kind=kind), f"ssc:{type_}")


def _parameter_set(component: ET.Element, name: str, values: dict[str, float | str]) -> None:
    binding = _sub(_sub(component, "ssd:ParameterBindings"), "ssd:ParameterBinding")
    pset = _sub(_sub(binding, "ssd:ParameterValues"), "ssv:ParameterSet", version="1.0", name=name)
    params = _sub(pset, "ssv:Parameters")
    for key, value in values.items():
        p = _sub(params, "ssv:Parameter", name=key)
        if isinstance(value, str):
            _sub(p, "ssv:String", value=value)
        else:
            _sub(p, "ssv:Real", value=repr(float(value)))


def system_structure(scenario: Scenario, plant_source: str, controller_source: str) -> ET.ElementTree:
    """The SystemStructure.ssd of the scenario's closed loop, the FMUs at the given sources (relative to it)."""
    for prefix, uri in NAMESPACES.items():
        ET.register_namespace(prefix, uri)
    plant_parameters, _, _, _ = scenario_inputs(scenario)
    settings = tunable_parameters(scenario)
    root = ET.Element(_q("ssd:SystemStructureDescription"), {
        "version": "1.0", "name": scenario.name, "generationTool": "wallmo ssp export",
        "description": f"the closed loop of the WallMo scenario {scenario.name!r}: {scenario.description}",
    })  # fmt: skip
    system = _sub(root, "ssd:System", name=scenario.name)
    elements = _sub(system, "ssd:Elements")

    plant = _sub(elements, "ssd:Component", name=PLANT, source=plant_source, type="application/x-fmu-sharedlibrary")
    connectors = _sub(plant, "ssd:Connectors")
    for name in INPUTS:
        _connector(connectors, name, "input", "Real")
    for name in REAL_OUTPUTS:
        _connector(connectors, name, "output", "Real")
    for name in BOOLEAN_OUTPUTS[: len(FLAG_INPUTS)]:
        _connector(connectors, name, "output", "Boolean")
    for name in plant_parameters:
        _connector(connectors, name, "parameter", "Real")
    _parameter_set(plant, scenario.name, dict(plant_parameters))

    ctrl = _sub(elements, "ssd:Component", name=CONTROLLER, source=controller_source,
                type="application/x-fmu-sharedlibrary")  # fmt: skip
    connectors = _sub(ctrl, "ssd:Connectors")
    for name in REAL_INPUTS:
        _connector(connectors, name, "input", "Real")
    for name in FLAG_INPUTS:
        _connector(connectors, name, "input", "Boolean")
    for name in INPUTS:
        _connector(connectors, name, "output", "Real")
    for name, value in settings.items():
        _connector(connectors, name, "parameter", "String" if isinstance(value, str) else "Real")
    _parameter_set(ctrl, scenario.name, settings)

    connections = _sub(system, "ssd:Connections")
    for name in (*REAL_OUTPUTS, *FLAG_INPUTS):
        _sub(connections, "ssd:Connection", startElement=PLANT, startConnector=name, endElement=CONTROLLER,
             endConnector=name)  # fmt: skip
    for name in INPUTS:
        _sub(connections, "ssd:Connection", startElement=CONTROLLER, startConnector=name, endElement=PLANT,
             endConnector=name)  # fmt: skip

    experiment = _sub(root, "ssd:DefaultExperiment", startTime="0.0", stopTime=repr(scenario.duration))
    annotation = _sub(_sub(experiment, "ssd:Annotations"), "ssc:Annotation", type=_OSP_ANNOTATION)
    _sub(_sub(annotation, "osp:Algorithm"), "osp:FixedStepAlgorithm", baseStepSize=repr(scenario.step))
    ET.indent(root)
    return ET.ElementTree(root)


def export_ssp(scenario: Scenario, dest: Path) -> Path:
    """Write the scenario's SSP package to ``dest`` (.ssp), whole or not at all; returns dest."""
    plant_fmu = fmu_path(2)
    plant_source = f"resources/{plant_fmu.name}"
    controller_source = f"resources/{CONTROLLER_MODEL}.fmu"
    ssd = system_structure(scenario, plant_source, controller_source)
    with tempfile.TemporaryDirectory(prefix="wallmo-ssp-") as tmp:
        controller = export_controller(scenario, Path(tmp) / f"{CONTROLLER_MODEL}.fmu")
        with replacing(dest) as out, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ET.tostring(ssd.getroot(), encoding="UTF-8", xml_declaration=True))
            z.write(plant_fmu, plant_source)
            z.write(controller, controller_source)
    return dest
