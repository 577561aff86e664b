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
              n_samples: 12002, converged: true, message: "...", nfev: 12}
    provenance: {inputs: [{path: ..., sha256: ..., derived: {fz_FL: "car model: ...", ...}}],
                 channel_map: default, laps: [1, 3], tyrefit: 0.1.0, command: "...", utc: "..."}

``provenance.inputs[].derived`` (only when the input had estimated channels: the fit result's
source carries ``derived``, see :func:`tyrefit.derived_fit.fit_derived`) maps each channel that was
estimated rather than measured to how it was estimated (:mod:`tyrefit.vehicle.derive`).  A fit on
derived inputs also writes the car description that derived them (``car``: description, sha256,
source, derived channels) and, with the input uncertainty, ``input_spread``, ``input_worst`` and
``input_dominant`` on each fitted parameter (:mod:`tyrefit.vehicle.record`); ``fm.car()`` reads the
car back.

:func:`load` validates a file and returns a :class:`~tyrefit.fitting.FittedModel`, the same
type a fit's ``result.fitted`` is: ``fm.model`` (the :class:`~tyrefit.model.ThermalModel` the
fitter used), ``fm.parameters("FL")``, ``fm.corners["FL"].stats``.  :func:`write` and :func:`load`
are thin wrappers over ``FittedModel.dumps`` and ``FittedModel.loads``: the text is the same, and
loading takes the file's folder as ``base`` so that a user term is found (and checked) there.

``model.options`` holds the model options (:mod:`tyrefit.model.options`) that
differ from the paper as printed; a version-2 file without it is the paper's
model.  A ``model.version: "1"`` file was fitted before the options existed,
with c_s held at c_s2 beyond alpha_c: it loads with the options of
:data:`~tyrefit.model.options.LEGACY_OPTIONS` (``c_s_beyond_alpha_c: saturate``),
so its parameters drive the model they were fitted with.
"""

from __future__ import annotations

import os
from pathlib import Path

from .fitting import FitResult, FittedModel
from .fitting.fitted import SCHEMA_NAME, SCHEMA_VERSION
from .model.spec import check_term_file, model_options_from_spec, model_spec, thermal_model_from_spec, user_terms
from .outputs import atomic_write_text
from .yamlfile import read_yaml_file


def write(fitted: FittedModel | FitResult, path: str | os.PathLike, *, command: str | None = None,
          input_uncertainty: dict | None = None) -> Path:
    """Write a fitted model (or a fit result's) as parameter YAML, atomically.

    ``command``: what to record as ``provenance.command`` (default: the command of the fit);
    ``input_uncertainty``: the report of :func:`tyrefit.derived_fit.input_uncertainty`, written as each
    parameter's ``input_spread``, ``input_worst`` and ``input_dominant`` (:meth:`FittedModel.with_input_uncertainty`).
    """
    fm = fitted.fitted if isinstance(fitted, FitResult) else fitted
    if command is not None:
        fm = fm.with_command(command)
    if input_uncertainty is not None:
        fm = fm.with_input_uncertainty(input_uncertainty)
    atomic_write_text(path, fm.dumps(base=Path(path).parent))
    return Path(path)


def load(path: str | os.PathLike, *, trust_terms: bool = False) -> FittedModel:
    """Read and validate a parameter file (clear error for a wrong schema, missing key, unknown unit).

    Loading runs no code: a file whose model has a user term (Python code) is refused
    unless ``trust_terms`` is true; see :func:`thermal_model_from_spec`.
    """
    p = Path(path)
    return FittedModel.from_dict(read_yaml_file(p, "parameter file"), where=str(p), base=p.parent,
                                 trust_terms=trust_terms)


__all__ = ["write", "load", "SCHEMA_NAME", "SCHEMA_VERSION", "check_term_file", "model_spec",
           "model_options_from_spec", "thermal_model_from_spec", "user_terms"]
