"""The export command: the fitted model as an FMU (FMI 3.0 or 2.0), C code or a CasADi function."""

from __future__ import annotations

from typing import Optional

import typer

from .app import app, console
from .common import TRUST_HELP, guard


@app.command("export")
def export_(
    params_: str = typer.Argument(..., metavar="PARAMS.yaml", help="Parameter YAML written by tyrefit fit."),
    fmu: Optional[str] = typer.Option(None, "--fmu", help="Write an FMU (FMI 3.0 Model Exchange; --fmi 2: "
                                      "FMI 2.0 Co-Simulation)."),
    fmi: int = typer.Option(3, "--fmi", help="FMI version of --fmu: 3 (Model Exchange) or 2 (Co-Simulation)."),
    step: Optional[float] = typer.Option(None, "--step", help="FMI 2: longest RK4 sub-step in seconds, the fit's "
                                         "sample step (default 0.01)."),
    c_dir: Optional[str] = typer.Option(None, "--c", help="Write C code (right-hand side, Jacobians, RK4 step, "
                                        "header, example main.c, Makefile) into this folder."),
    casadi_file: Optional[str] = typer.Option(None, "--casadi", help="Write the serialised casadi.Function "
                                              "(and FILE.json with names, units and values)."),
    corner: Optional[list[str]] = typer.Option(None, "--corner", help="Export this corner only (repeatable; "
                                               "default every corner of the file)."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Export the fitted model to other tools: FMU (FMI 3.0 / 2.0), C code, CasADi function."""
    from ..export import export
    from ..export.c import C_FILES
    from ..export.casadi_function import sidecar_path

    files = {"--fmu": fmu, "--casadi": casadi_file,
             "--casadi (FILE.json)": sidecar_path(casadi_file) if casadi_file else None}
    guard([params_], files, {"--c": (c_dir, C_FILES)})
    done = export(params_, fmu=fmu, fmi=fmi, step=step, c_dir=c_dir, casadi_file=casadi_file,
                  corners=[c.upper() for c in corner] if corner else None, trust_terms=trust_terms)
    for what, path in done.items():
        console.print(f"{what} written to {path}", highlight=False)
