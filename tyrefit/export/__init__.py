"""Export the fitted model to the tools engineers already use: FMU (FMI 3.0 and 2.0), C, CasADi.

>>> from tyrefit.export import export
>>> export("params.yaml", fmu="tyre.fmu")                 # FMI 3.0 Model Exchange, four corners
>>> export("params.yaml", fmu="tyre2.fmu", fmi=2)         # FMI 2.0 Co-Simulation, RK4 at the fit's step
>>> export("params.yaml", c_dir="tyre_c", casadi_file="tyre.casadi", corners=["FL"])

Every export is written from one :class:`~tyrefit.export.variables.ExportModel` (the variable
table, :mod:`.variables`) and evaluates the built model's own CasADi functions; see
docs/export.md for the variables, units, conventions and how to load each in other tools.
"""

from __future__ import annotations

from pathlib import Path

from ..exceptions import ExportError, MissingExtraError
from .variables import ExportModel, fitted_model

__all__ = ["ExportModel", "export", "fitted_model", "FMI_VERSIONS"]

FMI_VERSIONS = (2, 3)


def export(params: str | Path, *, fmu: str | Path | None = None, fmi: int = 3, step: float | None = None,
           c_dir: str | Path | None = None, casadi_file: str | Path | None = None,
           corners: list[str] | None = None, trust_terms: bool = False) -> dict[str, str]:
    """Write the asked exports of the parameter file ``params``; returns {what: path}.

    The exports that need no compiler (``c_dir``, ``casadi_file``) are written first, so that a
    missing compiler or FMPy (an error naming what to install) stops only the FMU.
    ``step``: FMI 2's longest RK4 sub-step [s], the fit's sample step (default 0.01 s).
    """
    from .c import write_c
    from .casadi_function import write_casadi

    if fmu is None and c_dir is None and casadi_file is None:
        raise ExportError("nothing to export: give --fmu FILE, --c DIR and/or --casadi FILE")
    if fmi not in FMI_VERSIONS:
        raise ExportError(f"--fmi {fmi}: use 3 (Model Exchange) or 2 (Co-Simulation)")
    model = fitted_model(params, corners, trust_terms=trust_terms)
    done: dict[str, str] = {}
    if c_dir is not None:
        done["C code"] = str(write_c(model, c_dir))
    if casadi_file is not None:
        done["CasADi function"] = str(write_casadi(model, casadi_file))
    if fmu is not None:
        try:
            if fmi == 3:
                from .fmi3 import write_fmi3

                done["FMI 3.0 Model Exchange FMU"] = str(write_fmi3(model, fmu))
            else:
                from .fmi2 import DEFAULT_STEP_S, write_fmi2

                done["FMI 2.0 Co-Simulation FMU"] = str(write_fmi2(model, fmu, step=step or DEFAULT_STEP_S))
        except (ExportError, MissingExtraError) as exc:
            if done:
                raise type(exc)(f"{exc} ({' and '.join(done.values())} written)") from None
            raise
    return done
