"""The car description file (YAML): the :class:`~tyrefit.vehicle.car.Car` that the generator drives,
the race optimiser optimises and :mod:`tyrefit.vehicle.derive` estimates wheel inputs with.

Schema ``tyrefit.car`` version 1 (see ``docs/car.md`` for filling one in from a spec sheet)::

    schema: {name: tyrefit.car, version: 1}
    name: sample car
    mass: 740 kg                      # with driver and the fuel at the start of the stint
    cog_height: 0.30 m
    wheelbase: 3.6 m
    weight_front: 46 %                # static front share of the weight
    track: {front: 1.60 m, rear: 1.55 m}
    aero: {cla: 4.5 m^2, cda: 1.4 m^2, balance: 45 %, air_density: 1.2 kg/m^3,
           ride_height_sensitivity: 0 1/m}          # the last two optional
    roll_balance: 52 %                # front share of the roll stiffness (lateral load transfer)
    brake_bias: 58 %                  # front share of the braking force
    driven_axle: rear                 # rear, front or all
    diff_lock: 0.5                    # 0 open ... 1 locked          (optional)
    power: 700 kW                     # at the wheels                  (optional)
    steering_ratio: 12                # steering wheel / road wheel    (optional)
    wheel_radius: 0.33 m
    suspension: {...}                 # spring and anti-roll-bar rates (optional, needed for dampers)
    tyre: {...}                       # optional: peak slips or Magic-Formula coefficients

Every quantity is a number in the canonical unit (the unit shown above) or a string
``"<number> <unit>"`` in any unit of the same dimension (``"1630 lb"``, ``"300 mm"``,
``"46 %"``).  Reading uses the bounded safe loader of :mod:`tyrefit.yamlfile`: loading a car file never runs code.
Every error is a :class:`~tyrefit.exceptions.CarFileError` naming the file, the key and
what to write instead.
"""

from __future__ import annotations

import math
import os
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import brentq

from ..exceptions import CarFileError, UnitError
from ..io.units import convert
from ..yamlfile import check_schema, read_yaml_file, short
from .car import DRIVEN_AXLES, Car
from .carschema import (CAR_KEYS, SUSPENSION_KEYS, TYRE_COMMON_KEYS, TYRE_MF_KEYS, TYRE_PEAK_KEYS, SCHEMA_NAME,
                        SCHEMA_VERSION, car_to_dict, car_yaml)
from .errors import VehicleError
from .suspension import Suspension
from .tyre import COMBINED_SLIP_LAWS, Tyre

__all__ = ["SCHEMA_NAME", "SCHEMA_VERSION", "car_from_dict", "car_to_dict", "car_yaml", "load_car", "perturbed",
           "sample_car_path", "write_car"]

def sample_car_path() -> Path:
    """The bundled description of the generator's default car (``tyrefit/data/cars/sample_car.yaml``)."""
    return Path(__file__).resolve().parents[1] / "data" / "cars" / "sample_car.yaml"


# ------------------------------------------------------------------ reading
def load_car(path: str | os.PathLike) -> Car:
    """Read and validate a car description; :class:`CarFileError` names the file and the key."""
    p = Path(path)
    return car_from_dict(read_yaml_file(p, "car description", CarFileError), where=str(p))


def car_from_dict(data: Any, *, where: str = "car") -> Car:
    """The :class:`Car` a parsed car description describes (see the module docstring)."""
    if not isinstance(data, dict):
        raise CarFileError(f"{where}: expected a mapping of car keys (schema, mass, cog_height, ...), "
                           f"got {type(data).__name__}; start from `tyrefit/data/cars/sample_car.yaml`")
    check_schema(data, where, SCHEMA_NAME, SCHEMA_VERSION, "car description", CarFileError)
    known = {k.split(".")[0] for k, *_ in CAR_KEYS} | {"schema", "name", "driven_axle", "wheel_radius",
                                                         "suspension", "tyre"}
    _no_unknown(data, known, where, "")
    for block, keys in (("track", ("front", "rear")),
                        ("aero", ("cla", "cda", "balance", "air_density", "ride_height_sensitivity"))):
        if block in data:
            _no_unknown(_block(data, block, where), set(keys), where, block + ".")
    values: dict[str, Any] = {}
    for key, attr, unit, required, lo, hi, text in CAR_KEYS:
        v = _quantity(data, key, unit, required, lo, hi, text, where)
        if v is not None:
            values[attr] = v
    axle = data.get("driven_axle", "rear")
    if axle not in DRIVEN_AXLES:
        raise CarFileError(f"{where}: driven_axle: {short(axle)} is not a driven axle; "
                           f"write one of {', '.join(DRIVEN_AXLES)}")
    values["driven_axle"] = axle
    radius = _quantity(data, "wheel_radius", "m", True, 0.1 - 1e-12, 1.0 + 1e-12,
                       "a loaded rolling radius from 0.1 m to 1 m", where)
    values["tyre"] = _tyre(data.get("tyre"), radius, where)
    if data.get("suspension") is not None:
        block = _block(data, "suspension", where)
        _no_unknown(block, {k for k, *_ in SUSPENSION_KEYS}, where, "suspension.")
        values["suspension"] = Suspension(**{k: _quantity(block, k, u, True, lo, hi, t, where, "suspension.")
                                             for k, u, lo, hi, t in SUSPENSION_KEYS})
    try:
        return Car(**values)
    except VehicleError as exc:  # combinations the per-key checks cannot see
        raise CarFileError(f"{where}: {exc}") from None


def _tyre(block: Any, radius: float, where: str) -> Tyre:
    """The tyre: peak slips (``peak_slip_angle`` ...) or Magic-Formula coefficients (``B_lateral`` ...)."""
    if block is None:
        return Tyre(radius=radius)
    if not isinstance(block, dict):
        raise CarFileError(f"{where}: tyre: expected a mapping (peak slips or Magic-Formula coefficients), "
                           f"got {short(block)}")
    peak = {k for k, *_ in TYRE_PEAK_KEYS} & set(block)
    mf = {k for k, *_ in TYRE_MF_KEYS} & set(block)
    if peak and mf:
        raise CarFileError(f"{where}: tyre: give either peak slips ({', '.join(sorted(peak))}) or Magic-Formula "
                           f"coefficients ({', '.join(sorted(mf))}), not both")
    table = TYRE_MF_KEYS if mf else TYRE_PEAK_KEYS
    _no_unknown(block, {k for k, *_ in TYRE_COMMON_KEYS + table} | {"combined_slip"}, where, "tyre.")
    law = block.get("combined_slip", "similarity")
    if law not in COMBINED_SLIP_LAWS:
        raise CarFileError(f"{where}: tyre.combined_slip: {short(law)} is not a combined-slip law; write one of "
                           f"{', '.join(COMBINED_SLIP_LAWS)} (docs/car.md)")
    given = {k: _quantity(block, k, u, False, lo, hi, t, where, "tyre.")
             for k, u, lo, hi, t in TYRE_COMMON_KEYS + table}
    given = {k: v for k, v in given.items() if v is not None}
    if mf:
        missing = [k for k, *_ in TYRE_MF_KEYS if k not in given]
        if missing:
            raise CarFileError(f"{where}: tyre.{missing[0]}: missing; Magic-Formula coefficients need "
                               "B_lateral, B_longitudinal, C and E")
        given.update(_peaks_from_mf(given.pop("B_lateral"), given.pop("B_longitudinal"), given.pop("C"),
                                    given.pop("E"), where))
    try:
        return Tyre(radius=radius, combined_slip=law, **given)
    except VehicleError as exc:
        raise CarFileError(f"{where}: tyre: {exc}") from None


def _peaks_from_mf(b_lat: float, b_long: float, c: float, e: float, where: str) -> dict[str, float]:
    """Peak slips and B*C of the tyre's normalised curve from raw Magic-Formula coefficients.

    ``F = D sin(C atan(B x - E (B x - atan(B x))))`` peaks where the argument is ``tan(pi / (2 C))``;
    with ``u = B x`` that is the root ``u_p`` of ``u - E (u - atan u) = tan(pi / (2 C))``, the same
    for both directions (one C and E).  Peak slips ``x_p = u_p / B`` (lateral: of ``tan(alpha)``)
    and the stiffness ratio ``k = u_p C``.  Coefficients whose peak falls outside the tyre model's
    ranges are refused under the file's own keys, with the values that would do.
    """
    target = math.tan(math.pi / (2.0 * c))
    # the left side, (1 - E) u + E atan(u), exceeds (1 - E) u - |E| pi / 2, so the root lies below half of
    # ``top`` (the factor 2 keeps the sign at ``top`` clear of round-off when 1 - E is tiny)
    top = 2.0 * (target + abs(e) * math.pi / 2.0) / (1.0 - e) + 1.0
    u_p = brentq(lambda u: (1.0 - e) * u + e * math.atan(u) - target, 0.0, top)
    k_lo, k_hi = _range("stiffness_ratio", TYRE_PEAK_KEYS)
    k = u_p * c
    if not k_lo <= k <= k_hi:
        e_at = [(u - target) / (u - math.atan(u)) for u in (k_lo / c, k_hi / c)]
        e_lo, e_hi = e_at[0], min(e_at[1], 1.0)
        lo, hi = _range("E", TYRE_MF_KEYS)
        hint = (f"with C={c!r}, give E from {e_lo:.4g} to {e_hi:.4g}" if e_hi > lo and e_lo < hi else
                f"no E from {lo:g} to {hi:g} does with C={c!r}: give a C further from 1")
        raise CarFileError(f"{where}: tyre.E: E={e!r} with C={c!r} puts the force peak at B*slip = {u_p:.4g}, "
                           f"a stiffness ratio B*C of {k:.4g}, which must be from {k_lo:g} to {k_hi:g}; {hint}")
    out = {"peak_slip_angle": math.atan(u_p / b_lat), "peak_slip_ratio": u_p / b_long, "shape": c,
           "stiffness_ratio": k}
    for key, attr, need, unit in (("B_lateral", "peak_slip_angle", u_p / math.tan(_range(
            "peak_slip_angle", TYRE_PEAK_KEYS)[1]), " 1/rad"), ("B_longitudinal", "peak_slip_ratio",
                                                              u_p / _range("peak_slip_ratio", TYRE_PEAK_KEYS)[1], "")):
        lo, hi = _range(attr, TYRE_PEAK_KEYS)
        if not lo < out[attr] < hi:
            raise CarFileError(f"{where}: tyre.{key}: {b_lat if key == 'B_lateral' else b_long:g}{unit} with C={c!r} "
                               f"and E={e!r} puts the force peak at {attr.replace('_', ' ')} {out[attr]:.4g}, "
                               f"which must be below {hi:g}: give {key} above {need:.4g}{unit}")
    return out


def _range(key: str, table) -> tuple[float, float]:
    """The (lo, hi) a key table gives ``key``."""
    return next((lo, hi) for k, _u, lo, hi, _t in table if k == key)


def _block(data: dict, key: str, where: str) -> dict:
    value = data.get(key)
    if not isinstance(value, dict):
        raise CarFileError(f"{where}: {key}: expected a mapping, got {short(value)}; see "
                           "tyrefit/data/cars/sample_car.yaml for the layout")
    return value


def _no_unknown(block: dict, known: set[str], where: str, prefix: str) -> None:
    unknown = sorted(str(k) for k in set(block) - known)
    if unknown:
        import difflib

        close = difflib.get_close_matches(unknown[0], sorted(known), n=1)
        hint = f" (did you mean {prefix}{close[0]}?)" if close else ""
        raise CarFileError(f"{where}: {prefix}{unknown[0]}: unknown key{hint}; known keys here: "
                           f"{', '.join(sorted(known))}")


def _quantity(block: dict, key: str, unit: str, required: bool, lo: float, hi: float, text: str, where: str,
              prefix: str = "") -> float | None:
    """The value of ``key`` (``a.b`` nests) in ``unit``: a number, or a string ``"<number> <unit>"``."""
    node: Any = block
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    name = prefix + key
    shown = unit or "a number"
    if node is None:
        if required:
            raise CarFileError(f"{where}: {name}: missing; write e.g. `{name}: {_example(unit)}`")
        return None
    if isinstance(node, bool) or not isinstance(node, (int, float, str)):
        raise CarFileError(f"{where}: {name}: {short(node)} is not a quantity; write a number in {shown} "
                           f"or a string such as `{name}: {_example(unit)}`")
    if isinstance(node, str):
        number, _, given_unit = node.strip().partition(" ")
        try:
            value = float(number)
        except ValueError:
            raise CarFileError(f"{where}: {name}: {node!r} is not a quantity; write `<number> <unit>`, "
                               f"e.g. `{name}: {_example(unit)}`") from None
        try:
            value = float(convert(np.array([value]), name, given_unit.strip() or unit, unit, where)[0])
        except UnitError:
            raise CarFileError(f"{where}: {name}: unit {given_unit.strip()!r} cannot be converted to "
                               f"{shown}; write e.g. `{name}: {_example(unit)}`") from None
    else:
        value = float(node)
    if not (math.isfinite(value) and lo < value < hi):
        raise CarFileError(f"{where}: {name}: {value:g}{' ' + unit if unit else ''} is out of range; "
                           f"it must be {text}")
    return value


def _example(unit: str) -> str:
    return {"kg": "740 kg", "m": "0.30 m", "": "0.5", "m^2": "4.5 m^2", "kg/m^3": "1.2 kg/m^3",
            "1/m": "0 1/m", "W": "700 kW", "m/s^2": "9.81 m/s^2", "N/m": "200 kN/m", "N": "4000 N",
            "rad": "0.17 rad", "1/rad": "10 1/rad"}.get(unit, f"1 {unit}")


# ------------------------------------------------------------------ writing
def write_car(car: Car, path: str | os.PathLike, *, name: str = "") -> Path:
    """Write ``car`` as a car description, atomically; :func:`load_car` reads back the same car."""
    car.to_yaml(path, name=name)
    return Path(path)


def perturbed(car: Car, **factors: float) -> Car:
    """``car`` with attributes scaled: ``perturbed(car, mass=1.02, cog_height=0.9)``.  ``aero``
    scales ClA and CdA together; ``roll_balance`` is clipped into (0, 1)."""
    known = {f.name for f in fields(Car)}
    changes: dict[str, float] = {}
    for key, factor in factors.items():
        for attr in (("cla", "cda") if key == "aero" else (key,)):
            if attr not in known:
                raise ValueError(f"unknown car attribute {attr!r}")
            changes[attr] = getattr(car, attr) * float(factor)
    if "roll_balance" in changes:
        changes["roll_balance"] = min(max(changes["roll_balance"], 1e-3), 1.0 - 1e-3)
    return replace(car, **changes)
