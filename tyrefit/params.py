"""The parameter YAML file: what ``tyrefit fit`` writes and the race optimiser reads.

Schema ``tyrefit.params`` version 1 (keys beyond these are allowed and kept)::

    schema: {name: tyrefit.params, version: 1}
    model:
      name: tread-carcass
      version: "2"
      terms: [friction, convection, track_conduction, tread_carcass, deflection, ...]
      effects: [{name: track_temp_profile, config: {lap_length: 4655.0}}, ...]  # extra terms/sensors
      options: {c_s_beyond_alpha_c: saturate}   # only departures from the printed equations
    corners:
      FL:
        parameters:
          p1: {value: 0.7291, stderr: 0.0012, unit: "1", bounds: [0, 1], at_bound: false}
          ...
        initial_state: {tread_temp_C: 88.1, carcass_temp_C: 86.0}
        runs: [{tread_temp_C: ..., carcass_temp_C: ...}, ...]          # when several files were fitted
        correlation: {names: [...], matrix: [[...]], condition_number: 41.0}
        fit: {rmse_C: 0.503, bias_C: 0.002, max_error_C: 1.9, noise_floor_C: 0.49, per_lap_rmse_C: {1: 0.51},
              n_samples: 12002, converged: true}
    provenance: {inputs: [{path: ..., sha256: ..., derived: {fz_FL: "car model: ...", ...}}],
                 channel_map: default, laps: [1, 3], tyrefit: 0.1.0, command: "...", utc: "..."}

``provenance.inputs[].derived`` (only when the input had estimated channels: the fit result's
source carries ``derived``, see :func:`tyrefit.derived_fit.fit_derived`) maps each channel that was
estimated rather than measured to how it was estimated (:mod:`tyrefit.vehicle.derive`).  A fit on
derived inputs also writes the car description that derived them (``car``: description, sha256,
source, derived channels) and, with the input uncertainty, ``input_spread``, ``input_worst`` and
``input_dominant`` on each fitted parameter (:mod:`tyrefit.vehicle.record`); ``pf.car()`` reads the
car back.

:func:`load` validates a file and returns a :class:`ParamsFile`, from which the
model of any corner is built with those parameters: ``pf.model()`` (the same
:class:`~tyrefit.model.ThermalModel` the fitter used) and ``pf.parameters("FL")``.

``model.options`` holds the model options (:mod:`tyrefit.model.options`) that
differ from the paper as printed; a version-2 file without it is the paper's
model.  A ``model.version: "1"`` file was fitted before the options existed,
with c_s held at c_s2 beyond alpha_c: it loads with the options of
:data:`~tyrefit.model.options.LEGACY_OPTIONS` (``c_s_beyond_alpha_c: saturate``),
so its parameters drive the model they were fitted with.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ._version import __version__
from .exceptions import FitSetupError, ModelError, OutputError, ParamsFileError, UntrustedCodeError
from .io.schema import CORNERS
from .io.yamlfile import check_schema, read_yaml_file, short
from .model import effects as _effects
from .model.constants import INITIAL_TEMP_RANGE_C
from .model.model import MODEL_NAME, MODEL_VERSION, BuiltModel, ThermalModel
from .model.options import LEGACY_OPTIONS, ModelOptions
from .model.parameters import Parameters
from .model.simulator import GapPolicy
from .model.terms import BASELINE_TERM_NAMES, baseline_terms
from .model.userterms import contained
from .outputs import atomic_write_text
from .vehicle.record import annotate_parameters, params_car_block, recorded_car

if TYPE_CHECKING:  # pragma: no cover
    from .fitting import FitResult

SCHEMA_NAME = "tyrefit.params"
SCHEMA_VERSION = 1
CORNER_NAMES = CORNERS


# ------------------------------------------------------------------ writing
def model_spec(model: ThermalModel | BuiltModel, *, base: str | os.PathLike | None = None) -> dict:
    """The ``model`` block: name, version, terms, and the extra effects with their options.

    A user term is recorded by its file (relative to ``base``, the parameter file's folder,
    when it lies below it), the class name and the file's sha256.
    """
    m = model.model if isinstance(model, BuiltModel) else model
    extras = []
    for t in [t for t in m.terms if t.name not in BASELINE_TERM_NAMES] + m.sensors:
        entry: dict[str, Any] = {"name": t.name}
        if t.config():
            entry["config"] = dict(t.config())
        src = getattr(t, "source", None)
        if src:
            file = Path(getattr(t, "source_file", src.rpartition(":")[0]))
            attr = src.rpartition(":")[2]
            rel = file
            if base is not None:
                check_term_file(file, Path(base))
                rel = Path(os.path.relpath(file.resolve(), Path(base).resolve()))
            entry["source"] = f"{rel.as_posix()}:{attr}"
            entry["sha256"] = getattr(t, "source_sha256", None) or _effects.file_sha256(file)
        extras.append(entry)
    spec: dict[str, Any] = {"name": MODEL_NAME, "version": MODEL_VERSION, "terms": [t.name for t in m.terms],
                            "sensors": [s.name for s in m.sensors], "effects": extras}
    options = m.options.non_default()
    if options:
        spec["options"] = options
    return spec


def check_term_file(file: str | os.PathLike, folder: str | os.PathLike, option: str = "a user term") -> None:
    """:class:`OutputError` unless the term file ``file`` lies in ``folder`` (the parameter file's) or below:
    a parameter file loads terms only from there (:func:`tyrefit.model.userterms.contained`)."""
    f, root = Path(file).resolve(), Path(folder).resolve()
    if not f.is_relative_to(root):
        raise OutputError(f"the term file {file} of {option} is outside {root}, the folder of the parameter "
                          "file, which loads terms only from its own folder or below: write the parameter file "
                          f"into {f.parent} (or a folder above it), or copy the term file beside it")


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


def result_to_dict(result: "FitResult", *, command: str | None = None,
                   base: str | os.PathLike | None = None) -> dict:
    corners: dict[str, Any] = {}
    for c, f in result.corners.items():
        params = {n: _Flow(e.to_dict()) for n, e in f.params.items()}
        block: dict[str, Any] = {
            "parameters": params,
            "initial_state": _Flow(f.initial_states[0]),
            "correlation": {"names": list(f.correlation_names),
                            "matrix": [[_num(v) for v in row] for row in f.correlation.tolist()],
                            "condition_number": _num(f.condition_number)},
            "fit": {"rmse_C": f.rmse, "bias_C": f.bias, "max_error_C": f.max_error,
                    "noise_floor_C": _num(f.noise_floor),
                    "per_lap_rmse_C": {int(k): float(v) for k, v in f.per_lap_rmse.items()},
                    "n_samples": f.n_samples, "converged": bool(f.converged), "message": f.message},
        }
        if len(f.initial_states) > 1:
            block["runs"] = [dict(s) for s in f.initial_states]
        corners[c] = block
    return {
        "schema": _Flow({"name": SCHEMA_NAME, "version": SCHEMA_VERSION}),
        "model": model_spec(result.model, base=base),
        "corners": corners,
        "skipped": dict(result.skipped),
        **({"car": car} if (car := params_car_block(result.sources)) else {}),
        "provenance": {
            "inputs": [{"path": s["path"], "sha256": s["sha256"], **({"derived": dict(s["derived"])}
                                                                    if s.get("derived") else {})}
                       for s in result.sources],
            "channel_map": ", ".join(sorted({str(s.get("channel_map") or "default") for s in result.sources})),
            "laps": [min(result.laps), max(result.laps)] if result.laps else [],
            "laps_used": list(result.laps),
            "tyrefit": __version__,
            "command": command if command is not None else " ".join(["tyrefit"] + sys.argv[1:]),
            "utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "fit_options": {"loss": result.options.loss, "fixed": dict(result.options.fix),
                            "estimate_tread0": result.options.estimate_tread0,
                            "gaps": result.options.gaps.to_dict()},
        },
    }


def write(result: "FitResult", path: str | os.PathLike, *, command: str | None = None,
          input_uncertainty: dict | None = None) -> Path:
    """Write a fit result as parameter YAML, atomically; with the report of
    :func:`tyrefit.derived_fit.input_uncertainty`, each parameter's ``input_spread``, ``input_worst``
    and ``input_dominant`` (:mod:`tyrefit.vehicle.record`)."""
    data = result_to_dict(result, command=command, base=Path(path).parent)
    if input_uncertainty is not None:
        data = annotate_parameters(data, input_uncertainty)
    text = yaml.dump(data, Dumper=_Dumper, sort_keys=False,
                     default_flow_style=None, width=120)
    atomic_write_text(path, text)
    return Path(path)


# ------------------------------------------------------------------ reading
@dataclass(frozen=True)
class CornerParams:
    corner: str
    #: the file's parameters (value, stderr, vary, note) on the model's declarations
    params: Parameters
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
    #: the user terms the file names may be imported (their code runs)
    trust_terms: bool = False

    def model(self) -> ThermalModel:
        """The thermal model the parameters belong to (same terms, effects and sensors)."""
        return thermal_model_from_spec(self.model_block, where=self.path, base=Path(self.path).parent,
                                       trust_terms=self.trust_terms)

    def build(self) -> BuiltModel:
        return self.model().build()

    def car(self):
        """The car description the inputs were derived with (``car.description``; None if not recorded)."""
        return recorded_car(self.raw, self.path)

    def parameters(self, corner: str) -> Parameters:
        """The model's parameters for one corner, with the file's values and standard errors (a copy)."""
        return self._corner(corner).params.copy()

    def initial_state(self, corner: str) -> dict[str, float]:
        return dict(self._corner(corner).initial_state)

    def gap_policy(self) -> GapPolicy:
        """The gap policy the file was fitted with (``provenance.fit_options.gaps``; the default if absent)."""
        opts = self.provenance.get("fit_options") if isinstance(self.provenance, dict) else None
        given = opts.get("gaps") if isinstance(opts, dict) else None
        if given is None:
            return GapPolicy()
        known = set(GapPolicy().to_dict())
        if not isinstance(given, dict) or set(given) - known:
            raise ParamsFileError(f"{self.path}: provenance.fit_options.gaps must be a mapping with "
                                  f"{' and '.join(sorted(known))}, got {short(given)}")
        try:
            return GapPolicy(**given)
        except FitSetupError as exc:
            raise ParamsFileError(f"{self.path}: provenance.fit_options.gaps: {exc}") from None

    def _corner(self, corner: str) -> CornerParams:
        if corner not in self.corners:
            raise ParamsFileError(f"{self.path}: no parameters for corner {corner}; "
                                  f"the file has {', '.join(self.corners) or 'none'}")
        return self.corners[corner]


def user_terms(block: dict) -> list[dict]:
    """The entries of ``model.effects`` that name Python code (``source: file.py:Name``)."""
    effects = block.get("effects") or []
    return [e for e in effects if isinstance(e, dict) and e.get("source")]


def thermal_model_from_spec(block: dict, *, where: str = "model", base: str | os.PathLike | None = None,
                            trust_terms: bool = False) -> ThermalModel:
    """Rebuild the model a ``model`` block describes.

    A user term runs code, so it is imported only with ``trust_terms``; its file is then
    taken relative to ``base`` (the parameter file's folder), never the current folder,
    and must match the recorded sha256.
    """
    terms = block.get("terms")
    if not isinstance(terms, list) or not terms or not all(isinstance(t, str) for t in terms):
        raise ParamsFileError(f"{where}: model.terms must be a non-empty list of term names")
    sensors = block.get("sensors") or []
    if not isinstance(sensors, list) or not all(isinstance(t, str) for t in sensors):
        raise ParamsFileError(f"{where}: model.sensors must be a list of sensor names")
    effects = block.get("effects") or []
    if not isinstance(effects, list):
        raise ParamsFileError(f"{where}: model.effects must be a list of {{name: ..., config: ...}} entries")
    extras = {e["name"]: e for e in effects if isinstance(e, dict) and "name" in e}
    for name in [*terms, *sensors]:
        if ":" in name and not (extras.get(name) or {}).get("source"):
            raise UntrustedCodeError(
                f"{where}: model term {short(name)} names Python code with no recorded sha256; a parameter file "
                "loads code only from a model.effects entry with its source and sha256, as tyrefit fit writes it, "
                "and only with --trust-terms; refit with --add FILE.py:NAME to record it")
    code = user_terms(block)
    if code and not trust_terms:
        e = code[0]
        sha = e.get("sha256")
        raise UntrustedCodeError(
            f"{where}: model term {short(e.get('name'))} is Python code in {str(e['source'])[:80]} "
            f"(sha256 {str(sha)[:16] + '…' if sha else 'not recorded'}); loading it runs that code. "
            "If you trust the file, add --trust-terms (API: tyrefit.params.load(path, trust_terms=True))")
    base_terms = {t.name: t for t in baseline_terms()}
    model_terms = []
    for name in terms:
        if name in base_terms:
            model_terms.append(base_terms[name])
            continue
        model_terms.append(_make_effect(name, extras.get(name, {}), where, base))
    sensor_objs = [_make_effect(name, extras.get(name, {}), where, base) for name in sensors]
    options = model_options_from_spec(block, where=where)
    try:
        model = ThermalModel(model_terms, options=options)
        return model.add(*sensor_objs) if sensor_objs else model
    except ModelError as exc:
        raise ParamsFileError(f"{where}: {exc}") from None


def model_options_from_spec(block: dict, *, where: str = "model") -> ModelOptions:
    """The model options a ``model`` block records, on top of those of its ``model.version``.

    A version-1 block (written before options existed) starts from
    :data:`~tyrefit.model.options.LEGACY_OPTIONS`; the current version from the paper's defaults.
    """
    version = block.get("version", MODEL_VERSION)
    version = str(version) if isinstance(version, (str, int)) and not isinstance(version, bool) else None
    if version != MODEL_VERSION and version not in LEGACY_OPTIONS:
        known = ", ".join(sorted({*LEGACY_OPTIONS, MODEL_VERSION}))
        raise ParamsFileError(f"{where}: model.version {short(block.get('version'))} is not supported "
                              f"(this tyrefit reads {known})")
    given = block.get("options") or {}
    if not isinstance(given, dict):
        raise ParamsFileError(f"{where}: model.options must be a mapping NAME: VALUE, got {short(given)}")
    try:
        return ModelOptions({**LEGACY_OPTIONS.get(version, {}), **{str(k): v for k, v in given.items()}})
    except ModelError as exc:
        raise ParamsFileError(f"{where}: model.options: {exc}") from None


def _make_effect(name: str, entry: dict, where: str, base: str | os.PathLike | None):
    try:
        if entry.get("source"):
            return _user_term(name, entry, where, base)
        config = entry.get("config") or {}
        if not isinstance(config, dict):
            raise ParamsFileError(f"{where}: model.effects {short(name)}: config must be a mapping")
        return _effects.library(name, **config)
    except (ModelError, TypeError) as exc:
        raise ParamsFileError(f"{where}: model term {name!r} cannot be rebuilt: {exc}") from None


def _user_term(name: str, entry: dict, where: str, base: str | os.PathLike | None):
    """A trusted user term: its file inside the parameter file's folder, its bytes matching the recorded hash."""
    source, sha = entry["source"], entry.get("sha256")
    if not isinstance(source, str) or ":" not in source:
        raise ParamsFileError(f"{where}: model.effects {short(name)}: source must be FILE.py:NAME, "
                              f"got {short(source)}")
    if not isinstance(sha, str) or len(sha) != 64:
        raise UntrustedCodeError(f"{where}: model term {short(name)} ({str(source)[:80]}) has no sha256 of its "
                                 "file, so tyrefit cannot tell that the code is the one that was fitted; "
                                 "refit to record it")
    path, _, attr = source.rpartition(":")
    file = contained(path, base if base is not None else ".", where)
    return _effects.resolve(f"{file}:{attr}", sha256=sha)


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


def load(path: str | os.PathLike, *, trust_terms: bool = False) -> ParamsFile:
    """Read and validate a parameter file (clear error for a wrong schema, missing key, unknown unit).

    Loading runs no code: a file whose model has a user term (Python code) is refused
    unless ``trust_terms`` is true; see :func:`thermal_model_from_spec`.
    """
    p = Path(path)
    data = read_yaml_file(p, "parameter file")
    where = str(p)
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
    tm = thermal_model_from_spec(model_block, where=where, base=p.parent, trust_terms=trust_terms)
    if not isinstance(data["corners"], dict) or not data["corners"]:
        raise ParamsFileError(f"{where}: corners must map corner names (FL, FR, RL, RR) to parameter blocks")
    corners: dict[str, CornerParams] = {}
    for c, block in data["corners"].items():
        cw = f"{where}: corners.{c}"
        if c not in CORNER_NAMES:
            raise ParamsFileError(f"{cw}: unknown corner (use FL, FR, RL, RR)")
        _mapping(block, cw, "parameters, initial_state, fit")
        for key in ("parameters", "initial_state"):
            if key not in block:
                raise ParamsFileError(f"{cw}: missing key {key!r}")
        entries = _mapping(block["parameters"], f"{cw}.parameters", "parameter name -> {value, unit, ...}")
        defaults = tm.default_parameters(c)
        fitted = Parameters()
        for name in defaults:
            entry = entries.get(name)
            pw = f"{cw}.parameters.{name}"
            if entry is None:
                raise ParamsFileError(f"{pw}: missing (the model's terms need it)")
            if not isinstance(entry, dict) or "value" not in entry:
                raise ParamsFileError(f"{pw}: missing key 'value'")
            unit = entry.get("unit", defaults[name].unit)
            if not isinstance(unit, (str, int)):
                raise ParamsFileError(f"{pw}.unit: not a unit ({short(unit)}); expected {defaults[name].unit!r}")
            factor = _unit_factor(str(unit), defaults[name].unit, pw)
            value = _number(entry["value"], f"{pw}.value") * factor
            lo, hi = defaults[name].bounds
            if not lo <= value <= hi:
                raise ParamsFileError(f"{pw}.value: {value:g} is outside the bounds of {name}, [{lo:g}, {hi:g}] "
                                      f"{defaults[name].unit}; the file is damaged or not from this model")
            se = _number(entry.get("stderr"), f"{pw}.stderr", allow_none=True)
            if se is not None and se < 0:
                raise ParamsFileError(f"{pw}.stderr: {se:g} is negative")
            vary = entry.get("vary", True)
            if not isinstance(vary, bool):
                raise ParamsFileError(f"{pw}.vary: {short(vary)} is not true or false")
            note = entry.get("note", "")
            fitted.add(defaults[name].with_(value=value, stderr=None if se is None else se * factor, vary=vary,
                                            note=str(note) if isinstance(note, (str, int, float)) else "",
                                            at_bound=bool(entry.get("at_bound", False))))
        init = _mapping(block["initial_state"], f"{cw}.initial_state", "tread_temp_C, carcass_temp_C")
        state: dict[str, float] = {}
        for key, v in init.items():
            iw = f"{cw}.initial_state.{key}"
            t = _number(v, iw)
            lo, hi = INITIAL_TEMP_RANGE_C
            if key.endswith("_C") and not lo <= t <= hi:
                raise ParamsFileError(f"{iw}: {t:g} °C is not a plausible tyre temperature ({lo:g} to {hi:g} °C)")
            state[str(key)] = t
        for key in ("tread_temp_C", "carcass_temp_C"):
            if key not in state:
                raise ParamsFileError(f"{cw}.initial_state: missing key {key!r}")
        fit_block = block.get("fit") or {}
        _mapping(fit_block, f"{cw}.fit", "fit statistics")
        corners[c] = CornerParams(c, fitted, state, dict(fit_block), block)
    return ParamsFile(where, model_block, corners, dict(provenance), data, trust_terms=trust_terms)
