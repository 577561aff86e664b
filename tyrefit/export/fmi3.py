"""FMI 3.0 Model Exchange: the fitted model through CasADi's ``DaeBuilder.export_fmu``.

The equations are the built model's own CasADi functions (``rhs``, ``output``, ``flows``)
called on the DaeBuilder's variables, so the FMU is the model that was fitted.  CasADi writes
the C code, the FMI wrapper and ``modelDescription.xml``; tyrefit compiles them against the FMI
headers that FMPy ships and packs the FMU.  Before packing, the model description is put right:

* CasADi names the helper variable of each equation ``__assign__<name>__``; for a derivative
  that is ``__assign__der(x)__``, which is not a legal name under the structured naming
  convention. These helpers are locals that the wrapper addresses by value reference only,
  so they are left out of the description.
* CasADi's wrapper does not evaluate initial equations, so a state that starts from a
  parameter (``initial="calculated"``) would start at zero, and CasADi would not list it among
  the InitialUnknowns. The states are therefore each temperature's change since the start
  (``FL.tread_delta``, exact start 0), and the temperatures are outputs ``FL.tread0 + delta``:
  the initial temperatures are ordinary parameters.
* CasADi writes start values and bounds with six significant digits (its binary holds the
  full values); they are written in full, so an importer that applies them runs the fit.
* Units are declared (``UnitDefinitions``) and the provenance is written into the
  description and an annotation.
"""

from __future__ import annotations

import os
import tempfile
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca

from ..exceptions import ExportError
from .build import compile_shared, compiler, fmi_headers, library_suffix, pack, platform_folder, units_element
from .variables import ExportModel, Variable, fmi_unit, unit_definitions

__all__ = ["write_fmi3", "check_casadi"]

#: the tyrefit annotation type in the model description
ANNOTATION = "org.tyrefit.provenance"
#: export_fmu writes into the current folder, which is the process's: one export at a time changes it
_CWD = threading.Lock()


def check_casadi() -> None:
    """Refuse a CasADi without the FMU export this module uses: 3.8.0 is the first release whose
    ``DaeBuilder`` has ``compile_fmu`` and ``pack_fmu`` and whose ``export_fmu`` returns the file map
    (3.7.2 has neither); tyrefit's core still runs on casadi 3.6.7."""
    if not (hasattr(ca.DaeBuilder, "export_fmu") and hasattr(ca.DaeBuilder, "compile_fmu")):
        raise ExportError(f"the FMI 3 export needs casadi 3.8.0 or newer (the first with DaeBuilder.compile_fmu and "
                          f"pack_fmu, and export_fmu's file map), but casadi {ca.__version__} is installed; "
                          "upgrade it: pip install 'casadi>=3.8,<3.9'")


def _opts(v, **extra) -> dict:
    out = {"description": v.description, **extra}
    if fmi_unit(v.unit):
        out["unit"] = fmi_unit(v.unit)
    return out


def dae(model: ExportModel, name: str) -> ca.DaeBuilder:
    """The DaeBuilder of the exported model: inputs, parameters, state changes, outputs."""
    d = ca.DaeBuilder(name)
    time = d.add("time", "independent", "continuous",
                 {"unit": "s", "description": "time; a term that reads time counts it from the recording's start"})
    u = ca.vertcat(*[d.add(v.name, "input", "continuous", _opts(v, start=v.start)) for v in model.inputs])
    pars = {v.name: d.add(v.name, "parameter", "tunable", _opts(
        v, start=v.start, **({"min": v.min} if v.min is not None else {}),
        **({"max": v.max} if v.max is not None else {}))) for v in model.parameters}
    outputs = {v.name: v for v in model.outputs}
    b = model.built
    for c in model.corners:
        delta = []
        for s in b.state_names:
            unit = {"unit": "K"}
            delta.append(d.add(f"{c}.{s}_delta", "local", "continuous",
                               {"start": 0.0, "initial": "exact", **unit,
                                "description": f"{s} temperature minus its initial value, {c}"}))
        start = [pars[f"{c}.tread0"], pars[f"{c}.carcass0"]] + [pars[f"{c}.tread0"]] * (b.nx - 2)
        x = ca.vertcat(*[s0 + dx for s0, dx in zip(start, delta)])
        p = ca.vertcat(*[pars[f"{c}.{n}"] for n in b.param_names])
        eq = model.corner_equations(c, x, u, p, time)
        for k, dx in enumerate(delta):
            d.eq(d.der(dx), eq["xdot"][k])
        rows = [v for v in model.outputs if v.corner == c]
        for k, v in enumerate(rows):
            y = d.add(v.name, "output", "continuous", _opts(outputs[v.name]))
            d.eq(y, eq["outputs"][k])
    return d


def _fix_description(xml_path: Path, model: ExportModel) -> None:
    """Drop the ``__assign__`` helpers, declare the units, and write the provenance."""
    tree = ET.parse(xml_path)
    root = tree.getroot()
    variables = root.find("ModelVariables")
    table = {v.name: v for v in model.inputs + model.parameters}
    for v in list(variables):
        if v.get("name", "").startswith("__assign__"):
            variables.remove(v)
        elif v.get("name") in table:  # CasADi writes six digits; the binary holds the full values
            for key in ("start", "min", "max"):
                value = getattr(table[v.get("name")], key)
                if value is not None and v.get(key) is not None:
                    v.set(key, repr(float(value)))
    root.set("description", model.describe())
    root.set("generationTool", f"tyrefit {model.provenance['tyrefit_version']} (CasADi {ca.__version__})")
    root.set("version", model.sha256[:16])
    used = list(dict.fromkeys(v.get("unit") for v in variables if v.get("unit")))
    units = units_element(unit_definitions([Variable(u, u, "") for u in used]))
    index = list(root).index(variables)
    root.insert(index, ET.Element("DefaultExperiment", {"startTime": "0"}))
    root.insert(index, units)
    notes = ET.SubElement(ET.SubElement(root, "Annotations"), "Annotation", {"type": ANNOTATION})
    ET.SubElement(notes, "Provenance", model.provenance)
    ET.indent(tree, space="  ")
    tree.write(xml_path, encoding="UTF-8", xml_declaration=True)


def write_fmi3(model: ExportModel, target: str | Path, *, name: str = "tyrefit_tyre") -> Path:
    """Write the FMI 3.0 Model Exchange FMU of ``model`` to ``target`` (atomically)."""
    check_casadi()
    cc = compiler("the FMU")
    headers = fmi_headers()
    d = dae(model, name)
    with tempfile.TemporaryDirectory(prefix="tyrefit-fmu-") as tmp:
        with _CWD:
            here = os.getcwd()
            os.chdir(tmp)
            try:
                files = d.export_fmu({"no_warning": True, "with_serialization": False})
            finally:
                os.chdir(here)
        if not isinstance(files, dict):
            check_casadi()
            raise ExportError(f"casadi {ca.__version__}: DaeBuilder.export_fmu did not return its file map; "
                              "upgrade it to 3.8.0 or newer: pip install 'casadi>=3.8,<3.9'")
        local = {Path(tmp, f): arc for f, arc in files.items()}
        _fix_description(Path(tmp, "modelDescription.xml"), model)
        binary = Path(tmp, name + library_suffix())
        sources = [p for p in local if p.suffix == ".c"]
        compile_shared(cc, sources, binary, [headers, Path(tmp)], "the FMU")
        local[binary] = f"binaries/{platform_folder(3)}/{binary.name}"
        return pack(local, target)
