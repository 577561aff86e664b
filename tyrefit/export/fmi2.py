"""FMI 2.0 Co-Simulation: tyrefit's own wrapper (``fmi2_wrapper.c``) around CasADi's generated C.

CasADi generates three functions of the whole FMU (every exported corner stacked):

``tf2_init(P) -> X``
    the full initial state from the parameters (sensor states start at the tread);
``tf2_step(X, U0, U1, P, t0, dt) -> X1``
    the built model's own RK4 step (``BuiltModel.step``: inputs linear from ``U0`` to ``U1``,
    exact updates of stiff sensor states), which is how tyrefit integrates;
``tf2_out(X, U, P, t) -> Y``
    the outputs: the sensor reading, both temperatures and every heat flow.

The wrapper integrates a communication step in sub-steps no longer than the fit's step, with
the inputs held (zero-order hold) or, when the importer sets their first derivatives
(``fmi2SetRealInputDerivatives``), linear within the step.
"""

from __future__ import annotations

import datetime as _dt
import os
import tempfile
import uuid
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import casadi as ca

from ..exceptions import ExportError
from .build import compile_shared, compiler, fmi_headers, library_suffix, pack, platform_folder, units_element
from .variables import ExportModel, Variable, fmi_unit, unit_definitions

__all__ = ["write_fmi2", "DEFAULT_STEP_S"]

#: the sub-step [s] when none is given: the step of the bundled recordings (100 Hz)
DEFAULT_STEP_S = 0.01
WRAPPER = "fmi2_wrapper.c"


def functions(model: ExportModel) -> list[ca.Function]:
    """``tf2_init``, ``tf2_step`` and ``tf2_out`` of every exported corner, stacked."""
    b = model.built
    nx, npc, _ = model.corner_sizes
    n = len(model.corners)
    X = ca.SX.sym("X", nx * n)
    U0 = ca.SX.sym("U0", len(model.inputs))
    U1 = ca.SX.sym("U1", len(model.inputs))
    P = ca.SX.sym("P", npc * n)
    t0, dt = ca.SX.sym("t0"), ca.SX.sym("dt")
    init, step, out = [], [], []
    for k, c in enumerate(model.corners):
        x = X[k * nx:(k + 1) * nx]
        p = P[k * npc:k * npc + b.np]
        tread0, carcass0 = P[k * npc + b.np], P[k * npc + b.np + 1]
        init.append(ca.vertcat(tread0, carcass0, *([tread0] * (nx - 2))))
        cst = ca.DM(model.constants(c))
        u0 = model.model_inputs(c, U0, t0)
        u1 = model.model_inputs(c, U1, t0 + dt)
        step.append(b.step(x, u0, u1, p, cst, dt))
        out.append(model.corner_equations(c, x, U0, p, t0)["outputs"])
    return [ca.Function("tf2_init", [P], [ca.vertcat(*init)]),
            ca.Function("tf2_step", [X, U0, U1, P, t0, dt], [ca.vertcat(*step)]),
            ca.Function("tf2_out", [X, U0, P, t0], [ca.vertcat(*out)])]


def _layout(model: ExportModel) -> list[tuple[Variable, str]]:
    """Every variable with its causality, in value-reference order (the wrapper's layout)."""
    return ([(v, "input") for v in model.inputs] + [(v, "parameter") for v in model.parameters]
            + [(v, "output") for v in model.outputs] + [(v, "local") for v in model.states])


def _fixed(v: Variable, causality: str) -> bool:
    """The initial temperatures: parameters that are set before initialization only."""
    return causality == "parameter" and v.name.endswith((".tread0", ".carcass0"))


def _config(model: ExportModel, guid: str, step: float) -> str:
    layout = _layout(model)
    starts = [v.start if v.start is not None else 0.0 for v, _ in layout]
    fixed = [int(_fixed(v, causality)) for v, causality in layout]
    nx, npc, ny = model.corner_sizes
    n = len(model.corners)
    return (f'#define TF_GUID "{guid}"\n#define TF_NU {len(model.inputs)}\n#define TF_NP {npc * n}\n'
            f"#define TF_NY {ny * n}\n#define TF_NX {nx * n}\n#define TF_STEP {step!r}\n"
            f"#define TF_START {{{', '.join(repr(float(s)) for s in starts)}}}\n"
            f"#define TF_FIXED {{{', '.join(map(str, fixed))}}}\n")


def _description(model: ExportModel, guid: str, name: str, step: float, sources: list[str]) -> ET.ElementTree:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": name, "guid": guid, "description": model.describe(),
        "generationTool": f"tyrefit {model.provenance['tyrefit_version']} (CasADi {ca.__version__})",
        "generationDateAndTime": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "version": model.sha256[:16], "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": name, "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "true",
        "maxOutputDerivativeOrder": "0", "canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false",
        "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for s in sources:
        ET.SubElement(files, "File", {"name": s})
    layout = _layout(model)
    root.append(units_element(unit_definitions([v for v, _ in layout])))
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0", "stepSize": repr(step)})
    tool = ET.SubElement(ET.SubElement(root, "VendorAnnotations"), "Tool", {"name": "tyrefit"})
    ET.SubElement(tool, "Provenance", model.provenance)
    variables = ET.SubElement(root, "ModelVariables")
    outputs = []
    for vr, (v, causality) in enumerate(layout):
        fixed = _fixed(v, causality)
        attrs = {"name": v.name, "valueReference": str(vr), "causality": causality, "description": v.description,
                 "variability": ("fixed" if fixed else "tunable") if causality == "parameter" else "continuous"}
        if causality == "parameter":
            attrs["initial"] = "exact"
        elif causality != "input":
            attrs["initial"] = "calculated"
        sv = ET.SubElement(variables, "ScalarVariable", attrs)
        real = {}
        if causality in ("input", "parameter"):
            real["start"] = repr(float(v.start))
        if fmi_unit(v.unit):
            real["unit"] = fmi_unit(v.unit)
        if v.min is not None:
            real["min"] = repr(v.min)
        if v.max is not None:
            real["max"] = repr(v.max)
        ET.SubElement(sv, "Real", real)
        if causality == "output":
            outputs.append(vr + 1)
    structure = ET.SubElement(root, "ModelStructure")
    for group in ("Outputs", "InitialUnknowns"):
        el = ET.SubElement(structure, group)
        for index in outputs:
            ET.SubElement(el, "Unknown", {"index": str(index)})
    tree = ET.ElementTree(root)
    ET.indent(tree, space="  ")
    return tree


def write_fmi2(model: ExportModel, target: str | Path, *, step: float = DEFAULT_STEP_S,
               name: str = "tyrefit_tyre") -> Path:
    """Write the FMI 2.0 Co-Simulation FMU of ``model`` to ``target`` (atomically); ``step``: the
    longest RK4 sub-step [s], the fit's step."""
    if not step > 0:
        raise ExportError(f"--step {step!r}: give the fit's sample step in seconds, e.g. {DEFAULT_STEP_S}")
    cc = compiler("the FMU")
    headers = fmi_headers()
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"tyrefit:{model.sha256}:{model.signature}:"
                                 f"{','.join(model.corners)}:{step!r}")) + "}"
    with tempfile.TemporaryDirectory(prefix="tyrefit-fmu2-") as tmp:
        folder = Path(tmp)
        cg = ca.CodeGenerator("tf2_model.c", {"with_header": True, "casadi_real": "double",
                                               "casadi_int": "long long int"})
        for fn in functions(model):
            cg.add(fn)
        cg.generate(str(folder) + os.sep)
        (folder / "tf2_config.h").write_text(_config(model, guid, step))
        (folder / WRAPPER).write_text(resources.files("tyrefit.export").joinpath(WRAPPER).read_text())
        sources = ["tf2_model.c", WRAPPER]
        _description(model, guid, name, step, sources).write(folder / "modelDescription.xml", encoding="UTF-8",
                                                               xml_declaration=True)
        binary = folder / (name + library_suffix())
        compile_shared(cc, [folder / s for s in sources], binary, [headers, folder], "the FMI 2 FMU")
        files = {folder / "modelDescription.xml": "modelDescription.xml",
                 binary: f"binaries/{platform_folder(2)}/{binary.name}"}
        files.update({folder / s: f"sources/{s}" for s in [*sources, "tf2_model.h", "tf2_config.h"]})
        return pack(files, target)
