"""``modelDescription.xml`` (FMI 2.0 co-simulation) and ``sources/buildDescription.xml``
of a servoctc FMU, from its table of variables (:mod:`._variables`)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

from .._version import __version__
from ._variables import Variable, value_references

__all__ = [
    "GENERATION_TOOL",
    "build_description",
    "model_description_fmi2",
    "model_description_fmi3",
    "value_references_fmi3",
]

#: ``generationTool`` of every FMU servoctc writes (how ``export fmu`` recognises its own)
GENERATION_TOOL = f"servoctc {__version__}"


#: the log categories of every FMU
_CATEGORIES = (
    ("logStatusDiscard", "a step that did not converge (fmi2Discard), with its reason"),
    ("logStatusError", "a call that failed (fmi2Error), with its reason"),
)


def _start(v: Variable) -> str:
    return str(int(v.start)) if v.type == "Integer" else repr(float(v.start))


def _text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _variable_attributes(v: Variable, vr: int) -> dict[str, str]:
    """A variable's attributes in both versions (FMI 3.0 adds its ``start``)."""
    attrs = {
        "name": v.name,
        "valueReference": str(vr),
        "description": v.description,
        "causality": v.causality,
        "variability": v.variability,
    }
    if v.causality != "input":
        attrs["initial"] = v.initial or ""
    return attrs


def _categories_and_experiment(
    root: ET.Element, version: int, start_time: float, stop_time: float, step: float
) -> None:
    """``LogCategories`` (:data:`_CATEGORIES`, their statuses named as FMI ``version``
    names them) and ``DefaultExperiment``, the same in both versions."""
    cats = ET.SubElement(root, "LogCategories")
    for name, what in _CATEGORIES:
        text = what.replace("2", str(version))
        ET.SubElement(cats, "Category", {"name": name, "description": text})
    ET.SubElement(
        root,
        "DefaultExperiment",
        {
            "startTime": repr(float(start_time)),
            "stopTime": repr(float(stop_time)),
            "stepSize": repr(float(step)),
        },
    )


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
    _categories_and_experiment(root, 2, start_time, stop_time, step)
    mv = ET.SubElement(root, "ModelVariables")
    vr = value_references(list(variables))
    for v in variables:
        attrs = _variable_attributes(v, vr[v.name])
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ET.SubElement(sv, v.type, {} if v.initial == "calculated" else {"start": _start(v)})
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [i for i, v in enumerate(variables, start=1) if v.causality == "output"]
    for tag in ("Outputs", "InitialUnknowns"):
        el = ET.SubElement(ms, tag)
        for i in outputs:
            ET.SubElement(el, "Unknown", {"index": str(i), "dependencies": ""})
    return _text(root)


#: FMI 3.0 names of the variables' types
_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32"}


def value_references_fmi3(variables: Sequence[Variable]) -> dict[str, int]:
    """FMI 3.0 value references, unique over all types: the Real (Float64) variables from
    0, the Integer (Int32) ones after them (as ``servoctc_fmi3.c`` maps them), then
    ``time``."""
    per_type = value_references(list(variables))
    nreal = sum(v.type == "Real" for v in variables)
    out = {v.name: per_type[v.name] + (nreal if v.type == "Integer" else 0) for v in variables}
    out["time"] = len(variables)
    return out


def model_description_fmi3(
    *,
    model_name: str,
    identifier: str,
    token: str,
    description: str,
    variables: Sequence[Variable],
    start_time: float,
    stop_time: float,
    step: float,
    variable_step: bool,
) -> str:
    """The FMI 3.0 ``modelDescription.xml``: co-simulation without event mode, flat
    names, the independent variable ``time``; as for FMI 2.0, no output depends directly
    on an input."""
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": model_name,
            "instantiationToken": token,
            "description": description,
            "generationTool": GENERATION_TOOL,
            "variableNamingConvention": "flat",
        },
    )
    ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": identifier,
            "needsExecutionTool": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canGetAndSetFMUState": "true",
            "canSerializeFMUState": "true",
            "providesDirectionalDerivatives": "false",
            "providesAdjointDerivatives": "false",
            "providesPerElementDependencies": "false",
            "canHandleVariableCommunicationStepSize": "true" if variable_step else "false",
            "maxOutputDerivativeOrder": "0",
            "providesIntermediateUpdate": "false",
            "mightReturnEarlyFromDoStep": "false",
            "canReturnEarlyAfterIntermediateUpdate": "false",
            "hasEventMode": "false",
            "providesEvaluateDiscreteStates": "false",
        },
    )
    _categories_and_experiment(root, 3, start_time, stop_time, step)
    mv = ET.SubElement(root, "ModelVariables")
    vr = value_references_fmi3(variables)
    ET.SubElement(
        mv,
        "Float64",
        {
            "name": "time",
            "valueReference": str(vr["time"]),
            "description": "simulation time, s",
            "causality": "independent",
            "variability": "continuous",
        },
    )
    for v in variables:
        attrs = _variable_attributes(v, vr[v.name])
        if v.initial != "calculated":
            attrs["start"] = _start(v)
        ET.SubElement(mv, _FMI3_TYPE[v.type], attrs)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [vr[v.name] for v in variables if v.causality == "output"]
    for tag in ("Output", "InitialUnknown"):
        for r in outputs:
            ET.SubElement(ms, tag, {"valueReference": str(r), "dependencies": ""})
    return _text(root)


def build_description(identifier: str, sources: Sequence[str]) -> str:
    """``sources/buildDescription.xml`` (FMI 3.0's; the Reference FMUs ship it with their
    FMI 2.0 FMUs too): one C99 source set; the FMI headers come from the build tool."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": identifier})
    fs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in sources:
        ET.SubElement(fs, "SourceFile", {"name": name})
    return _text(root)
