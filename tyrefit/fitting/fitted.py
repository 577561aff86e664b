"""The fitted model: one frozen :class:`FittedModel`, whether it comes from a fit or from a parameter file.

A :class:`FittedModel` holds the declared model (terms, sensors, options), the gap policy it was
fitted with, the provenance, and per corner a :class:`CornerModel`: the fitted
:class:`~tyrefit.model.Parameters`, the initial state of every run, the correlations and one
:class:`FitStats`.  ``fit()`` returns a :class:`~tyrefit.fitting.FitResult` whose ``fitted`` is one;
:func:`tyrefit.params.load` returns one.  Its only serialisations are :meth:`FittedModel.to_dict` /
:meth:`FittedModel.from_dict` (the parameter-file layout, :mod:`tyrefit.params`) and
:meth:`FittedModel.dumps` / :meth:`FittedModel.loads` (that layout as YAML text).

Room for what other parts record per corner: keys of a corner block, of its ``fit`` block or of a
parameter entry that this module does not know are kept in ``extras`` (``CornerModel.extras``,
``FitStats.extras``, ``CornerModel.param_extras``) and written back unchanged; top-level keys
beyond ``schema``, ``model``, ``corners``, ``skipped`` and ``provenance`` (a car block, say) are
kept in ``FittedModel.extras``.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import sys
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Mapping

import yaml

from .._version import __version__
from ..exceptions import ParamsFileError
from ..model.model import BuiltModel, ThermalModel
from ..model.parameters import Parameters
from ..model.simulator import GapPolicy
from ..model.spec import model_spec, thermal_model_from_spec
from ..printfuncs import fit_report
from ..vehicle.record import annotate_parameters, params_car_block, recorded_car
from .fitted_read import SCHEMA_NAME, SCHEMA_VERSION, TOP_KEYS, check_layout, read_corner, read_gaps

if TYPE_CHECKING:  # pragma: no cover
    from ..io.telemetry import Telemetry
    from ..vehicle.car import Car
    from .result import FitResult



def finite_or_none(v: float | None) -> float | None:
    """``v`` as a float, or None when it is missing or not finite (YAML and JSON carry no NaN)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class FitStats:
    """How well one corner's model follows its tread readings on the data it was fitted on."""

    rmse: float | None
    bias: float | None
    max_error: float | None
    per_lap_rmse: Mapping[int, float]
    n_samples: int | None
    converged: bool | None
    message: str = ""
    #: model evaluations of the solver (None in files written before it was recorded)
    nfev: int | None = None
    #: the sensor's white-noise standard deviation [degC] from the residual's second differences
    #: (:func:`tyrefit.fitting.noise.pooled_noise_floor`); None when too few evenly spaced readings
    #: or in files written before it was recorded
    noise_floor: float | None = None
    extras: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"rmse_C": finite_or_none(self.rmse), "bias_C": finite_or_none(self.bias),
                "max_error_C": finite_or_none(self.max_error), "noise_floor_C": finite_or_none(self.noise_floor),
                "per_lap_rmse_C": {int(k): float(v) for k, v in self.per_lap_rmse.items()},
                "n_samples": self.n_samples, "converged": self.converged, "message": self.message,
                "nfev": self.nfev, **dict(self.extras)}


@dataclass(frozen=True)
class CornerModel:
    """One corner of a fitted model: parameters, initial states, correlations and fit statistics."""

    #: the fitted parameters (value, stderr, vary, note, at_bound), in the model's order
    params: Parameters
    #: per run: {"tread_temp_C": ..., "carcass_temp_C": ...}
    initial_states: tuple[Mapping[str, float], ...]
    stats: FitStats
    #: {"names": [...], "matrix": [[...]], "condition_number": ...} (None for a non-finite entry)
    correlation: Mapping[str, Any] = field(default_factory=dict)
    extras: Mapping[str, Any] = field(default_factory=dict)
    #: parameter name -> keys of its entry beyond those of a Parameter
    param_extras: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def parameters(self) -> Parameters:
        """The fitted parameters (a copy, ready to simulate)."""
        return self.params.copy()

    def to_dict(self) -> dict:
        """The corner block of the parameter file."""
        block: dict[str, Any] = {
            "parameters": {n: {**e.to_dict(), **dict(self.param_extras.get(n, {}))} for n, e in self.params.items()},
            "initial_state": dict(self.initial_states[0]),
        }
        if len(self.initial_states) > 1:
            block["runs"] = [dict(s) for s in self.initial_states]
        if self.correlation:
            block["correlation"] = {"names": list(self.correlation["names"]),
                                    "matrix": [[finite_or_none(v) for v in row] for row in self.correlation["matrix"]],
                                    "condition_number": finite_or_none(self.correlation.get("condition_number"))}
        block["fit"] = self.stats.to_dict()
        block.update(self.extras)
        return block


@dataclass(frozen=True)
class FittedModel:
    """A fitted model: what a fit found and what a parameter file holds (see the module docstring)."""

    #: the declared model (terms, sensors, options)
    model: ThermalModel
    corners: Mapping[str, CornerModel]
    #: the gap policy the model was fitted with: a replay applies it alike
    gaps: GapPolicy = field(default_factory=GapPolicy)
    #: inputs (path, sha256, derived channels), laps, fit options, tyrefit version, command, time
    provenance: Mapping[str, Any] = field(default_factory=dict)
    skipped: Mapping[str, str] = field(default_factory=dict)
    #: top-level keys of the file beyond the layout's own
    extras: Mapping[str, Any] = field(default_factory=dict)
    #: where it came from: the parameter file's path, or "fit result"
    source: str = "fit result"

    # ------------------------------------------------------------ reading it
    def build(self) -> BuiltModel:
        return self.model.build()

    def car(self) -> "Car | None":
        """The car description the inputs were derived with (the ``car`` block's ``description``; None
        when the fit recorded none: it was fitted on measured inputs)."""
        return recorded_car(self.extras, self.source)

    def corner(self, corner: str) -> CornerModel:
        """One corner, or ParamsFileError naming the corners there are."""
        if corner not in self.corners:
            raise ParamsFileError(f"{self.source}: no parameters for corner {corner}; "
                                  f"the fitted model has {', '.join(self.corners) or 'none'}")
        return self.corners[corner]

    def parameters(self, corner: str) -> Parameters:
        """One corner's fitted parameters (a copy, ready to simulate)."""
        return self.corner(corner).parameters()

    def values(self, corner: str) -> dict[str, float]:
        """One corner's parameter values, name -> value."""
        return self.corner(corner).params.valuesdict()

    def free(self, corner: str) -> list[str]:
        """The parameters the fit of ``corner`` varied."""
        return self.corner(corner).params.free

    def held(self, corner: str) -> dict[str, float]:
        """The values of the parameters the fit of ``corner`` held (a refit holds them too)."""
        free = set(self.free(corner))
        return {n: v for n, v in self.values(corner).items() if n not in free}

    def with_corner(self, corner: str, model: ThermalModel, values: Mapping[str, float]) -> "FittedModel":
        """This fitted model on ``model`` (another term added, say), with ``corner``'s parameters set to
        ``values`` (the others at ``model``'s defaults) and no other corner."""
        params = model.default_parameters(corner)
        fitted = self.corner(corner).params
        for n, v in values.items():
            if n in params:  # a parameter the fit varied, or a new one, varies in a refit
                params.set(n, value=float(v), vary=n not in fitted or fitted[n].vary)
        cm = replace(self.corner(corner), params=params, param_extras={})
        return replace(self, model=model, corners={corner: cm})

    @property
    def laps(self) -> tuple[int, ...]:
        """The laps the model was fitted on (empty when the provenance does not say)."""
        return tuple(int(v) for v in self.provenance.get("laps_used") or ())

    def fitted_on(self, tel: "Telemetry") -> bool:
        """True when ``tel`` is the one recording the model was fitted on, with the same laps."""
        inputs = self.provenance.get("inputs") or []
        if len(inputs) != 1 or not isinstance(inputs[0], dict) or not inputs[0].get("sha256"):
            return False
        return inputs[0]["sha256"] == tel.meta.sha256 and tuple(tel.lap_numbers) == self.laps

    def fit_report(self, min_correl: float = 0.3) -> str:
        """Every corner as text (:func:`tyrefit.printfuncs.fit_report`): the same text as the fit's."""
        return fit_report(self.to_dict(), min_correl)

    # ------------------------------------------------------------ serialisation
    def to_dict(self, *, base: str | os.PathLike | None = None) -> dict:
        """The parameter-file layout (:mod:`tyrefit.params`) in plain types.

        ``base``: the folder the file will be in; a user term's file is recorded relative to it.
        """
        provenance = dict(self.provenance)
        options = dict(provenance.get("fit_options") or {})
        options["gaps"] = self.gaps.to_dict()
        provenance["fit_options"] = options
        return {"schema": {"name": SCHEMA_NAME, "version": SCHEMA_VERSION},
                "model": model_spec(self.model, base=base),
                "corners": {c: cm.to_dict() for c, cm in self.corners.items()},
                "skipped": dict(self.skipped), "provenance": provenance, **dict(self.extras)}

    def dumps(self, *, base: str | os.PathLike | None = None) -> str:
        """:meth:`to_dict` as YAML text (short mappings on one line)."""
        return yaml.dump(_flow(self.to_dict(base=base)), Dumper=_Dumper, sort_keys=False, default_flow_style=None,
                         width=120)

    @classmethod
    def from_dict(cls, data: Any, *, where: str = "parameter file", base: str | os.PathLike | None = None,
                  trust_terms: bool = False) -> "FittedModel":
        """Validate the parameter-file layout and rebuild the model (clear error for a wrong schema, a
        missing key, an unknown unit, a value out of bounds).

        ``base``: the parameter file's folder.  Reading runs no code: a model with a user term (Python
        code) is refused unless ``trust_terms``; see :func:`~tyrefit.model.spec.thermal_model_from_spec`.
        """
        model_block, provenance = check_layout(data, where)
        model = thermal_model_from_spec(model_block, where=where, base=base, trust_terms=trust_terms)
        corners = {}
        for c, block in data["corners"].items():
            parts = read_corner(c, block, model, f"{where}: corners.{c}")
            stats = parts.pop("stats")
            corners[c] = CornerModel(stats=FitStats(**stats), **parts)
        skipped = data.get("skipped") or {}
        skipped = {str(k): str(v) for k, v in skipped.items()} if isinstance(skipped, dict) else {}
        extras = {k: v for k, v in data.items() if k not in TOP_KEYS}
        return cls(model, corners, read_gaps(provenance, where), provenance, skipped, extras, where)

    @classmethod
    def loads(cls, text: str, *, base: str | os.PathLike | None = None, trust_terms: bool = False,
              where: str = "parameter file") -> "FittedModel":
        """:meth:`from_dict` of YAML text (parsed safely: no tag runs code)."""
        from ..yamlfile import parse_yaml

        try:
            data = parse_yaml(text, where, ParamsFileError)
        except yaml.YAMLError as exc:
            raise ParamsFileError(f"{where}: not valid YAML ({str(exc).splitlines()[0]})") from None
        return cls.from_dict(data, where=where, base=base, trust_terms=trust_terms)

    @classmethod
    def from_fit(cls, result: "FitResult", *, command: str | None = None) -> "FittedModel":
        """The fitted model of a fit result, with the fit's provenance."""
        opts = result.options
        provenance = {
            "inputs": [{"path": s["path"], "sha256": s["sha256"],
                        **({"derived": dict(s["derived"])} if s.get("derived") else {})} for s in result.sources],
            "channel_map": ", ".join(sorted({str(s.get("channel_map") or "default") for s in result.sources})),
            "laps": [min(result.laps), max(result.laps)] if result.laps else [],
            "laps_used": list(result.laps),
            "tyrefit": __version__,
            "command": command if command is not None else " ".join(["tyrefit"] + sys.argv[1:]),
            "utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "fit_options": {"loss": opts.loss, "fixed": dict(opts.fix), "estimate_tread0": opts.estimate_tread0,
                            "gaps": opts.gaps.to_dict()},
        }
        car = params_car_block(list(result.sources))
        return cls(result.model.model, {c: f.fitted for c, f in result.corners.items()}, opts.gaps, provenance,
                   dict(result.skipped), {"car": car} if car else {})

    def with_input_uncertainty(self, report: Mapping[str, Any]) -> "FittedModel":
        """The same model with each fitted parameter's ``input_spread``, ``input_worst`` and ``input_dominant``
        (in ``param_extras``) and the settings under ``car.input_uncertainty``, from the report of
        :func:`tyrefit.derived_fit.input_uncertainty` (:mod:`tyrefit.vehicle.record`)."""
        data = {"corners": {c: {"parameters": {n: dict(cm.param_extras.get(n, {})) for n in cm.params}}
                            for c, cm in self.corners.items()}, "car": dict(self.extras.get("car") or {})}
        data = annotate_parameters(data, report)
        corners = {c: replace(cm, param_extras={n: e for n, e in data["corners"][c]["parameters"].items() if e})
                   for c, cm in self.corners.items()}
        car = data["car"]
        return replace(self, corners=corners, extras={**dict(self.extras), "car": car})

    def with_command(self, command: str) -> "FittedModel":
        """The same model with ``provenance.command`` replaced (what a writer records)."""
        return replace(self, provenance={**dict(self.provenance), "command": command})


class _Flow(dict):
    """A mapping written on one line in the YAML file."""


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Flow, lambda d, data: d.represent_mapping("tag:yaml.org,2002:map", data.items(),
                                                                      flow_style=True))


def _flow(d: dict) -> dict:
    """The layout with the schema, every parameter entry and initial state on one line."""
    d = dict(d)
    d["schema"] = _Flow(d["schema"])
    corners = {}
    for c, block in d["corners"].items():
        block = dict(block)
        block["parameters"] = {n: _Flow(e) for n, e in block["parameters"].items()}
        block["initial_state"] = _Flow(block["initial_state"])
        corners[c] = block
    d["corners"] = corners
    return d


__all__ = ["FittedModel", "CornerModel", "FitStats", "SCHEMA_NAME", "SCHEMA_VERSION", "finite_or_none"]
