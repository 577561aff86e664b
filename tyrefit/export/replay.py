"""Run an exported FMU along a recording in FMPy, to check it against :func:`tyrefit.simulate`.

``input_table`` lays a recording's inputs out as the exported model's inputs (FMPy's structured
array, time first).  ``run_fmu`` simulates an FMU along it and returns the outputs at the
recording's rows:

* FMI 3 Model Exchange: FMPy's CVode, the inputs set (linearly interpolated) at every
  right-hand-side evaluation.  FMPy's own ``simulate_fmu`` sets continuous inputs only at its
  communication points and lets CVode step past them, which holds each input for up to a
  step and, at 100 Hz, moves the tread by up to 0.7 degC; this driver does not.
* FMI 2 Co-Simulation: one communication step per row, the inputs set at its start and, with
  ``input_derivatives``, their slopes to the next row passed to the FMU (linear within the step).
  (FMPy 0.3's ``simulate_fmu`` passes input derivatives only for FMUs with nine inputs.)
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..extras import require
from ..model.inputs import model_inputs
from .variables import ExportModel

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry

__all__ = ["input_table", "run_fmu"]


def input_table(model: ExportModel, tel: "Telemetry", rows: np.ndarray | None = None) -> np.ndarray:
    """The exported model's inputs along ``tel`` (``rows``: a boolean mask or indices, default all),
    time from 0, as FMPy's structured input array."""
    sel = np.arange(tel.time.size) if rows is None else np.flatnonzero(rows) if rows.dtype == bool else rows
    names = [v.name for v in model.inputs]
    table = np.zeros(sel.size, dtype=[("time", float)] + [(n, float) for n in names])
    table["time"] = tel.time[sel] - tel.time[sel[0]]
    for c in model.corners:
        U = model_inputs(model.built, tel, c)[sel]
        for j, row in enumerate(model.input_rows(c)):
            if row is not None:
                table[names[row]] = U[:, j]
    return table


def run_fmu(path: str | Path, table: np.ndarray, outputs: Sequence[str], *, relative_tolerance: float = 1e-8,
            input_derivatives: bool = True, start_values: dict | None = None) -> np.ndarray:
    """Simulate the FMU at ``path`` along ``table``; the ``outputs`` at the table's times (structured array)."""
    fmpy = require("export", "fmpy", what="running an FMU")
    md = fmpy.read_model_description(str(path))
    if md.fmiVersion.startswith("3") and md.modelExchange is not None:
        return _model_exchange(fmpy, str(path), md, table, list(outputs), relative_tolerance, start_values or {})
    return _co_simulation(fmpy, str(path), md, table, list(outputs), input_derivatives, start_values or {})


def _result(md, table: np.ndarray, outputs: list[str]):
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    result = np.zeros(table.size, dtype=[("time", float)] + [(n, float) for n in outputs])
    result["time"] = table["time"]
    return result, [vrs[n] for n in outputs], vrs


def _co_simulation(fmpy, path: str, md, table: np.ndarray, outputs: list[str], derivatives: bool,
                   start_values: dict) -> np.ndarray:
    from fmpy.fmi2 import FMU2Slave
    from fmpy.simulation import apply_start_values

    result, out_vrs, vrs = _result(md, table, outputs)
    names = [n for n in table.dtype.names if n != "time"]
    in_vrs = [vrs[n] for n in names]
    U = np.column_stack([table[n] for n in names])
    t = np.asarray(table["time"], dtype=float)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="replay")
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=float(t[0]))
        remaining = apply_start_values(fmu, md, dict(start_values))
        if remaining:
            raise KeyError(f"start values not set: {sorted(remaining)}")
        fmu.enterInitializationMode()
        fmu.setReal(in_vrs, U[0])
        fmu.exitInitializationMode()
        result[0] = (t[0], *fmu.getReal(out_vrs))
        order = [1] * len(in_vrs)
        for k in range(t.size - 1):
            h = float(t[k + 1] - t[k])
            fmu.setReal(in_vrs, U[k])
            if derivatives:
                fmu.setRealInputDerivatives(in_vrs, order, (U[k + 1] - U[k]) / h)
            fmu.doStep(float(t[k]), h)
            result[k + 1] = (t[k + 1], *fmu.getReal(out_vrs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return result


def _model_exchange(fmpy, path: str, md, table: np.ndarray, outputs: list[str], rtol: float,
                    start_values: dict) -> np.ndarray:
    from fmpy.fmi3 import FMU3Model
    from fmpy.simulation import Input, apply_start_values
    from fmpy.sundials import CVodeSolver

    unzipped = fmpy.extract(path)
    fmu = FMU3Model(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="replay")
    times = np.asarray(table["time"], dtype=float)
    result, out_vrs, _ = _result(md, table, outputs)
    try:
        fmu.instantiate()
        remaining = apply_start_values(fmu, md, dict(start_values))
        if remaining:
            raise KeyError(f"start values not set: {sorted(remaining)}")
        fmu.enterInitializationMode(startTime=float(times[0]))
        inputs = Input(fmu, md, table)
        inputs.apply(float(times[0]))
        fmu.exitInitializationMode()
        fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()

        def set_time(t: float) -> None:
            fmu.setTime(t)
            inputs.apply(t)

        solver = CVodeSolver(nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
                             get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                             get_dx=fmu.getContinuousStateDerivatives, get_z=fmu.getEventIndicators,
                             get_nominals=fmu.getNominalsOfContinuousStates, set_time=set_time, input=inputs,
                             startTime=float(times[0]), relativeTolerance=rtol, maxNumSteps=100_000)
        result[0] = (times[0], *fmu.getFloat64(out_vrs))
        t = float(times[0])
        for k in range(1, times.size):
            _, _, t = solver.step(t, float(times[k]))
            set_time(t)
            result[k] = (t, *fmu.getFloat64(out_vrs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return result
