"""Unit parsing and conversion to the canonical units (a thin layer over pint).

Telemetry files spell units in many ways: MoTeC writes ``C`` and ``F`` for
degrees Celsius and Fahrenheit (which pint would read as coulomb and farad),
``%`` for a slip ratio in percent, ``deg`` for angles, ``kph``... This module
normalises these spellings (:data:`ALIASES`), checks that a declared unit has
the dimension the channel needs, and converts arrays to the canonical unit.

The pint registry is built lazily (it takes a few tenths of a second), and no
registry is built at all when every unit already is the canonical one.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from ..exceptions import UnitError

#: spellings found in loggers' exports -> a pint-parsable unit ("" = dimensionless)
ALIASES: dict[str, str] = {
    "": "",
    "-": "",
    "1": "",
    "ratio": "",
    "none": "",
    "c": "degC",
    "°c": "degC",
    "degc": "degC",
    "deg c": "degC",
    "celsius": "degC",
    "f": "degF",
    "°f": "degF",
    "degf": "degF",
    "deg f": "degF",
    "fahrenheit": "degF",
    "k": "kelvin",
    "kelvin": "kelvin",
    "%": "percent",
    "pct": "percent",
    "deg": "degree",
    "°": "degree",
    "degrees": "degree",
    "kph": "km/h",
    "km/h": "km/h",
    "kmh": "km/h",
    "mph": "mile/hour",
    "m/s": "m/s",
    "ms": "millisecond",
    "psi": "psi",
    "psig": "psi",
    "bar": "bar",
    "mbar": "millibar",
    "kpa": "kPa",
    "pa": "Pa",
    "n": "newton",
    "kn": "kilonewton",
    "lbf": "lbf",
    "s": "second",
    "sec": "second",
    "m": "meter",
    "km": "kilometer",
    "rad": "radian",
    "g": "standard_gravity",
    "mm": "millimeter",
    "deg/s": "degree/second",
    "rpm": "revolutions_per_minute",
}

#: what a dimension is called in error messages: reference unit -> name
_DIMENSION_NAMES_BY_UNIT = {
    "degC": "a temperature", "m/s": "a velocity", "m": "a length", "s": "a time", "N": "a force",
    "Pa": "a pressure", "dimensionless": "a dimensionless number or angle", "kg": "a mass",
    "m/s**2": "an acceleration", "W": "a power", "J": "an energy",
}


@lru_cache(maxsize=1)
def registry() -> Any:
    """The shared pint UnitRegistry (built on first use)."""
    import pint

    ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    return ureg


def normalise(unit: str | None) -> str:
    """Map a unit spelling to a pint-parsable string (``"C" -> "degC"``, ``"%" -> "percent"``)."""
    if unit is None:
        return ""
    text = str(unit).strip()
    return ALIASES.get(text.lower(), text)


def _canonical_key(unit: str) -> str:
    return normalise(unit).replace(" ", "")


@lru_cache(maxsize=256)
def _parse(unit: str) -> Any:
    ureg = registry()
    try:
        return ureg.Unit(unit)
    except Exception as exc:  # pint raises several unrelated types for bad input
        raise UnitError(f"unknown unit {unit!r}: {exc}") from None


def _dimension(unit: str) -> str:
    """The dimension of ``unit`` as text in one order (pint's own text depends on how the unit was
    written: ``hp`` and ``W`` print their equal dimensions in different orders)."""
    dims = _parse(unit or "dimensionless").dimensionality
    return " * ".join(f"{k} ** {v:g}" if v != 1 else k for k, v in sorted(dims.items())) or "dimensionless"


@lru_cache(maxsize=1)
def _dimension_names() -> dict[str, str]:
    return {_dimension(u): name for u, name in _DIMENSION_NAMES_BY_UNIT.items()}


def _dim_name(dim: str) -> str:
    return _dimension_names().get(dim, dim)


def same_unit(a: str | None, b: str | None) -> bool:
    """True when two spellings name the same unit (no conversion needed)."""
    ka, kb = _canonical_key(a or ""), _canonical_key(b or "")
    if ka == kb:
        return True
    if {ka, kb} <= {"", "dimensionless"}:
        return True
    try:
        ua, ub = _parse(ka), _parse(kb)
    except UnitError:
        return False
    return ua == ub


def check_unit(channel: str, declared: str, canonical: str, where: str = "") -> None:
    """Raise :class:`UnitError` unless ``declared`` can be converted to ``canonical``."""
    src = normalise(declared)
    dst = normalise(canonical)
    if same_unit(src, dst):
        return
    loc = f" in {where}" if where else ""
    try:
        src_dim = _dimension(src)
    except UnitError:
        raise UnitError(
            f"channel {channel}{loc} declares unknown unit {declared!r}; "
            f"use a unit pint understands, e.g. {canonical or 'an empty unit'!r}"
        ) from None
    dst_dim = _dimension(dst)
    # angles are dimensionless in pint, but a slip ratio in degrees is still wrong
    angle_mismatch = (src_dim == dst_dim == "dimensionless"
                      and _is_angle(src) != _is_angle(dst) and not _is_ratio_like(src, dst))
    if src_dim != dst_dim or angle_mismatch:
        want = _dim_name(dst_dim)
        got = _dim_name(src_dim)
        if angle_mismatch:
            got = "an angle" if _is_angle(src) else "a number, not an angle"
            want = "an angle" if _is_angle(dst) else "a number (not an angle)"
        raise UnitError(
            f"channel {channel}{loc} declares unit {declared!r} ({got}), but it must be "
            f"{want} (canonical unit {canonical or 'dimensionless'!r}); fix the unit in the "
            "file's units row or the channel map"
        )


def _is_angle(unit: str) -> bool:
    if not unit:
        return False
    name = str(_parse(unit))
    return any(word in name for word in ("radian", "degree", "arcminute", "arcsecond", "turn", "gradian"))


def _is_ratio_like(src: str, dst: str) -> bool:
    return {src, dst} <= {"", "percent", "dimensionless"}


def convert(values: np.ndarray, channel: str, declared: str | None, canonical: str,
            where: str = "") -> np.ndarray:
    """Convert ``values`` from the ``declared`` unit to ``canonical``.

    ``declared`` None or equal to ``canonical`` returns ``values`` unchanged
    (no pint call).  Raises :class:`UnitError` for an unknown unit or one of
    the wrong dimension.
    """
    if declared is None or same_unit(declared, canonical):
        return values
    check_unit(channel, declared, canonical, where)
    src = normalise(declared)
    dst = normalise(canonical)
    ureg = registry()
    q = ureg.Quantity(np.asarray(values, dtype=float), src or "dimensionless")
    return np.asarray(q.to(dst or "dimensionless").magnitude, dtype=float)


def road_speeds_apart(channels: dict, diag=None) -> None:
    """Rename, in place, each ``wheel_speed_C`` declared in a speed unit (m/s, km/h, mph: a road speed,
    as many loggers log it) to ``wheel_road_speed_C``, whose canonical unit is m/s; say so in
    ``diag.note``.  The car's wheel radius turns it into rad/s when the inputs are derived."""
    for name in [n for n, ch in channels.items() if n.startswith("wheel_speed_") and ch.unit
                 and _is_velocity(ch.unit)]:
        ch = channels.pop(name)
        ch.name = name.replace("wheel_speed", "wheel_road_speed")
        channels[ch.name] = ch
        if diag is not None:
            diag.note(f"{name} ({ch.source}) is logged in {ch.unit}, a road speed: converted to m/s as "
                      f"{ch.name}; the car's wheel radius turns it into rad/s when the inputs are derived")


def _is_velocity(unit: str) -> bool:
    try:
        return _dim_name(_dimension(normalise(unit))) == "a velocity"
    except UnitError:  # an unknown unit: the conversion says so
        return False


def convert_from_canonical(values: np.ndarray, channel: str, canonical: str, target: str) -> np.ndarray:
    """Inverse of :func:`convert` (used by the writers to produce non-SI files)."""
    if same_unit(target, canonical):
        return np.asarray(values, dtype=float)
    check_unit(channel, target, canonical)
    ureg = registry()
    q = ureg.Quantity(np.asarray(values, dtype=float), normalise(canonical) or "dimensionless")
    return np.asarray(q.to(normalise(target) or "dimensionless").magnitude, dtype=float)
