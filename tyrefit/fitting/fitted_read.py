"""Checking the parameter-file layout as it is read: every error names the key and says how to fix it.

:meth:`tyrefit.fitting.FittedModel.from_dict` calls these; they return plain parts and build no model.
"""

from __future__ import annotations

import math
from typing import Any

from ..exceptions import FitSetupError, ParamsFileError
from ..io.schema import CORNERS
from ..model.constants import INITIAL_TEMP_RANGE_C
from ..model.model import MODEL_NAME, ThermalModel
from ..model.parameters import Parameters
from ..model.simulator import GapPolicy
from ..yamlfile import check_schema, short

SCHEMA_NAME = "tyrefit.params"
SCHEMA_VERSION = 1
#: the top-level keys of the layout; any other key is kept in ``FittedModel.extras``
TOP_KEYS = ("schema", "model", "corners", "skipped", "provenance")
#: the keys of a corner block read here; any other is kept in ``CornerModel.extras``
CORNER_KEYS = ("parameters", "initial_state", "runs", "correlation", "fit")
#: the keys of a corner's ``fit`` block and the FitStats field each fills; any other goes to ``FitStats.extras``
STATS_KEYS = {"rmse_C": "rmse", "bias_C": "bias", "max_error_C": "max_error", "per_lap_rmse_C": "per_lap_rmse",
              "n_samples": "n_samples", "converged": "converged", "message": "message", "nfev": "nfev",
              "noise_floor_C": "noise_floor"}
#: the keys of a parameter entry a :class:`~tyrefit.model.Parameter` writes; others go to ``param_extras``
PARAMETER_KEYS = ("value", "stderr", "unit", "bounds", "at_bound", "vary", "note")


def check_layout(data: Any, where: str) -> tuple[dict, dict]:
    """The ``model`` block and the provenance, after checking the schema and the top-level keys."""
    if not isinstance(data, dict):
        raise ParamsFileError(f"{where}: expected a mapping with schema, model, corners; got {type(data).__name__}")
    check_schema(data, where, SCHEMA_NAME, SCHEMA_VERSION, "parameter file")
    for key in ("model", "corners", "provenance"):
        if key not in data:
            raise ParamsFileError(f"{where}: missing key {key!r}")
    model_block = data["model"]
    if not isinstance(model_block, dict) or model_block.get("name") != MODEL_NAME:
        raise ParamsFileError(f"{where}: model.name must be {MODEL_NAME!r}")
    provenance = data["provenance"] if data["provenance"] is not None else {}
    _mapping(provenance, f"{where}: provenance", "provenance fields")
    laps = provenance.get("laps_used")
    if laps is not None and not (isinstance(laps, list) and all(isinstance(v, int) and not isinstance(v, bool)
                                                                for v in laps)):
        raise ParamsFileError(f"{where}: provenance.laps_used must be a list of lap numbers, got {short(laps)}")
    inputs = provenance.get("inputs")
    if inputs is not None and not (isinstance(inputs, list) and all(isinstance(e, dict) for e in inputs)):
        raise ParamsFileError(f"{where}: provenance.inputs must be a list of {{path, sha256}} entries, "
                              f"got {short(inputs)}")
    if not isinstance(data["corners"], dict) or not data["corners"]:
        raise ParamsFileError(f"{where}: corners must map corner names (FL, FR, RL, RR) to parameter blocks")
    return model_block, dict(provenance)


def read_gaps(provenance: dict, where: str) -> GapPolicy:
    """The gap policy the file was fitted with (``provenance.fit_options.gaps``; the default if absent)."""
    opts = provenance.get("fit_options")
    given = opts.get("gaps") if isinstance(opts, dict) else None
    if given is None:
        return GapPolicy()
    known = set(GapPolicy().to_dict())
    if not isinstance(given, dict) or set(given) - known:
        raise ParamsFileError(f"{where}: provenance.fit_options.gaps must be a mapping with "
                              f"{' and '.join(sorted(known))}, got {short(given)}")
    try:
        return GapPolicy(**given)
    except FitSetupError as exc:
        raise ParamsFileError(f"{where}: provenance.fit_options.gaps: {exc}") from None


def read_corner(corner: str, block: Any, model: ThermalModel, cw: str) -> dict:
    """The parts of a :class:`~tyrefit.fitting.CornerModel` (``stats`` as FitStats fields) from a corner block."""
    if corner not in CORNERS:
        raise ParamsFileError(f"{cw}: unknown corner (use FL, FR, RL, RR)")
    defaults = model.default_parameters(corner)
    _mapping(block, cw, "parameters, initial_state, fit")
    for key in ("parameters", "initial_state"):
        if key not in block:
            raise ParamsFileError(f"{cw}: missing key {key!r}")
    entries = _mapping(block["parameters"], f"{cw}.parameters", "parameter name -> {value, unit, ...}")
    fitted = Parameters()
    extras: dict[str, dict] = {}
    for name in defaults:
        entry = entries.get(name)
        pw = f"{cw}.parameters.{name}"
        if entry is None:
            raise ParamsFileError(f"{pw}: missing (the model's terms need it)")
        fitted.add(_parameter(entry, defaults[name], pw))
        more = {k: v for k, v in entry.items() if k not in PARAMETER_KEYS}
        if more:
            extras[name] = more
    runs = block.get("runs")
    if runs is not None and not (isinstance(runs, list) and runs):
        raise ParamsFileError(f"{cw}.runs: expected a list of initial states, one per run, got {short(runs)}")
    states = [_state(s, f"{cw}.runs[{i}]") for i, s in enumerate(runs)] if runs else \
        [_state(block["initial_state"], f"{cw}.initial_state")]
    return {"params": fitted, "initial_states": tuple(states), "stats": _stats(block.get("fit"), f"{cw}.fit"),
            "correlation": _correlation(block.get("correlation"), f"{cw}.correlation"),
            "extras": {k: v for k, v in block.items() if k not in CORNER_KEYS}, "param_extras": extras}


def _parameter(entry: Any, default, pw: str):
    if not isinstance(entry, dict) or "value" not in entry:
        raise ParamsFileError(f"{pw}: missing key 'value'")
    unit = entry.get("unit", default.unit)
    if not isinstance(unit, (str, int)):
        raise ParamsFileError(f"{pw}.unit: not a unit ({short(unit)}); expected {default.unit!r}")
    factor = _unit_factor(str(unit), default.unit, pw)
    value = _number(entry["value"], f"{pw}.value") * factor
    lo, hi = default.bounds
    if not lo <= value <= hi:
        raise ParamsFileError(f"{pw}.value: {value:g} is outside the bounds of {default.name}, [{lo:g}, {hi:g}] "
                              f"{default.unit}; the file is damaged or not from this model")
    se = _number(entry.get("stderr"), f"{pw}.stderr", allow_none=True)
    if se is not None and se < 0:
        raise ParamsFileError(f"{pw}.stderr: {se:g} is negative")
    vary = entry.get("vary", True)
    if not isinstance(vary, bool):
        raise ParamsFileError(f"{pw}.vary: {short(vary)} is not true or false")
    note = entry.get("note", "")
    return default.with_(value=value, stderr=None if se is None else se * factor, vary=vary,
                         note=str(note) if isinstance(note, (str, int, float)) else "",
                         at_bound=bool(entry.get("at_bound", False)))


def _state(init: Any, where: str) -> dict[str, float]:
    _mapping(init, where, "tread_temp_C, carcass_temp_C")
    state: dict[str, float] = {}
    for key, v in init.items():
        iw = f"{where}.{key}"
        t = _number(v, iw)
        lo, hi = INITIAL_TEMP_RANGE_C
        if str(key).endswith("_C") and not lo <= t <= hi:
            raise ParamsFileError(f"{iw}: {t:g} °C is not a plausible tyre temperature ({lo:g} to {hi:g} °C)")
        state[str(key)] = t
    for key in ("tread_temp_C", "carcass_temp_C"):
        if key not in state:
            raise ParamsFileError(f"{where}: missing key {key!r}")
    return state


def _stats(block: Any, where: str) -> dict:
    """FitStats fields from a ``fit`` block (missing statistics are None: older files may lack them)."""
    block = _mapping(block or {}, where, "fit statistics")
    per_lap = block.get("per_lap_rmse_C") or {}
    if not isinstance(per_lap, dict):
        raise ParamsFileError(f"{where}.per_lap_rmse_C: expected a mapping lap -> RMSE, got {short(per_lap)}")
    out: dict[str, Any] = {
        "rmse": _number(block.get("rmse_C"), f"{where}.rmse_C", allow_none=True),
        "bias": _number(block.get("bias_C"), f"{where}.bias_C", allow_none=True),
        "max_error": _number(block.get("max_error_C"), f"{where}.max_error_C", allow_none=True),
        "per_lap_rmse": {_whole(k, f"{where}.per_lap_rmse_C"): _number(v, f"{where}.per_lap_rmse_C.{k}")
                         for k, v in per_lap.items()},
        "n_samples": _whole(block["n_samples"], f"{where}.n_samples") if block.get("n_samples") is not None else None,
        "converged": bool(block["converged"]) if block.get("converged") is not None else None,
        "message": str(block.get("message") or ""),
        "nfev": _whole(block["nfev"], f"{where}.nfev") if block.get("nfev") is not None else None,
        "noise_floor": _number(block.get("noise_floor_C"), f"{where}.noise_floor_C", allow_none=True),
        "extras": {k: v for k, v in block.items() if k not in STATS_KEYS},
    }
    return out


def _correlation(block: Any, where: str) -> dict:
    if block is None:
        return {}
    block = _mapping(block, where, "names, matrix, condition_number")
    names, matrix = block.get("names") or [], block.get("matrix") or []
    if not isinstance(names, list) or not isinstance(matrix, list) or len(matrix) != len(names) or \
            not all(isinstance(row, list) and len(row) == len(names) for row in matrix):
        raise ParamsFileError(f"{where}: names and a square matrix of the same size are needed")
    return {"names": [str(n) for n in names],
            "matrix": [[_number(v, f"{where}.matrix", allow_none=True) for v in row] for row in matrix],
            "condition_number": _number(block.get("condition_number"), f"{where}.condition_number",
                                        allow_none=True)}


def _whole(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float, str)) or not str(value).lstrip("-").isdigit():
        raise ParamsFileError(f"{where}: {short(value)} is not a whole number")
    return int(value)


def _number(value: Any, where: str, *, allow_none: bool = False) -> float | None:
    """``value`` as a finite float, else ParamsFileError naming ``where``."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsFileError(f"{where}: not a number ({value!r})")
    v = float(value)
    if not math.isfinite(v):
        if allow_none:
            return None
        raise ParamsFileError(f"{where}: not a finite number ({value!r})")
    return v


def _mapping(value: Any, where: str, what: str) -> dict:
    if not isinstance(value, dict):
        raise ParamsFileError(f"{where}: expected a mapping of {what}, got {type(value).__name__} ({short(value)})")
    return value


def _unit_factor(given: str, expected: str, where: str) -> float:
    """Factor converting a value in unit ``given`` to ``expected`` (temperature differences allowed)."""
    from ..io.units import registry

    ureg = registry()
    if str(given).strip() == str(expected).strip():
        return 1.0
    norm = {"K": "kelvin", "degC": "kelvin", "delta_degC": "kelvin"}
    try:
        g = ureg.parse_units(norm.get(given, given).replace("^", "**")) if given not in ("1", "") else ureg.dimensionless
        e = ureg.parse_units(norm.get(expected, expected).replace("^", "**")) if expected not in ("1", "") else ureg.dimensionless
    except Exception:  # pint raises several unrelated types (TokenError, TypeError, AssertionError, ...)
        raise ParamsFileError(f"{where}: unknown unit {given!r}; expected {expected!r}") from None
    try:
        return float(ureg.Quantity(1.0, g).to(e).magnitude)
    except Exception:  # pint: DimensionalityError, or an overflow of the factor
        raise ParamsFileError(f"{where}: unit {given!r} cannot be converted to {expected!r}") from None
