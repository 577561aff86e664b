"""The parameter YAML file: what ``tyrefit fit`` writes and the race optimiser reads.

Schema ``tyrefit.params`` version 1 (keys beyond these are allowed and kept)::

    schema: {name: tyrefit.params, version: 1}
    model:
      name: tread-carcass
      version: "1"
      terms: [friction, convection, track_conduction, tread_carcass, deflection, ...]
      effects: [{name: track_temp_profile, config: {lap_length: 4655.0}}, ...]  # extra terms/sensors
    corners:
      FL:
        parameters:
          p1: {value: 0.7291, stderr: 0.0012, unit: "1", bounds: [0, 1], at_bound: false}
          ...
        initial_state: {tread_temp_C: 88.1, carcass_temp_C: 86.0}
        runs: [{tread_temp_C: ..., carcass_temp_C: ...}, ...]          # when several files were fitted
        correlation: {names: [...], matrix: [[...]], condition_number: 41.0}
        fit: {rmse_C: 0.503, bias_C: 0.002, max_error_C: 1.9, per_lap_rmse_C: {1: 0.51}, n_samples: 12002,
              converged: true}
    provenance: {inputs: [{path: ..., sha256: ...}], channel_map: default, laps: [1, 3], tyrefit: 0.1.0,
                 command: "...", utc: "..."}

:func:`load` validates a file and returns a :class:`ParamsFile`, from which the
model of any corner is built with those parameters: ``pf.model()`` (the same
:class:`~tyrefit.model.ThermalModel` the fitter used) and ``pf.parameters("FL")``.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from . import __version__
from .exceptions import ModelError, ParamsFileError
from .model import effects as _effects
from .model.model import MODEL_NAME, MODEL_VERSION, BuiltModel, ThermalModel
from .model.parameters import Parameters
from .model.terms import BASELINE_TERM_NAMES, baseline_terms

if TYPE_CHECKING:  # pragma: no cover
    from .fit import FitResult

SCHEMA_NAME = "tyrefit.params"
SCHEMA_VERSION = 1
CORNER_NAMES = ("FL", "FR", "RL", "RR")


# ------------------------------------------------------------------ writing
def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write a text file atomically: a temporary file in the same folder, then rename."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write a file atomically: a temporary file in the same folder, fsync, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def model_spec(model: ThermalModel | BuiltModel) -> dict:
    """The ``model`` block: name, version, terms, and the extra effects with their options."""
    m = model.model if isinstance(model, BuiltModel) else model
    extras = []
    for t in [t for t in m.terms if t.name not in BASELINE_TERM_NAMES] + m.sensors:
        entry: dict[str, Any] = {"name": t.name}
        if t.config():
            entry["config"] = dict(t.config())
        src = getattr(t, "source", None)
        if src:
            entry["source"] = src
        extras.append(entry)
    return {"name": MODEL_NAME, "version": MODEL_VERSION, "terms": [t.name for t in m.terms],
            "sensors": [s.name for s in m.sensors], "effects": extras}


class _Flow(dict):
    """A mapping written on one line in the YAML file."""


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Flow, lambda d, data: d.represent_mapping("tag:yaml.org,2002:map", data.items(),
                                                                      flow_style=True))


def _num(v: float | None):
    if v is None:
        return None
    v = float(v)
    if not math.isfinite(v):
        return None
    return v


def result_to_dict(result: "FitResult", *, command: str | None = None) -> dict:
    corners: dict[str, Any] = {}
    for c, f in result.corners.items():
        params = {}
        for n, e in f.params.items():
            entry = {"value": e.value, "stderr": _num(e.stderr), "unit": e.unit,
                     "bounds": [_num(e.bounds[0]), _num(e.bounds[1])], "at_bound": bool(e.at_bound),
                     "vary": bool(e.vary)}
            if e.note:
                entry["note"] = e.note
            params[n] = _Flow(entry)
        block: dict[str, Any] = {
            "parameters": params,
            "initial_state": _Flow(f.initial_states[0]),
            "correlation": {"names": list(f.correlation_names),
                            "matrix": [[_num(v) for v in row] for row in f.correlation.tolist()],
                            "condition_number": _num(f.condition_number)},
            "fit": {"rmse_C": f.rmse, "bias_C": f.bias, "max_error_C": f.max_error,
                    "per_lap_rmse_C": {int(k): float(v) for k, v in f.per_lap_rmse.items()},
                    "n_samples": f.n_samples, "converged": bool(f.converged), "message": f.message},
        }
        if len(f.initial_states) > 1:
            block["runs"] = [dict(s) for s in f.initial_states]
        corners[c] = block
    return {
        "schema": _Flow({"name": SCHEMA_NAME, "version": SCHEMA_VERSION}),
        "model": model_spec(result.model),
        "corners": corners,
        "skipped": dict(result.skipped),
        "provenance": {
            "inputs": [{"path": s["path"], "sha256": s["sha256"]} for s in result.sources],
            "channel_map": ", ".join(sorted({str(s.get("channel_map") or "default") for s in result.sources})),
            "laps": [min(result.laps), max(result.laps)] if result.laps else [],
            "laps_used": list(result.laps),
            "tyrefit": __version__,
            "command": command if command is not None else " ".join(["tyrefit"] + sys.argv[1:]),
            "utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "fit_options": {"loss": result.options.loss, "fixed": dict(result.options.fix),
                            "estimate_tread0": result.options.estimate_tread0},
        },
    }


def write(result: "FitResult", path: str | os.PathLike, *, command: str | None = None) -> Path:
    """Write a fit result as parameter YAML, atomically."""
    text = yaml.dump(result_to_dict(result, command=command), Dumper=_Dumper, sort_keys=False,
                     default_flow_style=None, width=120)
    atomic_write_text(path, text)
    return Path(path)


# ------------------------------------------------------------------ reading
@dataclass(frozen=True)
class CornerParams:
    corner: str
    values: dict[str, float]
    stderr: dict[str, float | None]
    initial_state: dict[str, float]
    fit: dict
    raw: dict


@dataclass(frozen=True)
class ParamsFile:
    """A validated parameter file."""

    path: str
    model_block: dict
    corners: dict[str, CornerParams]
    provenance: dict
    raw: dict = field(repr=False)

    def model(self) -> ThermalModel:
        """The thermal model the parameters belong to (same terms, effects and sensors)."""
        return thermal_model_from_spec(self.model_block, where=self.path)

    def build(self) -> BuiltModel:
        return self.model().build()

    def parameters(self, corner: str) -> Parameters:
        """The model's parameters for one corner, with the file's values."""
        cp = self._corner(corner)
        params = self.model().default_parameters(corner)
        for name in params:
            if name not in cp.values:
                raise ParamsFileError(f"{self.path}: corners.{corner}.parameters has no {name!r} "
                                      f"(the model {self.model_block.get('terms')} needs it)")
            params.set(name, value=cp.values[name])
        return params

    def initial_state(self, corner: str) -> dict[str, float]:
        return dict(self._corner(corner).initial_state)

    def _corner(self, corner: str) -> CornerParams:
        if corner not in self.corners:
            raise ParamsFileError(f"{self.path}: no parameters for corner {corner}; "
                                  f"the file has {', '.join(self.corners) or 'none'}")
        return self.corners[corner]


def thermal_model_from_spec(block: dict, *, where: str = "model") -> ThermalModel:
    terms = block.get("terms")
    if not isinstance(terms, list) or not terms:
        raise ParamsFileError(f"{where}: model.terms must be a non-empty list of term names")
    extras = {e["name"]: e for e in block.get("effects", []) if isinstance(e, dict) and "name" in e}
    base = {t.name: t for t in baseline_terms()}
    model_terms = []
    for name in terms:
        if name in base:
            model_terms.append(base[name])
            continue
        model_terms.append(_make_effect(name, extras.get(name, {}), where))
    sensors = [_make_effect(name, extras.get(name, {}), where) for name in block.get("sensors", [])]
    try:
        return ThermalModel(model_terms).add(*sensors) if sensors else ThermalModel(model_terms)
    except ModelError as exc:
        raise ParamsFileError(f"{where}: {exc}") from None


def _make_effect(name: str, entry: dict, where: str):
    try:
        if entry.get("source"):
            return _effects.resolve(entry["source"])
        return _effects.get(name, **(entry.get("config") or {}))
    except (ModelError, TypeError) as exc:
        raise ParamsFileError(f"{where}: model term {name!r} cannot be rebuilt: {exc}") from None


def _unit_factor(given: str, expected: str, where: str) -> float:
    """Factor converting a value in unit ``given`` to ``expected`` (temperature differences allowed)."""
    from .io.units import registry

    ureg = registry()
    if str(given).strip() == str(expected).strip():
        return 1.0
    norm = {"K": "kelvin", "degC": "kelvin", "delta_degC": "kelvin"}
    try:
        g = ureg.parse_units(norm.get(given, given).replace("^", "**")) if given not in ("1", "") else ureg.dimensionless
        e = ureg.parse_units(norm.get(expected, expected).replace("^", "**")) if expected not in ("1", "") else ureg.dimensionless
    except Exception:
        raise ParamsFileError(f"{where}: unknown unit {given!r}; expected {expected!r}") from None
    try:
        return float(ureg.Quantity(1.0, g).to(e).magnitude)
    except Exception:
        raise ParamsFileError(f"{where}: unit {given!r} cannot be converted to {expected!r}") from None


def load(path: str | os.PathLike) -> ParamsFile:
    """Read and validate a parameter file (clear error for a wrong schema, missing key, unknown unit)."""
    p = Path(path)
    if not p.is_file():
        raise ParamsFileError(f"parameter file {str(p)!r} not found")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ParamsFileError(f"{p}: not valid YAML ({str(exc).splitlines()[0]})") from None
    where = str(p)
    if not isinstance(data, dict):
        raise ParamsFileError(f"{where}: expected a mapping with schema, model, corners; got {type(data).__name__}")
    schema = data.get("schema")
    if not isinstance(schema, dict) or schema.get("name") != SCHEMA_NAME:
        raise ParamsFileError(f"{where}: not a tyrefit parameter file (schema.name must be {SCHEMA_NAME!r}, "
                              f"got {schema.get('name') if isinstance(schema, dict) else schema!r})")
    if schema.get("version") != SCHEMA_VERSION:
        raise ParamsFileError(f"{where}: schema version {schema.get('version')!r} is not supported "
                              f"(this tyrefit reads version {SCHEMA_VERSION})")
    for key in ("model", "corners", "provenance"):
        if key not in data:
            raise ParamsFileError(f"{where}: missing key {key!r}")
    model_block = data["model"]
    if not isinstance(model_block, dict) or model_block.get("name") != MODEL_NAME:
        raise ParamsFileError(f"{where}: model.name must be {MODEL_NAME!r}")
    tm = thermal_model_from_spec(model_block, where=where)
    if not isinstance(data["corners"], dict) or not data["corners"]:
        raise ParamsFileError(f"{where}: corners must map corner names (FL, FR, RL, RR) to parameter blocks")
    corners: dict[str, CornerParams] = {}
    for c, block in data["corners"].items():
        cw = f"{where}: corners.{c}"
        if c not in CORNER_NAMES:
            raise ParamsFileError(f"{cw}: unknown corner (use FL, FR, RL, RR)")
        if not isinstance(block, dict):
            raise ParamsFileError(f"{cw}: expected a mapping")
        for key in ("parameters", "initial_state"):
            if key not in block:
                raise ParamsFileError(f"{cw}: missing key {key!r}")
        defaults = tm.default_parameters(c)
        values: dict[str, float] = {}
        stderr: dict[str, float | None] = {}
        for name in defaults:
            entry = block["parameters"].get(name)
            pw = f"{cw}.parameters.{name}"
            if entry is None:
                raise ParamsFileError(f"{pw}: missing (the model's terms need it)")
            if not isinstance(entry, dict) or "value" not in entry:
                raise ParamsFileError(f"{pw}: missing key 'value'")
            unit = str(entry.get("unit", defaults[name].unit))
            factor = _unit_factor(unit, defaults[name].unit, pw)
            try:
                values[name] = float(entry["value"]) * factor
            except (TypeError, ValueError):
                raise ParamsFileError(f"{pw}.value: not a number ({entry['value']!r})") from None
            se = entry.get("stderr")
            stderr[name] = None if se is None else float(se) * factor
        init = block["initial_state"]
        for key in ("tread_temp_C", "carcass_temp_C"):
            if not isinstance(init, dict) or key not in init:
                raise ParamsFileError(f"{cw}.initial_state: missing key {key!r}")
        corners[c] = CornerParams(c, values, stderr, {k: float(v) for k, v in init.items()},
                                  dict(block.get("fit", {})), block)
    return ParamsFile(where, model_block, corners, dict(data["provenance"] or {}), data)
