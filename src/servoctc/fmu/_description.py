"""``modelDescription.xml`` (FMI 2.0 co-simulation) and ``sources/buildDescription.xml``
of a servoctc FMU, from its table of variables (:mod:`._variables`)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from .._version import __version__
from ._variables import Variable, value_references

__all__ = ["GENERATION_TOOL", "build_description", "model_description_fmi2"]

#: ``generationTool`` of every FMU servoctc writes (how ``export fmu`` recognises its own)
GENERATION_TOOL = f"servoctc {__version__}"


def _start(v: Variable) -> str:
    return str(int(v.start)) if v.type == "Integer" else repr(float(v.start))


def _text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def model_description_fmi2(
    *,
    model_name: str,
    identifier: str,
    guid: str,
    description: str,
    variables: Sequence[Variable],
    sources: Sequence[str],
    start_time: float,
    stop_time: float,
    step: float,
    variable_step: bool,
) -> str:
    """The FMI 2.0 ``modelDescription.xml``: co-simulation only, flat variable names, no
    units; outputs change only in ``fmi2DoStep`` (no direct feedthrough: their
    ``dependencies`` are empty), so a master can chain FMUs in Gauss-Seidel order."""
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": model_name,
            "guid": guid,
            "description": description,
            "generationTool": GENERATION_TOOL,
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": identifier,
            "needsExecutionTool": "false",
            "canHandleVariableCommunicationStepSize": "true" if variable_step else "false",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in sources:
        ET.SubElement(files, "File", {"name": name})
    cats = ET.SubElement(root, "LogCategories")
    for name, what in (
        ("logStatusDiscard", "a step that did not converge (fmi2Discard), with its reason"),
        ("logStatusError", "a call that failed (fmi2Error), with its reason"),
    ):
        ET.SubElement(cats, "Category", {"name": name, "description": what})
    ET.SubElement(
        root,
        "DefaultExperiment",
        {
            "startTime": repr(float(start_time)),
            "stopTime": repr(float(stop_time)),
            "stepSize": repr(float(step)),
        },
    )
    mv = ET.SubElement(root, "ModelVariables")
    vr = value_references(list(variables))
    for v in variables:
        attrs = {
            "name": v.name,
            "valueReference": str(vr[v.name]),
            "description": v.description,
            "causality": v.causality,
            "variability": v.variability,
        }
        if v.causality != "input":
            attrs["initial"] = v.initial or ""
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ET.SubElement(sv, v.type, {} if v.initial == "calculated" else {"start": _start(v)})
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [i for i, v in enumerate(variables, start=1) if v.causality == "output"]
    for tag in ("Outputs", "InitialUnknowns"):
        el = ET.SubElement(ms, tag)
        for i in outputs:
            ET.SubElement(el, "Unknown", {"index": str(i), "dependencies": ""})
    return _text(root)


def build_description(identifier: str, sources: Sequence[str]) -> str:
    """``sources/buildDescription.xml`` (the FMI 3.0 layout the Reference FMUs also ship
    with FMI 2.0 FMUs): one C99 source set; the FMI headers come from the build tool."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": identifier})
    fs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in sources:
        ET.SubElement(fs, "SourceFile", {"name": name})
    return _text(root)
