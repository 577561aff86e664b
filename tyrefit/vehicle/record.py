"""The car that travels with fitted parameters.

A p1 fitted on derived slips is right only for the car description that derived them, so a fit on
derived inputs records that description in the parameter file, and the race optimiser reads it
back::

    car:
      description: {schema: ..., mass: 740.0 kg, ..., tyre: {..., combined_slip: similarity}}
      sha256: 5f0c...            # of the car file given, else of the description's canonical text
      source: cars/gt.yaml       # or "api" (a Car object)
      derived_channels: [fx_FL, fy_FL, ...]
      input_uncertainty: {perturbations: {...}, combined_slip: {...}, refits: 17}   # with --input-uncertainty

and each fitted parameter gains ``input_spread``, ``input_worst`` and ``input_dominant`` (the
car or tyre parameter with the largest share of the spread; :func:`tyrefit.derived_fit.input_uncertainty`).

Everything here works on plain dicts: :func:`car_record` builds the entry a fit result's source
carries, :func:`params_car_block` the parameter file's ``car`` block, :func:`annotate_parameters`
adds the input uncertainty, :func:`recorded_car` reads the car back (no code runs:
:func:`~tyrefit.vehicle.carfile.car_from_dict`), and :func:`car_differences` names the keys in
which two cars differ.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from ..exceptions import CarFileError
from .car import Car
from .carfile import car_from_dict
from .carschema import car_to_dict, car_yaml

__all__ = ["annotate_parameters", "car_differences", "car_record", "params_car_block", "recorded_car"]

#: the per-parameter keys :func:`annotate_parameters` writes
UNCERTAINTY_KEYS = ("input_spread", "input_worst", "input_dominant")


def car_record(car: Car, path: str | os.PathLike | None = None) -> dict:
    """The description of ``car`` with its sha256 (of the file at ``path`` when given) and source."""
    if path is not None:
        digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    else:
        digest = hashlib.sha256(car_yaml(car).encode()).hexdigest()
    return {"description": car_to_dict(car), "sha256": digest, "source": str(path) if path is not None else "api"}


def params_car_block(sources: list[dict]) -> dict | None:
    """The ``car`` block of a parameter file from a fit result's sources (None if no source has a car)."""
    for s in sources:
        if s.get("car"):
            return {**s["car"], "derived_channels": sorted(s.get("derived") or {})}
    return None


def annotate_parameters(data: dict, uncertainty: dict) -> dict:
    """``data`` (a parameter file as a dict) with the input uncertainty of each fitted parameter
    (``corners.<C>.parameters.<p>.input_*``) and its settings under ``car.input_uncertainty``."""
    for c, block in uncertainty.get("corners", {}).items():
        entries = data.get("corners", {}).get(c, {}).get("parameters", {})
        for name, e in block["parameters"].items():
            if name in entries:
                entries[name].update({k: e[k] for k in UNCERTAINTY_KEYS})
    settings = {k: uncertainty[k] for k in ("perturbations", "combined_slip", "refits") if k in uncertainty}
    data.setdefault("car", {})["input_uncertainty"] = settings
    return data


def recorded_car(raw: Any, where: str = "parameter file") -> Car | None:
    """The car a parameter file records (``car.description``), or None when it records none."""
    block = raw.get("car") if isinstance(raw, dict) else None
    if block is None:
        return None
    if not isinstance(block, dict) or not isinstance(block.get("description"), dict):
        raise CarFileError(f"{where}: car: expected a mapping with a `description` (the car description the "
                           "fit derived its inputs with); refit with `tyrefit fit FILE --car car.yaml`")
    return car_from_dict(block["description"], where=f"{where}: car.description")


def car_differences(a: Car, b: Car) -> list[str]:
    """The car-file keys (``aero.cla``, ``tyre.peak_slip_angle``, ...) in which ``a`` and ``b`` differ."""
    def flat(d: dict, prefix: str = "") -> dict:
        out: dict = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[prefix + k] = v
        return out

    fa, fb = flat(car_to_dict(a)), flat(car_to_dict(b))
    return sorted(k for k in set(fa) | set(fb) if fa.get(k) != fb.get(k))
