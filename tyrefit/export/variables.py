"""The variable table every export is written from: one fitted model, its corners, names and units.

:func:`fitted_model` reads a parameter file (the one place an export reads it) into an
:class:`ExportModel`: the :class:`~tyrefit.model.BuiltModel` the fit used, the corners to export,
their fitted parameters and initial states, and the variables of the exported model in one order:

inputs
    the model's inputs: channels shared by the four wheels (car speed, air and track temperature,
    any shared channel a term reads, e.g. ``distance``) once, then each corner's own
    (``FL.wheel_vx``, ``FL.fx``, ...). The model input ``time`` is the exported model's time.
parameters
    per corner, the model's parameters (``FL.p1``, ...) with the fitted values and the bounds, then
    the initial states (``FL.tread0``, ``FL.carcass0``).
states
    per corner, the model's states (``FL.state.tread``, ``FL.state.carcass``, then a sensor's own states).
outputs
    per corner, the sensor reading, both temperatures and every heat flow by term name
    (``FL.sensor``, ``FL.tread``, ``FL.carcass``, ``FL.Q.friction``, ...).

:meth:`ExportModel.corner_equations` evaluates the built model's own CasADi functions
(``rhs``, ``output``, ``flows``, ``step``) on symbols laid out in this order, so every export
is the model that was fitted, not a re-derivation.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._version import __version__
from ..exceptions import ExportError
from ..io.schema import CHANNELS, CORNERS

__all__ = ["ExportModel", "Variable", "fitted_model", "fmi_unit", "unit_definitions"]

#: the model's input that is the exported model's own time
TIME = "time"


@dataclass(frozen=True)
class Variable:
    """One variable of the exported model."""

    name: str             #: structured name, e.g. ``FL.fx``
    unit: str             #: tyrefit unit text ("" or "1": dimensionless)
    description: str
    corner: str | None = None
    start: float | None = None
    min: float | None = None
    max: float | None = None


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def fitted_model(path: str | Path, corners: list[str] | None = None, *, trust_terms: bool = False) -> "ExportModel":
    """The model a parameter file describes, for the given corners (default: every corner it has).

    The file is read only here, through :func:`tyrefit.params.load` and the model it builds.
    """
    from .. import params as P

    pf = P.load(path, trust_terms=trust_terms)
    have = list(pf.corners)
    chosen = list(corners) if corners else [c for c in CORNERS if c in have]
    for c in chosen:
        if c not in CORNERS:
            raise ExportError(f"--corner {c!r}: unknown corner; use one of {', '.join(CORNERS)}")
        if c not in have:
            raise ExportError(f"--corner {c}: {path} has no parameters for {c}; it has {', '.join(have)}")
    built = pf.build()
    params = {c: pf.parameters(c) for c in chosen}
    init = {c: pf.initial_state(c) for c in chosen}
    return ExportModel(str(path), _sha256(path), built.model.signature(), built, tuple(chosen), params, init)


@dataclass(frozen=True)
class ExportModel:
    """A fitted model ready to export: the built model, the corners, their values, and the variable table."""

    source: str                      #: the parameter file
    sha256: str                      #: of the parameter file
    signature: str                   #: the model's structure key (``ThermalModel.signature``)
    built: Any                       #: the :class:`~tyrefit.model.BuiltModel`
    corners: tuple[str, ...]
    params: dict                     #: corner -> :class:`~tyrefit.model.Parameters`
    initial: dict                    #: corner -> {tread_temp_C, carcass_temp_C}

    # -------------------------------------------------------------- provenance
    @property
    def provenance(self) -> dict[str, str]:
        return {"parameter_file": Path(self.source).name, "parameter_file_sha256": self.sha256,
                "tyrefit_version": __version__, "model_signature": self.signature, "casadi_version": ca.__version__}

    def describe(self) -> str:
        """One line for a model description: what the model is and where it came from."""
        terms = ", ".join(self.built.term_names + [s.name for s in self.built.sensors])
        return (f"tyrefit tread/carcass tyre thermal model ({terms}) for {', '.join(self.corners)}, "
                f"fitted in {Path(self.source).name} (sha256 {self.sha256}); tyrefit {__version__}, "
                f"model signature {self.signature}")

    # ------------------------------------------------------------------ inputs
    @property
    def shared_inputs(self) -> list[str]:
        """Model inputs that are one channel for the whole car (not ``time``)."""
        return [n for n in self.built.input_names if n != TIME and not CHANNELS[n].per_corner]

    @property
    def corner_inputs(self) -> list[str]:
        return [n for n in self.built.input_names if n != TIME and CHANNELS[n].per_corner]

    @property
    def reads_time(self) -> bool:
        return TIME in self.built.input_names

    @property
    def inputs(self) -> list[Variable]:
        out = [Variable(n, CHANNELS[n].unit, CHANNELS[n].description, start=_input_start(n))
               for n in self.shared_inputs]
        for c in self.corners:
            out += [Variable(f"{c}.{n}", CHANNELS[n].unit, f"{CHANNELS[n].description}, {c}", c, _input_start(n))
                    for n in self.corner_inputs]
        return out

    def input_rows(self, corner: str) -> list[int | None]:
        """For each of the model's inputs (``input_names``), its row in :attr:`inputs` (None: time)."""
        names = [v.name for v in self.inputs]
        rows: list[int | None] = []
        for n in self.built.input_names:
            if n == TIME:
                rows.append(None)
            else:
                rows.append(names.index(f"{corner}.{n}" if CHANNELS[n].per_corner else n))
        return rows

    # -------------------------------------------------------------- parameters
    def parameter_vector(self, corner: str) -> np.ndarray:
        return self.built.param_vector(self.params[corner])

    def initial_state(self, corner: str) -> np.ndarray:
        init = self.initial[corner]
        return self.built.initial_state(float(init["tread_temp_C"]), float(init["carcass_temp_C"]))

    def constants(self, corner: str) -> np.ndarray:
        return self.built.constants(corner)

    @property
    def parameters(self) -> list[Variable]:
        out = []
        for c in self.corners:
            for name in self.built.param_names:
                p = self.params[c][name]
                lo, hi = p.bounds
                out.append(Variable(f"{c}.{name}", p.unit, f"{p.description or name}, {c}", c, float(p.value),
                                    lo if math.isfinite(lo) else None, hi if math.isfinite(hi) else None))
            x0 = self.initial_state(c)
            out.append(Variable(f"{c}.tread0", "degC", f"initial tread temperature, {c}", c, float(x0[0])))
            out.append(Variable(f"{c}.carcass0", "degC", f"initial carcass temperature, {c}", c, float(x0[1])))
        return out

    # ------------------------------------------------------------------ states
    @property
    def states(self) -> list[Variable]:
        out = []
        for c in self.corners:
            for k, s in enumerate(self.built.state_names):
                what = {"tread": "tread temperature", "carcass": "carcass temperature"}.get(
                    s, f"sensor state {s} (starts at the tread temperature)")
                out.append(Variable(f"{c}.state.{s}", "degC", f"{what}, {c}", c, float(self.initial_state(c)[k])))
        return out

    # ----------------------------------------------------------------- outputs
    @property
    def outputs(self) -> list[Variable]:
        out = []
        for c in self.corners:
            out += [Variable(f"{c}.sensor", "degC", f"what the tread sensor reads, {c}", c),
                    Variable(f"{c}.tread", "degC", f"tread temperature, {c}", c),
                    Variable(f"{c}.carcass", "degC", f"carcass temperature, {c}", c)]
            for t in self.built.terms:
                into = ", ".join(f"{'+' if s > 0 else '-'}{b}" for b, s in t.into.items())
                out.append(Variable(f"{c}.Q.{t.name}", "W", f"heat flow {t.name} ({into}), {c}", c))
        return out

    # --------------------------------------------------------------- equations
    def model_inputs(self, corner: str, u_all, time=None):
        """The corner's model inputs (``input_names`` order) picked from every input of :attr:`inputs`."""
        parts = []
        for row in self.input_rows(corner):
            if row is None:
                if time is None:
                    raise ExportError("the model reads time, but this export has no time variable")
                parts.append(time)
            else:
                parts.append(u_all[row])
        return ca.vertcat(*parts)

    def corner_equations(self, corner: str, x, u_all, p, time=None) -> dict:
        """The model's equations of one corner on symbols (SX or MX) in the table's layout.

        ``x``: the corner's full state (degC); ``u_all``: every input of :attr:`inputs`;
        ``p``: the corner's parameters (``param_names`` order); ``time``: the model's time.
        Returns ``xdot`` and ``outputs`` (the corner's rows of :attr:`outputs`), from the built
        model's own functions.
        """
        b = self.built
        u = self.model_inputs(corner, u_all, time)
        c = ca.DM(self.constants(corner))
        outs = ca.vertcat(b.output(x, u, p, c), x[0], x[1], b.flows(x, u, p, c))
        return {"xdot": b.rhs(x, u, p, c), "outputs": outs}

    @property
    def corner_sizes(self) -> tuple[int, int, int]:
        """Per corner: states, parameters (with the two initial temperatures), outputs."""
        b = self.built
        return b.nx, b.np + 2, 3 + len(b.terms)


def _input_start(name: str) -> float:
    """A harmless start value for an input before the importer sets it."""
    from ..model.constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C

    return {"ambient_temp": DEFAULT_AMBIENT_C, "track_temp": DEFAULT_TRACK_C, "fz": 3000.0}.get(name, 0.0)


# ------------------------------------------------------------------- units
#: FMI base-unit exponents and offset of the units tyrefit channels use that pint cannot reduce as FMI does
_SPECIAL = {"degC": ({"K": 1}, 1.0, 273.15), "K": ({"K": 1}, 1.0, 0.0), "rad": ({"rad": 1}, 1.0, 0.0),
            "rad/s": ({"rad": 1, "s": -1}, 1.0, 0.0)}
_PINT_TO_FMI = {"kilogram": "kg", "meter": "m", "second": "s", "kelvin": "K", "ampere": "A", "mole": "mol",
                "candela": "cd"}


def fmi_unit(unit: str) -> str | None:
    """The FMI unit name of a tyrefit unit text; None for a dimensionless one."""
    u = str(unit).strip()
    return None if u in ("", "1") else u


def _base_unit(unit: str) -> tuple[dict[str, int], float, float] | None:
    if unit in _SPECIAL:
        return _SPECIAL[unit]
    import pint

    from ..io.units import registry

    ureg = registry()
    text = re.sub(r"\bper\b", "/", unit).replace("^", "**")
    try:
        q = ureg.Quantity(1.0, ureg.parse_units(text)).to_base_units()
    except (pint.errors.PintError, AttributeError, TypeError, ValueError, SyntaxError):  # declared by name only
        return None
    exps = {}
    for name, power in q.unit_items():
        if name not in _PINT_TO_FMI or float(power) != int(power):
            return None
        exps[_PINT_TO_FMI[name]] = int(power)
    return exps, float(q.magnitude), 0.0


def unit_definitions(variables: list[Variable]) -> list[tuple[str, dict[str, int], float, float]]:
    """``(name, base-unit exponents, factor, offset)`` of every unit the variables use, in first-use order
    (empty exponents: a unit tyrefit cannot reduce to SI base units, declared by name only)."""
    seen: dict[str, tuple[str, dict[str, int], float, float]] = {}
    for v in variables:
        name = fmi_unit(v.unit)
        if name is None or name in seen:
            continue
        base = _base_unit(name)
        seen[name] = (name, *(base if base else ({}, 1.0, 0.0)))
    return list(seen.values())
